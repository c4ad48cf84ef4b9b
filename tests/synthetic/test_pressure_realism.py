"""The pressure synthesiser against the 2020 study's recordings: levels, poll timing, blow shapes, end of blow.

Run as a script to print the measured figures side by side:
``.venv/bin/python tests/synthetic/test_pressure_realism.py``.
"""

from __future__ import annotations

import csv
import gzip
import json
from collections.abc import Iterator
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from teleassist.model.vocabulary import SIP_AND_PUFF
from teleassist.studies.argallab2020 import fixture_pack
from teleassist.synthetic.pressure import SipPuffDevice, blow_trace

PACK = fixture_pack()
pytestmark = [pytest.mark.fixtures, pytest.mark.skipif(PACK is None, reason="argallab-2020 fixture pack absent")]
Blow = tuple[np.ndarray, np.ndarray, float]  # times, pressures of the blow, time of its "input stopped"


def _csv(path: Path) -> Iterator[dict[str, str]]:
    with gzip.open(path, "rt", newline="") as f:
        yield from csv.DictReader(f)


@cache
def calibration_joy() -> tuple[np.ndarray, np.ndarray]:
    """Times and pressures of the raw /joy streams of subjects 002 and 003."""
    t, p = [], []
    for path in sorted(PACK.glob("calibration/*/p_um_given_ui/_joy.csv.gz")):
        rows = [(float(r["rosbagTimestamp"]), json.loads(r["axes"])[0]) for r in _csv(path)]
        t.append(np.array([r[0] for r in rows]))
        p.append(np.array([r[1] for r in rows]))
    return t, p


@cache
def trial_blows() -> list[Blow]:
    """Blows of the 120 no-assistance trials: the after-stream pressure between "input stopped" rows."""
    blows = []
    for path in sorted(PACK.glob("trials/*/*_no_assistance_*.csv.gz")):
        t, p = [], []
        for row in _csv(path):
            if not row["sip_puff_frame_id"]:
                continue
            if row["sip_puff_frame_id"] == "input stopped":
                if t:
                    blows.append((np.array(t), np.array(p), float(row["time"])))
                t, p = [], []
            else:
                t.append(float(row["time"]))
                p.append(json.loads(row["sip_puff_axes"])[0])
    return [b for b in blows if np.count_nonzero(np.abs(b[1]) >= 0.002) >= 2]


def synthetic_blows(n: int = 400, seed: int = 0) -> dict[str, list[Blow]]:
    rng = np.random.default_rng(seed)
    out: dict[str, list[Blow]] = {"hard": [], "soft": []}
    for i in range(n):
        phi = SIP_AND_PUFF.actions[i % 4]
        trace = blow_trace(phi, rng)
        out["hard" if phi.startswith("Hard") else "soft"].append((trace.t_s[:-1], trace.pressure[:-1], float(trace.t_s[-1])))
    return out


def blow_stats(blows: list[Blow]) -> dict[str, np.ndarray]:
    """Per blow: peak |p|, active duration, time from first activity to |p| > 0.3, lag of "input stopped"."""
    stats: dict[str, list[float]] = {"peak": [], "duration": [], "soft_band_s": [], "stop_lag": []}
    for t, p, stop in blows:
        m = np.abs(p)
        active = np.flatnonzero(m >= 0.002)
        stats["peak"].append(m.max())
        stats["duration"].append(t[active[-1]] - t[active[0]])
        above = np.flatnonzero(m > 0.3)
        stats["soft_band_s"].append(t[above[0]] - t[active[0]] if above.size else np.nan)
        stats["stop_lag"].append(stop - t[active[-1]])
    return {k: np.array(v) for k, v in stats.items()}


def recorded_by_strength() -> dict[str, dict[str, np.ndarray]]:
    blows = trial_blows()
    hard = [b for b in blows if np.abs(b[1]).max() > 0.5]
    soft = [b for b in blows if np.abs(b[1]).max() <= 0.3]
    return {"hard": blow_stats(hard), "soft": blow_stats(soft)}


