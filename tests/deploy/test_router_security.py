"""The multi-host router of deploy/zenoh/onboard-router.json5, run by `teleassist router` with throwaway certificates.

Who gets in (TLS with the lab CA, usrpwd users) and what each user may
publish (access control) is checked on real Zenoh sessions built from
teleassist BusConfigs, the way services join.
"""

from __future__ import annotations

import json
import time
import uuid
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest
import zenoh
from deploy_helpers import DEPLOY, Certs, RouterProcess
from ports import free_port

from teleassist.bus import BusConfig
from teleassist.schemas import AssistanceControl, Heartbeat, MeasuredAction, RobotCommand, Stream, encode, keys

PASSWORDS = {"onboard": "onboard-" + uuid.uuid4().hex, "lab": "lab-" + uuid.uuid4().hex, "observer": "obs-" + uuid.uuid4().hex}


@dataclass
class Onboard:
    router: RouterProcess
    session: str
    local: str
    """The loopback listener of the onboard services."""
    remote: str
    """The TLS listener of the lab's machines (by name, so the certificate is checked)."""
    ca: Path
    certs: Certs

    def bus(self, user: str | None, *, password: str | None = None, remote: bool = True, ca: Path | str | None = "lab") -> BusConfig:
        root = str(self.ca if ca == "lab" else ca or "")
        return BusConfig(
            mode="client",
            connect=[self.remote if remote else self.local],
            tls_root_ca=root if remote else "",
            username=user or "",
            password=password if password is not None else PASSWORDS.get(user or "", ""),
        )


def open_session(bus: BusConfig, timeout_ms: int = 1500) -> zenoh.Session:
    conf = bus.zenoh()
    conf.insert_json5("connect/timeout_ms", json.dumps(timeout_ms))  # refusals should fail fast here
    return zenoh.open(conf)


@pytest.fixture
def onboard(tmp_path: Path, certs: Certs, router_process: type[RouterProcess]) -> Onboard:
    users = tmp_path / "router-users.txt"
    users.write_text("".join(f"{u}:{p}\n" for u, p in PASSWORDS.items()))
    users.chmod(0o600)
    text = (DEPLOY / "zenoh" / "onboard-router.json5").read_text()
    text = text.replace("/etc/teleassist/tls/", f"{certs.dir}/").replace("/etc/teleassist/router-users.txt", str(users))
    config = tmp_path / "onboard-router.json5"
    config.write_text(text)
    session = "t" + uuid.uuid4().hex[:10]
    local, remote = free_port(), free_port()
    router = router_process(
        ["--config", str(config), "--session", session, "--listen", f"tcp/127.0.0.1:{local}", "--listen", f"tls/127.0.0.1:{remote}"]
    )
    return Onboard(router, session, f"tcp/127.0.0.1:{local}", f"tls/localhost:{remote}", certs.ca, certs)


class Rig:
    """An onboard session subscribed to everything, with a ping queryable that serves as an ordering barrier."""

    def __init__(self, onboard: Onboard) -> None:
        self.o = onboard
        self.zs = open_session(onboard.bus("onboard", remote=False))
        self.sub = self.zs.declare_subscriber(keys.pattern(onboard.session), zenoh.handlers.FifoChannel(1024))
        self.ping_key = f"teleassist/{onboard.session}/probe/ping"
        self.q = self.zs.declare_queryable(self.ping_key, lambda q: q.reply(q.key_expr, b"pong"))

    def sent_by(self, client: zenoh.Session, key: str, payload: bytes) -> list[str]:
        """Put from ``client``, then a query round trip through the router: what did the onboard side get by then?"""
        client.put(key, payload)
        replies = [r for r in client.get(self.ping_key, timeout=5.0) if r.ok is not None]
        assert replies, "the ping queryable did not answer"
        got = []
        while (s := self.sub.try_recv()) is not None:
            got.append(str(s.key_expr))
        return got

    def close(self) -> None:
        self.q.undeclare()
        self.sub.undeclare()
        self.zs.close()


@pytest.fixture
def rig(onboard: Onboard) -> Iterator[Rig]:
    r = Rig(onboard)
    yield r
    r.close()


def _msg(session: str, msg):  # type: ignore[no-untyped-def]
    msg.session = session
    msg.source = "test"
    return encode(msg)


