"""Fixtures of the deployment tests (helpers in deploy_helpers.py)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from deploy_helpers import Certs, RouterProcess, make_certs


@pytest.fixture(scope="session")
def certs(tmp_path_factory: pytest.TempPathFactory) -> Certs:
    pytest.importorskip("cryptography", reason="the TLS tests make certificates with the 'cryptography' package (pip install -e '.[test]')")
    return make_certs(tmp_path_factory.mktemp("tls") / "tls")


@pytest.fixture
def router_process() -> Iterator[type[RouterProcess]]:
    """Start routers with ``router_process([...args])``; every one started is stopped after the test."""
    started: list[RouterProcess] = []

    class Started(RouterProcess):
        def __init__(self, argv: list[str], **kw: object) -> None:
            super().__init__(argv, **kw)  # type: ignore[arg-type]
            started.append(self)

    yield Started
    for r in started:
        r.stop()
