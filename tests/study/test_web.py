"""The study service over HTTP, WebSocket and the bus: bad input is refused and changes nothing; keys, samples and a crash."""

from __future__ import annotations

import asyncio
import json
import time
from typing import Any

import aiohttp
import pytest

from teleassist.bus import Node, wait_until
from teleassist.schemas import CalibrationPrompt, CalibrationResponse, Heartbeat, MeasuredAction, SessionEvent, SipPuffSample, Stream

from .conftest import StudyProcess

pytestmark = pytest.mark.slow


def create(study: StudyProcess, participant: str = "P01", nonce: str = "create0001") -> tuple[int, Any]:
    return study.post({"type": "create_participant", "participant": participant, "interface": "sip_and_puff", "nonce": nonce})


def state_files(tmp) -> dict[str, bytes]:
    folder = tmp / "state"
    return {p.name: p.read_bytes() for p in folder.iterdir()} if folder.is_dir() else {}


async def ws_exchange(url: str, role: str, frames: list[Any], *, expect: int) -> list[dict[str, Any]]:
    """Send frames over /ws and collect the first ``expect`` error frames (bounded by a timeout)."""
    errors: list[dict[str, Any]] = []
    async with aiohttp.ClientSession() as http, http.ws_connect(url.replace("http", "ws") + f"ws?role={role}") as ws:
        for frame in frames:
            if isinstance(frame, bytes):
                await ws.send_bytes(frame)
            elif isinstance(frame, str):
                await ws.send_str(frame)
            else:
                await ws.send_str(json.dumps(frame))
        async with asyncio.timeout(10):
            while len(errors) < expect:
                msg = await ws.receive()
                if msg.type != aiohttp.WSMsgType.TEXT:
                    break
                data = json.loads(msg.data)
                if data["type"] == "error":
                    errors.append(data)
    return errors


def test_bad_http_requests_are_refused_with_a_reason_and_change_nothing(study_env) -> None:
    study, watcher, _, tmp = study_env
    assert study.get("/api/state")["session"] is None
    cases = [
        ({"raw": b"{not json"}, 400, "malformed JSON"),
        ({"body": {"type": "launch_rocket"}}, 400, "invalid request"),
        (
            {"body": {"type": "create_participant", "participant": "P01", "interface": "sip_and_puff", "nonce": "n0000001", "admin": True}},
            400,
            "unknown field",
        ),
        ({"body": {"type": "answer", "prompt_id": -1, "response": "Soft Puff", "rt_s": 1, "nonce": "n0000002"}}, 400, ">= 0"),
        (
            {"body": {"type": "create_participant", "participant": "../../etc/passwd1", "interface": "sip_and_puff", "nonce": "n0000003"}},
            400,
            "pseudonymous code",
        ),
        (
            {"body": {"type": "create_participant", "participant": "Jane Doe", "interface": "sip_and_puff", "nonce": "n0000004"}},
            400,
            "never a name",
        ),
        (
            {"body": {"type": "create_participant", "participant": "P02", "interface": "telepathy", "nonce": "n0000005"}},
            400,
            "no interface plugin",
        ),
        ({"body": {"type": "advance", "step": "phase1"}}, 400, "no participant is selected"),
        ({"body": {"type": "create_participant", "participant": "P01", "interface": "sip_and_puff", "nonce": "bad nonce!"}}, 400, "nonce"),
        ({"body": {"type": "settings", "cue": "fireworks"}, "origin": "http://evil.example"}, 403, "cross-origin"),
        ({"raw": b"participant=P01", "content_type": "application/x-www-form-urlencoded"}, 415, "application/json"),
    ]
    for kwargs, status, why in cases:
        raw = kwargs.get("raw")
        code, reply = study.post(
            kwargs.get("body"), raw=raw, content_type=kwargs.get("content_type", "application/json"), origin=kwargs.get("origin")
        )
        assert code == status and why in reply["error"], (kwargs, code, reply)
    assert state_files(tmp) == {}
    assert watcher.messages(SessionEvent) == []


def test_creation_is_announced_once_and_a_replayed_creation_is_refused(study_env) -> None:
    study, watcher, _, tmp = study_env
    code, reply = create(study)
    assert code == 200 and reply["ok"] and reply["state"]["session"]["participant"] == "P01"
    (start,) = watcher.wait(lambda m: any(isinstance(x, SessionEvent) for x in m), what="SessionEvent")
    assert start.kind == "start" and start.participant == "P01" and len(start.block_order) == 3
    before = state_files(tmp)
    code, reply = create(study)
    assert code == 400 and "already exists" in reply["error"]
    assert state_files(tmp) == before and len(watcher.messages(SessionEvent)) == 1


