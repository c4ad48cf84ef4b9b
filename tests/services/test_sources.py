"""The adapter's input sources: a js device (a FIFO stands in for /dev/input/js0), the terminal keyboard (a pty), and nested configuration."""

from __future__ import annotations

import logging
import os
import pty
import struct
import threading
from pathlib import Path

import pytest
from pipeline_helpers import Services, collect, deployment

from teleassist.bus import BusConfig, Node, wait_until
from teleassist.errors import ConfigError
from teleassist.plugins import RawSample, load_interface
from teleassist.plugins.devices.linux import JS_EVENT_AXIS, JS_EVENT_BUTTON
from teleassist.runtime.config import service_config
from teleassist.schemas import MeasuredAction, SipPuffSample, Stream
from teleassist.services.adapter.config import AdapterConfig, KeyboardSourceConfig
from teleassist.services.adapter.sources import KeyboardReader, terminal_keys


def js(ms: int, value: int, kind: int, number: int) -> bytes:
    return struct.pack("<IhBB", ms, value, kind, number)


def test_nested_fields_come_from_flags_and_the_environment(tmp_path: Path) -> None:
    dep = deployment(BusConfig(), "s", tmp_path, {"adapter": {"source": "replay", "replay": {"config": {"subject": "002"}, "speed": 2.0}}})
    cfg = service_config(
        dep, "adapter", AdapterConfig, environ={"TELEASSIST__ADAPTER__REPLAY__SPEED": "0"}, settings=["replay.config.subject=003"]
    )
    assert (cfg.replay.config, cfg.replay.speed, cfg.source) == ({"subject": "003"}, 0.0, "replay")
    assert dep.services["adapter"]["replay"] == {"config": {"subject": "002"}, "speed": 2.0}  # the file's table is left as it was
    with pytest.raises(ConfigError, match=r"the deployment configuration: \[services.adapter.replay\] subjekt: unknown field"):
        service_config(dep, "adapter", AdapterConfig, environ={}, settings=["replay.subjekt=1"])


def test_the_adapter_reads_a_js_device_and_a_lost_device_ends_the_blow(
    tmp_path: Path, bus: BusConfig, session_id: str, services: Services
) -> None:
    dev = tmp_path / "dev"
    dev.mkdir()
    os.mkfifo(dev / "js0")
    writer = os.open(dev / "js0", os.O_RDWR)  # held open: the adapter sees a device, not an unplug
    dep = deployment(
        bus, session_id, tmp_path / "lake", {"adapter": {"source": "device", "device": {"backend": "linux-js", "dev_dir": str(dev)}}}
    )
    with Node(service="probe", session=session_id, bus=bus) as probe:
        probe.subscribe(Stream.MEASURED)
        probe.subscribe(Stream.RAW)
        adapter = services.start(dep, "adapter")
        assert adapter.service.source.reader.device == "js0"  # the first device found
        assert adapter.service.measured.wait_matched(10.0) and adapter.service.raw.wait_matched(10.0)
        os.write(writer, js(1, 1, JS_EVENT_BUTTON, 0) + js(1, 3300, JS_EVENT_AXIS, 0))  # the puff side closes, a soft puff
        got = collect(probe, lambda ms: any(isinstance(m, MeasuredAction) and m.action for m in ms), timeout_s=10.0)
        puff = next(m for m in got if isinstance(m, MeasuredAction) and m.action)
        assert (puff.action, puff.interface, puff.event_id) == ("Soft Puff", "sip_and_puff", 1)
        os.close(writer)  # unplugged: the stream reads end of file

        def released(ms):
            return any(isinstance(m, MeasuredAction) and m.end for m in ms) and any(
                isinstance(m, SipPuffSample) and m.buttons == [0, 0] for m in ms
            )

        ended = collect(probe, released, timeout_s=10.0)  # the end marker and the release sample travel on two streams
    stop = next(m for m in ended if isinstance(m, MeasuredAction) and m.end)
    assert (stop.label, stop.event_id) == ("input stopped", 1)
    raw = [m for m in got + ended if isinstance(m, SipPuffSample)]
    assert raw[0].pressure == pytest.approx(-3300 / 32767) and (raw[-1].pressure, raw[-1].buttons) == (0.0, [0, 0])
    assert raw[0].origin_ns == puff.origin_ns  # the measured action descends from the raw sample, stamped when it was read


def test_terminal_bytes_become_key_names() -> None:
    assert terminal_keys(b"\x1b[A\x1b[1;2B 3q\x1b") == [
        ("ArrowUp", False),
        ("ArrowDown", True),
        (" ", False),
        ("3", False),
        ("q", False),
        ("Escape", False),
    ]
    assert terminal_keys(b"Q") == [("q", True)]


def test_the_keyboard_source_holds_a_repeating_key_and_releases_it_when_the_repeats_stop() -> None:
    master, slave = pty.openpty()
    snp = load_interface("sip_and_puff")
    source = KeyboardReader(snp, snp.config(), "snp", KeyboardSourceConfig(release_ms=100.0), logging.getLogger("test"), fd=slave)
    got: list[RawSample] = []
    lock = threading.Lock()

    def emit(samples: list[RawSample]) -> bool:
        with lock:
            got.extend(samples)
        return True

    source.start(emit)
    try:
        repeat = threading.Event()
        for _ in range(200):  # the terminal's auto-repeat of ArrowUp (a soft puff, ramping like the device), every 30 ms
            os.write(master, b"\x1b[A")
            if any(s.pressure < -0.14 for s in got):
                break
            repeat.wait(0.03)
        assert any(s.pressure < -0.14 for s in got) and got[-1].buttons == [1, 0]  # still held while it repeats
        assert wait_until(lambda: got[-1].buttons == [0, 0], 5.0)  # the repeats stopped: released, the blow ended
    finally:
        source.stop()
        os.close(master)
        os.close(slave)
    pressures = [s.pressure for s in got]
    assert min(pressures) == pytest.approx(-(0.002 + 0.3) / 2, abs=0.011) and pressures[-1] == 0.0
