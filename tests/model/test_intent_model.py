"""Intent models without torch: the logistic baseline, the numpy GRU forward, the streaming tracker, the file and the store."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from intent_data import COMMANDS, recording

from teleassist.model.errors import ModelError, StoreError
from teleassist.model.inference import normalized_entropy
from teleassist.model.intent.blows import labelled_blows
from teleassist.model.intent.gru import GruWeights
from teleassist.model.intent.logistic import RunningSummary, summaries
from teleassist.model.intent.model import IntentModel, Training
from teleassist.model.intent.storage import IntentStore, from_json, load_intent_model, to_json, write_intent_model
from teleassist.model.intent.training import train
from teleassist.model.store import ModelStore
from teleassist.plugins import load_interface, play
from teleassist.studies.argallab2020.models import read_study_model

SIP = load_interface("sip_and_puff")


def _blows(participant: str, prompts: int, seed: int, distortion: float = 0.3):
    return [b for b in labelled_blows(recording(participant, prompts, seed=seed, distortion=distortion), SIP.discretiser()) if b.label]


@pytest.fixture(scope="module")
def logistic_model() -> IntentModel:
    return train("logistic", _blows("p1", 24, seed=1), mode="personal", seed=0)


def _gru_model(seed: int = 0, hidden: int = 5) -> IntentModel:
    """A GRU model with random weights (the forward pass and the file do not care how they were trained)."""
    spec = train("logistic", _blows("p1", 8, seed=1), mode="personal").features
    rng = np.random.default_rng(seed)
    d, c = len(spec.names), 4
    w = GruWeights(
        *(rng.normal(0, 0.5, shape) for shape in [(3 * hidden, d), (3 * hidden, hidden), (3 * hidden,), (3 * hidden,), (c, hidden), (c,)])
    )
    return IntentModel(
        "gru", "p1", SIP.spec.actions, spec, w, {"hidden": hidden}, seed, Training("personal", ("p1",), {"p1": 8}, {}, 0.0, 0.0)
    )


def test_the_running_summary_is_the_vectorised_one() -> None:
    z = np.random.default_rng(0).normal(size=(30, 5))
    rs = RunningSummary(5)
    assert np.allclose(np.array([rs.step(row).copy() for row in z]), summaries(z))


def test_the_logistic_baseline_learns_the_prompts_of_its_own_participant(logistic_model: IntentModel) -> None:
    m = logistic_model
    assert m.kind == "logistic" and m.participant == "p1" and m.labels == SIP.spec.actions
    assert m.training.blows == {"p1": 24} and m.training.accuracy >= 0.75  # chance is 0.25
    new = _blows("p1", 12, seed=7)
    right = [m.labels[int(np.argmax(m.posteriors(b.samples)[-1]))] == b.label for b in new]
    assert np.mean(right) >= 0.6


def test_training_is_deterministic_given_the_seed() -> None:
    blows = _blows("p1", 8, seed=1)
    a, b = train("logistic", blows, mode="personal", seed=3), train("logistic", blows, mode="personal", seed=3)
    assert np.array_equal(a.weights.w, b.weights.w)


@pytest.mark.parametrize("kind", ["logistic", "gru"])
def test_the_tracker_gives_a_distribution_over_phi_with_the_inference_entropy(kind: str, logistic_model: IntentModel) -> None:
    model = logistic_model if kind == "logistic" else _gru_model()
    tracker = model.tracker()
    assert tracker.current.samples == 0 and tracker.current.entropy == 1.0  # before a sample: the uniform prior
    blow = _blows("p1", 4, seed=5)[0]
    for n, s in enumerate(blow.samples, start=1):
        post = tracker.step(s)
        p = np.array(post.posterior)
        assert post.labels == SIP.spec.actions and post.samples == n
        assert p.sum() == pytest.approx(1.0) and (p >= 0).all()
        assert post.entropy == pytest.approx(float(normalized_entropy(p)))
        assert post.inferred == post.labels[int(np.argmax(p))]


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), cut=st.floats(0.0, 1.0))
def test_a_posterior_never_depends_on_later_samples(seed: int, cut: float) -> None:
    model = _gru_model(seed % 7)
    blow = _blows("p1", 2, seed=seed, distortion=0.5)[seed % 2]
    whole = model.posteriors(blow.samples)
    n = max(1, int(cut * len(blow.samples)))
    assert np.array_equal(model.posteriors(blow.samples[:n]), whole[:n])
    assert np.allclose(whole, _softmax(model.weights.run(model.features.standardiser(_features(model, blow.samples)))))


def _features(model: IntentModel, samples) -> np.ndarray:
    from teleassist.model.intent.features import blow_features

    return blow_features(model.features.extractor(), samples)


def _softmax(logits: np.ndarray) -> np.ndarray:
    e = np.exp(logits - logits.max(axis=1, keepdims=True))
    return e / e.sum(axis=1, keepdims=True)


def test_observe_finds_the_blows_in_the_discretisers_stream(logistic_model: IntentModel) -> None:
    rec = recording("p1", 3, seed=9)
    blows = labelled_blows(rec, SIP.discretiser())
    tracker = logistic_model.tracker()
    live: dict[int, list[tuple[float, ...]]] = {}
    for played in play(rec.samples, SIP.discretiser()):
        post = tracker.observe(played.sample, played.actions)
        if post is not None:
            live.setdefault(post.event_id, []).append(post.posterior)
    assert sorted(live) == [b.event_id for b in blows]
    for b in blows:  # the same posteriors as a tracker reset by hand at each blow
        assert np.array_equal(np.array(live[b.event_id]), logistic_model.posteriors(b.samples))
    assert not tracker.in_blow and tracker.current.samples == len(blows[-1])


@pytest.mark.parametrize("kind", ["logistic", "gru"])
def test_a_model_file_round_trips_to_the_same_posteriors(kind: str, logistic_model: IntentModel, tmp_path: Path) -> None:
    model = logistic_model if kind == "logistic" else _gru_model()
    path = write_intent_model(model, tmp_path / "m.json")
    loaded = IntentModel.load(path)
    assert loaded.ref == str(path) and to_json(loaded) == to_json(model)
    blow = _blows("p1", 2, seed=11)[1]
    assert np.array_equal(loaded.posteriors(blow.samples), model.posteriors(blow.samples))
    doc = json.loads(path.read_text())
    assert doc["format"] == "teleassist.intent_model" and doc["kind"] == kind and doc["labels"] == list(COMMANDS)
    assert set(doc["features"]) == {"extractor", "names", "options", "mean", "std"}
    assert set(doc["training"]) >= {"mode", "participants", "blows", "sources", "loss", "accuracy"}


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.update(labels=list(reversed(d["labels"]))), "labels are .* expected Φ of 'sip_and_puff' in canonical order"),
        (lambda d: d["weights"]["w_hh"].pop(), r"weights.w_hh has shape \(14, 5\), expected \(15, 5\)"),
        (lambda d: d["weights"].update(extra=[1.0]), "unknown field weights.extra"),
        (lambda d: d["weights"]["b_out"].__setitem__(2, 1e999), r"Number out of range - at `\$.weights"),
        (lambda d: d["features"]["names"].pop(), "features.names are .* but this teleassist's sip_and_puff extractor computes"),
        (lambda d: d["features"]["std"].__setitem__(0, 0.0), r"features.std\[0\] = 0.0 is not > 0"),
        (lambda d: d.update(interface="chin_switch"), "interface: .*chin_switch"),
        (lambda d: d.update(format_version=99), "format_version 99 is newer"),
        (lambda d: d.update(hyper={"hidden": 6}), "hyper.hidden is 6 but the weights have hidden size 5"),
        (lambda d: d.pop("seed"), "missing required field `seed`"),
    ],
)
def test_a_bad_model_file_is_rejected_naming_the_file_and_the_field(edit, message: str, tmp_path: Path) -> None:
    doc = json.loads(to_json(_gru_model()))
    edit(doc)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc).replace("Infinity", "1e999"))
    with pytest.raises(ModelError, match=f"^{path}: .*{message}"):
        load_intent_model(path)
    with pytest.raises(ModelError, match="not a JSON object"):
        from_json(b"[", where="x")


def test_the_intent_store_keeps_versions_beside_the_user_models(logistic_model: IntentModel, tmp_path: Path) -> None:
    user_store = ModelStore(tmp_path)
    user_store.save(_user_model())
    store = IntentStore(tmp_path)
    with pytest.raises(StoreError, match="no intent model for p1/sip_and_puff"):
        store.current("p1", "sip_and_puff")
    first = store.save(logistic_model)
    second = store.save(logistic_model, make_current=False)
    assert (first.version, second.version) == (1, 2)
    assert first.path == tmp_path / "p1" / "sip_and_puff" / "intent-v0001.json"
    assert store.current("p1", "sip_and_puff") == first
    assert to_json(store.load("p1", "sip_and_puff")) == to_json(logistic_model)
    assert [v.version for v in user_store.versions("p1", "sip_and_puff")] == [1]  # the user model's versions are its own
    assert user_store.current("p1", "sip_and_puff").version == 1


def _user_model():
    """A user model of participant p1 (synthetic: the store only needs a valid one)."""
    from teleassist.model.noise import synthetic_model

    return synthetic_model("paper", 0.1, 0.1, seed=0, participant="p1")


def test_a_model_for_other_features_is_refused_when_fine_tuning(logistic_model: IntentModel) -> None:
    from teleassist.model.errors import FitError

    with pytest.raises(FitError, match="cannot fine-tune a logistic/sip_and_puff model into a gru/sip_and_puff one"):
        train("gru", _blows("p2", 4, seed=2), mode="finetune", base=logistic_model)
    with pytest.raises(FitError, match="no labelled blows"):
        train("logistic", [], mode="personal")


def test_fine_tuning_starts_from_the_pooled_model_and_records_it(logistic_model: IntentModel) -> None:
    from teleassist.model.intent.storage import digest

    tuned = train("logistic", _blows("p2", 3, seed=4, distortion=0.6), mode="finetune", base=logistic_model)
    assert tuned.participant == "p2" and tuned.training.mode == "finetune"
    assert tuned.training.blows == {"p1": 24, "p2": 3} and tuned.training.base == digest(logistic_model)
    assert tuned.features == logistic_model.features  # same features and standardisation as the pooled model
    assert not np.array_equal(tuned.weights.w, logistic_model.weights.w)


@pytest.mark.fixtures
def test_a_model_trained_on_the_study_records_its_sources(argallab_pack) -> None:
    from teleassist.studies.argallab2020.phase2 import calibration_blows

    data, files = calibration_blows(argallab_pack / "calibration", ["003"])
    model = train("logistic", data["003"], mode="personal", sources=files)
    manifest = {}
    for line in (argallab_pack / "MANIFEST.tsv").read_text().splitlines()[1:]:
        cols = line.split("\t")
        manifest.update({c: cols for c in cols if c.startswith("calibration/")})
    for path, sha in model.training.sources.items():
        assert sha in manifest[f"calibration/{path}"]
    assert model.training.blows == {"003": sum(1 for b in data["003"] if b.label)}
    distortion = read_study_model(argallab_pack / "models" / "003.json").p_um_given_ui
    assert distortion.shape == (4, 4)
