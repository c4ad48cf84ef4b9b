"""`teleassist simulate`: the paper's simulation study (§VI) at the original scale, into a folder of Parquet, CSV and Figure 5."""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

from teleassist.cli import Command
from teleassist.errors import UsageError

if TYPE_CHECKING:
    import polars as pl

    from teleassist.sim.findings import Finding

T = TypeVar("T")

DESCRIPTION = """\
Runs synthetic users (a = the optimal action, φi ~ p(φi|a), φm ~ p(φm|φi)) through the point-robot task under
each assistance policy, with the policies' own decision tables, for every cell of assistance × noise in p(φi|a) ×
noise in p(φm|φi). Presets: 'paper' (Table I: turns {1,2,3} crossed, the paper's noise definition, ε 0.9, the other
trial factors drawn per episode) and 'argallab-2020' (the 2020 study's noise definition with start corner, start
direction, start mode, goal orientation and ε {.5,...,.9} crossed; the turn corner drawn). --interface NAME runs the
point robot with that interface's default mapping and its own input distortion: p(φm|φi) derived from the interface
plugin's generative model through its real discretiser (Monte Carlo, seeded), with the noise level in p(φm|φi) read as
the impairment of the model's person (--distortion noise keeps the noise definition). --task arm6 runs the 6-DoF arm
(reach a pose, then grasp, one axis or pair at a time; preset 'arm6': moving axes {2,4,6} crossed, the 2020 noise
definition) with --interface sip_and_puff, joystick or head_array. --grid FILE reads a grid (TOML or JSON, e.g. a
previous run's simulation.json); the flags below override single fields of it.

Writes DIR/episodes/part-*.parquet (one row per episode), DIR/summary.csv, DIR/summary_by_turns.csv,
DIR/summary_by_epsilon.csv (several ε), DIR/comparisons.csv (paired differences), DIR/figure5.png and
DIR/simulation.json. A seed gives the same files byte for byte whatever --jobs is."""


def _levels(kind: Callable[[str], T], what: str) -> Callable[[str], tuple[T, ...]]:
    def parse(text: str) -> tuple[T, ...]:
        try:
            return tuple(kind(v.strip()) for v in text.split(",") if v.strip())
        except ValueError:
            raise argparse.ArgumentTypeError(f"{what} must be a comma-separated list, e.g. 0.1,0.3 (got {text!r})") from None

    return parse


def _add(parser: argparse.ArgumentParser) -> None:
    from teleassist.sim.figure import ERROR_BARS
    from teleassist.sim.grid import PRESETS

    source = parser.add_mutually_exclusive_group()
    source.add_argument("--preset", choices=list(PRESETS), help="the study grid (default paper; arm6 with --task arm6)")
    source.add_argument(
        "--grid",
        type=Path,
        metavar="FILE",
        help="a grid file, TOML or JSON with the Grid fields, or a run's simulation.json (default: --preset)",
    )
    parser.add_argument(
        "--episodes-per-cell",
        type=int,
        default=4800,
        metavar="N",
        help="episodes per assistance × noise × noise cell (default 4800, the original study's)",
    )
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="seed of every random draw, an integer >= 0 (default 0)")
    parser.add_argument("--jobs", type=int, metavar="J", help="worker processes; results do not depend on it (default: all cores)")
    parser.add_argument("--out", type=Path, metavar="DIR", help="output folder (default ./simulations/<grid>-seed<S>)")
    parser.add_argument("--force", action="store_true", help="replace the outputs of an earlier run in DIR (default: refuse)")
    over = parser.add_argument_group("grid overrides (default: the preset's or grid file's value)")
    over.add_argument(
        "--task", choices=["point_robot", "arm6"], help="what the episodes run on (preset: point_robot; arm6 picks the arm6 preset)"
    )
    over.add_argument(
        "--interface",
        metavar="NAME",
        help="interface whose default mapping drives the task: sip_and_puff, joystick, head_array or any installed interface with a "
        "point-robot mapping (preset: sip_and_puff); on the point robot it also sets --distortion interface",
    )
    over.add_argument(
        "--distortion",
        choices=["noise", "interface"],
        help="p(φm|φi) from the noise definition, or the interface's own (its generative model through its discretiser, "
        "the noise level as its impairment) (preset: noise; interface with --interface on the point robot)",
    )
    over.add_argument("--noise", metavar="NAME", help="noise definition of both distributions: paper or argallab-2020")
    over.add_argument(
        "--noise-ui", type=_levels(float, "--noise-ui"), metavar="LEVELS", help="noise levels in p(φi|a), comma-separated, each in [0, 1]"
    )
    over.add_argument(
        "--noise-um", type=_levels(float, "--noise-um"), metavar="LEVELS", help="noise levels in p(φm|φi), comma-separated, each in [0, 1]"
    )
    over.add_argument(
        "--assistance", type=_levels(str, "--assistance"), metavar="NAMES", help="assistance policies (plugin names), comma-separated"
    )
    over.add_argument(
        "--epsilon",
        type=_levels(float, "--epsilon"),
        metavar="LEVELS",
        help="entropy thresholds ε, normalised entropy in [0, 1], comma-separated",
    )
    over.add_argument("--turns", type=_levels(int, "--turns"), metavar="LIST", help="numbers of turns of the path, comma-separated")
    over.add_argument("--max-steps", type=int, metavar="N", help="step cap of an episode, loop iterations (preset: 200)")
    over.add_argument(
        "--temperature",
        type=float,
        metavar="T",
        help="policy temperature of the synthetic user, >= 0 (preset: 0, always the optimal action)",
    )
    over.add_argument(
        "--drift",
        metavar="SPEC",
        help="drift of the users' true p(φm|φi) over an episode: eta:+D@T (noise grows by D over T steps) or shift:A@T "
        "(a fraction A of soft blows turns hard over T steps) (default: none)",
    )
    over.add_argument(
        "--adapt",
        choices=["on", "off"],
        help="adapt each episode's p(φm|φi) online from its own steps (default off); with --drift or --adapt on the episodes "
        "get a model_error column (mean total-variation distance of the assistance's rows to the truth at the episode's end)",
    )
    parser.add_argument(
        "--error-bars", choices=list(ERROR_BARS), default="ci95", help="error bars of Figure 5 (default ci95, the 95%% CI of the mean)"
    )
    parser.add_argument("--no-figure", action="store_true", help="skip figure5.png (default: draw it)")


