"""Configuration of the four pipeline services (their ``[services.<instance>]`` tables).

Every field has a default, so the embedded ``default.toml`` only states what
it chooses. The same Structs configure the in-process composition
(:mod:`teleassist.pipeline.session`), so a live session and its in-process
twin are built from one file.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated, Any, Literal

import msgspec

from teleassist.model.assistance import DEFAULT_EPSILON
from teleassist.model.store import DEFAULT_STORE_ENV
from teleassist.pipeline.freshness import MAX_INPUT_AGE_S
from teleassist.pipeline.schedule import ScheduleConfig
from teleassist.runtime.config import ServiceConfig

Seconds = Annotated[float, msgspec.Meta(ge=0.0, le=3600.0, description="A duration in seconds.")]
Range = Annotated[tuple[float, float], msgspec.Meta(description="A (low, high) range, drawn uniformly.")]
Probability = Annotated[float, msgspec.Meta(ge=0.0, le=1.0)]
Form = Literal["known_goal", "full"]
InputAge = Annotated[
    float,
    msgspec.Meta(gt=0.0, le=10.0, description="Wall clock: how old (since its raw sample) input may be when it is acted on, seconds."),
]


def model_store(configured: str, lake: Path) -> Path:
    """Where user models live: the configured folder, else ``$TELEASSIST_MODEL_STORE``, else ``.teleassist/models`` beside the lake."""
    if configured:
        return Path(configured)
    env = os.environ.get(DEFAULT_STORE_ENV)
    return Path(env) if env else lake.resolve().parent / ".teleassist" / "models"


class SyntheticUserConfig(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """A simulated participant: their model (the paper's synthetic noise), and how they time their blows."""

    participant: str = "synthetic"
    """Participant id under which the user's own model is stored and announced."""
    noise: Literal["paper", "argallab-2020"] = "paper"
    """Noise definition of the user's model (teleassist.model.noise)."""
    eta_ui: Probability = 0.1
    """Noise level of p(φi|a), the internal model."""
    eta_um: Probability = 0.2
    """Noise level of p(φm|φi), the input distortion."""
    seed: int = 7
    """Seeds the model and every draw of the user's behaviour."""
    temperature: Annotated[float, msgspec.Meta(ge=0.0, le=100.0)] = 0.0
    """0: the user always intends a*; > 0: a ~ softmax(-cost / temperature) over the state's action costs."""
    pause_s: Range = (0.2, 0.5)
    """Reaction pause after each blow (and after a trial starts), seconds."""
    overshoot_s: Range = (0.05, 0.25)
    """A motion blow is held this much longer than the robot needs to reach the next waypoint, seconds."""
    tap_s: Range = (0.1, 0.3)
    """Hold of a key press for interfaces driven through their keyboard emulation, seconds."""
    store: str = ""
    """Model store folder; "" = $TELEASSIST_MODEL_STORE, else .teleassist/models beside the lake."""


class DeviceSourceConfig(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """Hardware read through one of the interface's device backends."""

    backend: str = ""
    """Backend name (linux-js, linux-evdev, sdl); "" = the first available one."""
    device: str = ""
    """Persistent id, path or node name; "" = the first device found."""
    dev_dir: str = ""
    """Linux backends: the device folder (default /dev/input); another folder serves tests and benchmarks."""
    retry_s: Annotated[float, msgspec.Meta(gt=0.0, le=60.0)] = 0.5
    """How often a lost device is looked for again, seconds."""


class ReplaySourceConfig(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """A recorded raw stream fed through the adapter as if live."""

    source: Literal["argallab-2020"] = "argallab-2020"
    """argallab-2020: the study's raw phase-2 calibration recording of ``subject`` (fixture pack)."""
    subject: str = "002"
    """The recorded subject."""
    speed: Annotated[float, msgspec.Meta(ge=0.0, le=1000.0)] = 1.0
    """Playback speed: 1 = as recorded, 0 = as fast as the bus takes it."""
    restamp: bool = True
    """Shift the recorded times onto the wall clock (intervals kept, so the labels do not change; latency reads true at speed 1)."""


class KeyboardSourceConfig(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """The interface's keyboard emulation, driven from the terminal the adapter runs in."""

    release_ms: Annotated[float, msgspec.Meta(ge=50.0, le=2000.0)] = 550.0
    """Terminals report no key-up: a key counts as released this long after its last press or auto-repeat, ms."""


class BusSourceConfig(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """Raw samples another service publishes on ``raw/<name>``, e.g. the study app's keyboard emulation of the participant page."""

    publisher: str = "study"
    """Instance whose heartbeats keep an open blow alive: when they stop, the blow ends (a stop)."""
    timeout_s: Annotated[float, msgspec.Meta(gt=0.0, le=10.0)] = 0.5
    """How long the publisher may be silent (no heartbeat) before an open blow is ended, seconds."""


class AdapterConfig(ServiceConfig, kw_only=True, forbid_unknown_fields=True):
    """One interface instance: raw samples in, measured actions out."""

    interface: str = "sip_and_puff"
    """The interface plugin (see `teleassist plugins list`)."""
    name: str = ""
    """Interface instance name: the key segment of its streams; "" = the plugin name."""
    config: dict[str, Any] = {}
    """The interface plugin's configuration (its config_type's fields); the simulator's motion paradigm reads it too."""
    source: Literal["synthetic", "device", "replay", "keyboard", "bus"] = "synthetic"
    """Where raw samples come from (bus: published by another service on ``raw/<name>``; the adapter does not republish them)."""
    synthetic: SyntheticUserConfig = msgspec.field(default_factory=SyntheticUserConfig)
    device: DeviceSourceConfig = msgspec.field(default_factory=DeviceSourceConfig)
    replay: ReplaySourceConfig = msgspec.field(default_factory=ReplaySourceConfig)
    keyboard: KeyboardSourceConfig = msgspec.field(default_factory=KeyboardSourceConfig)
    bus: BusSourceConfig = msgspec.field(default_factory=BusSourceConfig)


class InferenceConfig(ServiceConfig, kw_only=True, forbid_unknown_fields=True):
    """The participant's model and the inference forms to publish."""

    participant: str = "synthetic"
    """Whose model to load from the store (and whose announcements to follow)."""
    interface: str = "sip_and_puff"
    """The interface plugin the model is for (its control mapping)."""
    name: str = ""
    """Interface instance to serve; "" = the plugin name."""
    version: Annotated[int, msgspec.Meta(ge=1)] | None = None
    """Pin a model version; None = the store's current one, then every announced one."""
    store: str = ""
    """Model store folder; "" = $TELEASSIST_MODEL_STORE, else .teleassist/models beside the lake."""
    forms: Annotated[list[Form], msgspec.Meta(min_length=1, max_length=2)] = msgspec.field(default_factory=lambda: ["known_goal"])
    """Inference forms published for every measured command: known_goal (a* from the robot state, the 2020 study's) and/or full (paper eq. 6)."""
    beta: Annotated[float, msgspec.Meta(ge=0.0, le=1000.0)] = 1.0
    """Full form: p(a|s) = softmax(-beta · action cost) over the robot state's action costs."""
    max_input_age_s: InputAge = MAX_INPUT_AGE_S
    """Wall clock: a measured command older than this (since its raw sample) gets no inference (counted as ``stale``), seconds."""


class PolicyConfig(ServiceConfig, kw_only=True, forbid_unknown_fields=True):
    """An assistance plugin with ε, switchable per trial by AssistanceControl messages."""

    policy: str = "none"
    """The assistance plugin in force until an AssistanceControl names another."""
    epsilon: Probability = DEFAULT_EPSILON
    """Entropy threshold ε until an AssistanceControl sets another."""
    form: Form = "known_goal"
    """Which inference form to decide on."""
    interface: str = "sip_and_puff"
    """The interface plugin (its Φ and control mapping)."""
    name: str = ""
    """Interface instance to serve; "" = the plugin name."""
    same_channel: bool = False
    """Safety: never correct across the interface's channels (sip/puff polarity); block instead."""
    no_motion_to_switch: bool = False
    """Safety: never turn a motion command into a mode switch; block instead."""
    max_per_event: Annotated[int, msgspec.Meta(ge=0)] | None = None
    """Safety: at most this many interventions per blow or press."""
    inference_timeout_s: Annotated[float, msgspec.Meta(gt=0.0, le=10.0)] = 0.05
    """Wall clock: a measured command whose inference has not arrived after this long becomes no command, seconds."""
    lockstep_timeout_s: Annotated[float, msgspec.Meta(gt=0.0, le=600.0)] = 5.0
    """Lock-step: how long to wait for an inference, robot state or trial setting before giving up (no command), seconds."""
    max_input_age_s: InputAge = MAX_INPUT_AGE_S
    """Wall clock: a measured action older than this (since its raw sample) is not decided: the first of a run becomes no command, the rest are shed (counted), seconds."""


class SimulatorConfig(ServiceConfig, kw_only=True, forbid_unknown_fields=True):
    """The point robot, its teleoperation layer, the trial lifecycle and the watchdog."""

    interface: str = "sip_and_puff"
    """The interface plugin whose commands drive the robot (its mapping and motion paradigm)."""
    name: str = ""
    """Interface instance whose commands are applied; "" = the plugin name."""
    interface_config: dict[str, Any] | None = None
    """The interface's configuration for its motion paradigm; None = the ``config`` of the deployment's adapter for this instance."""
    clock: Literal["lockstep", "wall"] = "lockstep"
    """lockstep: simulated time, each frame waits for the pipeline's answer (deterministic); wall: real time with the watchdog."""
    speed: Annotated[float, msgspec.Meta(ge=0.0, le=1000.0)] = 1.0
    """lockstep: simulated seconds per wall second (0 = as fast as the pipeline answers)."""
    frame_s: Annotated[float, msgspec.Meta(gt=0.0, le=1.0)] = 0.02
    """Robot state period, seconds (lockstep: simulated)."""
    dt_s: Annotated[float, msgspec.Meta(gt=0.0, le=0.1)] = 0.01
    """Physics step, seconds."""
    linear_speed: Annotated[float, msgspec.Meta(gt=0.0, le=100.0)] = 3.9
    """Translation speed while a motion command is held, world units/s."""
    angular_speed: Annotated[float, msgspec.Meta(gt=0.0, le=100.0)] = 1.56
    """Rotation speed while a motion command is held, rad/s."""
    participant: str = "synthetic"
    """Participant id written into the trial events."""
    schedule: ScheduleConfig = msgspec.field(default_factory=ScheduleConfig)
    epsilon: Probability = DEFAULT_EPSILON
    """ε the simulator sends with each trial's condition."""
    inter_trial_s: Seconds = 1.0
    """Pause between trials (the robot waits at the next start), seconds."""
    repeat: bool = False
    """Start the schedule again when it is done (otherwise the robot idles)."""
    watchdog_s: Annotated[float, msgspec.Meta(gt=0.0, le=10.0)] = 0.15
    """wall: while the robot moves, stop when a watched upstream's heartbeat is older than this, seconds. The last heartbeat
    can precede a failure by one heartbeat interval (50 ms), so 0.15 stops the robot within 200 ms of it (tests/deploy/test_faults.py)."""
    watch: list[str] = msgspec.field(default_factory=lambda: ["adapter", "inference", "policy"])
    """Upstream service instances whose heartbeats keep the robot alive; lockstep waits for all of them before the first frame."""
    lockstep_timeout_s: Annotated[float, msgspec.Meta(gt=0.0, le=600.0)] = 2.0
    """lockstep: a frame not answered after this long is closed with what arrived, and the robot stops, seconds."""
    control_every_s: Annotated[float, msgspec.Meta(gt=0.0, le=600.0)] = 1.0
    """The current AssistanceControl is published again this often (a restarted policy learns it), seconds."""
    max_input_age_s: InputAge = MAX_INPUT_AGE_S
    """wall: a command older than this (since its raw sample) is not applied: the robot stops (counted as stale), seconds."""
    latency_log: str = ""
    """Diagnostics: write (origin_ns, applied_ns) of every applied command to this file at exit (int64 pairs)."""
