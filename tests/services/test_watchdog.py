"""The simulator's watchdog over real Zenoh: a held motion goes on while upstream beats, and stops when an upstream goes silent.

The test plays the upstream services: it sends the commands a policy would,
and heartbeats as the instances the simulator watches.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from pipeline_helpers import Services, deployment, metric

from teleassist.bus import BusConfig, Node, wait_until
from teleassist.schemas import Heartbeat, RobotCommand, Stream

SNP = "sip_and_puff"


class Upstream:
    """Heartbeats every 50 ms as one service instance, until silenced."""

    def __init__(self, bus: BusConfig, session: str, instance: str) -> None:
        self.node = Node(service=instance, instance=instance, session=session, bus=bus).open()
        self.pub = self.node.publisher(Stream.HEARTBEAT, instance)
        self.instance = instance
        self.silent = threading.Event()
        self._thread = threading.Thread(target=self._beat, daemon=True)
        self._thread.start()

    def _beat(self) -> None:
        while not self.silent.wait(0.05):
            self.pub.publish(Heartbeat(service=self.instance, instance=self.instance))

    def close(self) -> None:
        self.silent.set()
        self._thread.join()
        self.node.close()


@pytest.fixture
def rig(tmp_path: Path, bus: BusConfig, session_id: str, services: Services) -> Iterator[dict[str, Any]]:
    dep = deployment(
        bus,
        session_id,
        tmp_path / "lake",
        {
            "simulator": {
                "clock": "wall",
                "inter_trial_s": 0.0,
                "watch": ["adapter", "policy"],
                "watchdog_s": 0.2,
                "schedule": {"conditions": ["none"], "trials_per_block": 1, "time_limit_s": 3600.0},
            }
        },
    )
    upstream = {name: Upstream(bus, session_id, name) for name in ("adapter", "policy")}
    sim = services.start(dep, "simulator")
    with Node(service="policy-cmd", session=session_id, bus=bus) as node:
        pub = node.publisher(Stream.COMMAND, SNP)
        assert pub.wait_matched(10.0) and wait_until(lambda: ready(sim), 10.0)
        yield {"sim": sim, "pub": pub, "upstream": upstream}
    for u in upstream.values():
        u.close()


def ready(sim: Any) -> bool:
    """The trial runs and the simulator has heard every watched upstream: only then does it keep a motion going.

    A matched command publisher says nothing of the heartbeats: each pair of
    peers meshes on its own, so the simulator may hear the commands first, and
    until then the watchdog takes the silent upstream as dead and stops the
    motion on its next tick (see the test below).
    """
    service = sim.service
    return service.core.running is not None and all(w in service.heartbeats for w in service.watch)


def hold_a_motion(sim: Any, pub: Any) -> None:
    """Switch to the first segment's mode (one blow per switch), then hold the soft blow that moves along it."""
    core = sim.service.core
    mapping = core.mapping
    for event in range(1, 4):
        state = core.state()
        a = state.optimal_action
        phi = mapping.phi(state.mode, a)
        pub.publish(RobotCommand(interface=SNP, event_id=event, action=phi))
        if a in ("move_p", "move_n"):
            assert wait_until(lambda: core.teleop.moving, 5.0)
            return
        pub.publish(RobotCommand(interface=SNP, event_id=event, action="", end=True))
        assert wait_until(lambda mode=state.mode: core.state().mode != mode, 5.0)
    raise AssertionError("no motion after three switches")


