"""Configuration of the study service: where it serves, what the protocol asks, where it keeps state."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from teleassist.model.assistance import PAPER_CONDITIONS
from teleassist.model.stopping import DEFAULT_STOP_THRESHOLD
from teleassist.runtime.config import ServiceConfig

Design = Literal["abccba", "abcabc"]
TrialSource = Annotated[str, msgspec.Meta(pattern=r"^[A-Za-z0-9_.\-]{1,64}$")]
"""generated (the seeded generator) or an installed trial set, e.g. argallab-2020."""
Cue = Literal["off", "visual", "sound"]


PARTICIPANT_RULE = r"^(?=[A-Za-z0-9._-]*[0-9])[A-Za-z0-9][A-Za-z0-9._-]{0,31}$"
"""A pseudonymous code such as ``P07``: letters, digits, '.', '_' and '-', at least one digit, at most 32 characters."""


class StudyConfig(ServiceConfig, kw_only=True, forbid_unknown_fields=True):
    """The ``[services.study]`` table. Protocol sizes default to the 2020 study's (paper section VII)."""

    host: str = "127.0.0.1"
    """Address the web app listens on. Loopback unless the lab network is trusted: the app has no login."""
    port: int = 8080
    """TCP port of the web app; 0 picks a free one (logged at start)."""
    state_dir: str = ".teleassist/study"
    """Folder of the per-participant protocol state (JSON, written atomically) and calibration journals."""
    model_store: str = ""
    """Model store folder; empty = $TELEASSIST_MODEL_STORE, else .teleassist/models."""
    interface: str = "sip_and_puff"
    """Interface plugin preselected in the console."""
    instances: dict[str, str] = {}
    """Interface plugin → adapter instance name on the bus (default: the plugin name)."""
    participant_pattern: str = PARTICIPANT_RULE
    """Regular expression a participant id must match (pseudonymous codes only, never names or paths)."""
    task: str = "point_robot"
    """Task the calibration and evaluation are for."""

    phase1_blocks: int = 6
    """Phase 1 blocks; every (mode, action) is shown once per block."""
    phase1_window_s: float = 5.0
    """Phase 1: seconds to answer one prompt."""
    phase1_max_attempts: int = 3
    """Phase 1 rounds before the console asks the experimenter to decide (continue or repeat)."""
    phase2_repeats: int = 15
    """Phase 2: prompts per interface action."""
    phase2_window_s: float = 0.0
    """Phase 2: seconds per prompt window; 0 = the interface's calibration recipe (sip-and-puff: 4 s)."""
    prior: str = ""
    """Offer phase 2 with a population prior of other participants' models: "store" (this study's model store), or a model store,
    a folder of model files or a lake; "" = phase 2 is always the full calibration. A model fitted with it is a partial calibration."""
    prior_prompts: int = 3
    """Phase 2 with the prior: prompts per command first; then the stopping rule prompts the command whose row would still move most,
    until every command's expected change is below ``stop_threshold`` (at most ``phase2_repeats`` prompts per command)."""
    stop_threshold: float = DEFAULT_STOP_THRESHOLD
    """The stopping rule: expected L1 change of a row from one more prompt below which that command needs no more prompts."""
    phase2_max_requeues: int = 3
    """Phase 2: how often one unanswered prompt is asked again before it is dropped."""
    grace_s: float = 0.3
    """Late-arrival allowance after a window closes: answers and samples timed inside the window still count."""
    pause_s: float = 1.0
    """Pause between prompts, seconds."""
    proficiency_l2: float = 0.22
    """Phase 1 is passed when every fitted p(φi|a) row is within this L2 distance of the true one-hot."""

    conditions: list[str] = msgspec.field(default_factory=lambda: list(PAPER_CONDITIONS))
    """Assistance conditions (assistance plugin names) compared in the evaluation."""
    blocks_per_condition: int = 2
    """Evaluation blocks per condition."""
    trials_per_block: int = 6
    """Trials per evaluation block."""
    design: Design = "abccba"
    """Block order: a rotation of the condition permutations per participant, then reversed (abccba) or repeated (abcabc)."""
    trials: TrialSource = "generated"
    """Trial configurations: generated (the seeded generator), or an installed trial set (argallab-2020: the 2020 study's 36, needs the fixture pack)."""
    trial_seed: int = 2020
    """Seed of the trial generator (with the participant's index, so participants differ but repeat)."""
    turns: list[int] = msgspec.field(default_factory=lambda: [3])
    """Generator: the number of turns to draw from (the study used 3)."""
    time_limit_s: float = 50.0
    """Trial time limit, seconds (the study's 50 s)."""
    epsilon: float = 0.9
    """Entropy threshold ε sent with each condition."""
    inter_trial_s: float = 3.0
    """Pause between trials, seconds."""
    start_timeout_s: float = 5.0
    """A trial whose start the simulator has not confirmed within this time is reported and can be retried."""
    tlx_weights: bool = False
    """Also ask the 15 NASA-TLX pairwise comparisons once, after the last block (weighted TLX)."""
    cue: Cue = "off"
    """Feedback when assistance filtered or corrected a command: off (as in the 2020 study), visual, or sound (visual + tone)."""

    def __post_init__(self) -> None:
        positive = {
            "phase1_blocks": self.phase1_blocks,
            "phase1_max_attempts": self.phase1_max_attempts,
            "phase2_repeats": self.phase2_repeats,
            "prior_prompts": self.prior_prompts,
            "blocks_per_condition": self.blocks_per_condition,
            "trials_per_block": self.trials_per_block,
        }
        for name, value in positive.items():
            if value < 1:
                raise msgspec.ValidationError(f"{name} must be >= 1, got {value}")
        if not 0.0 < self.stop_threshold <= 2.0:
            raise msgspec.ValidationError(f"stop_threshold must be in (0, 2] (an L1 change), got {self.stop_threshold}")
        for name, value in {
            "phase1_window_s": self.phase1_window_s,
            "start_timeout_s": self.start_timeout_s,
            "time_limit_s": self.time_limit_s,
        }.items():
            if not value > 0:
                raise msgspec.ValidationError(f"{name} must be > 0 seconds, got {value}")
        for name, value in {
            "phase2_window_s": self.phase2_window_s,
            "grace_s": self.grace_s,
            "pause_s": self.pause_s,
            "inter_trial_s": self.inter_trial_s,
        }.items():
            if not value >= 0:
                raise msgspec.ValidationError(f"{name} must be >= 0 seconds, got {value}")
        if not 0.0 <= self.epsilon <= 1.0:
            raise msgspec.ValidationError(f"epsilon must be in [0, 1], got {self.epsilon}")
        if not self.conditions or len(set(self.conditions)) != len(self.conditions):
            raise msgspec.ValidationError(f"conditions must be distinct and non-empty, got {self.conditions}")
        if not 0 <= self.port <= 65535:
            raise msgspec.ValidationError(f"port must be 0-65535, got {self.port}")
