"""Shared test helpers: free loopback ports and bus configurations that never collide; the suite's order."""

from __future__ import annotations

import os
import sys
import uuid
from collections.abc import Iterator
from typing import TYPE_CHECKING

import pytest
from ports import free_port

from teleassist.bus import BusConfig, Node
from teleassist.studies.argallab2020 import fixture_pack

if TYPE_CHECKING:
    from pipeline_helpers import Services

# The suite starts hundreds of Python processes (every service of every session it runs): where the
# environment forbids bytecode, each of them would compile teleassist's sources again.
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
sys.dont_write_bytecode = False


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Modules with slow tests first: pytest-xdist hands out whole modules in this order (``--dist loadfile
    --no-loadscope-reorder``), so the long ones start early and the short ones fill the workers' ends, not one
    worker left alone with a long module while the others idle."""
    slow = {item.path for item in items if item.get_closest_marker("slow")}
    items.sort(key=lambda item: item.path not in slow)  # stable: each module's tests stay together, in order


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
