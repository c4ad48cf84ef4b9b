"""The paper's per-trial metrics, computed from the logged streams (domain notes §5, §8).

A trial is the window from its ``start`` to its ``end`` :class:`~teleassist.schemas.TrialEvent`
(same session and ``trial_id``); every message of the session inside the window
belongs to it. Per finished trial:

- ``time_s``: end marker − start marker, capped at the trial's time limit
  (``time_limit_s`` of its configuration, 50 s by default); ``duration_s`` is
  the uncapped value.
- ``final_distance``: Manhattan distance from the last robot state in the
  window to the goal of the configuration, world units; on an arm (a goal
  pose of six values) the sum over the six axes, metres and radians.
- ``success``: ``final_distance <= 0.1`` and the uncapped time within the
  limit; on an arm, the object grasped within the limit (``task`` says which).
- ``mode_switches``: mode changes between consecutive robot states in the
  window (the user's switches: the start mode is set before the start
  marker). The statistics use successful trials only, against
  ``optimal_mode_switches``, the switches of the optimal plan of that
  configuration (5 in the study's trials); ``excess_mode_switches`` is the
  difference.
- ``interventions_samples``: decisions in the window whose outcome is
  ``filtered`` or ``corrected``.
- ``interventions_events``: rising edges of the intervention signal. The signal
  is the time-ordered sequence of the trial's measured actions, each on when a
  decision descending from it (same session, interface and ``origin_ns``)
  intervened, plus any decision that no measured action explains. A run of
  consecutive intervened samples is one event; a sample that passed, carried
  no command, or ended the blow closes it.

The trial event's own ``end`` fields (``reported_*``) are kept beside the
recomputed values, so a producer that disagrees with the lake shows up.

A trial whose window overlaps a loss the logger recorded (``trial_gaps``:
messages of a stream the metrics read that never reached the lake) is
``incomplete``, with ``missing_messages`` and ``gap_streams``: its metrics
come from a partial record, so the summary and the tests leave it out and
the report lists it.
"""

from __future__ import annotations

from collections.abc import Iterable
from functools import cache

import duckdb
import msgspec
import polars as pl

from teleassist.model.assistance import PAPER_CONDITIONS
from teleassist.task.metrics import SUCCESS_DISTANCE
from teleassist.task.trial import Trial

CONDITIONS = PAPER_CONDITIONS
"""Assistance conditions in report order."""
INTERVENED = ("filtered", "corrected")

