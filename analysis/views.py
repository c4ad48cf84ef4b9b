"""DuckDB views over a lake: one per stream, plus sessions, trials and per-trial metrics.

:func:`connect` opens an in-memory DuckDB connection with these views:

=================  ==========================================================
view               rows
=================  ==========================================================
raw_samples        every raw device sample (``raw`` stream)
measured_actions   φm per sample (``measured``)
inferences         inference results (``inference``)
decisions          assistance decisions (``decision``)
commands           robot commands (``command``)
robot_states       robot states (``state``)
trial_events       trial markers (``trial``)
controls           assistance / trial control messages (``control``)
calibration        calibration prompts and responses (``calibration``)
session_events     session start / resume / end (``session``)
questionnaires     questionnaire responses (``questionnaire``)
user_models        user-model announcements (``model``)
heartbeats         service heartbeats (``heartbeat``)
probes             latency probes (``probe``)
sessions           one row per session: participant, protocol, time span, trial count
trials             one row per trial run: who, condition, block, configuration, start / end, its goal (``arm``: a 6-DoF pose)
trial_windows      start and end time of every finished trial
trial_states, …    robot states, measured actions, decisions, commands and inferences inside a trial, with its ``trial_id``
lake_gaps          what the lake is missing: the logger's ``_gaps`` rows of a loss (``gap``, ``joined``, ``overflow``)
trial_gaps         per trial, the losses whose publication window overlaps it: messages missing and the streams
trial_metrics      one row per finished trial: the paper's metrics (see :mod:`.metrics`), flagged ``incomplete``
                   when it overlaps a loss of a stream its metrics read
=================  ==========================================================

Every stream view reads ``<lake>/<stream>/*/*.parquet`` with
``read_parquet(..., hive_partitioning = true, union_by_name = true)``, so
``session`` is a column (always text, even when an id looks like a number)
and files written before a field was appended still query together with
newer ones. A stream without files is an empty view with the stream's
columns, so queries work on any lake. The lake path is bound as a query
parameter, never pasted into SQL.
"""

from __future__ import annotations

from pathlib import Path

import duckdb
import pyarrow as pa

from teleassist.lake import layout
from teleassist.lake.arrow import stream_schema
from teleassist.lake.tables import GAPS, GAPS_SCHEMA, LOSS_KINDS
from teleassist.schemas import Stream

STREAM_VIEWS: dict[Stream, str] = {
    Stream.RAW: "raw_samples",
    Stream.MEASURED: "measured_actions",
    Stream.INFERENCE: "inferences",
    Stream.DECISION: "decisions",
    Stream.COMMAND: "commands",
    Stream.STATE: "robot_states",
    Stream.TRIAL: "trial_events",
    Stream.CONTROL: "controls",
    Stream.CALIBRATION: "calibration",
    Stream.SESSION: "session_events",
    Stream.QUESTIONNAIRE: "questionnaires",
    Stream.MODEL: "user_models",
    Stream.HEARTBEAT: "heartbeats",
    Stream.PROBE: "probes",
}

_READ = "select * from read_parquet($glob, hive_partitioning = true, union_by_name = true, hive_types = {'session': 'VARCHAR'})"

SESSIONS_SQL = """
create or replace view sessions as
with ev as (
    select session, participant, protocol, interface, kind, t_ns, block_order, notes from session_events
), starts as (
    select session, first(participant order by t_ns) as participant, first(protocol order by t_ns) as protocol,
           first(interface order by t_ns) as interface, first(block_order order by t_ns) as block_order,
           min(t_ns) as start_ns, first(notes order by t_ns) as notes
    from ev where kind = 'start' group by session
), ends as (
    select session, max(t_ns) as end_ns from ev where kind = 'end' group by session
), resumes as (
    select session, count(*) as resumes from ev where kind = 'resume' group by session
), tr as (
    select session, count(*) as trials, min(participant) filter (where participant <> '') as trial_participant from trials group by session
)
select coalesce(s.session, tr.session) as session,
       coalesce(nullif(s.participant, ''), tr.trial_participant) as participant,
       s.protocol, s.interface, s.block_order, s.start_ns, e.end_ns,
       (e.end_ns - s.start_ns) / 1e9 as duration_s, coalesce(r.resumes, 0) as resumes, coalesce(tr.trials, 0) as trials, s.notes
from starts s
full join tr using (session)
left join ends e on e.session = coalesce(s.session, tr.session)
left join resumes r on r.session = coalesce(s.session, tr.session)
"""

