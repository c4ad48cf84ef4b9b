"""Per-sample cost of interface-level intent inference: the tracker's step, numpy GRU and logistic baseline, and the inference stage's.

The inference service would call ``tracker.step`` for every raw sample at the
device's rate (about 250 Hz while blowing), so the budget is 200 µs per sample
on 2 cores. Each step is timed on its own (perf_counter_ns) over the blows of
the 2020 study's raw calibration recording (the fixture pack), else synthetic
Breeze-like ramps, in R passes; a sample's cost is its best of the R passes
(a shared machine preempts the process for milliseconds at a time, which says
nothing about the step), and the figures are p50 and p99 over samples, in µs.
The raw p99 of every timing is printed too. Baseline, in the same run:
the sip-and-puff discretiser's step on the same samples, so the ratio (tracker
p50 / discretiser p50) does not depend on how loaded the machine is. The
weights are random (the cost does not depend on their values); the GRU has
the default hidden size. ``core`` is what the inference service does per raw
sample in the interface form (:class:`~teleassist.services.inference.core.InferenceCore`:
the sample's measured actions, then the raw sample that releases their
results, each result built as the message it publishes), bus decoding aside.

    .venv/bin/python benchmarks/intent_inference.py [--hidden H] [--repeat R]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from _common import bench_line, percentiles_us, study_pack

from teleassist.model.intent.features import Standardiser, extractor
from teleassist.model.intent.gru import GruWeights
from teleassist.model.intent.logistic import SUMMARY, LogisticWeights
from teleassist.model.intent.model import FeatureSpec, IntentModel, Training
from teleassist.model.intent.training import GruHyper
from teleassist.plugins import SipPuffSample, load_interface, load_replay_source, validated_config
from teleassist.services.inference.config import InferenceConfig
from teleassist.services.inference.core import InferenceCore

TARGET_US = 200.0


def _stream() -> tuple[str, list[SipPuffSample]]:
    if study_pack() is not None:
        source = load_replay_source("argallab-2020")
        recording = source.open(
            config=validated_config(source.config_type, {"subject": "002"}, "argallab-2020"), instance="sip_and_puff", lake=Path()
        )
        return recording.name, list(recording.samples())
    samples, t = [], 1
    for blow in range(60):
        peak = (-1) ** blow * (0.2 if blow % 3 else 0.8)
        n = int(abs(peak) / 0.0108582)
        side = [0, 1] if peak > 0 else [1, 0]
        for v in [*np.linspace(peak / n, peak, n), *np.linspace(peak, peak / n, n)]:
            t += 4_000_000
            samples.append(SipPuffSample(interface="sip_and_puff", pressure=float(v), buttons=side, origin_ns=t))
        t += 4_000_000
        samples.append(SipPuffSample(interface="sip_and_puff", pressure=0.0, buttons=[0, 0], origin_ns=t))
    return "synthetic ramps", samples


def _models(hidden: int) -> tuple[IntentModel, IntentModel]:
    ex = extractor("sip_and_puff")
    d = len(ex.names)
    spec = FeatureSpec("sip_and_puff", ex.names, ex.options, Standardiser(np.zeros(d), np.ones(d)))
    labels = load_interface("sip_and_puff").spec.actions
    c, rng = len(labels), np.random.default_rng(0)
    training = Training("pooled", (), {}, {}, 0.0, 0.0)
    shapes = [(3 * hidden, d), (3 * hidden, hidden), (3 * hidden,), (3 * hidden,), (c, hidden), (c,)]
    gru = IntentModel("gru", "pooled", labels, spec, GruWeights(*(rng.normal(0, 0.3, s) for s in shapes)), {}, 0, training)
    w = LogisticWeights(rng.normal(0, 0.3, (c, len(SUMMARY) * d)), rng.normal(0, 0.3, c))
    return gru, IntentModel("logistic", "pooled", labels, spec, w, {}, 0, training)


def _time_tracker(model: IntentModel, played: list[tuple[SipPuffSample, list]], repeat: int) -> np.ndarray:
    """(repeat, samples) ns of ``tracker.observe``, one fresh tracker per pass."""
    costs = np.empty((repeat, len(played)), dtype=np.int64)
    clock = time.perf_counter_ns
    for r in range(repeat):
        tracker = model.tracker()
        for i, (sample, actions) in enumerate(played):
            t0 = clock()
            tracker.observe(sample, actions)
            costs[r, i] = clock() - t0
    return costs


def _time_core(model: IntentModel, played: list[tuple[SipPuffSample, list]], repeat: int) -> np.ndarray:
    """(repeat, samples) ns of the inference core's interface form: the sample's measured actions, then the sample, one fresh core per pass."""
    costs = np.empty((repeat, len(played)), dtype=np.int64)
    clock = time.perf_counter_ns
    for r in range(repeat):
        core = InferenceCore(InferenceConfig(forms=["interface"]), intent=model)
        seq = 0
        for i, (sample, actions) in enumerate(played):
            t0 = clock()
            for a in actions:
                core.on_measured(a, seq)
                seq += 1
            core.on_raw(sample)
            costs[r, i] = clock() - t0
    return costs


def _time_discretiser(samples: list[SipPuffSample], repeat: int) -> np.ndarray:
    costs = np.empty((repeat, len(samples)), dtype=np.int64)
    clock = time.perf_counter_ns
    for r in range(repeat):
        d = load_interface("sip_and_puff").discretiser()
        for i, s in enumerate(samples):
            t0 = clock()
            d.step(s)
            costs[r, i] = clock() - t0
    return costs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hidden", type=int, default=GruHyper.hidden, help=f"GRU hidden units (default {GruHyper.hidden})")
    parser.add_argument("--repeat", type=int, default=5, help="passes over the stream; a sample's cost is its best pass (default 5)")
    args = parser.parse_args()
    name, samples = _stream()
    disc = load_interface("sip_and_puff").discretiser()
    played = [(s, disc.step(s)) for s in samples]
    gru, logistic = _models(args.hidden)
    costs = _time_discretiser(samples, args.repeat)
    base = percentiles_us(costs.min(axis=0))
    print(f"stream {name}: {len(samples)} samples x {args.repeat} passes; discretiser step p50 {base['p50']:.2f} us")
    for label, model in (("gru", gru), ("logistic", logistic)):
        costs = _time_tracker(model, played, args.repeat)
        p, raw = percentiles_us(costs.min(axis=0)), percentiles_us(costs.ravel())
        print(
            f"{label}: tracker.observe per sample p50 {p['p50']:.1f} us, p99 {p['p99']:.1f} us, p99.9 {p['p99.9']:.1f} us "
            f"(every timing: p99 {raw['p99']:.1f} us, p99.9 {raw['p99.9']:.1f} us)"
        )
        print(bench_line(f"intent_{label}_step_p50", f"<={TARGET_US:g}us/sample", p["p50"], "us", p["p50"] / base["p50"]))
        print(bench_line(f"intent_{label}_step_p99", f"<={TARGET_US:g}us/sample", p["p99"], "us"))
        core = percentiles_us(_time_core(model, played, args.repeat).min(axis=0))
        print(f"{label}: inference core, interface form, per raw sample p50 {core['p50']:.1f} us, p99 {core['p99']:.1f} us")
        print(bench_line(f"intent_{label}_core_p50", f"<={TARGET_US:g}us/sample", core["p50"], "us", core["p50"] / base["p50"]))


if __name__ == "__main__":
    main()