def _within(value: float, sample: np.ndarray) -> bool:
    sample = sample[~np.isnan(sample)]
    return bool(np.percentile(sample, 10) <= value <= np.percentile(sample, 90))


def test_every_recorded_pressure_lies_on_the_device_levels() -> None:
    device = SipPuffDevice()
    _, pressures = calibration_joy()
    m = np.abs(np.concatenate(pressures))
    error = np.abs(device.levels[device.quantise(m)] - m)
    assert error.max() < 0.06 * device.level_step
    seen = np.unique(device.quantise(m))
    assert seen.size >= 0.95 * device.levels.size


def test_recorded_samples_come_on_the_two_millisecond_poll_grid_and_mostly_one_level_apart() -> None:
    times, pressures = calibration_joy()
    dt = np.concatenate([np.diff(t) for t in times])
    dp = np.concatenate([np.abs(np.diff(p)) for p in pressures])
    busy = dt < 0.02
    on_grid = np.abs(dt[busy] / 0.002 - np.round(dt[busy] / 0.002)) < 0.25
    assert on_grid.mean() > 0.9
    assert np.median(dt[busy]) == pytest.approx(0.004, abs=0.0015)
    moved = dp > 1e-9
    one_level = np.abs(dp[moved] - SipPuffDevice().level_step) < 0.001
    synth = np.concatenate([np.abs(np.diff(b[1])) for blows in synthetic_blows().values() for b in blows])
    synth_one = np.abs(synth[synth > 0] - SipPuffDevice().level_step) < 0.001
    assert one_level.mean() > 0.7 and abs(synth_one.mean() - one_level.mean()) < 0.2


@pytest.mark.parametrize(
    ("strength", "stat"),
    [("hard", "soft_band_s"), ("hard", "duration"), ("hard", "stop_lag"), ("soft", "peak"), ("soft", "duration"), ("soft", "stop_lag")],
)
def test_synthetic_blows_look_like_recorded_ones(strength: str, stat: str) -> None:
    recorded = recorded_by_strength()[strength][stat]
    synthetic = blow_stats(synthetic_blows()[strength])[stat]
    assert _within(float(np.nanmedian(synthetic)), recorded), (np.nanmedian(synthetic), np.nanpercentile(recorded, [10, 50, 90]))
    assert _within(float(np.nanmedian(recorded)), synthetic), (np.nanmedian(recorded), np.nanpercentile(synthetic, [10, 50, 90]))


def test_hard_blows_saturate_about_as_often_as_recorded_ones() -> None:
    recorded = recorded_by_strength()["hard"]["peak"]
    synthetic = blow_stats(synthetic_blows()["hard"])["peak"]
    assert abs(np.mean(synthetic == 1.0) - np.mean(recorded == 1.0)) < 0.2


def main() -> None:
    recorded, synthetic = recorded_by_strength(), {k: blow_stats(v) for k, v in synthetic_blows().items()}
    print(f"{'blow':5} {'statistic':12} {'recorded p10 / p50 / p90':>28} {'synthetic p10 / p50 / p90':>28}")
    for strength in ("hard", "soft"):
        for stat in ("peak", "soft_band_s", "duration", "stop_lag") if strength == "hard" else ("peak", "duration", "stop_lag"):
            r, s = (np.nanpercentile(x[strength][stat], [10, 50, 90]) for x in (recorded, synthetic))
            print(f"{strength:5} {stat:12} {' / '.join(f'{v:.3f}' for v in r):>28} {' / '.join(f'{v:.3f}' for v in s):>28}")
    print(
        f"hard blows at full scale: recorded {np.mean(recorded['hard']['peak'] == 1):.2f}, synthetic {np.mean(synthetic['hard']['peak'] == 1):.2f}"
    )
    times, _ = calibration_joy()
    dt = np.concatenate([np.diff(t) for t in times])
    print(f"calibration sample interval inside bursts (< 20 ms): median {np.median(dt[dt < 0.02]) * 1000:.1f} ms")


if __name__ == "__main__":
    if PACK is None:
        raise SystemExit("the argallab-2020 fixture pack is not present")
    main()
