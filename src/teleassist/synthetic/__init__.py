"""Synthetic users: the paper's generative model as an input source, its episodes on the task, and raw sip-and-puff traces.

- :mod:`~teleassist.synthetic.user`: :class:`SyntheticUser` (a ~ p(a|s), φi ~ p(φi|a),
  φm ~ p(φm|φi)) and :class:`UserSampler`, which binds users to a task graph;
- :mod:`~teleassist.synthetic.episodes`: :func:`run_episodes` (vectorised) and
  :func:`run_episode` (the scalar reference loop);
- :mod:`~teleassist.synthetic.pressure`: :func:`blow_trace`, the raw samples of one blow.
"""

from teleassist.synthetic.episodes import DEFAULT_MAX_STEPS, Assist, EpisodeBatch, EpisodeTrace, ScalarAssist, run_episode, run_episodes
from teleassist.synthetic.pressure import BlowShape, PressureTrace, SipPuffDevice, blow_trace
from teleassist.synthetic.user import SyntheticUser, UserDistributions, UserDraw, UserSampler, policy_table

__all__ = [
    "DEFAULT_MAX_STEPS",
    "Assist",
    "BlowShape",
    "EpisodeBatch",
    "EpisodeTrace",
    "PressureTrace",
    "ScalarAssist",
    "SipPuffDevice",
    "SyntheticUser",
    "UserDistributions",
    "UserDraw",
    "UserSampler",
    "blow_trace",
    "policy_table",
    "run_episode",
    "run_episodes",
]