METRICS_SQL = f"""
create or replace view trial_metrics as
with tm as materialized (
    select session, trial_id, t_ns, seq, origin_ns, interface, event_id, action from trial_measured
), td as materialized (
    select session, trial_id, t_ns, seq, origin_ns, interface, outcome from trial_decisions
), st as (
    select session, trial_id, t_ns, seq, x, y, mode, z, roll, pitch, theta, grasped,
           lag(mode) over (partition by session, trial_id order by t_ns, seq) as prev_mode
    from trial_states
), states as (
    select session, trial_id, count(*) as states,
           count(*) filter (where prev_mode is not null and mode <> prev_mode) as mode_switches,
           arg_max(x, t_ns) as final_x, arg_max(y, t_ns) as final_y, arg_max(coalesce(z, 0), t_ns) as final_z,
           arg_max(coalesce(roll, 0), t_ns) as final_roll, arg_max(coalesce(pitch, 0), t_ns) as final_pitch,
           arg_max(theta, t_ns) as final_theta, coalesce(bool_or(grasped), false) as grasped
    from st group by all
), dec as (
    select session, trial_id, count(*) as decisions,
           count(*) filter (where outcome in {INTERVENED}) as interventions_samples,
           count(*) filter (where outcome = 'filtered') as filtered,
           count(*) filter (where outcome = 'corrected') as corrected
    from td group by all
), flagged as (
    select session, interface, origin_ns, bool_or(outcome in {INTERVENED}) as intervened
    from td where origin_ns > 0 group by all
), signal as (
    select m.session, m.trial_id, m.t_ns, m.seq, coalesce(f.intervened, false) as active
    from tm m
    left join flagged f on f.session = m.session and f.interface = m.interface and f.origin_ns = m.origin_ns and m.origin_ns > 0
    union all
    select d.session, d.trial_id, d.t_ns, d.seq, d.outcome in {INTERVENED} as active
    from td d
    anti join tm m on m.session = d.session and m.interface = d.interface and m.origin_ns = d.origin_ns and d.origin_ns > 0
), edges as (
    select session, trial_id,
           active and not coalesce(lag(active) over (partition by session, trial_id order by t_ns, seq), false) as rising
    from signal
), events as (
    select session, trial_id, count(*) filter (where rising) as interventions_events from edges group by all
), meas as (
    select session, trial_id, count(*) filter (where action <> '') as measured_commands,
           count(distinct event_id) filter (where action <> '') as blows
    from tm group by all
)
select t.session, t.participant, t.condition, t.block, t.trial, t.trial_id,
       least(t.duration_s, t.time_limit_s) as time_s,
       t.duration_s, t.time_limit_s,
       case when t.arm then 'arm6' else 'point_robot' end as task,
       abs(s.final_x - t.goal_x) + abs(s.final_y - t.goal_y) + case when t.arm
           then abs(s.final_z - t.goal_z) + abs(s.final_roll - t.goal_roll) + abs(s.final_pitch - t.goal_pitch) + abs(s.final_theta - t.goal_yaw)
           else 0 end as final_distance,
       case when t.arm then coalesce(s.grasped, false) else final_distance <= {SUCCESS_DISTANCE!r} end
           and t.duration_s <= t.time_limit_s as success,
       coalesce(s.mode_switches, 0) as mode_switches,
       coalesce(d.interventions_samples, 0) as interventions_samples,
       coalesce(e.interventions_events, 0) as interventions_events,
       coalesce(d.filtered, 0) as filtered, coalesce(d.corrected, 0) as corrected, coalesce(d.decisions, 0) as decisions,
       coalesce(m.measured_commands, 0) as measured_commands, coalesce(m.blows, 0) as blows, coalesce(s.states, 0) as states,
       s.final_x, s.final_y, t.goal_x, t.goal_y, t.timed_out, t.start_ns, t.end_ns, t.config,
       t.reported_time_s, t.reported_final_distance, t.reported_success, t.reported_mode_switches,
       g.trial_id is not null as incomplete, coalesce(g.missing_messages, 0) as missing_messages, coalesce(g.gap_streams, '') as gap_streams
from trials t
left join trial_gaps g using (session, trial_id)
left join states s using (session, trial_id)
left join dec d using (session, trial_id)
left join events e using (session, trial_id)
left join meas m using (session, trial_id)
where t.end_ns is not null
"""

COLUMNS = (
    "participant",
    "condition",
    "block",
    "trial",
    "time_s",
    "success",
    "final_distance",
    "mode_switches",
    "interventions_samples",
    "interventions_events",
    "optimal_mode_switches",
    "excess_mode_switches",
    "duration_s",
    "time_limit_s",
    "filtered",
    "corrected",
    "decisions",
    "measured_commands",
    "blows",
    "session",
    "trial_id",
    "reported_success",
    "reported_final_distance",
    "reported_mode_switches",
    "incomplete",
    "missing_messages",
    "gap_streams",
)
"""The columns of ``trials.csv``, in order."""


@cache
def optimal_mode_switches(config: str, interface: str = "") -> int | None:
    """Mode switches of the optimal plan of a trial configuration: a point-robot :class:`~teleassist.task.Trial`, or an arm trial
    driven by ``interface`` (its mode set decides the plan); None when it is neither, or the interface is not known."""
    from teleassist.task.graph import build_graph

    try:
        trial = msgspec.json.decode(config, type=Trial)
    except (msgspec.DecodeError, msgspec.ValidationError, ValueError):
        return _arm_optimal_mode_switches(config, interface)
    try:
        return build_graph(trial).optimal_mode_switches(0)
    except ValueError:
        return None