TRIALS_SQL = """
create or replace view trials as
with ev as (
    select session, trial_id, kind, t_ns, seq, participant, condition, block, trial, config,
           time_s, final_distance, success, mode_switches, steps, coalesce(sim_ns, 0) as sim_ns
    from trial_events where trial_id <> ''
), starts as (
    select * from ev where kind = 'start' qualify row_number() over (partition by session, trial_id order by t_ns, seq) = 1
), ends as (
    select * from ev where kind = 'end' qualify row_number() over (partition by session, trial_id order by t_ns desc, seq desc) = 1
), reasons as (
    select session, trial_id, bool_or(kind = 'timeout') as timed_out, bool_or(kind = 'restart') as restarted from ev group by all
), cfg as (
    select s.*, case when json_valid(s.config) then s.config end as doc from starts s
)
select s.session, s.trial_id, s.participant, s.condition, s.block, s.trial, s.config,
       s.t_ns as start_ns, e.t_ns as end_ns,
       case when s.sim_ns > 0 and e.sim_ns > 0 then (e.sim_ns - s.sim_ns) else (e.t_ns - s.t_ns) end / 1e9 as duration_s,
       coalesce(try_cast(json_extract(s.doc, '$.time_limit_s') as double), {default_limit}) as time_limit_s,
       try_cast(json_extract(s.doc, '$.goal[0]') as double) as goal_x,
       try_cast(json_extract(s.doc, '$.goal[1]') as double) as goal_y,
       coalesce(json_array_length(s.doc, '$.goal'), 0) = 6 as arm,
       try_cast(json_extract(s.doc, '$.goal[2]') as double) as goal_z,
       try_cast(json_extract(s.doc, '$.goal[3]') as double) as goal_roll,
       try_cast(json_extract(s.doc, '$.goal[4]') as double) as goal_pitch,
       try_cast(json_extract(s.doc, '$.goal[5]') as double) as goal_yaw,
       coalesce(r.timed_out, false) as timed_out, coalesce(r.restarted, false) as restarted,
       e.time_s as reported_time_s, e.final_distance as reported_final_distance, e.success as reported_success,
       e.mode_switches as reported_mode_switches, e.steps as reported_steps
from cfg s
left join ends e using (session, trial_id)
left join reasons r using (session, trial_id)
"""

TAGGED = {
    "trial_states": Stream.STATE,
    "trial_measured": Stream.MEASURED,
    "trial_decisions": Stream.DECISION,
    "trial_commands": Stream.COMMAND,
    "trial_inferences": Stream.INFERENCE,
}
"""Views of the messages inside a trial's window (start marker <= t_ns <= end marker), tagged with its ``trial_id``."""

WINDOWS_SQL = "create or replace view trial_windows as select session, trial_id as window_trial_id, start_ns, end_ns from trials where end_ns is not null"

TAGGED_SQL = """
create or replace view {view} as
select w.window_trial_id as trial_id, x.*{exclude}
from {source} x
asof join trial_windows w on x.session = w.session and x.t_ns >= w.start_ns
where x.t_ns <= w.end_ns
"""


UNMEASURED_STREAMS = (Stream.HEARTBEAT.value, Stream.PROBE.value, Stream.SYNC.value)
"""Streams no trial metric reads: a loss of theirs alone leaves a trial whole."""