def test_lab_receives_onboard_traffic_over_tls(rig: Rig, onboard: Onboard) -> None:
    with open_session(onboard.bus("lab")) as lab:
        sub = lab.declare_subscriber(keys.pattern(onboard.session, Stream.COMMAND), zenoh.handlers.FifoChannel(16))
        key = keys.key(onboard.session, Stream.COMMAND, "snp")
        deadline = time.monotonic() + 10
        sample = None
        while sample is None and time.monotonic() < deadline:  # the subscription needs a moment to reach the router
            rig.zs.put(key, _msg(onboard.session, RobotCommand(interface="snp", action="Soft Puff")))
            time.sleep(0.05)
            sample = sub.try_recv()
        assert sample is not None and str(sample.key_expr) == key


def test_lab_may_run_a_study_but_never_move_the_robot(rig: Rig, onboard: Onboard) -> None:
    s = onboard.session
    with open_session(onboard.bus("lab")) as lab:
        control = keys.key(s, Stream.CONTROL, "policy")
        assert rig.sent_by(lab, control, _msg(s, AssistanceControl(policy="filter"))) == [control]
        for stream, msg in (
            (Stream.COMMAND, RobotCommand(interface="snp", action="Soft Puff")),
            (Stream.MEASURED, MeasuredAction(interface="snp", action="Soft Puff")),
        ):
            assert rig.sent_by(lab, keys.key(s, stream, "snp"), _msg(s, msg)) == [], f"the lab could publish on {stream.value}"
        # its own heartbeat passes; a heartbeat faking an onboard service (which the watchdog trusts) does not
        own, fake = keys.key(s, Stream.HEARTBEAT, "logger"), keys.key(s, Stream.HEARTBEAT, "policy")
        assert rig.sent_by(lab, own, _msg(s, Heartbeat(service="logger", instance="logger"))) == [own]
        assert rig.sent_by(lab, fake, _msg(s, Heartbeat(service="policy", instance="policy"))) == []


def test_observer_may_only_receive(rig: Rig, onboard: Onboard) -> None:
    s = onboard.session
    with open_session(onboard.bus("observer")) as observer:
        assert rig.sent_by(observer, keys.key(s, Stream.CONTROL, "policy"), _msg(s, AssistanceControl(policy="none"))) == []
        assert rig.sent_by(observer, keys.key(s, Stream.HEARTBEAT, "logger"), _msg(s, Heartbeat(service="logger", instance="logger"))) == []


REFUSED = {
    "wrong password": dict(user="lab", password="guess"),
    "unknown user": dict(user="mallory", password="x"),
    "no user": dict(user=None),
    "no CA: the router's certificate is not trusted": dict(user="lab", ca=None),
    "a CA that did not sign the router's certificate": dict(user="lab", ca="rogue"),
    "no user on the loopback listener": dict(user=None, remote=False),
}


def test_unauthorised_clients_are_refused(onboard: Onboard) -> None:
    def attempt(kw: dict[str, object]) -> str | None:
        kw = dict(kw)
        if kw.get("ca") == "rogue":
            kw["ca"] = onboard.certs.rogue_ca
        try:
            open_session(onboard.bus(**kw)).close()  # type: ignore[arg-type]
        except zenoh.ZError as exc:
            return str(exc)
        return None

    with ThreadPoolExecutor(len(REFUSED)) as pool:
        outcome = dict(zip(REFUSED, pool.map(attempt, REFUSED.values())))
    admitted = [why for why, err in outcome.items() if err is None]
    assert admitted == [], f"admitted: {admitted}"
    assert all("Unable to connect" in err for err in outcome.values() if err)
    # and the right credentials do get in, over TLS and over loopback
    for bus in (onboard.bus("lab"), onboard.bus("onboard", remote=False)):
        open_session(bus).close()


def test_plain_tcp_to_the_tls_listener_is_refused(onboard: Onboard) -> None:
    bus = onboard.bus("lab")
    plain = BusConfig(mode="client", connect=["tcp/" + bus.connect[0].split("/", 1)[1]], username="lab", password=PASSWORDS["lab"])
    with pytest.raises(zenoh.ZError):
        open_session(plain).close()
