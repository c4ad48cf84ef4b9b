"""The interface form with the synthetic participant: a phase-2 calibration of the same generative model, and an intent model trained on it.

The synthetic user (:mod:`teleassist.services.adapter.synthetic`) produces,
for an intended φi, a measured φm ~ p(φm | φi) and the raw samples of φm
(sip-and-puff: a pressure trace shaped like the study's device; any other
interface: its keyboard emulation). :func:`synthetic_phase2` prompts every
command of Φ in turn, as phase 2 does, and records those raw samples with the
prompt windows, so :func:`~teleassist.model.intent.blows.labelled_blows` labels
each blow with the prompted command, exactly as for a person's recording.
An intent model trained on it learns what this participant's raw samples say
about φi: whatever the generator puts into them, and no more.
"""

from __future__ import annotations

import numpy as np

from teleassist.model.intent import IntentModel
from teleassist.model.intent.blows import Prompt, Recording, labelled_blows
from teleassist.model.intent.model import Kind
from teleassist.model.intent.training import train
from teleassist.model.user_model import UserModel
from teleassist.plugins import sample_time
from teleassist.schemas import RawSample
from teleassist.services.adapter.synthetic import RawSynth
from teleassist.services.interfaces import Served
from teleassist.synthetic.user import cumulative

PROMPT_S = 4.0
"""Spacing of the prompts, seconds (the 2020 phase 2 showed one every few seconds)."""
WINDOW_S = 3.5
"""How long a prompt's window stays open, seconds."""
T0_NS = 1_600_000_000 * 1_000_000_000


def synthetic_phase2(model: UserModel, synth: RawSynth, *, prompts_per_command: int, seed: int) -> Recording:
    """Phase 2 of the synthetic participant of ``model``: every command prompted ``prompts_per_command`` times, cycling through Φ."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 2]))
    labels = model.mapping.interface.actions
    um = cumulative(model.p_um_given_ui)
    samples: list[RawSample] = []
    prompts: list[Prompt] = []
    for n in range(prompts_per_command * len(labels)):
        i = n % len(labels)
        t_s = 1.0 + PROMPT_S * n
        prompts.append(Prompt(labels[i], t_s, t_s + WINDOW_S, n))
        j = min(int(np.searchsorted(um[i], rng.random(), side="right")), len(labels) - 1)
        start_ns = T0_NS + round((t_s + float(rng.uniform(0.3, 0.8))) * 1e9)
        samples += synth.blow(labels[j], t0_ns=start_ns, hold_s=None, rng=rng)
    times = tuple((sample_time(s) - T0_NS) * 1e-9 for s in samples)
    return Recording(model.participant, model.interface, tuple(samples), times, tuple(prompts), {f"synthetic:{model.participant}": ""})


def train_synthetic_intent(
    model: UserModel, synth: RawSynth, interface: Served, *, prompts_per_command: int = 30, seed: int = 0, kind: Kind = "logistic"
) -> IntentModel:
    """An intent model of the synthetic participant, trained on their synthetic phase 2 (blows delimited by the served discretiser)."""
    recording = synthetic_phase2(model, synth, prompts_per_command=prompts_per_command, seed=seed)
    blows = labelled_blows(recording, interface.plugin.discretiser(config=interface.config, instance=interface.instance))  # type: ignore[arg-type]
    return train(kind, blows, mode="personal", seed=seed, participant=model.participant, sources=recording.files)
