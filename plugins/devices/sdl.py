"""SDL joysticks through pygame: the portable alternative (macOS, Windows, Linux without js access).

pygame is an optional dependency (``pip install 'teleassist[sdl]'``) and is
imported only when this backend is used. Devices are named by SDL's GUID
plus the index among devices with that GUID, which is stable across
re-plugging as long as identical devices keep their order.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from types import ModuleType
from typing import Any

from teleassist.plugins.devices import DeviceError, DeviceInfo, DeviceState


def _pygame() -> ModuleType:
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    os.environ.setdefault("SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS", "1")  # read the stick without a focused window
    try:
        import pygame
    except ImportError:
        raise DeviceError("the sdl device backend needs pygame: pip install 'teleassist[sdl]'") from None
    if not pygame.joystick.get_init():
        pygame.joystick.init()
    return pygame


class _SdlStream:
    def __init__(self, pygame: ModuleType, info: DeviceInfo, index: int) -> None:
        self.pygame, self.info = pygame, info
        self.stick: Any = pygame.joystick.Joystick(index)
        self.stick.init()
        self._last: DeviceState | None = None

    def read(self, *, timeout_s: float) -> list[DeviceState]:
        deadline = time.monotonic() + max(timeout_s, 0.0)
        while True:
            self.pygame.event.pump()
            now = time.time_ns()
            if not self.stick.get_init():
                return [DeviceState(device=self.info.id, t_ns=now, connected=False)]
            state = DeviceState(
                device=self.info.id,
                t_ns=now,
                axes=tuple(max(-1.0, min(1.0, float(self.stick.get_axis(i)))) for i in range(self.stick.get_numaxes())),
                buttons=tuple(1 if self.stick.get_button(i) else 0 for i in range(self.stick.get_numbuttons())),
            )
            if self._last is None or (state.axes, state.buttons) != (self._last.axes, self._last.buttons):
                self._last = state  # event-driven like the js API: only changes are readings
                return [state]
            if time.monotonic() >= deadline:
                return []
            time.sleep(0.001)  # SDL offers no blocking read on one joystick; poll at 1 kHz

    def close(self) -> None:
        self.stick.quit()


@dataclass
class SdlBackend:
    name: str = "sdl"

    def available(self) -> bool:
        try:
            _pygame()
        except DeviceError:
            return False
        return True

    def list_devices(self) -> list[DeviceInfo]:
        if not self.available():
            return []
        pygame = _pygame()
        pygame.event.pump()  # let SDL process hot-plug events, so the count is current
        seen: dict[str, int] = {}
        out = []
        for i in range(pygame.joystick.get_count()):
            stick = pygame.joystick.Joystick(i)
            guid = stick.get_guid()
            n = seen[guid] = seen.get(guid, -1) + 1
            out.append(DeviceInfo(id=f"sdl-{guid}-{n}", path=f"sdl:{i}", name=stick.get_name(), backend=self.name))
        return out

    def open(self, device: DeviceInfo) -> _SdlStream:
        return _SdlStream(_pygame(), device, int(device.path.split(":", 1)[1]))
