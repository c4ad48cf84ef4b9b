"""Loopback ports for tests that never collide: each pytest-xdist worker draws from a block of its own.

A port the kernel hands out for ``bind(0)`` is free only until it is closed: a test that then gives it to a
service as its rendezvous could meet the same port handed to another worker's test meanwhile, or taken as
the source port of one of the many outgoing connections a Zenoh mesh opens. So ports come from below the
kernel's ephemeral range (which every ``:0`` listen and every outgoing connection uses), a block per
worker, taken in turn from a random start (two suites run at once rarely meet) and checked free with a bind.
"""

from __future__ import annotations

import itertools
import os
import random
import socket
from pathlib import Path

LOWEST = 10_000
"""The first port of the first worker's block."""


def _block() -> range:
    """This worker's ports: its share of ``LOWEST`` up to the ephemeral range."""
    try:
        ephemeral_low = int(Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        ephemeral_low = 49_152  # the IANA dynamic range, where /proc does not say
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    index = int(worker[2:]) if worker[2:].isdigit() else 0
    workers = max(1, int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")))
    size = (ephemeral_low - LOWEST) // workers
    return range(LOWEST + index * size, LOWEST + (index + 1) * size)


_BLOCK = _block()
_START = random.randrange(len(_BLOCK))
_NEXT = itertools.cycle(itertools.chain(_BLOCK[_START:], _BLOCK[:_START]))


def free_port() -> int:
    """The next port of this worker's block that nothing listens on (or holds) now."""
    for _ in range(len(_BLOCK)):
        port = next(_NEXT)
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                continue
        return port
    raise RuntimeError(f"no free loopback port in {_BLOCK}")
