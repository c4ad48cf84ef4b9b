"""Device backends without hardware: js and evdev decoding from bytes, listing on a temporary /dev/input, the missing-device error, hot-plug."""

from __future__ import annotations

import importlib.util
import os
import struct
from pathlib import Path

import pytest

from teleassist.plugins import (
    DeviceError,
    DeviceInfo,
    DeviceState,
    EvdevBackend,
    EvdevDecoder,
    JsDecoder,
    LinuxJoystickBackend,
    Reconnecting,
    SdlBackend,
    find_device,
    load_interface,
)
from teleassist.plugins.devices.linux import (
    EV_ABS,
    EV_KEY,
    EV_SYN,
    INPUT_EVENT,
    JS_EVENT_AXIS,
    JS_EVENT_BUTTON,
    JS_EVENT_INIT,
    SYN_DROPPED,
    SYN_REPORT,
)

BREEZE = "usb-Origin_Instruments_Corp._Breeze-joystick"


def js(ms: int, value: int, kind: int, number: int) -> bytes:
    return struct.pack("<IhBB", ms, value, kind, number)


def ev(kind: int, code: int, value: int) -> bytes:
    return INPUT_EVENT.pack(0, 0, kind, code, value)


def test_js_events_decode_into_readings_one_per_millisecond_stamp() -> None:
    d = JsDecoder("breeze")
    init = (
        js(0, 0, JS_EVENT_AXIS | JS_EVENT_INIT, 0)
        + js(0, 0, JS_EVENT_AXIS | JS_EVENT_INIT, 1)
        + js(0, 1, JS_EVENT_BUTTON | JS_EVENT_INIT, 1)
    )
    assert [(s.axes, s.buttons) for s in d.feed(init, t_ns=1)] == [((0.0, 0.0), (0, 1))]
    # the Breeze sends both axes with the same stamp: one reading
    blow = js(10, -6554, JS_EVENT_AXIS, 0) + js(10, -6554, JS_EVENT_AXIS, 1) + js(14, -32767, JS_EVENT_AXIS, 0)
    out = d.feed(blow, t_ns=2)
    assert [s.axes for s in out] == [(-6554 / 32767, -6554 / 32767), (-1.0, -6554 / 32767)]
    assert all(s.device == "breeze" and s.t_ns == 2 for s in out)


def test_a_partial_js_event_waits_for_its_remaining_bytes() -> None:
    d = JsDecoder("js0")
    data = js(5, 32767, JS_EVENT_AXIS, 0)
    assert d.feed(data[:3], t_ns=1) == []
    assert d.feed(data[3:], t_ns=2)[0].axes == (1.0,)


def test_evdev_events_decode_on_syn_report_and_skip_a_dropped_report() -> None:
    d = EvdevDecoder("ev0", abs_ranges={0: (0, 1023), 1: (0, 1023)}, keys=[0x120, 0x121])
    out = d.feed(ev(EV_ABS, 0, 1023) + ev(EV_KEY, 0x121, 1) + ev(EV_SYN, SYN_REPORT, 0), t_ns=1)
    assert [(s.axes, s.buttons) for s in out] == [((1.0, 0.0), (0, 1))]  # an axis not reported yet reads as centred
    assert d.feed(ev(EV_SYN, SYN_DROPPED, 0) + ev(EV_ABS, 1, 512) + ev(EV_SYN, SYN_REPORT, 0), t_ns=2) == []
    assert d.feed(ev(EV_ABS, 1, 512) + ev(EV_SYN, SYN_REPORT, 0), t_ns=3)[0].axes[1] == pytest.approx(0.0, abs=1e-3)
    opened = EvdevDecoder("ev0", abs_ranges={0: (-128, 127)}, keys=[], initial={0: 127})
    assert opened.feed(ev(EV_SYN, SYN_REPORT, 0), t_ns=4)[0].axes == (1.0,)  # the state at open comes from the kernel


def test_listing_an_empty_or_missing_dev_input(tmp_path: Path) -> None:
    assert LinuxJoystickBackend(dev=tmp_path / "absent").list_devices() == []
    (tmp_path / "input").mkdir()
    assert LinuxJoystickBackend(dev=tmp_path / "input").list_devices() == []
    with pytest.raises(DeviceError) as err:
        find_device(LinuxJoystickBackend(dev=tmp_path / "input"), BREEZE)
    assert str(err.value) == f"backend 'linux-js' found no device {BREEZE!r}; devices found: none"


def _fake_input(tmp_path: Path) -> tuple[Path, Path]:
    dev, sys = tmp_path / "dev", tmp_path / "sys"
    (dev / "by-id").mkdir(parents=True)
    for node, name in (("js0", "Logitech Extreme 3D"), ("js1", "Origin Instruments Breeze"), ("event3", "Origin Instruments Breeze")):
        (dev / node).write_bytes(b"")
        (sys / node / "device").mkdir(parents=True)
        (sys / node / "device" / "name").write_text(name + "\n")
    os.symlink("../js1", dev / "by-id" / BREEZE)
    os.symlink("../event3", dev / "by-id" / "usb-Origin_Instruments_Corp._Breeze-event-joystick")
    return dev, sys


