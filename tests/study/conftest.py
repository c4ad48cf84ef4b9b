"""A real study service (``teleassist run study``) on a private bus, and a bus node that watches what it publishes."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from teleassist.bus import BusConfig, Node, Received
from teleassist.schemas import Stream

SMALL = {
    "phase1_blocks": 1,
    "phase2_repeats": 1,
    "phase2_window_s": 1.2,
    "pause_s": 0.3,
    "grace_s": 0.3,
    "trials_per_block": 2,
    "blocks_per_condition": 1,
    "inter_trial_s": 0.5,
    "metrics_port": -1,
}
"""A short protocol: one phase 1 block, one phase 2 prompt per command, two trials per block."""


def toml_value(v: Any) -> str:
    """A TOML value: inline tables for dicts, JSON for the rest (strings, numbers, booleans and lists agree)."""
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + "}"
    return json.dumps(v)


def deployment(tmp: Path, session: str, bus: BusConfig, services: dict[str, dict[str, Any]]) -> Path:
    lines = [f'session = "{session}"', f'lake = "{tmp / "lake"}"', "[bus]", f'rendezvous = "{bus.rendezvous}"']
    for name, table in services.items():
        lines.append(f"[services.{name}]")
        for k, v in table.items():
            lines.append(f"{k} = {toml_value(v)}")
    path = tmp / "deployment.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


class StudyProcess:
    """``teleassist run study --port 0`` in a subprocess; ``url`` comes from its start-up log line."""

    def __init__(self, config: Path, *, instance: str = "study") -> None:
        self.config = config
        self.instance = instance
        self.proc: subprocess.Popen[str] | None = None
        self.url = ""
        self.log: list[str] = []

    def start(self, timeout_s: float = 30.0) -> StudyProcess:
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "teleassist", "run", "study", "--instance", self.instance, "--config", str(self.config), "--port", "0"],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
        )
        found = threading.Event()

        def read() -> None:
            assert self.proc is not None and self.proc.stdout is not None
            for line in self.proc.stdout:
                self.log.append(line.rstrip())
                m = re.search(r"url=(http://\S+/)", line)
                if m and not self.url:
                    self.url = m[1]
                    found.set()

        threading.Thread(target=read, daemon=True).start()
        if not found.wait(timeout_s):
            self.stop()
            raise AssertionError("the study service did not start:\n" + "\n".join(self.log[-30:]))
        return self

    def stop(self) -> int | None:
        if self.proc is None:
            return None
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        return self.proc.returncode

    def kill(self) -> None:
        assert self.proc is not None
        self.proc.kill()
        self.proc.wait(10)

    # --- HTTP ---------------------------------------------------------------------------
    def get(self, path: str) -> Any:
        with urllib.request.urlopen(self.url + path.lstrip("/"), timeout=5) as r:
            return json.loads(r.read())

    def post(
        self, body: Any, *, raw: bytes | None = None, content_type: str = "application/json", origin: str | None = None
    ) -> tuple[int, Any]:
        data = raw if raw is not None else json.dumps(body).encode()
        headers = {"Content-Type": content_type}
        if origin:
            headers["Origin"] = origin
        req = urllib.request.Request(self.url + "api", data=data, headers=headers, method="POST")
        try:
            with urllib.request.urlopen(req, timeout=5) as r:
                return r.status, json.loads(r.read())
        except urllib.error.HTTPError as exc:
            return exc.code, json.loads(exc.read() or b"{}")

    def session(self) -> dict[str, Any] | None:
        return self.get("/api/state")["session"]

    def wait_for(self, predicate: Any, timeout_s: float = 15.0, what: str = "condition") -> dict[str, Any]:
        """Poll the state until ``predicate(session)`` holds (bounded)."""
        deadline = time.monotonic() + timeout_s
        last = None
        while time.monotonic() < deadline:
            last = self.session()
            if last is not None and predicate(last):
                return last
            time.sleep(0.05)
        raise AssertionError(f"timed out waiting for {what}; last state: {json.dumps(last)[:800]}")


class Watcher:
    """A bus node that records every message of the study's session, by stream."""

    def __init__(self, node: Node) -> None:
        self.node = node
        self.lock = threading.Lock()
        self.seen: list[tuple[str, Any]] = []
        for stream in (Stream.CALIBRATION, Stream.SESSION, Stream.QUESTIONNAIRE, Stream.MODEL, Stream.CONTROL, Stream.RAW):
            node.subscribe(stream)
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        for event in self.node.events():
            if isinstance(event, Received):
                with self.lock:
                    self.seen.append((event.key_expr, event.msg))

    def messages(self, cls: type | None = None) -> list[Any]:
        with self.lock:
            return [m for _, m in self.seen if cls is None or isinstance(m, cls)]

    def keys(self) -> list[str]:
        with self.lock:
            return [k for k, _ in self.seen]

    def wait(self, predicate: Any, timeout_s: float = 10.0, what: str = "messages") -> list[Any]:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            msgs = self.messages()
            if predicate(msgs):
                return msgs
            time.sleep(0.02)
        raise AssertionError(f"timed out waiting for {what}; saw {len(self.messages())} messages")


@pytest.fixture
def study_env(tmp_path: Path, bus: BusConfig, session_id: str) -> Iterator[tuple[StudyProcess, Watcher, Node, Path]]:
    """A running study service (short protocol) and a watcher node on its bus."""
    table = {**SMALL, "state_dir": str(tmp_path / "state"), "model_store": str(tmp_path / "models")}
    config = deployment(tmp_path, session_id, bus, {"study": table})
    with Node(service="watcher", session=session_id, bus=bus) as node:
        watcher = Watcher(node)
        study = StudyProcess(config).start()
        try:
            yield study, watcher, node, tmp_path
        finally:
            study.stop()