@pytest.mark.parametrize("dies", ["adapter", "policy"])
def test_a_held_motion_continues_while_upstream_beats_and_stops_when_one_goes_silent(rig: dict[str, Any], dies: str) -> None:
    sim, core = rig["sim"], rig["sim"].service.core
    hold_a_motion(sim, rig["pub"])
    start = core.state()
    # no command for far longer than the watchdog's 200 ms, but every upstream beats: a steady soft hold goes on
    assert wait_until(lambda: abs(core.state().x - start.x) + abs(core.state().y - start.y) >= 1.5, 5.0)
    assert core.teleop.moving and metric(sim, "teleassist_simulator_watchdog_stops_total") == 0
    rig["upstream"][dies].silent.set()
    assert wait_until(lambda: metric(sim, "teleassist_simulator_watchdog_stops_total") == 1, 5.0)
    assert not core.teleop.moving
    stopped = core.state()
    assert wait_until(lambda: core.robot.state.elapsed_s > stopped.elapsed_s + 0.1, 5.0)  # time goes on ...
    assert (core.state().x, core.state().y) == (stopped.x, stopped.y)  # ... and the robot stays where it stopped


def test_a_motion_commanded_before_a_watched_upstream_was_ever_heard_is_stopped_at_once(
    tmp_path: Path, bus: BusConfig, session_id: str, services: Services
) -> None:
    """Never heard is silent: the motion stops on the watchdog's next tick, and the blow stays locked until its end."""
    dep = deployment(
        bus,
        session_id,
        tmp_path / "lake",
        {"simulator": {"clock": "wall", "inter_trial_s": 0.0, "watch": ["adapter", "policy"], "watchdog_s": 0.2}},
    )
    adapter = Upstream(bus, session_id, "adapter")  # the policy never beats
    sim = services.start(dep, "simulator")
    core = sim.service.core
    try:
        with Node(service="policy-cmd", session=session_id, bus=bus) as node:
            pub = node.publisher(Stream.COMMAND, SNP)
            assert pub.wait_matched(10.0)
            assert wait_until(lambda: core.running is not None and "adapter" in sim.service.heartbeats, 10.0)
            state = core.state()
            pub.publish(RobotCommand(interface=SNP, event_id=1, action=core.mapping.phi(state.mode, "move_p")))
            assert wait_until(lambda: metric(sim, "teleassist_simulator_watchdog_stops_total") == 1, 5.0)
            assert metric(sim, "teleassist_simulator_commands_applied_total") == 1 and not core.teleop.moving
            pub.publish(RobotCommand(interface=SNP, event_id=1, action=core.mapping.phi(state.mode, "move_p")))  # the same blow, held
            assert wait_until(lambda: metric(sim, "teleassist_simulator_commands_applied_total") == 2, 5.0)
            assert not core.teleop.moving and (core.state().x, core.state().y) == (state.x, state.y)
    finally:
        adapter.close()


def test_a_command_older_than_the_input_age_limit_stops_a_held_motion_instead_of_being_applied(rig: dict[str, Any]) -> None:
    sim, core = rig["sim"], rig["sim"].service.core
    hold_a_motion(sim, rig["pub"])
    state = core.state()
    applied = metric(sim, "teleassist_simulator_commands_applied_total")
    late = time.time_ns() - 400_000_000  # its raw sample was read 0.4 s ago: the pipeline fell behind
    rig["pub"].publish(RobotCommand(interface=SNP, event_id=99, action=core.mapping.phi(state.mode, state.optimal_action)), origin_ns=late)
    assert wait_until(lambda: metric(sim, "teleassist_simulator_commands_stale_total") == 1, 5.0)
    assert not core.teleop.moving and metric(sim, "teleassist_simulator_commands_applied_total") == applied


def test_a_lockstep_frame_nobody_answers_is_closed_by_the_timeout_without_motion(
    tmp_path: Path, bus: BusConfig, session_id: str, services: Services
) -> None:
    dep = deployment(
        bus, session_id, tmp_path / "lake", {"simulator": {"watch": [], "speed": 0.0, "lockstep_timeout_s": 0.3, "inter_trial_s": 0.0}}
    )
    sim = services.start(dep, "simulator")
    assert wait_until(lambda: metric(sim, "teleassist_simulator_frames_unanswered_total") >= 2, 10.0)
    core = sim.service.core
    start = core.robot.body.reset()
    assert (core.robot.state.x, core.robot.state.y, core.robot.state.mode) == (
        start.x,
        start.y,
        start.mode,
    ) and not core.teleop.moving
