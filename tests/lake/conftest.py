"""Fixtures of the lake tests: logger processes that are always reaped."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from lake_helpers import LoggerProcess

from teleassist.bus import BusConfig


@pytest.fixture
def logger_factory(tmp_path: Path, bus: BusConfig) -> Iterator[Callable[..., LoggerProcess]]:
    started: list[LoggerProcess] = []

    def make(session: str, lake: Path, *settings: str, instance: str = "logger", config: str = "") -> LoggerProcess:
        lp = LoggerProcess(tmp_path, bus, session, lake, *settings, instance=instance, config=config)
        started.append(lp)
        return lp

    yield make
    for lp in started:
        if lp.proc is not None and lp.proc.poll() is None:
            lp.proc.kill()
            lp.proc.wait(10)
