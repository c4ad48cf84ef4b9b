"""The test suite's ports: a block per pytest-xdist worker, disjoint, below the kernel's ephemeral range."""

from __future__ import annotations

import socket
from pathlib import Path

import ports
import pytest


def test_workers_draw_from_disjoint_blocks_below_the_ephemeral_range(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PYTEST_XDIST_WORKER_COUNT", "3")
    blocks = []
    for worker in ("gw0", "gw1", "gw2"):
        monkeypatch.setenv("PYTEST_XDIST_WORKER", worker)
        blocks.append(set(ports._block()))
    low = int(Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()[0])
    assert all(len(b) > 1000 for b in blocks)
    assert not (blocks[0] & blocks[1]) and not (blocks[1] & blocks[2]) and not (blocks[0] & blocks[2])
    assert max(max(b) for b in blocks) < low and min(min(b) for b in blocks) >= ports.LOWEST


def test_a_port_in_use_is_skipped_and_none_is_handed_out_twice() -> None:
    first = ports.free_port()
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as held:
        held.bind(("127.0.0.1", first + 1))
        held.listen()
        second = ports.free_port()
    assert first in ports._BLOCK and second in ports._BLOCK
    assert second not in (first, first + 1)
