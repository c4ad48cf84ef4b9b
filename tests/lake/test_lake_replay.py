"""Replay source ``lake``: a session recorded from a joystick device, replayed from the lake through a fresh adapter, measures the same."""

from __future__ import annotations

import json
import os
import struct
from pathlib import Path

import pytest
from pipeline_helpers import Services, collect, deployment

from teleassist.bus import BusConfig, Node
from teleassist.cli import main
from teleassist.errors import ConfigError
from teleassist.lake import reader
from teleassist.plugins import load_replay_source
from teleassist.plugins.devices.linux import JS_EVENT_AXIS, JS_EVENT_BUTTON
from teleassist.schemas import MeasuredAction, Stream

FULL = 32767


def js(ms: int, value: int, kind: int, number: int) -> bytes:
    return struct.pack("<IhBB", ms, value, kind, number)


def fields(m: MeasuredAction) -> tuple[object, ...]:
    return (m.action, m.label, m.event_id, m.end, round(m.magnitude, 9))


@pytest.fixture
def recorded(tmp_path: Path, bus: BusConfig, session_id: str) -> tuple[Path, str, list[tuple[object, ...]]]:
    """A wall-clock session of a joystick device (a FIFO stands in for /dev/input/js0), logged into a lake."""
    dev = tmp_path / "dev"
    dev.mkdir()
    os.mkfifo(dev / "js0")
    writer = os.open(dev / "js0", os.O_RDWR)
    lake = tmp_path / "lake"
    tables = {
        "logger": {"rotate_s": 0.5},
        "adapter": {"interface": "joystick", "source": "device", "device": {"backend": "linux-js", "dev_dir": str(dev)}},
    }
    dep = deployment(bus, session_id, lake, tables)
    services = Services()
    try:
        with Node(service="probe", session=session_id, bus=bus) as probe:
            probe.subscribe(Stream.MEASURED)
            services.start(dep, "logger")
            adapter = services.start(dep, "adapter")
            assert adapter.service.measured.wait_matched(10.0)
            t = 1
            for x, y, button in [
                (0, 0, 0),
                (9000, 0, 0),
                (26000, 3000, 0),
                (30000, 16000, 0),
                (8000, 20000, 0),
                (0, 0, 0),
                (0, 0, 1),
                (0, 0, 0),
                (0, -25000, 0),
                (-2000, -31000, 0),
                (0, 0, 0),
            ]:
                os.write(writer, js(t, x, JS_EVENT_AXIS, 0) + js(t, y, JS_EVENT_AXIS, 1) + js(t, button, JS_EVENT_BUTTON, 0))
                t += 40
            got = collect(probe, lambda ms: sum(isinstance(m, MeasuredAction) and m.end for m in ms) >= 3, timeout_s=20.0)
            assert [m.action for m in got if isinstance(m, MeasuredAction) and m.action][:2] == ["Right", "Right"]
    finally:
        services.stop()
        os.close(writer)
    logged = [m for _, _, m in reader.read_stream(lake, session_id, Stream.MEASURED)]
    assert len(logged) >= len([m for m in got if isinstance(m, MeasuredAction)]) > 10
    return lake, session_id, [fields(m) for m in logged]  # type: ignore[arg-type]


def test_a_joystick_session_replayed_from_the_lake_through_a_fresh_adapter_measures_the_same(
    recorded: tuple[Path, str, list[tuple[object, ...]]], bus: BusConfig, services: Services, tmp_path: Path
) -> None:
    lake, session, logged = recorded
    again = session + "r"
    table = {"interface": "joystick", "source": "replay", "replay": {"source": "lake", "config": {"session": session}, "speed": 0.0}}
    dep = deployment(bus, again, lake, {"adapter": table})
    with Node(service="probe", session=again, bus=bus) as probe:
        probe.subscribe(Stream.MEASURED)
        services.start(dep, "adapter")
        got = collect(probe, lambda ms: len(ms) >= len(logged), timeout_s=20.0)
    assert [fields(m) for m in got] == logged  # the same actions, bands, events, ends and magnitudes, in order


def test_plugins_play_reads_the_lake_too(recorded: tuple[Path, str, list[tuple[object, ...]]], capsys: pytest.CaptureFixture[str]) -> None:
    lake, session, logged = recorded
    assert main(["plugins", "play", "joystick", "--source", "lake", "--set", f"session={session}", "--lake", str(lake)]) == 0
    played = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [(p["action"], p["label"], p["event_id"], p["end"], round(p["magnitude"], 9)) for p in played] == logged


def test_the_lake_source_says_what_it_holds_instead(recorded: tuple[Path, str, list[tuple[object, ...]]], tmp_path: Path) -> None:
    lake, session, _ = recorded
    source = load_replay_source("lake")
    with pytest.raises(ConfigError, match=f"no session 'nope' in {lake}; sessions: {session}"):
        source.open(config=source.config_type(session="nope"), instance="joystick", lake=lake)
    with pytest.raises(
        ConfigError, match=f"session '{session}' in {lake} has no raw samples of instance 'sip_and_puff'; it has raw samples of: joystick"
    ):
        source.open(config=source.config_type(session=session), instance="sip_and_puff", lake=lake)
    with pytest.raises(ConfigError, match="name the logged session"):
        source.open(config=source.config_type(), instance="joystick", lake=lake)
    recording = source.open(config=source.config_type(session=session, instance="joystick", lake=str(lake)), instance="left", lake=tmp_path)
    first = next(iter(recording.samples()))
    assert first.interface == "left"  # re-addressed to the replaying instance
