"""``[services.simulator]``: the robot service: the robot plugin it hosts, its clock, the trial schedule and the watchdog."""

from __future__ import annotations

from typing import Annotated, Any, Literal

import msgspec

from teleassist.model.assistance import DEFAULT_EPSILON
from teleassist.plugins import DEFAULT_ROBOT
from teleassist.runtime.config import InputAge, Probability, Seconds, ServiceConfig
from teleassist.services.freshness import MAX_INPUT_AGE_S
from teleassist.services.simulator.schedule import ScheduleConfig


class SimulatorConfig(ServiceConfig, kw_only=True, forbid_unknown_fields=True):
    """The robot (a robot plugin), its teleoperation layer, the trial lifecycle and the watchdog."""

    robot: Annotated[str, msgspec.Meta(pattern=r"^[A-Za-z0-9_.\-]{1,64}$")] = DEFAULT_ROBOT
    """The robot plugin hosted (``teleassist plugins list --kind robot``): point_robot (the 2020 study's, simulated), arm6 (a simulated
    6-DoF arm), ros2 (a ROS 2 robot over Zenoh), or a third-party one. Every stage of the interface instance takes its task from it."""
    robot_config: dict[str, Any] = {}
    """The robot plugin's own configuration (its config_type's fields), e.g. ``{ linear_speed = 3.9 }`` for point_robot."""
    interface: str = "sip_and_puff"
    """The interface plugin whose commands drive the robot (its mapping and motion paradigm)."""
    name: str = ""
    """Interface instance whose commands are applied; "" = the plugin name."""
    config: dict[str, Any] | None = None
    """The interface plugin's configuration (its motion paradigm); None = the ``config`` of the deployment's adapter for this instance."""
    clock: Literal["lockstep", "wall"] = "lockstep"
    """lockstep: simulated time, each frame waits for the pipeline's answer (deterministic); wall: real time with the watchdog."""
    speed: Annotated[float, msgspec.Meta(ge=0.0, le=1000.0)] = 1.0
    """lockstep: simulated seconds per wall second (0 = as fast as the pipeline answers)."""
    frame_s: Annotated[float, msgspec.Meta(gt=0.0, le=1.0)] = 0.02
    """Robot state period, seconds (lockstep: simulated)."""
    dt_s: Annotated[float, msgspec.Meta(gt=0.0, le=0.1)] = 0.01
    """Physics step, seconds (a real robot's command step: its input is stepped, and its command sent, at this period)."""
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
