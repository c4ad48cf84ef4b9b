"""The interface form with the synthetic participant: a phase-2 calibration of the same generative model, and an intent model trained on it.

The synthetic user (:mod:`teleassist.services.adapter.synthetic`) produces,
for an intended φi, the raw samples of its attempt through the interface's
generative model (sip-and-puff: a pressure trace shaped like the study's
device; joystick: a deflection; head array: pad presses), which that model's
impairment distorts. :func:`synthetic_phase2` prompts every
command of Φ in turn, as phase 2 does, and records those raw samples with the
prompt windows, so :func:`~teleassist.model.intent.blows.labelled_blows` labels
each blow with the prompted command, exactly as for a person's recording.
An intent model trained on it learns what this participant's raw samples say
about φi: whatever the generator puts into them, and no more.

:func:`interface_form_study` runs the whole pipeline in process
(:func:`~teleassist.services.inprocess.run_in_process`) for synthetic
participants, with the inference and the policy on the known-goal form or on
the interface form alone, and reports steps, interventions and success per
interface and condition. The synthetic participant's intention is known, so
this is the measurable counterpart of the agreement on the 2020 logs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgspec
import numpy as np

from teleassist.model.intent import IntentModel, IntentStore
from teleassist.model.intent.blows import Prompt, Recording, labelled_blows
from teleassist.model.intent.model import Kind
from teleassist.model.intent.training import train
from teleassist.model.user_model import UserModel
from teleassist.plugins import GenerativeModel, sample_time
from teleassist.runtime.config import DeploymentConfig, service_config
from teleassist.schemas import RawSample, TrialEvent
from teleassist.services.adapter.config import AdapterConfig
from teleassist.services.adapter.factory import synthetic_user_model
from teleassist.services.adapter.synthetic import person
from teleassist.services.inprocess import SessionRun, run_in_process
from teleassist.services.interfaces import Served, served
from teleassist.synthetic.user import cumulative

PROMPT_S = 4.0
"""Spacing of the prompts, seconds (the 2020 phase 2 showed one every few seconds)."""
WINDOW_S = 3.5
"""How long a prompt's window stays open, seconds."""
T0_NS = 1_600_000_000 * 1_000_000_000


def synthetic_phase2(model: UserModel, body: GenerativeModel, *, draw_measured: bool, prompts_per_command: int, seed: int) -> Recording:
    """Phase 2 of the synthetic participant of ``model``: every command prompted ``prompts_per_command`` times, cycling through Φ.

    ``body`` attempts each prompt: the prompted command itself, its impairment distorting it (the interface's own distortion), or,
    with ``draw_measured``, a φm drawn from the model's p(φm|φi) and attempted cleanly (a noise definition's distortion).
    """
    rng = np.random.default_rng(np.random.SeedSequence([seed, 2]))
    labels = model.mapping.interface.actions
    um = cumulative(model.p_um_given_ui)
    samples: list[RawSample] = []
    prompts: list[Prompt] = []
    for n in range(prompts_per_command * len(labels)):
        i = n % len(labels)
        t_s = 1.0 + PROMPT_S * n
        prompts.append(Prompt(labels[i], t_s, t_s + WINDOW_S, n))
        j = min(int(np.searchsorted(um[i], rng.random(), side="right")), len(labels) - 1) if draw_measured else i
        start_ns = T0_NS + round((t_s + float(rng.uniform(0.3, 0.8))) * 1e9)
        samples += body.attempt(labels[j], t0_ns=start_ns, hold_s=None, rng=rng)
    times = tuple((sample_time(s) - T0_NS) * 1e-9 for s in samples)
    return Recording(model.participant, model.interface, tuple(samples), times, tuple(prompts), {f"synthetic:{model.participant}": ""})


def train_synthetic_intent(
    model: UserModel,
    body: GenerativeModel,
    interface: Served,
    *,
    draw_measured: bool,
    prompts_per_command: int = 30,
    seed: int = 0,
    kind: Kind = "logistic",
) -> IntentModel:
    """An intent model of the synthetic participant, trained on their synthetic phase 2 (blows delimited by the served discretiser)."""
    recording = synthetic_phase2(model, body, draw_measured=draw_measured, prompts_per_command=prompts_per_command, seed=seed)
    blows = labelled_blows(recording, interface.plugin.discretiser(config=interface.config, instance=interface.instance))  # type: ignore[arg-type]
    return train(kind, blows, mode="personal", seed=seed, participant=model.participant, sources=recording.files)


@dataclass(frozen=True)
class ConditionRow:
    """One line of the synthetic interface-form study: one interface, inference form and assistance condition, over the seeds."""

    interface: str
    form: str
    condition: str
    trials: int
    success: float
    """Share of trials that reached the goal."""
    steps: float
    """Mean steps (moves and mode switches the robot made) per trial."""
    time_s: float
    """Mean trial time, simulated seconds."""
    interventions: float
    """Mean blows per trial with a filtered or corrected decision (those of the safety rules and the timeouts excluded)."""


