"""User models: JSON round trip, key order without meaning, and one clear error per malformed or inconsistent file."""

from __future__ import annotations

import json
import random
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from model_strategies import one_hot_model, user_models

from teleassist.model.errors import ModelError
from teleassist.model.user_model import ModelMetadata, UserModel, compare_models, load_model
from teleassist.model.vocabulary import SIP_AND_PUFF, SNP_POINT_ROBOT, UnknownLabel, mapping_for


@settings(max_examples=50, deadline=None)
@given(user_models())
def test_json_round_trip_is_exact(model: UserModel) -> None:
    back = UserModel.from_json(model.to_json())
    assert np.array_equal(back.p_ui_given_a, model.p_ui_given_a)
    assert np.array_equal(back.p_um_given_ui, model.p_um_given_ui)
    assert back.metadata == model.metadata
    assert back.digest == model.digest


def _shuffled(obj: object, rng: random.Random) -> object:
    if isinstance(obj, dict):
        items = list(obj.items())
        rng.shuffle(items)
        return {k: _shuffled(v, rng) for k, v in items}
    return obj


def test_key_order_carries_no_meaning() -> None:
    model = one_hot_model()
    doc = json.loads(model.to_json())
    for seed in range(5):
        back = UserModel.from_json(json.dumps(_shuffled(doc, random.Random(seed))))
        assert compare_models(model, back).max_abs == 0.0


def test_deadband_columns_are_kept_in_interface_order() -> None:
    labels = SIP_AND_PUFF.actions + SIP_AND_PUFF.deadband_labels
    um = np.full((4, 6), 1 / 6)
    model = UserModel("P01", SNP_POINT_ROBOT, one_hot_model().p_ui_given_a, um, ModelMetadata(method="t"), measured_labels=labels)
    back = UserModel.from_json(model.to_json())
    assert back.measured_labels == labels
    assert back.distortion("Hard Puff")["Soft-Hard Sip Deadband"] == pytest.approx(1 / 6)


def _doc() -> dict:
    return json.loads(one_hot_model().to_json())


BAD = [
    (
        "row does not sum to 1",
        lambda d: d["p_um_given_ui"]["Soft Sip"].update({"Soft Sip": 0.5}),
        "p_um_given_ui['Soft Sip'] sums to 0.5, not 1",
    ),
    (
        "negative entry",
        lambda d: d["p_ui_given_a"]["t"]["mode_l"].update({"Hard Sip": 1.5, "Soft Sip": -0.5}),
        "p_ui_given_a['t']['mode_l']['Hard Sip'] = 1.5 is not a probability",
    ),
    (
        "unknown action label",
        lambda d: d["p_ui_given_a"]["x"]["move_p"].update({"Medium Puff": 0.0}),
        "p_ui_given_a['x']['move_p']: unknown interface action 'Medium Puff'",
    ),
    ("missing mode", lambda d: d["p_ui_given_a"].pop("y"), "p_ui_given_a: missing mode 'y'"),
    (
        "unknown task action",
        lambda d: d["p_ui_given_a"]["x"].update({"jump": d["p_ui_given_a"]["x"]["move_p"]}),
        "p_ui_given_a['x']: unknown task action 'jump'",
    ),
    (
        "missing measured label",
        lambda d: d["p_um_given_ui"]["Hard Sip"].pop("Soft Sip"),
        "p_um_given_ui['Hard Sip']: missing measured label 'Soft Sip'",
    ),
    (
        "not a number",
        lambda d: d["p_um_given_ui"]["Hard Puff"].update({"Hard Puff": "1"}),
        "p_um_given_ui['Hard Puff']['Hard Puff'] = '1' is not a number",
    ),
    (
        "unknown interface",
        lambda d: d.update({"interface": "joystick"}),
        "no control mapping for interface 'joystick' and task 'point_robot'",
    ),
    ("unknown field", lambda d: d.update({"comment": "x"}), "Object contains unknown field `comment`"),
    ("participant with path characters", lambda d: d.update({"participant": "../etc"}), "at `$.participant`"),
    ("newer format", lambda d: d.update({"format_version": 99}), "format_version 99 is newer than this teleassist reads"),
    ("another format", lambda d: d.update({"format": "other"}), "format is 'other', expected 'teleassist.user_model'"),
]


@pytest.mark.parametrize(("what", "mutate", "message"), BAD, ids=[b[0] for b in BAD])
def test_a_bad_file_gives_one_error_naming_the_file_and_field(tmp_path: Path, what: str, mutate, message: str) -> None:
    doc = _doc()
    mutate(doc)
    path = tmp_path / "P01.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(ModelError) as err:
        load_model(path)
    text = str(err.value)
    assert text.startswith(f"{path}: ")
    assert message in text
    assert "\n" not in text


def test_not_json_and_unreadable_files(tmp_path: Path) -> None:
    (tmp_path / "a.json").write_text("{not json")
    with pytest.raises(ModelError, match=r"a.json: not a JSON object"):
        load_model(tmp_path / "a.json")
    with pytest.raises(ModelError, match=r"missing.json: cannot read the model file"):
        load_model(tmp_path / "missing.json")


def test_array_construction_is_validated_too() -> None:
    ui = one_hot_model().p_ui_given_a
    with pytest.raises(ModelError, match=r"p_ui_given_a has shape \(3, 4\), expected \(3, 4, 4\)"):
        UserModel("P01", SNP_POINT_ROBOT, ui[:, :, 0], np.eye(4), ModelMetadata(method="t"))
    with pytest.raises(ModelError, match=r"p_um_given_ui\['Hard Sip'\]\['Soft Puff'\] = nan"):
        um = np.eye(4)
        um[1, 2] = np.nan
        UserModel("P01", SNP_POINT_ROBOT, ui, um, ModelMetadata(method="t"))
    with pytest.raises(ModelError, match=r"measured labels must be"):
        UserModel(
            "P01",
            SNP_POINT_ROBOT,
            ui,
            np.eye(4),
            ModelMetadata(method="t"),
            measured_labels=("Hard Sip", "Hard Puff", "Soft Puff", "Soft Sip"),
        )


def test_arrays_are_read_only() -> None:
    model = one_hot_model()
    with pytest.raises(ValueError):
        model.p_um_given_ui[0, 0] = 0.5


def test_vocabulary_extensions() -> None:
    assert SIP_AND_PUFF.channel("Hard Puff") == SIP_AND_PUFF.channel("Soft-Hard Puff Deadband") == "puff"
    assert SIP_AND_PUFF.channel("Soft Sip") == "sip"
    assert SIP_AND_PUFF.merged_action("Soft-Hard Sip Deadband") == "Hard Sip"
    with pytest.raises(UnknownLabel, match="Zero Band"):
        SIP_AND_PUFF.merged_action("Zero Band")
    assert mapping_for("sip_and_puff", "point_robot") is SNP_POINT_ROBOT
    assert SNP_POINT_ROBOT.task.mode_switches == ("mode_r", "mode_l")
