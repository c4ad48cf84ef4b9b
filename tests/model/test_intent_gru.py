"""The intent GRU trained with PyTorch (skipped without it) and run in numpy."""

from __future__ import annotations

import numpy as np
import pytest
from intent_data import recording

from teleassist.model.intent.blows import labelled_blows
from teleassist.model.intent.features import blow_features
from teleassist.model.intent.gru import GruWeights
from teleassist.model.intent.storage import digest
from teleassist.model.intent.training import GruHyper, train
from teleassist.plugins import load_interface

torch = pytest.importorskip("torch")

SIP = load_interface("sip_and_puff")
SMALL = GruHyper(hidden=6, epochs=40, lr=0.03, finetune_epochs=15)


def _blows(participant: str, prompts: int, seed: int, distortion: float = 0.3):
    return [b for b in labelled_blows(recording(participant, prompts, seed=seed, distortion=distortion), SIP.discretiser()) if b.label]


@pytest.fixture(scope="module")
def pooled():
    return train("gru", _blows("p1", 16, seed=1) + _blows("p2", 16, seed=2), mode="pooled", seed=0, gru=SMALL)


def test_the_numpy_forward_is_torchs_gru(pooled) -> None:
    w: GruWeights = pooled.weights
    gru = torch.nn.GRU(w.features, w.hidden, batch_first=True).double()
    out = torch.nn.Linear(w.hidden, len(pooled.labels)).double()
    with torch.no_grad():
        for p, a in zip(
            [gru.weight_ih_l0, gru.weight_hh_l0, gru.bias_ih_l0, gru.bias_hh_l0, out.weight, out.bias],
            [w.w_ih, w.w_hh, w.b_ih, w.b_hh, w.w_out, w.b_out],
        ):
            p.copy_(torch.from_numpy(np.array(a)))
        blow = _blows("p3", 2, seed=3)[0]
        z = pooled.features.standardiser(blow_features(pooled.features.extractor(), blow.samples))
        expected = out(gru(torch.from_numpy(z)[None])[0])[0].numpy()
    assert np.allclose(w.run(z), expected, atol=1e-10)


def test_gru_training_is_deterministic_given_the_seed_and_learns(pooled) -> None:
    again = train("gru", _blows("p1", 16, seed=1) + _blows("p2", 16, seed=2), mode="pooled", seed=0, gru=SMALL)
    assert np.array_equal(again.weights.w_hh, pooled.weights.w_hh)
    other = train("gru", _blows("p1", 16, seed=1) + _blows("p2", 16, seed=2), mode="pooled", seed=1, gru=SMALL)
    assert not np.array_equal(other.weights.w_hh, pooled.weights.w_hh)
    assert pooled.participant == "pooled" and pooled.training.blows == {"p1": 16, "p2": 16}
    assert pooled.training.accuracy >= 0.75  # chance is 0.25
    assert pooled.hyper["hidden"] == 6 and pooled.seed == 0


def test_fine_tuning_adapts_the_pooled_gru_to_a_few_blows(pooled) -> None:
    own = _blows("p9", 4, seed=9, distortion=0.6)
    tuned = train("gru", own, mode="finetune", base=pooled, seed=0, gru=SMALL)
    assert tuned.participant == "p9" and tuned.training.base == digest(pooled)
    assert tuned.training.blows == {"p1": 16, "p2": 16, "p9": 4}
    assert tuned.features == pooled.features
    assert not np.array_equal(tuned.weights.w_ih, pooled.weights.w_ih)
    assert tuned.weights.hidden == pooled.weights.hidden


def test_fine_tuning_with_rehearsal_keeps_the_other_commands(pooled) -> None:
    rehearsed = _blows("p1", 16, seed=1) + _blows("p2", 16, seed=2)
    one_command = [b for b in _blows("p9", 8, seed=9) if b.label == "Soft Sip"][:1]
    tuned = train("gru", one_command, mode="finetune", base=pooled, seed=0, gru=SMALL, rehearsal=rehearsed)
    assert tuned.training.blows == {"p1": 16, "p2": 16, "p9": 1}  # rehearsed blows are the pooled ones, counted once
    answers = {tuned.labels[int(np.argmax(tuned.posteriors(b.samples)[-1]))] for b in rehearsed}
    assert len(answers) >= 3