def test_listing_names_devices_by_persistent_id(tmp_path: Path) -> None:
    dev, sys = _fake_input(tmp_path)
    found = LinuxJoystickBackend(dev=dev, sys=sys).list_devices()
    assert [(d.id, d.name, d.persistent) for d in found] == [
        ("js0", "Logitech Extreme 3D", False),
        (BREEZE, "Origin Instruments Breeze", True),
    ]
    assert [d.id for d in EvdevBackend(dev=dev, sys=sys).list_devices()] == ["usb-Origin_Instruments_Corp._Breeze-event-joystick"]
    assert find_device(LinuxJoystickBackend(dev=dev, sys=sys), "js1").id == BREEZE
    with pytest.raises(DeviceError) as err:
        find_device(LinuxJoystickBackend(dev=dev, sys=sys), "usb-Other-joystick")
    assert str(err.value) == (
        f"backend 'linux-js' found no device 'usb-Other-joystick'; devices found: js0 (Logitech Extreme 3D, {dev}/js0); "
        f"{BREEZE} (Origin Instruments Breeze, {dev}/js1)"
    )


def test_hot_plug_reports_the_loss_and_reopens_the_same_persistent_id(tmp_path: Path) -> None:
    """Regular files stand in for device nodes: EOF reads as an unplug, as ENODEV does on a real one."""
    dev, sys = _fake_input(tmp_path)
    (dev / "js1").write_bytes(js(1, -3277, JS_EVENT_AXIS, 0) + js(1, 1, JS_EVENT_BUTTON, 0))
    stream = Reconnecting(LinuxJoystickBackend(dev=dev, sys=sys), BREEZE, retry_s=0.0)
    first = stream.read(timeout_s=0.0)
    assert [(s.axes, s.buttons, s.connected) for s in first] == [((-3277 / 32767,), (1,), True)]
    assert [s.connected for s in stream.read(timeout_s=0.0)] == [False]
    # unplugged: the node is gone; the stream keeps trying without raising
    (dev / "by-id" / BREEZE).unlink()
    (dev / "js1").unlink()
    assert stream.read(timeout_s=0.0) == []
    # plugged into another port: a new node, the same persistent id
    (dev / "js4").write_bytes(js(9, 6554, JS_EVENT_AXIS, 0))
    os.symlink("../js4", dev / "by-id" / BREEZE)
    again = stream.read(timeout_s=0.0)
    assert [(s.device, s.axes) for s in again] == [(BREEZE, (6554 / 32767,))]
    assert stream.opens == 2
    stream.close()


def test_a_lost_device_becomes_a_stop_sample_for_the_breeze() -> None:
    snp = load_interface("sip_and_puff")
    blowing = snp.from_device(DeviceState(device=BREEZE, t_ns=7, axes=(-0.25, -0.25), buttons=(0, 1)))
    assert (blowing.pressure, blowing.buttons) == (0.25, [0, 1])  # js reports sip negative; the study's /joy had sip > 0
    lost = snp.from_device(DeviceState(device=BREEZE, t_ns=8, connected=False))
    assert (lost.pressure, lost.buttons) == (0.0, [0, 0])


@pytest.mark.skipif(importlib.util.find_spec("pygame") is not None, reason="pygame is installed")
def test_sdl_backend_without_pygame_says_how_to_get_it() -> None:
    backend = SdlBackend()
    assert not backend.available() and backend.list_devices() == []
    with pytest.raises(DeviceError, match=r"needs pygame: pip install 'teleassist\[sdl\]'"):
        backend.open(DeviceInfo(id="sdl-x-0", path="sdl:0", name="", backend="sdl"))


def test_permission_denied_is_a_clear_error(tmp_path: Path) -> None:
    if os.geteuid() == 0:
        pytest.skip("root reads any file")
    node = tmp_path / "js0"
    node.write_bytes(b"")
    node.chmod(0)
    with pytest.raises(DeviceError, match="permission denied; add yourself to the 'input' group"):
        LinuxJoystickBackend(dev=tmp_path).open(DeviceInfo(id="js0", path=str(node), name="", backend="linux-js"))


class _FlakyStream:
    """A device stream whose reads fail the way an unplugged device or pygame does."""

    def __init__(self, errors: list[BaseException]) -> None:
        self.errors, self.closed = errors, False

    def read(self, *, timeout_s: float) -> list[DeviceState]:
        if self.errors:
            raise self.errors.pop(0)
        return [DeviceState(device="flaky", t_ns=1, axes=(0.5,))]

    def close(self) -> None:
        self.closed = True
        raise OSError("already gone")


class _FlakyBackend:
    name = "flaky"

    def __init__(self, errors: list[BaseException]) -> None:
        self.errors = errors
        self.streams: list[_FlakyStream] = []

    def available(self) -> bool:
        return True

    def list_devices(self) -> list[DeviceInfo]:
        return [DeviceInfo(id="flaky", path="/dev/flaky", name="Flaky", backend=self.name)]

    def open(self, device: DeviceInfo) -> _FlakyStream:
        self.streams.append(_FlakyStream(self.errors))
        return self.streams[-1]


def test_a_read_that_raises_is_a_lost_device_and_the_stream_retries() -> None:
    class PygameError(RuntimeError):  # what pygame.error is
        pass

    backend = _FlakyBackend([OSError(19, "No such device"), PygameError("Joystick not initialized")])
    stream = Reconnecting(backend, "flaky", retry_s=0.0, wall_ns=lambda: 42)
    for _ in range(2):
        lost = stream.read(timeout_s=0.0)
        assert [(s.device, s.t_ns, s.connected) for s in lost] == [("flaky", 42, False)]
    assert stream.failures == 2 and "Joystick not initialized" in stream.last_error
    assert [s.axes for s in stream.read(timeout_s=0.0)] == [(0.5,)]
    assert stream.opens == 3 and all(s.closed for s in backend.streams[:2])
    snp = load_interface("sip_and_puff")
    assert snp.from_device(lost[0]).buttons == [0, 0]  # and the interface reads the loss as a release: stop
