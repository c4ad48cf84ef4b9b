"""Instructions per message of each piece of the live path, counted by valgrind (callgrind): figures that do not move with the host.

The latency benchmarks (bus_latency.py, pipeline_latency.py) judge the
targets, but one run's ratio moves by ±0.06–0.1 with what else this shared
machine runs. The cost of a hop is set by how much Python runs on it after the
service wakes (each step then costs about ten times its warm price), and that
is what this counts, exactly: each stage runs N messages in a child under
``valgrind --tool=callgrind``, once only building the inputs and once also
running the stage over them, and the difference over N is its instructions
per message.

Stages: the runtime's receive of one message (decode, session, age,
sequence, counters, the event handed to the handler in the node's turn)
and the decode alone; a publish (header stamp,
encode; the put is a no-op) and the codec floor's build-and-encode; a
co-located hop (the publish and the in-process hand-off to the next node's
handler, :mod:`teleassist.bus.local`); and the
pipeline's cores per event: the adapter (js bytes -> raw sample -> measured
action), the inference (known goal), the policy (the inference that decides a
measured command, after the measured action arrived) and the simulator (apply).

    python benchmarks/hop_instructions.py [--events 1000]
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import bench_line

T0 = 1_700_000_000_000_000_000
_COLLECTED = re.compile(r"Collected : ([\d,]+)")


def _when_run(work: Callable[[], None]) -> Callable[[bool], None]:
    """A stage whose build-only run needs nothing beyond its inputs (only the policy's does: the measured actions first)."""
    return lambda run: work() if run else None


def _bus_inputs(n: int) -> tuple[Callable[[bool], None], ...]:
    from bus_latency import codec_probe

    from teleassist.bus import Node, Publisher
    from teleassist.bus.subscription import Subscription
    from teleassist.bus.turn import Turn
    from teleassist.schemas import LatencyProbe, Stream, decoder, encode, keys

    node = Node(service="relay", session="bench")  # never opened: the checks and the stamp need no session
    key = keys.key("bench", Stream.PROBE, "hop1")
    sub = Subscription(key, Stream.PROBE, decoder(Stream.PROBE), session="bench", metrics=node.metrics, log=node.log)
    turn = Turn()
    decode = decoder(Stream.PROBE).decode

    class Payload:  # what a Zenoh sample carries: bytes on request
        __slots__ = ("_b",)

        def __init__(self, b: bytes) -> None:
            self._b = b

        def to_bytes(self) -> bytes:
            return self._b

    class Sample:
        __slots__ = ("key_expr", "payload")

        def __init__(self, b: bytes) -> None:
            self.key_expr, self.payload = key, Payload(b)

    samples = [
        Sample(encode(LatencyProbe(payload=b"x" * 128, session="bench", source="src", boot_ns=1, seq=i, t_ns=1, origin_ns=1)))
        for i in range(n)
    ]

    class NoPut:
        def put(self, payload: bytes) -> None:
            pass

    no_put = NoPut()
    pub = Publisher(node, Stream.PROBE, keys.key("bench", Stream.PROBE, "hop2"), no_put)  # type: ignore[arg-type]
    payload = b"x" * 128

    def run_receive() -> None:
        sub.read(samples, lambda event: None, turn)

    def run_decode() -> None:
        for s in samples:
            decode(s.payload.to_bytes())

    def run_publish() -> None:
        for _ in range(n):
            pub.publish(LatencyProbe(hop=1, payload=payload), origin_ns=5)

    def run_codec() -> None:
        for i in range(n):
            no_put.put(codec_probe(payload, i, 5, 1))

    return _when_run(run_receive), _when_run(run_decode), _when_run(run_publish), _when_run(run_codec), _local_handoff(n)


def _local_handoff(n: int) -> Callable[[bool], None]:
    """A co-located hop: a publisher on a hub hands each message to another node's subscription and handler (a no-op put)."""
    from teleassist.bus import Hub, Node, Publisher
    from teleassist.bus.local import Inlet
    from teleassist.bus.subscription import Subscription
    from teleassist.schemas import LatencyProbe, Stream, decoder, keys

    hub = Hub()  # never opened: the routes need no session
    sender, receiver = Node(service="relay", session="bench", hub=hub), Node(service="sink", session="bench", hub=hub)
    key = keys.key("bench", Stream.PROBE, "hop1")
    sub = Subscription(key, Stream.PROBE, decoder(Stream.PROBE), session="bench", metrics=receiver.metrics, log=receiver.log)
    hub.join(Inlet(key, sub, receiver._mailbox))  # type: ignore[arg-type]

    class NoPut:
        def put(self, payload: bytes) -> None:
            pass

    pub = Publisher(sender, Stream.PROBE, key, NoPut(), hub.route(key))  # type: ignore[arg-type]
    receiver._mailbox.start(lambda event: None, "sink")  # type: ignore[union-attr]
    payload = b"x" * 128

    def run_handoff() -> None:
        for _ in range(n):
            pub.publish(LatencyProbe(hop=1, payload=payload), origin_ns=5)

    return _when_run(run_handoff)


def _pipeline_inputs(stage: str, n: int) -> Callable[[bool], None]:
    from teleassist.model.inference import InferenceTables
    from teleassist.model.noise import synthetic_model
    from teleassist.plugins import JsDecoder
    from teleassist.plugins.devices.linux import JS_EVENT, JS_EVENT_AXIS
    from teleassist.schemas import MeasuredAction, RobotCommand, RobotState, Stream, decoder, encode
    from teleassist.services.adapter.core import AdapterCore
    from teleassist.services.inference.config import InferenceConfig
    from teleassist.services.inference.core import InferenceCore
    from teleassist.services.interfaces import served
    from teleassist.services.policy.config import PolicyConfig
    from teleassist.services.policy.core import PolicyCore
    from teleassist.services.simulator.config import SimulatorConfig
    from teleassist.services.simulator.core import SimulatorCore
    from teleassist.services.simulator.schedule import ScheduledTrial
    from teleassist.task import make_trial

    interface = served("sip_and_puff")
    snp, cfg = interface.plugin, interface.config
    model = synthetic_model("paper", 0.3, 0.4, seed=3).with_ref("p/sip_and_puff/1")

    def wire(stream: Stream, msgs: list) -> list:  # as a subscriber holds them: decoded from the bus bytes
        dec = decoder(stream)
        return [dec.decode(encode(m)) for m in msgs]

    def measured(i: int) -> MeasuredAction:
        m = MeasuredAction(
            interface="sip_and_puff",
            action="Soft Puff",
            label="Soft Puff",
            event_id=i + 1,
            magnitude=0.2,
            origin_ns=T0 + i,
            session="bench",
            source="adapter",
        )
        m.seq = i
        return m

    if stage == "adapter":
        core, js = AdapterCore(snp, cfg, "sip_and_puff"), JsDecoder("js0", axes=[0.0], buttons=[0, 1])
        reader = snp.device_reader(instance="sip_and_puff", config=cfg)
        data = [JS_EVENT.pack(4 * i + 1, -(3000 + 300 * (i % 2)), JS_EVENT_AXIS, 0) for i in range(n)]  # a soft puff, two levels

        def run_adapter() -> None:
            for i, d in enumerate(data):
                for s in js.feed(d, t_ns=T0 + i * 4_000_000):
                    core.step(reader(s))

        return _when_run(run_adapter)
    if stage == "inference":
        inference = InferenceCore(InferenceConfig(participant="p"))
        inference.set_model(model)
        inference.on_state(RobotState(trial_id="t1", x=22.5, y=5.0, theta=0.0, mode="x", optimal_action="move_p", session="bench"))
        ms = wire(Stream.MEASURED, [measured(i) for i in range(n)])

        def run_inference() -> None:
            for m in ms:
                inference.on_measured(m, m.seq)

        return _when_run(run_inference)
    if stage == "policy":
        policy = PolicyCore(PolicyConfig(policy="filter", epsilon=0.9), mapping=interface.mapping)
        tables = InferenceTables.from_model(model)
        ms = [measured(i) for i in range(n)]
        results = wire(
            Stream.INFERENCE,
            [
                tables.known_goal("x", "move_p", m.action).to_message(
                    interface=m.interface, event_id=m.event_id, measured_seq=m.seq, origin_ns=m.origin_ns
                )
                for m in ms
            ],
        )

        def run_policy(run: bool) -> None:
            for m, r in zip(ms, results):
                policy.on_measured(
                    m, seq=m.seq, boot_ns=1, now_ns=T0
                )  # first, in both runs: not on the way to the robot (the command waits for its inference)
                if run:
                    for o in policy.on_inference(r, now_ns=T0):
                        o.command  # noqa: B018 - what the service publishes first

        return run_policy
    if stage == "simulator":
        sim = SimulatorCore(
            SimulatorConfig(participant="p", inter_trial_s=0.0),
            interface=interface,
            schedule=[ScheduledTrial(1, "t1", 0, "filter", make_trial(turns=3, start_mode="t"))],
            epoch_ns=T0,
        )
        sim.start()
        sim.step(now_ns=T0)
        commands = wire(
            Stream.COMMAND,
            [
                RobotCommand(
                    interface="sip_and_puff",
                    event_id=1,
                    action="Soft Puff",
                    magnitude=0.2,
                    origin_ns=T0 + i,
                    session="bench",
                    source="policy",
                )
                for i in range(n)
            ],
        )

        def run_simulator() -> None:
            for c in commands:
                sim.apply(c, t_ns=T0)

        return _when_run(run_simulator)
    raise ValueError(stage)


STAGES = {
    "bus_receive": "runtime receive: the checks (incl. decode), counters, the event handed over in the node's turn",
    "bus_decode": "msgspec decode alone (of the sample's bytes, as the codec floor)",
    "bus_publish": "runtime publish (stamp + encode; no-op put)",
    "codec_build_encode": "codec floor: build + encode (no-op put)",
    "local_handoff": "co-located hop: runtime publish (no-op put) and the in-process hand-off to the next node's handler",
    "adapter": "adapter core: js bytes -> measured action",
    "inference": "inference core: known-goal result",
    "policy": "policy core: the inference that decides a command",
    "simulator": "simulator core: apply a command",
}


def child(stage: str, n: int, run: bool) -> None:
    """Build the inputs of ``n`` messages, then (``run``) run the stage over them: the parent counts the difference."""
    if stage.startswith(("bus_", "codec_", "local_")):
        receive, decode, publish, codec, handoff = _bus_inputs(n)
        work = {
            "bus_receive": receive,
            "bus_decode": decode,
            "bus_publish": publish,
            "codec_build_encode": codec,
            "local_handoff": handoff,
        }[stage]
    else:
        work = _pipeline_inputs(stage, n)
    work(run)


def instructions(stage: str, n: int, *, run: bool) -> int:
    env = {
        **os.environ,
        "OPENBLAS_NUM_THREADS": "1",
        "PYTHONHASHSEED": "0",
    }  # no idle BLAS threads spinning into the count; the same dict probes every run
    cmd = [
        "valgrind",
        "--tool=callgrind",
        "--callgrind-out-file=/dev/null",
        sys.executable,
        __file__,
        "--child",
        stage,
        "--events",
        str(n),
    ] + ([] if run else ["--build-only"])
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, check=True)
    m = _COLLECTED.search(out.stderr)
    if m is None:
        raise RuntimeError(f"callgrind gave no count for {stage}: {out.stderr[-400:]}")
    return int(m.group(1).replace(",", ""))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--events", type=int, default=1000, help="messages per stage (default 1000)")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--build-only", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument(
        "--only", action="append", choices=list(STAGES), metavar="STAGE", help="count only this stage (repeatable; default: all)"
    )
    args = ap.parse_args()
    if args.child:
        child(args.child, args.events, not args.build_only)
        return 0
    if shutil.which("valgrind") is None:
        print("valgrind is not installed (Debian: apt install valgrind); nothing counted", file=sys.stderr)
        return 1
    counts = {}
    print(f"{'stage':20} {'instructions/message':>22}   what")
    for stage, what in STAGES.items():
        if args.only and stage not in args.only:
            continue
        counts[stage] = (instructions(stage, args.events, run=True) - instructions(stage, args.events, run=False)) / args.events
        print(f"{stage:20} {counts[stage]:22,.0f}   {what}", flush=True)
    for stage, n in counts.items():
        print(bench_line(f"hop_instructions_{stage}", "-", n, "instructions"))
    if {"bus_receive", "bus_decode", "bus_publish", "codec_build_encode"} <= set(counts):
        extra = counts["bus_receive"] - counts["bus_decode"] + counts["bus_publish"] - counts["codec_build_encode"]
        print(
            f"a runtime hop costs {extra:,.0f} instructions more than the codec floor's (receive beyond decode, publish beyond build + encode)"
        )
        print(bench_line("hop_instructions_runtime_over_codec", "-", extra, "instructions"))
    if {"bus_receive", "bus_publish", "local_handoff"} <= set(counts):
        over_bus = counts["bus_publish"] + counts["bus_receive"] - counts["local_handoff"]
        print(
            f"a co-located hop costs {over_bus:,.0f} instructions less than a publish and a receive over the bus (network and wake not counted)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