def synthetic_session(
    interface: str, form: str, *, seed: int, eta_ui: float, eta_um: float, trials_per_block: int, store: Path, lake: Path
) -> SessionRun:
    """One in-process session of the synthetic participant on the point robot, deciding on ``form``.

    For the interface form the participant's intent model is trained on a
    synthetic phase 2 of the same generative model first, and stored where
    the inference service looks for it.
    """
    participant = f"syn{seed}"
    services: dict[str, dict[str, Any]] = {
        "inference": {"participant": participant, "interface": interface, "forms": [form], "store": str(store)},
        "policy": {"interface": interface, "form": form},
        "simulator": {"interface": interface, "participant": participant, "schedule": {"trials_per_block": trials_per_block}},
        "adapter": {
            "interface": interface,
            "synthetic": {"participant": participant, "seed": seed, "eta_ui": eta_ui, "eta_um": eta_um, "store": str(store)},
        },
    }
    deployment = msgspec.convert({"session": f"syn-{interface}", "lake": str(lake), "services": services}, DeploymentConfig)
    if form == "interface":
        acfg = service_config(deployment, "adapter", AdapterConfig, environ={})
        served_if = served(interface, "")
        user = synthetic_user_model(acfg.synthetic, served_if)
        body = person(served_if.plugin, served_if.config, served_if.instance, acfg.synthetic)
        draw = acfg.synthetic.distortion == "noise"
        IntentStore(store).save(train_synthetic_intent(user, body, served_if, draw_measured=draw, seed=seed))
    return run_in_process(deployment)


def interface_form_study(
    interfaces: Sequence[str],
    *,
    seeds: Sequence[int],
    eta_ui: float = 0.1,
    eta_um: float = 0.3,
    trials_per_block: int = 2,
    work: Path,
    forms: Sequence[str] = ("known_goal", "interface"),
) -> list[ConditionRow]:
    """Steps, interventions and success per interface, form and condition, over the synthetic participants of ``seeds``."""
    rows = []
    for interface in interfaces:
        for form in forms:
            ends: dict[str, list[TrialEvent]] = {}
            acts: dict[str, set[tuple[int, int]]] = {}
            for seed in seeds:
                where = work / f"{interface}-{form}-{seed}"
                run = synthetic_session(
                    interface,
                    form,
                    seed=seed,
                    eta_ui=eta_ui,
                    eta_um=eta_um,
                    trials_per_block=trials_per_block,
                    store=where / "models",
                    lake=where / "lake",
                )
                for e in run.trial_events:
                    if e.kind == "end":
                        ends.setdefault(e.condition, []).append(e)
                for d in run.decisions:  # one per blow: a decision is made for every sample of it
                    if d.outcome != "passed" and "(safety)" not in d.reason:
                        acts.setdefault(d.policy, set()).add((seed, d.event_id))
            for condition, events in ends.items():
                n = len(events)
                rows.append(
                    ConditionRow(
                        interface,
                        form,
                        condition,
                        n,
                        float(np.mean([e.success for e in events])),
                        float(np.mean([e.steps for e in events])),
                        float(np.mean([e.time_s for e in events])),
                        len(acts.get(condition, ())) / n,
                    )
                )
    return rows


def study_lines(rows: Sequence[ConditionRow]) -> list[str]:
    lines = [
        f"{'interface':<13} {'form':<11} {'condition':<11} {'trials':>6} {'success':>8} {'steps':>7} {'time s':>7} {'interv. blows/trial':>19}"
    ]
    for r in rows:
        lines.append(
            f"{r.interface:<13} {r.form:<11} {r.condition:<11} {r.trials:>6} {100 * r.success:>7.1f}% {r.steps:>7.1f} {r.time_s:>7.1f} {r.interventions:>19.2f}"
        )
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m teleassist.sim.interface_form``: the synthetic interface-form study, printed as a table."""
    import argparse
    import sys
    import tempfile

    parser = argparse.ArgumentParser(prog="python -m teleassist.sim.interface_form", description=main.__doc__)
    parser.add_argument(
        "--interfaces",
        default="sip_and_puff",
        help="comma-separated built-in or installed interfaces with a generative model: sip_and_puff (default), joystick, head_array",
    )
    parser.add_argument("--seeds", type=int, default=10, metavar="N", help="synthetic participants, seeds 1..N (default 10)")
    parser.add_argument("--eta-um", type=float, default=0.3, help="noise of p(φm|φi) (default 0.3)")
    parser.add_argument("--eta-ui", type=float, default=0.1, help="noise of p(φi|a) (default 0.1)")
    parser.add_argument("--trials-per-block", type=int, default=2, metavar="K", help="trials per condition block (default 2)")
    args = parser.parse_args(argv)
    from teleassist.errors import TeleassistError

    with tempfile.TemporaryDirectory() as work:
        try:
            rows = interface_form_study(
                args.interfaces.split(","),
                seeds=range(1, args.seeds + 1),
                eta_ui=args.eta_ui,
                eta_um=args.eta_um,
                trials_per_block=args.trials_per_block,
                work=Path(work),
            )
        except TeleassistError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 1
    print("\n".join(study_lines(rows)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