def test_websocket_input_is_validated_by_role_and_content(study_env) -> None:
    study, watcher, _, _tmp = study_env
    create(study)
    study.post({"type": "advance", "step": "phase1"})
    s = study.wait_for(lambda s: s["prompt"] is not None, what="the first phase 1 prompt")
    pid = s["prompt"]["prompt_id"]
    before = len(watcher.messages(CalibrationResponse))
    frames = [
        "{oops",
        b"\x00\x01binary",
        {"type": "advance", "step": "pause"},  # a console request from the participant page
        {"type": "answer", "prompt_id": pid, "response": "Soft Puff", "rt_s": -0.5, "nonce": "ws000001"},
        {"type": "answer", "prompt_id": pid, "response": "Loud Puff", "rt_s": 0.5, "nonce": "ws000002"},
        {"type": "answer", "prompt_id": pid + 99, "response": "Soft Puff", "rt_s": 0.5, "nonce": "ws000003"},
        {"type": "key", "key": "x" * 500, "down": True},
    ]
    errors = asyncio.run(ws_exchange(study.url, "participant", frames, expect=len(frames)))
    reasons = [e["message"] for e in errors]
    assert "malformed JSON" in reasons[0] and "JSON text" in reasons[1] and "experimenter console" in reasons[2]
    assert ">= 0" in reasons[3] and "not an action" in reasons[4] and "not the one on screen" in reasons[5] and "length" in reasons[6]
    assert len(watcher.messages(CalibrationResponse)) == before
    assert study.session()["stage"] == "phase1" and not study.session()["paused"]


def test_a_replayed_answer_counts_once(study_env) -> None:
    study, watcher, _, _ = study_env
    create(study)
    study.post({"type": "advance", "step": "phase1"})
    s = study.wait_for(lambda s: s["prompt"] is not None, what="a prompt")
    answer = {"type": "answer", "prompt_id": s["prompt"]["prompt_id"], "response": "Soft Puff", "rt_s": 0.4, "nonce": "replay0001"}
    errors = asyncio.run(ws_exchange(study.url, "participant", [answer, answer], expect=1))
    assert "already received" in errors[0]["message"]
    watcher.wait(lambda m: any(isinstance(x, CalibrationResponse) for x in m), what="the answer")
    assert [r.prompt_id for r in watcher.messages(CalibrationResponse)] == [answer["prompt_id"]]


def test_phase2_keys_become_raw_samples_and_measured_actions_become_labelled_responses(study_env) -> None:
    study, watcher, node, _ = study_env
    create(study)
    study.post({"type": "advance", "step": "phase1"})
    f = {
        ("x", "move_p"): "Soft Puff",
        ("x", "move_n"): "Soft Sip",
        ("y", "move_p"): "Soft Puff",
        ("y", "move_n"): "Soft Sip",
        ("t", "move_p"): "Soft Sip",
        ("t", "move_n"): "Soft Puff",
    }
    switch = {"mode_r": "Hard Puff", "mode_l": "Hard Sip"}

    async def answer_all() -> None:
        async with aiohttp.ClientSession() as http, http.ws_connect(study.url.replace("http", "ws") + "ws?role=participant") as ws:
            answered: set[int] = set()
            async with asyncio.timeout(60):
                while True:
                    data = json.loads((await ws.receive()).data)
                    if data["type"] != "state" or not data["session"]:
                        continue
                    s = data["session"]
                    if s["stage"] != "phase1":
                        return
                    p = s["prompt"]
                    if p and p["prompt_id"] not in answered:
                        answered.add(p["prompt_id"])
                        phi = switch.get(p["target"]) or f[(p["mode"], p["target"])]
                        await ws.send_str(
                            json.dumps(
                                {
                                    "type": "answer",
                                    "prompt_id": p["prompt_id"],
                                    "response": phi,
                                    "rt_s": 0.3,
                                    "nonce": f"p1a{p['prompt_id']:06d}",
                                }
                            )
                        )

    asyncio.run(answer_all())
    assert study.wait_for(lambda s: s["stage"] == "phase1_done", what="the check")["phase1_check"]["passed"]
    study.post({"type": "advance", "step": "phase2"})
    s = study.wait_for(lambda s: s["stage"] == "phase2" and s["prompt"] is not None, what="a phase 2 prompt")
    target = s["prompt"]["target"]

    async def press() -> None:
        async with aiohttp.ClientSession() as http, http.ws_connect(study.url.replace("http", "ws") + "ws?role=participant") as ws:
            await ws.send_str(json.dumps({"type": "key", "key": "ArrowUp", "down": True}))
            await asyncio.sleep(0.15)  # the key is held: the emulated device ramps at its own rate
            await ws.send_str(json.dumps({"type": "key", "key": "ArrowUp", "down": False}))
            await asyncio.sleep(0.2)

    asyncio.run(press())
    raw = watcher.wait(lambda m: any(isinstance(x, SipPuffSample) and x.buttons == [0, 0] for x in m), what="the end of the emulated blow")
    samples = [m for m in raw if isinstance(m, SipPuffSample)]
    assert len(samples) > 10 and min(x.pressure for x in samples) < -0.05 and samples[-1].pressure == 0.0
    assert all(k.endswith("/raw/sip_and_puff") for k, m in zip(watcher.keys(), watcher.messages()) if isinstance(m, SipPuffSample))
    # the adapter's measured actions in the window become labelled responses
    pub = node.publisher(Stream.MEASURED, "sip_and_puff")
    assert pub.wait_matched(5)
    for _ in range(3):
        pub.publish(
            MeasuredAction(interface="sip_and_puff", action=target, label=target, event_id=7, magnitude=0.2), origin_ns=time.time_ns()
        )
    msgs = watcher.wait(lambda m: sum(isinstance(x, CalibrationResponse) and x.phase == 2 for x in m) >= 3, what="phase 2 responses")
    labelled = [m for m in msgs if isinstance(m, CalibrationResponse) and m.phase == 2]
    assert {m.response for m in labelled} == {target} and {m.event_id for m in labelled} == {7}


