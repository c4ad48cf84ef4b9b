"""Synthetic phase-2 calibration for the intent tests: blows shaped like the Breeze's, and the 2020 study's CSV layout.

A soft command ramps to a level inside the soft band and back; a hard one
ramps through the soft band to a level above the hard threshold. A
participant's "distortion" makes some soft blows overshoot into the deadband
and some hard ones stop short of it, so the discretiser's label is wrong
for them while the shape of the blow (how it rises, how long it is held)
still tells the prompt apart.
"""

from __future__ import annotations

import csv
import gzip
import io
from pathlib import Path

import numpy as np

from teleassist.model.intent.blows import Prompt, Recording
from teleassist.schemas import SipPuffSample

STEP = 0.0108582
COMMANDS = ("Hard Puff", "Hard Sip", "Soft Puff", "Soft Sip")
T0_NS = 1_600_000_000 * 1_000_000_000


def blow_levels(command: str, rng: np.random.Generator, *, distortion: float) -> list[float]:
    """Pressures of one blow (sip > 0): up in device steps, held with small jitter, down."""
    hard = command.startswith("Hard")
    sign = 1.0 if command.endswith("Sip") else -1.0
    wrong = rng.random() < distortion
    if hard:
        peak = rng.uniform(0.32, 0.48) if wrong else rng.uniform(0.6, 0.9)
        hold = int(rng.integers(5, 15))
    else:
        peak = rng.uniform(0.31, 0.4) if wrong else rng.uniform(0.08, 0.25)
        hold = int(rng.integers(30, 60))
    up = list(np.arange(STEP, peak, STEP * (2.0 if hard else 1.0)))
    held = list(peak + rng.normal(0, 0.004, hold))
    return [round(sign * v, 7) for v in [*up, *held, *up[::-1]]]


def recording(participant: str, prompts: int, *, seed: int, distortion: float = 0.3, stray: bool = True) -> Recording:
    """``prompts`` prompts cycling through Φ, one blow each (and a stray blow before the first prompt)."""
    rng = np.random.default_rng(seed)
    samples: list[SipPuffSample] = []
    times: list[float] = []

    def blow(levels: list[float], start_s: float) -> None:
        side = [1, 0] if min(levels) < 0 else [0, 1]
        t = start_s
        for v in levels:
            dt = float(rng.uniform(0.002, 0.006))
            t += dt
            samples.append(_sample(v, side, t))
            times.append(t)
        t += 0.004
        samples.append(_sample(0.0, [0, 0], t))
        times.append(t)

    if stray:
        blow(blow_levels("Soft Sip", rng, distortion=0.0), 0.1)
    out = []
    for n in range(prompts):
        command = COMMANDS[n % len(COMMANDS)]
        t = 2.0 + 4.0 * n
        out.append(Prompt(command, t, t + 3.5, n))
        blow(blow_levels(command, rng, distortion=distortion), t + float(rng.uniform(0.3, 0.8)))
    return Recording(participant, "sip_and_puff", tuple(samples), tuple(times), tuple(out), {"synthetic": participant})


def _sample(v: float, buttons: list[int], t_s: float) -> SipPuffSample:
    t_ns = T0_NS + round(t_s * 1e9)
    return SipPuffSample(interface="sip_and_puff", device="synthetic", pressure=v, buttons=buttons, origin_ns=t_ns, t_ns=t_ns)


def write_phase2(calibration: Path, rec: Recording) -> Path:
    """``calibration/<participant>/p_um_given_ui/`` in the 2020 study's CSV layout (fixture README §5)."""
    folder = calibration / rec.participant / "p_um_given_ui"
    folder.mkdir(parents=True, exist_ok=True)
    header = ["rosbagTimestamp", "header", "seq", "stamp", "secs", "nsecs", "frame_id"]

    def stamp(t_s: float) -> list[object]:
        ns = T0_NS + round(t_s * 1e9)
        return [ns // 1_000_000_000, ns % 1_000_000_000]

    joy, labels = io.StringIO(), io.StringIO()
    wj, wl = csv.writer(joy), csv.writer(labels)
    wj.writerow([*header, "axes", "buttons"])
    wl.writerow([*header, "axes", "buttons"])
    for n, (t, s) in enumerate(zip(rec.times_s, rec.samples), start=1):
        wj.writerow([t, "", n, "", *stamp(t), "''", f"[{s.pressure}, {s.pressure}]", str([*s.buttons, 0, 0, 0, 0, 0, 0])])
        name = "input stopped" if not any(s.buttons) else "Zero Band"
        wl.writerow([t, "", n, "", *stamp(t), f'"{name}"', f"[{s.pressure}]", "[0, 0, 0, 0]"])
    (folder / "_joy.csv.gz").write_bytes(gzip.compress(joy.getvalue().encode()))
    (folder / "_joy_sip_puff.csv.gz").write_bytes(gzip.compress(labels.getvalue().encode()))
    prompts = io.StringIO()
    wp = csv.writer(prompts)
    wp.writerow([*header, "command"])
    for n, p in enumerate(rec.prompts):
        wp.writerow([p.t_s, "", 2 * n + 1, "", *stamp(p.t_s), "''", f'"{p.command}"'])
        wp.writerow([p.end_s, "", 2 * n + 2, "", *stamp(p.end_s), "''", "''"])
    (folder / "_command_prompt.csv").write_text(prompts.getvalue())
    return folder
