"""NASA-TLX (blanks flagged, weights), Likert scores and rankings from questionnaire responses in a lake."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest
from lake_builder import LakeBuilder, close

from teleassist.analysis import questionnaires
from teleassist.analysis.views import connect

ITEMS = list(questionnaires.TLX_ITEMS)
PAIRS = [f"{a}|{b}" for a, b in itertools.combinations(ITEMS, 2)]


def weights_answers(prefer: list[str]) -> list[str]:
    """Answer each pair with the subscale that comes first in ``prefer``."""
    return [min(p.split("|"), key=prefer.index) for p in PAIRS]


@pytest.fixture
def lake(tmp_path: Path) -> Path:
    b = LakeBuilder(tmp_path)
    common = dict(participant="P1")
    b.questionnaire(
        "s1", 10, **common, instrument="nasa_tlx", block=0, condition="none", items=ITEMS, values=[60.0, 30.0, 45.0, 20.0, 50.0, 40.0]
    )
    b.questionnaire(
        "s1", 20, **common, instrument="nasa_tlx", block=1, condition="corrective", items=ITEMS, values=[30.0, None, 20.0, 10.0, 25.0, 15.0]
    )
    b.questionnaire("s1", 30, **common, instrument="nasa_tlx_weights", block=-1, items=PAIRS, answers=weights_answers(ITEMS))
    b.questionnaire(
        "s1",
        40,
        **common,
        instrument="likert",
        block=-1,
        condition="corrective",
        items=["helpful", "easy", "trust"],
        values=[7.0, 1.0, 4.0],
    )
    b.questionnaire("s1", 41, **common, instrument="likert", block=-1, condition="filter", items=["helpful", "easy"], values=[5.5, 9.0])
    b.questionnaire(
        "s1",
        50,
        **common,
        instrument="ranking",
        items=list(questionnaires.RANKING_ITEMS),
        answers=["corrective>filter>none", "corrective>none>filter", "filter>filter>none", ""],
    )
    b.questionnaire("s2", 10, participant="P2", instrument="nasa_tlx", block=0, condition="filter", items=ITEMS, values=[50.0] * 6)
    b.questionnaire(
        "s2", 11, participant="P2", instrument="nasa_tlx_weights", block=0, items=PAIRS[:-1], answers=weights_answers(ITEMS)[:-1]
    )
    return b.write()


def test_raw_tlx_is_the_mean_and_a_blank_is_flagged_not_scored(lake: Path) -> None:
    rows = {(r["session"], r["block"]): r for r in questionnaires.tlx(connect(lake)).to_dicts()}
    full, blank = rows[("s1", 0)], rows[("s1", 1)]
    assert close(full["raw_tlx"], 245 / 6) and full["blanks"] == 0 and full["flags"] == ""
    assert blank["raw_tlx"] is None and blank["weighted_tlx"] is None
    assert blank["blanks"] == 1 and blank["blank_items"] == "physical" and "blank: physical" in blank["flags"]
    assert close(blank["raw_tlx_blank_as_zero"], 100 / 6)  # the study's score, kept beside the flag


def test_weighted_tlx_uses_the_pairwise_comparisons(lake: Path) -> None:
    full = next(r for r in questionnaires.tlx(connect(lake)).to_dicts() if (r["session"], r["block"]) == ("s1", 0))
    weights = {k: 5 - i for i, k in enumerate(ITEMS)}  # mental chosen in all 5 of its pairs, frustration in none
    assert sum(weights.values()) == 15
    expected = sum(weights[k] * v for k, v in zip(ITEMS, [60.0, 30.0, 45.0, 20.0, 50.0, 40.0])) / 15
    assert close(full["weighted_tlx"], expected) and full["weights_block"] == -1


def test_incomplete_comparisons_are_flagged_and_not_used(lake: Path) -> None:
    p2 = next(r for r in questionnaires.tlx(connect(lake)).to_dicts() if r["session"] == "s2")
    assert close(p2["raw_tlx"], 50.0) and p2["weighted_tlx"] is None
    assert "weights unusable" in p2["flags"] and "1 of the 15 comparisons are missing" in p2["flags"]


def test_weights_reject_answers_outside_the_pair() -> None:
    answers = weights_answers(ITEMS)
    answers[0] = "effort"  # the first pair is mental|physical
    weights, why = questionnaires.tlx_weights({"items": PAIRS, "answers": answers})
    assert weights is None and "not one of the pair" in why


def test_likert_maps_seven_points_to_plus_three_minus_three(lake: Path) -> None:
    rows = {(r["condition"], r["item"]): r for r in questionnaires.likert(connect(lake)).to_dicts()}
    assert [rows[("corrective", i)]["score"] for i in ("helpful", "easy", "trust")] == [3.0, -3.0, 0.0]
    assert rows[("filter", "helpful")]["score"] is None and "not an integer" in rows[("filter", "helpful")]["flag"]
    assert rows[("filter", "easy")]["score"] is None
    summary = {(r["item"], r["condition"]): r for r in questionnaires.likert_summary(questionnaires.likert(connect(lake))).to_dicts()}
    assert summary[("helpful", "corrective")]["mean"] == 3.0 and summary[("helpful", "filter")]["n"] == 0


def test_rankings_give_ranks_and_flag_malformed_answers(lake: Path) -> None:
    ranks = questionnaires.rankings(connect(lake))
    pref = {r["condition"]: r["rank"] for r in ranks.filter(ranks["item"] == "preference").to_dicts()}
    assert pref == {"corrective": 1, "filter": 2, "none": 3}
    bad = ranks.filter(ranks["item"] == "helpfulness")
    assert bad["rank"].null_count() == bad.height and "repeats" in bad["flag"][0]
    assert ranks.filter(ranks["item"] == "difficulty")["flag"].to_list() == ["blank"]
    summary = {(r["item"], r["condition"]): r for r in questionnaires.ranking_summary(ranks).to_dicts()}
    assert summary[("preference", "corrective")]["first"] == 1 and summary[("intuitiveness", "none")]["mean_rank"] == 2.0
