"""The paper's finding (§VI, Fig. 5) on CI-sized runs, with a family-wise error bound rather than a lucky seed.

The claims are computed from the run, never compared with stored numbers:
with internal-model noise <= 0.3 corrective < filter <= none in every cell
(filter strictly below none from input distortion 0.3 on), and the gaps shrink
as the internal-model noise grows. See :mod:`teleassist.sim.findings` for the
tests and their Bonferroni bound.
"""

from __future__ import annotations

import polars as pl
import pytest

from teleassist.sim.findings import paper_finding
from teleassist.sim.grid import preset, with_levels
from teleassist.sim.runner import run_grid
from teleassist.sim.summary import compare, summarise


@pytest.fixture(scope="module", params=[0, 1], ids=["seed0", "seed1"])
def study(request: pytest.FixtureRequest) -> pl.DataFrame:
    """The whole 2020 grid at a quarter of its scale (1,200 episodes per cell, about a second)."""
    return pl.from_arrow(run_grid(preset("argallab-2020"), 1200, seed=request.param))


def test_the_paper_finding_holds_on_the_2020_grid(study: pl.DataFrame) -> None:
    finding = paper_finding(compare(study, ("none", "filter", "corrective")), alpha=0.001)
    assert finding is not None
    assert finding.holds, "\n".join(c.line() for c in finding.checks if not c.holds)
    claims = {c.claim for c in finding.checks}
    assert {"corrective < filter", "filter < none", "filter <= none", "corrective gap shrinks", "filter gap shrinks"} <= claims
    assert sum(c.claim == "corrective < filter" for c in finding.checks) == 8  # every cell with η_ui <= 0.3
    assert finding.z_critical > 4.0


def test_the_means_are_ordered_in_every_accurate_cell(study: pl.DataFrame) -> None:
    """The same claim on the plain means of summary.csv, the way a reader of Fig. 5 sees it."""
    wide = summarise(study, ("none", "filter", "corrective")).pivot(
        on="assistance", index=["noise_ui_a", "noise_um_ui"], values="mean_total_steps"
    )
    accurate = wide.filter(pl.col("noise_ui_a") <= 0.3)
    assert accurate.height == 8
    assert (accurate["corrective"] < accurate["filter"]).all()
    assert (accurate.filter(pl.col("noise_um_ui") >= 0.3)["filter"] < accurate.filter(pl.col("noise_um_ui") >= 0.3)["none"]).all()
    gap = wide.with_columns(gap=pl.col("none") - pl.col("corrective"))
    for um, rows in gap.group_by("noise_um_ui"):
        g = rows.sort("noise_ui_a")["gap"].to_list()
        assert g[0] > g[-1] > 0, (um, g)


def test_the_footnote_noise_makes_assistance_inert_when_the_internal_model_is_the_noisier() -> None:
    """With (1 − η)·one-hot + η/|Φ| in both models the known-goal posterior prefers φm over f(a*) exactly when η_ui > η_um.

    So in those cells none, filter and corrective are the same episodes (the
    paired design makes that exact), and with η_ui < η_um both policies act and
    are ordered. This is why the 'paper' preset cannot show the finding in
    every accurate cell, while the 2020 noise definition does.
    """
    grid = with_levels(preset("paper"), noise_ui_a=[0.1, 0.3, 0.5], noise_um_ui=[0.1, 0.3, 0.5])
    episodes = pl.from_arrow(run_grid(grid, 600, seed=9))
    keys = ["noise_ui_a", "noise_um_ui", "episode"]
    steps = episodes.pivot(on="assistance", index=keys, values="total_steps")
    inert = steps.filter(pl.col("noise_ui_a") > pl.col("noise_um_ui"))
    assert inert.height == 3 * 600
    assert (inert["none"] == inert["filter"]).all() and (inert["none"] == inert["corrective"]).all()
    assert (episodes.filter(pl.col("noise_ui_a") > pl.col("noise_um_ui"))["interventions"] == 0).all()
    acting = summarise(episodes.filter(pl.col("noise_ui_a") < pl.col("noise_um_ui")), grid.assistance)
    wide = acting.pivot(on="assistance", index=["noise_ui_a", "noise_um_ui"], values="mean_total_steps")
    assert (wide["corrective"] < wide["filter"]).all() and (wide["filter"] < wide["none"]).all()


def test_the_finding_is_not_judged_without_the_three_conditions() -> None:
    episodes = pl.from_arrow(
        run_grid(with_levels(preset("paper"), assistance=["none", "corrective"], noise_ui_a=[0.1], noise_um_ui=[0.5]), 50)
    )
    assert paper_finding(compare(episodes, ("none", "corrective"))) is None
