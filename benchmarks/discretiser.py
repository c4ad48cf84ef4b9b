"""Per-sample cost of the interface discretisers: the adapter's core on the pipeline's latency path.

The pipeline's budget is p99 <= 2 ms from raw sample to applied command over
several hops, so the discretiser should cost microseconds. Baseline, in the
same run: the bare work every step must do anyway (the band lookup and
building the MeasuredAction), so the ratio is the discretiser's own overhead.
The stream is the 2020 study's raw calibration recording when the fixture pack
is present, else a synthetic one with the same ramps.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from teleassist.plugins import (
    HeadArraySample,
    JoystickSample,
    MeasuredAction,
    SipPuffSample,
    load_interface,
    load_replay_source,
    validated_config,
)
from teleassist.plugins.sip_and_puff import band

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import study_pack

REPEAT = 5


def _snp_stream() -> tuple[str, list[SipPuffSample]]:
    if study_pack() is not None:
        source = load_replay_source("argallab-2020")
        recording = source.open(
            config=validated_config(source.config_type, {"subject": "002"}, "argallab-2020"), instance="snp", lake=Path()
        )
        return recording.name, list(recording.samples())
    samples = []
    for blow in range(400):
        peak = (-1) ** blow * (0.2 if blow % 3 else 0.8)
        n = int(abs(peak) / 0.0108582)
        levels = [(i + 1) * 0.0108582 * (1 if peak > 0 else -1) for i in range(n)]
        for v in levels + levels[::-1]:
            samples.append(
                SipPuffSample(interface="snp", pressure=v, buttons=[0, 1] if v > 0 else [1, 0], origin_ns=len(samples) * 4_000_000 + 1)
            )
        samples.append(SipPuffSample(interface="snp", pressure=0.0, buttons=[0, 0], origin_ns=len(samples) * 4_000_000 + 1))
    return "synthetic", samples


def _per_sample_ns(fn, samples) -> float:  # type: ignore[no-untyped-def]
    best = float("inf")
    for _ in range(REPEAT):
        t = time.perf_counter_ns()
        fn(samples)
        best = min(best, (time.perf_counter_ns() - t) / len(samples))
    return best


def main() -> None:
    snp = load_interface("sip_and_puff")
    source, stream = _snp_stream()
    sip, puff, _ = snp.config().normalised()

    def bare(samples: list[SipPuffSample]) -> None:
        for s in samples:
            label = band(s.pressure, sip, puff)
            MeasuredAction(interface="snp", action=label, label=label, event_id=1, magnitude=abs(s.pressure), origin_ns=s.origin_ns)

    def discretise(samples: list[SipPuffSample]) -> None:
        d = snp.discretiser()
        for s in samples:
            d.step(s)

    base, ours = _per_sample_ns(bare, stream), _per_sample_ns(discretise, stream)
    print(f"sip_and_puff on {source} ({len(stream)} samples): {ours / 1e3:.2f} us/sample; bare band + message {base / 1e3:.2f} us/sample")
    print(f"BENCH name=discretiser_sip_and_puff target=<=20us/sample measured={ours / 1e3:.4g} unit=us ratio={ours / base:.3f}")

    for name, samples in (
        (
            "joystick",
            [
                JoystickSample(
                    interface="js", axes=[0.5 * ((i // 50) % 2), 0.1], buttons=[int(i % 200 == 0), 0], origin_ns=i * 4_000_000 + 1
                )
                for i in range(20_000)
            ],
        ),
        (
            "head_array",
            [
                HeadArraySample(interface="ha", pads=[float((i // 50) % 2), 0.0, float(i % 300 < 20)], origin_ns=i * 4_000_000 + 1)
                for i in range(20_000)
            ],
        ),
    ):
        plugin = load_interface(name)

        def run(samples: list, plugin=plugin) -> None:  # type: ignore[no-untyped-def]
            d = plugin.discretiser()
            for s in samples:
                d.step(s)

        cost = _per_sample_ns(run, samples)
        print(f"{name} ({len(samples)} samples): {cost / 1e3:.2f} us/sample")
        print(f"BENCH name=discretiser_{name} target=<=20us/sample measured={cost / 1e3:.4g} unit=us ratio={cost / base:.3f}")


if __name__ == "__main__":
    main()
