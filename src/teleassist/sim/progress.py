"""A one-line progress bar on a terminal, silent anywhere else (logs, pipes, CI)."""

from __future__ import annotations

import sys
import time
from typing import TextIO

_REDRAW_S = 0.1


class ProgressBar:
    """Counts work done out of ``total`` and redraws at most every 0.1 s; call it with each increment, then :meth:`close`."""

    def __init__(
        self, total: int, *, label: str = "", unit: str = "", stream: TextIO | None = None, enabled: bool | None = None, width: int = 28
    ) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.total, self.label, self.unit, self.width = max(1, total), label, unit, width
        self.done = 0
        self.t0 = time.monotonic()
        self._drawn = 0.0

    def __call__(self, n: int) -> None:
        self.done += n
        now = time.monotonic()
        if self.enabled and (now - self._drawn >= _REDRAW_S or self.done >= self.total):
            self._drawn = now
            self.stream.write("\r" + self.line(now - self.t0))
            self.stream.flush()

    def line(self, elapsed: float) -> str:
        frac = min(1.0, self.done / self.total)
        filled = round(frac * self.width)
        eta = elapsed / frac - elapsed if 0 < frac < 1 else 0.0
        tail = f" ETA {eta:4.0f} s" if frac < 1 else ""
        return f"{self.label} [{'#' * filled}{'.' * (self.width - filled)}] {frac:4.0%} {self.done:,}/{self.total:,} {self.unit} {elapsed:5.1f} s{tail}  "

    def close(self) -> None:
        if self.enabled and self.done:
            self.stream.write("\n")
            self.stream.flush()

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
