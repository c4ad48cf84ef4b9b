"""Shared test helpers: free loopback ports and bus configurations that never collide."""

from __future__ import annotations

import socket
import uuid
from collections.abc import Iterator
from typing import TYPE_CHECKING

import pytest

from teleassist.bus import BusConfig, Node
from teleassist.studies.argallab2020 import fixture_pack

if TYPE_CHECKING:
    from pipeline_helpers import Services


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def bus() -> BusConfig:
    """A private loopback bus: its own rendezvous port."""
    return BusConfig(rendezvous=f"tcp/127.0.0.1:{free_port()}")


@pytest.fixture
def session_id() -> str:
    return "t" + uuid.uuid4().hex[:10]


@pytest.fixture
def node_pair(bus: BusConfig, session_id: str) -> Iterator[tuple[Node, Node]]:
    """Two open nodes on one private bus (publisher side, subscriber side)."""
    with Node(service="pub", session=session_id, bus=bus) as a, Node(service="sub", session=session_id, bus=bus) as b:
        yield a, b


@pytest.fixture
def argallab_pack():
    """The 2020 study's fixture pack, or a clean skip where it is absent."""
    pack = fixture_pack()
    if pack is None:
        pytest.skip("argallab-2020 fixture pack not found (set TELEASSIST_ARGALLAB_2020 or place it at ../shared/fixtures/argallab-2020)")
    return pack


@pytest.fixture
def services() -> Iterator[Services]:
    """Pipeline services started in threads of this process; all stopped and joined after the test."""
    from pipeline_helpers import Services

    s = Services()
    try:
        yield s
    finally:
        s.stop()
