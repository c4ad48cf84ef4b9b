"""The evaluation plan: counterbalanced block order and the trials of every block.

Block order (domain notes §5): each participant gets one of the |C|!
orders of the conditions in rotation (participant index mod |C|!), so over
six participants every condition appears in every position equally often;
with ``abccba`` the second half mirrors the first, which also balances a
linear practice effect within each participant.

Trials come from the seeded generator (``teleassist.task.sample_trials``,
seeded by the study seed and the participant index) or from an installed
trial set (the 2020 study's 36 configurations), whose configurations recorded
under each condition are split over that condition's blocks in index order.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import msgspec
import numpy as np

from teleassist.plugins import load_trial_set, split_into_blocks
from teleassist.task.trial import DEFAULT_TIME_LIMIT_S, GENERATED, sample_trials


class PlannedTrial(msgspec.Struct, frozen=True, kw_only=True):
    """One slot of the plan: which configuration, and its index in the source (-1 = generated)."""

    config: str
    """The :class:`~teleassist.task.Trial` as JSON."""
    index: int = -1


class Block(msgspec.Struct, kw_only=True):
    condition: str
    trials: list[PlannedTrial]


def block_order(conditions: Sequence[str], participant_index: int, *, blocks_per_condition: int = 2, design: str = "abccba") -> list[str]:
    """The conditions in block order for one participant."""
    orders = list(itertools.permutations(conditions))
    first = list(orders[participant_index % len(orders)])
    out: list[str] = []
    for rep in range(blocks_per_condition):
        out += list(reversed(first)) if (design == "abccba" and rep % 2) else first
    return out


def plan_blocks(
    order: Sequence[str],
    *,
    trials_per_block: int,
    source: str,
    seed: int,
    participant_index: int,
    turns: Sequence[int] = (3,),
    time_limit_s: float = DEFAULT_TIME_LIMIT_S,
) -> list[Block]:
    """The trials of every block in ``order``: seeded draws (``source`` "generated"), or an installed trial set's configurations."""
    if source == GENERATED:
        rng = np.random.default_rng([seed, participant_index])
        return [
            Block(
                condition=c,
                trials=[
                    PlannedTrial(config=t.to_json()) for t in sample_trials(rng, trials_per_block, tuple(turns), time_limit_s=time_limit_s)
                ],
            )
            for c in order
        ]
    blocks = split_into_blocks(load_trial_set(source), order, trials_per_block)
    return [
        Block(
            condition=c,
            trials=[
                PlannedTrial(config=msgspec.structs.replace(t.trial, time_limit_s=time_limit_s).to_json(), index=t.index) for t in block
            ],
        )
        for c, block in zip(order, blocks)
    ]