def _arm_optimal_mode_switches(config: str, interface: str) -> int | None:
    from teleassist.errors import PluginError
    from teleassist.plugins import load_interface, load_robot
    from teleassist.task.arm6 import ArmTrial, build_arm_graph

    try:
        trial = msgspec.json.decode(config, type=ArmTrial)
        mapping = load_robot("arm6").mapping(interface=load_interface(interface))
        return build_arm_graph(trial, mapping).optimal_mode_switches(0)
    except (msgspec.DecodeError, msgspec.ValidationError, ValueError, PluginError):
        return None


def _where(
    participants: Iterable[str] | None, sessions: Iterable[str] | None, conditions: Iterable[str] | None
) -> tuple[str, dict[str, list[str]]]:
    """A WHERE clause of fixed fragments; every value is a bound parameter."""
    clauses, params = [], {}
    for name, values in (("participant", participants), ("session", sessions), ("condition", conditions)):
        if values is not None:
            clauses.append(f"list_contains(${name}s, {name})")
            params[f"{name}s"] = [str(v) for v in values]
    return (" where " + " and ".join(clauses)) if clauses else "", params


def trial_metrics(
    con: duckdb.DuckDBPyConnection,
    *,
    participants: Iterable[str] | None = None,
    sessions: Iterable[str] | None = None,
    conditions: Iterable[str] | None = None,
) -> pl.DataFrame:
    """One row per finished trial (the ``trial_metrics`` view plus the optimum), in participant, condition, block, trial order."""
    where, params = _where(participants, sessions, conditions)
    frame = con.sql(f"select * from trial_metrics{where}", params=params).pl()
    interface = dict(con.sql("select session, interface from sessions where interface is not null").fetchall())
    optimum = pl.Series(
        "optimal_mode_switches",
        [
            optimal_mode_switches(c, interface.get(s) or "") if c else None
            for c, s in zip(frame["config"].to_list(), frame["session"].to_list())
        ],
        dtype=pl.Int64,
    )
    order = {c: k for k, c in enumerate(CONDITIONS)}
    return (
        frame.with_columns(optimum)
        .with_columns(
            (pl.col("mode_switches") - pl.col("optimal_mode_switches")).alias("excess_mode_switches"),
            pl.col("condition").replace_strict(order, default=len(order)).alias("_order"),
        )
        .sort("participant", "_order", "condition", "block", "trial", "session", "trial_id")
        .drop("_order")
    )


def trials_csv_frame(metrics: pl.DataFrame) -> pl.DataFrame:
    """The ``trials.csv`` columns of a :func:`trial_metrics` frame."""
    return metrics.select(COLUMNS)


def per_condition(metrics: pl.DataFrame) -> pl.DataFrame:
    """The per-condition summary: trials, time, success, final distance, mode switches in successful trials, interventions."""
    order = {c: k for k, c in enumerate(CONDITIONS)}
    ok = pl.col("success")
    return (
        metrics.group_by("condition")
        .agg(
            pl.len().alias("trials"),
            pl.col("participant").n_unique().alias("participants"),
            pl.col("time_s").mean().alias("time_mean"),
            pl.col("time_s").std().alias("time_sd"),
            pl.col("time_s").median().alias("time_median"),
            (pl.col("success").mean() * 100).alias("success_pct"),
            pl.col("final_distance").mean().alias("distance_mean"),
            pl.col("final_distance").median().alias("distance_median"),
            ok.sum().alias("successful"),
            pl.col("mode_switches").filter(ok).mean().alias("mode_switches_mean"),
            pl.col("mode_switches").filter(ok).std().alias("mode_switches_sd"),
            pl.col("mode_switches").filter(ok).median().alias("mode_switches_median"),
            pl.col("mode_switches").filter(ok).max().alias("mode_switches_max"),
            pl.col("optimal_mode_switches").filter(ok).mean().alias("optimal_mode_switches"),
            pl.col("interventions_samples").mean().alias("interventions_samples_mean"),
            pl.col("interventions_events").mean().alias("interventions_events_mean"),
        )
        .with_columns(pl.col("condition").replace_strict(order, default=len(order)).alias("_order"))
        .sort("_order", "condition")
        .drop("_order")
    )