def _grid(args: argparse.Namespace):
    from teleassist.sim.grid import load_grid, preset, with_levels

    base = load_grid(args.grid) if args.grid else preset(args.preset or ("arm6" if args.task == "arm6" else "paper"))
    if args.task and args.task != base.task:
        raise UsageError(
            f"--task {args.task} does not fit grid {base.name!r} (task {base.task}); use --preset arm6 or a grid file of that task"
        )
    distortion = args.distortion or ("interface" if args.interface and base.task == "point_robot" else None)
    renamed = args.interface and (args.interface != base.interface or (distortion or base.distortion) != base.distortion)
    return with_levels(
        base,
        name=f"{base.name}-{args.interface}" if renamed else None,
        interface=args.interface,
        distortion=distortion,
        noise=args.noise,
        noise_ui_a=args.noise_ui,
        noise_um_ui=args.noise_um,
        assistance=args.assistance,
        epsilon=args.epsilon,
        turns=args.turns,
        max_steps=args.max_steps,
        temperature=args.temperature,
        drift=args.drift,
        adapt=None if args.adapt is None else args.adapt == "on",
    )


def _run(args: argparse.Namespace) -> int:
    from teleassist.sim.findings import paper_finding
    from teleassist.sim.progress import ProgressBar
    from teleassist.sim.runner import default_jobs
    from teleassist.sim.study import simulate

    if args.jobs is None:
        args.jobs = default_jobs()
    if args.jobs < 1:
        raise UsageError("--jobs must be >= 1")
    grid = _grid(args)
    out = args.out or Path("simulations") / f"{grid.name}-seed{args.seed}"
    cells = len(grid.assistance) * len(grid.noise_ui_a) * len(grid.noise_um_ui)
    total = cells * args.episodes_per_cell
    t0 = time.perf_counter()
    with ProgressBar(total, label="simulate", unit="episodes") as bar:
        result = simulate(
            grid,
            out,
            episodes_per_cell=args.episodes_per_cell,
            seed=args.seed,
            jobs=args.jobs,
            force=args.force,
            figure=not args.no_figure,
            error_bars=args.error_bars,
            progress=bar,
        )
    wall = time.perf_counter() - t0
    print(
        f"simulated {total:,} episodes ({cells} cells × {args.episodes_per_cell:,}) of grid '{grid.name}' in {wall:.1f} s with {args.jobs} job(s)"
    )
    print(f"interface {grid.interface} on the {grid.task}; p(φm|φi): {distortion_line(grid)}")
    print(table(result.summary))
    if "mean_model_error" in result.summary.columns:
        print(table(result.summary, "mean_model_error", "mean model error (TV to the true p(φm|φi) at the episode's end)"))
    finding = paper_finding(result.comparisons)
    if finding is not None:
        print(report(finding))
    print(f"wrote {out}/: " + ", ".join(sorted(result.manifest.files.values())) + ", simulation.json")
    return 0


def distortion_line(grid) -> str:  # type: ignore[no-untyped-def]
    """Where the run's p(φm|φi) came from, in words."""
    if grid.distortion == "interface":
        return f"the interface's own, its generative model impaired by η_um ({grid.distortion_attempts} attempts per action and level)"
    return f"the {grid.noise} noise definition at η_um"


def table(summary: pl.DataFrame, column: str = "mean_total_steps", title: str = "mean total steps (SD)") -> str:
    """A summary column per noise cell, one column per condition (total steps with their SD)."""
    conditions = list(dict.fromkeys(summary["assistance"].to_list()))
    cells = sorted({(r["noise_ui_a"], r["noise_um_ui"]) for r in summary.iter_rows(named=True)})
    value = {(r["assistance"], r["noise_ui_a"], r["noise_um_ui"]): r for r in summary.iter_rows(named=True)}
    lines = [title, "η_ui  η_um  " + "".join(f"{c:>17}" for c in conditions)]

    def cell(r: dict | None) -> str:
        if r is None:
            return f"{'-':>17}"
        if column == "mean_total_steps":
            return f"{r[column]:>9.2f} ({r['sd_total_steps'] or 0:5.2f})"
        return f"{r[column]:>17.4f}"

    for ui, um in cells:
        lines.append(f"{ui:<5g} {um:<5g} " + "".join(cell(value.get((c, ui, um))) for c in conditions))
    return "\n".join(lines)


def report(finding: Finding) -> str:
    failed = [c.line() for c in finding.checks if not c.holds]
    return "\n".join([finding.summary(), *failed])


COMMAND = Command(
    help="run the paper's simulation study (Table I grid or the 2020 study's) and draw Figure 5",
    description=DESCRIPTION,
    add_arguments=_add,
    run=_run,
)
