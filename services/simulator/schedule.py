"""The session's trial schedule: which trials run, in which blocks, under which assistance condition.

A schedule is data the simulator works through: trials drawn by the robot
plugin's seeded generator (the point robot's is :func:`teleassist.task.sample_trials`) or an installed trial set's
own configurations (a study's, registered under ``teleassist.trial_sets``),
grouped into blocks of one condition each. The block order is ``conditions``
repeated ``blocks`` times, so a counterbalanced order is just a different list
(``["corrective", "none", "filter"]``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated, Any

import msgspec

from teleassist.errors import ConfigError
from teleassist.model.assistance import PAPER_CONDITIONS
from teleassist.plugins import load_trial_set, split_into_blocks
from teleassist.task.trial import GENERATED

if TYPE_CHECKING:
    from teleassist.services.interfaces import SessionRobot

STUDY = "study"
"""The schedule that is the study app asking for each trial (``control/trial``), beside the generator and installed trial sets."""

Condition = Annotated[
    str, msgspec.Meta(pattern=r"^[A-Za-z0-9_.\-]{1,64}$", description="An installed assistance policy, e.g. none, filter, corrective.")
]


class ScheduleConfig(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """Which trials the simulator runs (a table inside the simulator's configuration)."""

    trials: Annotated[str, msgspec.Meta(pattern=r"^[A-Za-z0-9_.\-]{1,64}$")] = GENERATED
    """generated: seeded random trials; study: no schedule of its own, each trial is asked for by a TrialControl on
    ``control/trial`` (the study service's console); any other name: an installed trial set (e.g. argallab-2020, the 2020
    study's configurations), each configuration under its own condition."""
    conditions: Annotated[list[Condition], msgspec.Meta(min_length=1, max_length=64)] = msgspec.field(
        default_factory=lambda: list(PAPER_CONDITIONS)
    )
    """Block order: one block per entry, repeated ``blocks`` times."""
    blocks: Annotated[int, msgspec.Meta(ge=1, le=100)] = 1
    """How often the block order repeats (the study ran 2)."""
    trials_per_block: Annotated[int, msgspec.Meta(ge=1, le=1000)] = 2
    """Trials in each block (the study ran 6)."""
    turns: Annotated[list[Annotated[int, msgspec.Meta(ge=1, le=20)]], msgspec.Meta(min_length=1)] = msgspec.field(
        default_factory=lambda: [3]
    )
    """generated, on the point robot: the numbers of turns to draw from (the study's paths have 3); other robots draw by their own settings."""
    seed: int = 0
    """generated: seed of the trial generator."""
    time_limit_s: Annotated[float, msgspec.Meta(gt=0.0, le=3600.0)] | None = None
    """Trial time limit, seconds; None: the robot's own (the point robot's 50 s, the 2020 study's; the arm's 120 s) and a trial set's as recorded."""


@dataclass(frozen=True)
class ScheduledTrial:
    """One run of the schedule."""

    number: int
    """1 … n in schedule order."""
    trial_id: str
    block: int
    """Block index, from 0."""
    condition: str
    trial: Any
    """The robot's trial configuration (a :class:`teleassist.task.Trial` on the point robot)."""
    index: int = -1
    """The study's configuration index (0-35), or -1 for a generated trial."""


def block_order(config: ScheduleConfig) -> list[str]:
    """The condition of every block, in order."""
    return list(config.conditions) * config.blocks


def build_schedule(config: ScheduleConfig, *, participant: str, robot: SessionRobot | None = None) -> list[ScheduledTrial]:
    """The trials of a session in order; trial ids are ``<participant>-<number>``, the same in every run of the same configuration.

    Generated trials are the ``robot``'s (None: the point robot's); a trial set's must be trials of that robot.
    """
    if config.trials == STUDY:
        return []
    if robot is None:
        from teleassist.services.interfaces import SessionRobot

        robot = SessionRobot.load()
    order = block_order(config)
    per_block = config.trials_per_block
    if config.trials == GENERATED:
        drawn = robot.plugin.trials(
            n=len(order) * per_block,
            seed=config.seed,
            time_limit_s=robot.plugin.time_limit_s if config.time_limit_s is None else config.time_limit_s,
            turns=config.turns,
            config=robot.config,
        )
        picks = [[(t, -1) for t in drawn[b * per_block : (b + 1) * per_block]] for b in range(len(order))]
    else:
        blocks = split_into_blocks(load_trial_set(config.trials), order, per_block)
        limit = {} if config.time_limit_s is None else {"time_limit_s": config.time_limit_s}
        picks = [[(msgspec.structs.replace(t.trial, **limit), t.index) for t in block] for block in blocks]
        wrong = {type(t).__name__ for block in picks for t, _ in block if not robot.plugin.accepts(t, config=robot.config)}
        if wrong:
            raise ConfigError(
                f"schedule: trial set {config.trials!r} holds {', '.join(sorted(wrong))} trials, which robot {robot.plugin.name!r} does not run"
            )
    out = []
    for block, (condition, trials) in enumerate(zip(order, picks)):
        for trial, index in trials:
            n = len(out) + 1
            out.append(ScheduledTrial(n, f"{participant}-{n:03d}", block, condition, trial, index))
    return out
