"""A third-party interface, scaffolded outside the repository, pip-installed into this environment, found and conforming.

Nothing in the repository changes: the package is built from a temporary
folder, discovered through its entry point alone, and uninstalled afterwards.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from teleassist.cli import main
from teleassist.plugins import installed
from teleassist.plugins.testing import RULES, check_interface

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent


def _run(*argv: str, cwd: Path, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(argv, cwd=cwd, env={**os.environ, **(env or {})}, capture_output=True, text=True, timeout=300)


def _git_status() -> str:
    try:
        return subprocess.run(["git", "status", "--porcelain", "--ignored=no"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return "no git"


@pytest.fixture(scope="module")
def external(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, Path]]:
    name = f"ext_probe_{os.getpid()}"
    work = tmp_path_factory.mktemp("external")
    assert not work.resolve().is_relative_to(ROOT)
    before = _git_status()
    assert main(["plugins", "new", name, "--dir", str(work)]) == 0
    package = work / f"teleassist-{name.replace('_', '-')}"
    pip = _run(sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation", "--quiet", str(package), cwd=work)
    assert pip.returncode == 0, pip.stderr
    try:
        yield name, package
    finally:
        _run(sys.executable, "-m", "pip", "uninstall", "--yes", "--quiet", f"teleassist-{name.replace('_', '-')}", cwd=work)
        assert name not in {p.name for p in installed("interface")}
        assert _git_status() == before


def test_it_shows_up_in_plugins_list_with_its_own_package(external: tuple[str, Path]) -> None:
    name, package = external
    out = _run(str(BIN / "teleassist"), "plugins", "list", cwd=package.parent)
    assert out.returncode == 0, out.stderr
    rows = [line.split() for line in out.stdout.splitlines()]
    assert ["interface", name, f"teleassist-{name.replace('_', '-')}", "0.1.0", "ok", f"teleassist_{name}:INTERFACE"] in rows


def test_it_passes_the_contract_kit_in_process_and_in_its_own_tests(external: tuple[str, Path]) -> None:
    name, package = external
    assert [r for r in check_interface(name) if not r.ok] == []
    tests = _run(sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(package / "tests"), cwd=package.parent)
    assert tests.returncode == 0, tests.stdout + tests.stderr
    assert f"{len(RULES) + 1} passed" in tests.stdout  # one test per contract rule, plus the listing test


def test_the_allow_list_keeps_it_out_unless_named(external: tuple[str, Path]) -> None:
    name, package = external
    listed = _run(str(BIN / "teleassist"), "plugins", "list", cwd=package.parent, env={"TELEASSIST_PLUGINS": "sip_and_puff"})
    row = next(r for r in (line.split() for line in listed.stdout.splitlines()) if name in r)
    assert (row[1], row[4]) == (name, "disabled")
    check = _run(str(BIN / "teleassist"), "plugins", "check", name, cwd=package.parent, env={"TELEASSIST_PLUGINS": ""})
    assert check.returncode == 1 and "is installed but not allowed by TELEASSIST_PLUGINS=''" in check.stdout
    allowed = _run(str(BIN / "teleassist"), "plugins", "check", name, cwd=package.parent, env={"TELEASSIST_PLUGINS": f"interface:{name}"})
    assert allowed.returncode == 0, allowed.stdout


PIPELINE = """
[services.inference]
interface = "{name}"
[services.policy]
interface = "{name}"
[services.simulator]
interface = "{name}"
speed = 0.0
[services.simulator.schedule]
trials_per_block = 1
[services.adapter]
interface = "{name}"
[services.adapter.synthetic]
eta_um = 0.2
"""


@pytest.mark.slow
def test_the_pipeline_runs_with_it_over_the_bus(external: tuple[str, Path], tmp_path: Path, bus, session_id: str) -> None:  # type: ignore[no-untyped-def]
    """The four services as processes, its mapping, discretiser, keyboard emulation (the synthetic user's hands) and motion paradigm: the session equals its in-process twin."""
    import signal

    from pipeline_helpers import collect, deployment_file, session_done

    from teleassist.bus import Node
    from teleassist.runtime.config import load_deployment
    from teleassist.schemas import Stream, TrialEvent
    from teleassist.services.inprocess import outcome_rows, run_in_process

    name, _ = external
    config = deployment_file(tmp_path, bus, session_id, PIPELINE.format(name=name))
    deployment = load_deployment(config)
    twin = run_in_process(deployment)
    markers = len(twin.trial_events)
    with Node(service="probe", session=session_id, bus=deployment.bus) as probe:
        probe.subscribe(Stream.TRIAL)
        probe.subscribe(Stream.SESSION)
        proc = subprocess.Popen(
            [sys.executable, "-m", "teleassist", "up", "--config", str(config)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        try:
            got = collect(probe, session_done(markers), timeout_s=90.0)
        finally:
            proc.send_signal(signal.SIGINT)
            out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    live = [m for m in got if isinstance(m, TrialEvent)]
    ends = [e for e in live if e.kind == "end"]
    assert [e.condition for e in ends] == ["none", "filter", "corrective"] and all(e.success for e in ends)
    assert outcome_rows(live) == outcome_rows(twin.trial_events)
    stored = list((tmp_path / ".teleassist" / "models" / "synthetic").iterdir())
    assert [p.name for p in stored] == [name]  # the synthetic participant's model, stored for this interface