def test_a_killed_service_resumes_its_session_where_it_stopped(study_env) -> None:
    study, watcher, _, _tmp = study_env
    create(study)
    study.post({"type": "advance", "step": "phase1"})
    s = study.wait_for(lambda s: s["prompt"] is not None, what="a prompt")
    interrupted = s["prompt"]
    study.kill()  # SIGKILL: no teardown, no goodbye
    again = StudyProcess(study.config).start()
    try:
        watcher.wait(lambda m: any(isinstance(x, SessionEvent) and x.kind == "resume" for x in m), what="SessionEvent resume")
        s = again.session()
        assert s["participant"] == "P01" and s["stage"] == "phase1" and s["paused"] and s["resumes"] == 1
        ends = [m for m in watcher.messages(CalibrationPrompt) if m.kind == "end" and m.prompt_id == interrupted["prompt_id"]]
        assert len(ends) == 1, "the interrupted prompt is closed on the bus"
        again.post({"type": "advance", "step": "continue"})
        s = again.wait_for(lambda s: s["prompt"] is not None, what="the re-asked prompt")
        assert (s["prompt"]["mode"], s["prompt"]["target"]) == (interrupted["mode"], interrupted["target"])
        assert s["prompt"]["prompt_id"] > interrupted["prompt_id"]
    finally:
        again.stop()


def test_service_health_combines_heartbeats_and_liveliness(study_env, bus, session_id) -> None:
    study, _, _, _ = study_env

    def health() -> dict[str, Any]:
        return study.get("/api/health")

    def rows() -> dict[tuple[str, str], dict[str, Any]]:
        return {(r["service"], r["instance"]): r for r in health()["services"]}

    with Node(service="simulator", session=session_id, bus=bus) as sim:
        beats = sim.publisher(Stream.HEARTBEAT, "simulator")
        assert beats.wait_matched(5)

        def beating() -> bool:
            beats.publish(Heartbeat(service="simulator", instance="simulator", pid=1, interval_s=0.05))
            r = rows()
            ok = [
                r.get(row, {}).get("ok", False) for row in (("simulator", "simulator"), ("study", "study"))
            ]  # the study's own heartbeats too (its first may come after the simulator's)
            return all(ok) and ("watcher", "watcher") in r

        assert wait_until(beating, 10), rows()
        h, r = health(), rows()
        assert "simulator" not in h["missing"] and {"adapter", "inference", "policy", "logger"} <= set(h["missing"])
        assert not r[("watcher", "watcher")]["ok"] and r[("watcher", "watcher")]["note"] == "no heartbeat", "a token without heartbeats"
        beats.publish(Heartbeat(service="simulator", instance="simulator", pid=1, interval_s=0.05, state="stopping"))
        assert wait_until(lambda: rows()[("simulator", "simulator")]["note"] == "stopping", 5)
        assert "simulator" in health()["missing"]
