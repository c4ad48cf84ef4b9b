"""The statistics on data whose results are known in closed form."""

from __future__ import annotations

import math

import polars as pl
import pytest
from scipy import stats as sps

from teleassist.analysis.stats import PAIRED, POOLED, REPEATED, friedman_conover, kruskal_conover, results_frame, stars


def test_kruskal_wallis_and_conover_holm_match_the_closed_form() -> None:
    """Three groups of three with no overlap: ranks 1-3, 4-6, 7-9."""
    r = kruskal_conover({"none": [1, 2, 3], "filter": [4, 5, 6], "corrective": [7, 8, 9]}, metric="m")
    n, k = 9, 3
    h = 12 / (n * (n + 1)) * sum(s**2 / 3 for s in (6, 15, 24)) - 3 * (n + 1)
    assert r.test == POOLED and math.isclose(r.statistic, h) and math.isclose(h, 7.2)
    assert math.isclose(r.p, math.exp(-h / 2))  # chi-square with 2 df
    # Conover: t = |mean rank difference| / sqrt(S2 (N-1-H)/(N-k) (1/ni + 1/nj)), S2 = (sum R^2 - N(N+1)^2/4)/(N-1)
    s2 = (sum(i * i for i in range(1, 10)) - n * (n + 1) ** 2 / 4) / (n - 1)
    se = math.sqrt(s2 * (n - 1 - h) / (n - k) * (2 / 3))
    raw = {("none", "filter"): 3 / se, ("none", "corrective"): 6 / se, ("filter", "corrective"): 3 / se}
    p = {pair: 2 * sps.t.sf(t, n - k) for pair, t in raw.items()}
    # Holm: smallest first, times (m - rank), running maximum
    ordered = sorted(p, key=p.get)
    holm, running = {}, 0.0
    for i, pair in enumerate(ordered):
        running = max(running, min(1.0, p[pair] * (3 - i)))
        holm[pair] = running
    for pair, expected in holm.items():
        assert math.isclose(r.pairwise[pair], expected, rel_tol=1e-9), pair


def test_friedman_matches_the_closed_form_and_runs_conover_for_blocks() -> None:
    values = {"P1": (1.0, 2.0, 3.0), "P2": (1.0, 3.0, 2.0), "P3": (1.0, 2.0, 3.0), "P4": (2.0, 1.0, 3.0)}
    table = pl.DataFrame(
        [
            {"participant": p, "condition": c, "value": v[i]}
            for p, v in values.items()
            for i, c in enumerate(("none", "filter", "corrective"))
        ]
    )
    r = friedman_conover(table, metric="m")
    n, k = 4, 3
    rank_sums = [5.0, 8.0, 11.0]  # column rank sums of the table above
    chi2 = 12 / (n * k * (k + 1)) * sum(s**2 for s in rank_sums) - 3 * n * (k + 1)
    assert (
        r.test == REPEATED and r.unit == "participants" and math.isclose(r.statistic, chi2) and math.isclose(r.p, sps.chi2.sf(chi2, k - 1))
    )
    assert set(r.pairwise) == {("none", "filter"), ("none", "corrective"), ("filter", "corrective")}
    assert r.pair("corrective", "none") == r.pairwise[("none", "corrective")] < r.pairwise[("none", "filter")]


def test_friedman_drops_incomplete_participants_and_says_so() -> None:
    rows = [
        ("P1", "none", 1.0),
        ("P1", "filter", 2.0),
        ("P1", "corrective", 3.0),
        ("P2", "none", 1.5),
        ("P2", "filter", 2.5),
        ("P2", "corrective", 3.5),
        ("P3", "none", 2.0),
    ]
    r = friedman_conover(pl.DataFrame(rows, schema=["participant", "condition", "value"], orient="row"))
    assert r.n == {"none": 2, "filter": 2, "corrective": 2} and "1 participant(s)" in r.note


def test_identical_rankings_do_not_produce_a_zero_p() -> None:
    rows = [(p, c, v) for p in ("P1", "P2", "P3") for c, v in (("none", 9.0), ("filter", 5.0), ("corrective", 5.0))]
    r = friedman_conover(pl.DataFrame(rows, schema=["participant", "condition", "value"], orient="row"))
    assert r.pairwise == {} and "degenerate" in r.note and r.p < 0.06


def test_two_conditions_use_wilcoxon_signed_rank() -> None:
    rows = [(f"P{k}", c, v + (k if c == "filter" else 0)) for k in range(1, 7) for c, v in (("filter", 10.0), ("corrective", 4.0))]
    r = friedman_conover(pl.DataFrame(rows, schema=["participant", "condition", "value"], orient="row"))
    assert r.test == PAIRED and math.isclose(r.p, sps.wilcoxon([11, 12, 13, 14, 15, 16], [4] * 6).pvalue)


@pytest.mark.parametrize(
    "values, note", [({"none": [1.0, 1.0], "filter": [1.0]}, "identical"), ({"none": [1.0], "filter": []}, "fewer than two")]
)
def test_degenerate_inputs_give_nan_with_a_reason(values: dict, note: str) -> None:
    r = kruskal_conover(values)
    assert math.isnan(r.p) and note in r.note


def test_significance_marks() -> None:
    assert [stars(p) for p in (0.2, 0.049, 0.0099, 0.00099, math.nan, None)] == ["", "*", "**", "***", "", ""]


def test_results_frame_has_one_row_per_test_with_every_pair() -> None:
    a = kruskal_conover({"none": [1, 2, 3], "filter": [4, 5, 6], "corrective": [7, 8, 9]}, metric="time_s")
    b = kruskal_conover({"filter": [1, 2, 3, 4], "corrective": [5, 6, 7, 8]}, metric="interventions_events")
    frame = results_frame([a, b])
    assert frame["metric"].to_list() == ["time_s", "interventions_events"]
    assert {"statistic", "p", "p_none_filter", "p_none_corrective", "p_filter_corrective", "significance"} <= set(frame.columns)
    assert frame["p_none_filter"][1] is None and frame["p_filter_corrective"][1] is not None
    assert frame["n"][0] == "none=3;filter=3;corrective=3"
