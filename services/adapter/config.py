"""``[services.<adapter>]``: one interface instance, its input source and the source's own table.

Every field has a default, so the embedded ``default.toml`` only states what it
chooses. The same Struct configures the in-process composition
(:mod:`teleassist.services.inprocess`), so a live session and its in-process
twin are built from one file.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

import msgspec

from teleassist.runtime.config import Probability, Range, ServiceConfig


class SyntheticUserConfig(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """A simulated participant: their model (the paper's synthetic noise), and how they time their blows."""

    participant: str = "synthetic"
    """Participant id under which the user's own model is stored and announced."""
    noise: Literal["paper", "argallab-2020"] = "paper"
    """Noise definition of the user's internal model p(φi|a) (teleassist.model.noise), and of p(φm|φi) with ``distortion = "noise"``."""
    distortion: Literal["interface", "noise"] = "interface"
    """interface: the interface's own distortion, its generative model impaired by ``eta_um`` (the user's stored p(φm|φi) is
    measured from it by Monte Carlo through the real discretiser); noise: φm ~ p(φm|φi) of the noise definition, attempted cleanly."""
    eta_ui: Probability = 0.1
    """Noise level of p(φi|a), the internal model."""
    eta_um: Probability = 0.2
    """Input distortion: the impairment of the generative model (distortion = interface), else the noise level of p(φm|φi)."""
    attempts: Annotated[int, msgspec.Meta(ge=10, le=100_000)] = 400
    """distortion = interface: Monte Carlo attempts per interface action behind the user's stored p(φm|φi)."""
    seed: int = 7
    """Seeds the model and every draw of the user's behaviour."""
    temperature: Annotated[float, msgspec.Meta(ge=0.0, le=100.0)] = 0.0
    """0: the user always intends a*; > 0: a ~ softmax(-cost / temperature) over the state's action costs."""
    pause_s: Range = (0.2, 0.5)
    """Reaction pause after each attempt (and after a trial starts), seconds."""
    overshoot_s: Range = (0.05, 0.25)
    """A motion attempt is held this much longer than the robot needs to reach the next waypoint, seconds."""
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

    source: Annotated[str, msgspec.Meta(pattern=r"^[A-Za-z0-9_.\-]{1,64}$")] = "argallab-2020"
    """An installed replay source (`teleassist plugins list --kind replay`); argallab-2020: the 2020 study's raw phase-2 calibration recordings."""
    config: dict[str, Any] = {}
    """The replay source's own configuration (its config_type's fields), e.g. ``{ subject = "003" }`` for argallab-2020."""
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