GAPS_SQL = f"""
create or replace view lake_gaps as
select session, key_expr, stream, source, boot_ns, kind, prev_seq, seq, missing,
       coalesce(from_ns, recv_ns) as from_ns, coalesce(to_ns, recv_ns) as to_ns
from _lake_gaps where kind in {LOSS_KINDS!r}
"""

TRIAL_GAPS_SQL = f"""
create or replace view trial_gaps as
select t.session, t.trial_id, sum(g.missing) as missing_messages,
       string_agg(distinct g.stream, ',' order by g.stream) as gap_streams
from trials t
join lake_gaps g on g.session = t.session and g.from_ns <= coalesce(t.end_ns, g.to_ns) and g.to_ns >= t.start_ns
where g.stream not in {UNMEASURED_STREAMS!r}
group by all
"""


def register_gaps(con: duckdb.DuckDBPyConnection, lake: Path) -> None:
    """``_lake_gaps``: every ``_gaps`` part united with an empty table of the current schema (old parts lack columns)."""
    empty = pa.schema([*GAPS_SCHEMA, pa.field("session", pa.string())]).empty_table()
    con.register("_schema_gaps", empty)
    glob = str(Path(lake) / GAPS / "*" / "*.parquet")
    if any((Path(lake) / GAPS).glob("*/*.parquet")):
        rel = con.sql(f"{_READ} union all by name select * from _schema_gaps", params={"glob": glob})
    else:
        rel = con.table("_schema_gaps")
    rel.create_view("_lake_gaps", replace=True)


def _empty(stream: Stream) -> pa.Table:
    return pa.schema([*stream_schema(stream), pa.field("session", pa.string())]).empty_table()


def register_streams(con: duckdb.DuckDBPyConnection, lake: Path) -> dict[str, int]:
    """Create the stream views; returns the number of files behind each.

    Each view is the files united by name with an empty table of the stream's
    current schema, so a column appended after the files were written is
    there (null) and queries written for the current schema run on old lakes.
    """
    files = {}
    for stream, view in STREAM_VIEWS.items():
        found = sum(1 for _ in layout.parts(lake, stream))
        files[view] = found
        empty = f"_schema_{view}"
        con.register(empty, _empty(stream))
        if found:
            rel = con.sql(f"{_READ} union all by name select * from {empty}", params={"glob": layout.glob(lake, stream)})
        else:
            rel = con.table(empty)
        rel.create_view(view, replace=True)
    return files


def connect(lake: str | Path, *, database: str = ":memory:") -> duckdb.DuckDBPyConnection:
    """A DuckDB connection with every view of this module registered over ``lake``."""
    from teleassist.analysis.metrics import METRICS_SQL
    from teleassist.errors import UsageError
    from teleassist.task.trial import DEFAULT_TIME_LIMIT_S

    lake = Path(lake)
    if not lake.is_dir():
        raise UsageError(f"{lake}: not a lake folder")
    con = duckdb.connect(database)
    con.execute("set enable_progress_bar = false")  # a library and a one-shot CLI print nothing to stderr
    register_streams(con, lake)
    con.execute(TRIALS_SQL.format(default_limit=float(DEFAULT_TIME_LIMIT_S)))
    con.execute(SESSIONS_SQL)
    con.execute(WINDOWS_SQL)
    register_gaps(con, lake)
    con.execute(GAPS_SQL)
    con.execute(TRIAL_GAPS_SQL)
    for view, stream in TAGGED.items():
        own = "trial_id" in stream_schema(stream).names  # robot states carry their own; the window's is the one used
        con.execute(TAGGED_SQL.format(view=view, source=STREAM_VIEWS[stream], exclude=" exclude (trial_id)" if own else ""))
    con.execute(METRICS_SQL)
    return con


def views(con: duckdb.DuckDBPyConnection) -> list[str]:
    """The names of the registered views, sorted."""
    return [r[0] for r in con.execute("select view_name from duckdb_views() where not internal order by view_name").fetchall()]
