"""A third-party robot, scaffolded outside the repository by `plugins new --kind robot`, pip-installed, found, conforming and driven.

Nothing in the repository changes: the package is built from a temporary
folder, discovered through its ``teleassist.robots`` entry point alone, and
uninstalled afterwards.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from test_external_plugin import _git_status, _run

from teleassist.cli import main
from teleassist.plugins import installed
from teleassist.plugins.testing import ROBOT_RULES, check_robot

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def external(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, Path]]:
    name = f"ext_robot_{os.getpid()}"
    work = tmp_path_factory.mktemp("external-robot")
    before = _git_status()
    assert main(["plugins", "new", "--kind", "robot", name, "--dir", str(work)]) == 0
    package = work / f"teleassist-{name.replace('_', '-')}"
    pip = _run(sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation", "--quiet", str(package), cwd=work)
    assert pip.returncode == 0, pip.stderr
    try:
        yield name, package
    finally:
        _run(sys.executable, "-m", "pip", "uninstall", "--yes", "--quiet", f"teleassist-{name.replace('_', '-')}", cwd=work)
        assert name not in {p.name for p in installed("robot")}
        assert _git_status() == before


def test_it_is_listed_and_passes_the_robot_kit_in_process_and_in_its_own_tests(external: tuple[str, Path]) -> None:
    name, package = external
    assert name in {p.name for p in installed("robot")}
    assert [r for r in check_robot(name) if not r.ok] == []
    tests = _run(sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(package / "tests"), cwd=package.parent)
    assert tests.returncode == 0, tests.stdout + tests.stderr
    assert f"{len(ROBOT_RULES) + 1} passed" in tests.stdout  # one test per rule, plus the listing test


def test_a_synthetic_session_runs_on_it(external: tuple[str, Path], tmp_path: Path) -> None:
    import msgspec

    from teleassist.runtime.config import DeploymentConfig
    from teleassist.services.inprocess import run_in_process

    name, _ = external
    services = {
        "inference": {},
        "policy": {},
        "simulator": {"robot": name, "schedule": {"trials_per_block": 1}},
        "adapter": {"source": "synthetic", "synthetic": {"eta_um": 0.2}},
    }
    run = run_in_process(msgspec.convert({"session": "ext", "lake": str(tmp_path / "lake"), "services": services}, DeploymentConfig))
    ends = [e for e in run.trial_events if e.kind == "end"]
    assert run.finished and [e.condition for e in ends] == ["none", "filter", "corrective"] and all(e.success for e in ends)
