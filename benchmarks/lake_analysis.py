"""Import of the 2020 study's trial logs into a lake, and the full per-trial metrics query over it, against bare baselines in the same run.

Figures (issue 6):

- ``lake_import_fixture``: wall time of the ``argallab-2020`` importer plugin on the
  whole fixture pack (108 trials, calibration, models) into an empty lake, with its
  default worker processes. Baseline: parsing the same 108 gzipped CSVs with the
  csv module, the least any importer must do; ratio = import / baseline.
- ``lake_import_rate``: messages written per second by that import.
- ``lake_metrics_query``: ``connect`` + ``trial_metrics`` (every trial's time,
  distance, success, mode switches, interventions as samples and rising
  edges, optimum) over the imported lake, best of ``--repeat``. Baseline: a
  CSV-based analysis' floor, reading the 108 logs again; ratio = query /
  baseline (below 1: the lake answers faster than the logs can even be read).

Each import and query runs in this process, after one warm-up of the query.

    .venv/bin/python benchmarks/lake_analysis.py [--repeat N] [--jobs N]

``benchmarks/lake.py`` may import :func:`run` to print the same lines.
"""

from __future__ import annotations

import argparse
import csv
import gzip
import io
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import STUDY_PACK_ENV, bench_line, study_pack

IMPORT_TARGET = "<=60s for 108 trials"
QUERY_TARGET = "<=2s"


def _best(fn, repeat: int) -> float:  # type: ignore[no-untyped-def]
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _text(path: Path) -> str:
    return gzip.decompress(path.read_bytes()).decode() if path.suffix == ".gz" else path.read_text()


def run(*, repeat: int = 3, jobs: int | None = None) -> list[str]:
    """Measure, print the figures and their BENCH lines, and return the lines."""
    from teleassist.analysis.metrics import trial_metrics
    from teleassist.analysis.views import connect
    from teleassist.lake.inventory import summarize
    from teleassist.plugins import load_importer

    pack = study_pack()
    if pack is None:
        print(f"the argallab-2020 fixture pack was not found (set {STUDY_PACK_ENV}): nothing to measure")
        return []
    files = sorted((pack / "trials").glob("*/*.csv*"))
    t_read = _best(lambda: [list(csv.reader(io.StringIO(_text(f)))) for f in files], repeat)
    lines = []
    with tempfile.TemporaryDirectory() as tmp:
        lake = Path(tmp) / "lake"
        t0 = time.perf_counter()
        for _ in load_importer("argallab-2020").run(
            pack, lake, participants=None, replace_existing=False, skip_existing=False, processes=jobs
        ):
            pass
        t_import = time.perf_counter() - t0
        messages = sum(d.rows for session in summarize(lake).sessions for d in session.datasets)
        trials = trial_metrics(connect(lake)).height
        print(
            f"import: {trials} trials, {messages} messages in {t_import:.2f} s ({messages / t_import:,.0f} msg/s); reading the CSVs alone {t_read:.2f} s"
        )
        lines.append(bench_line("lake_import_fixture", IMPORT_TARGET, t_import, "s", t_import / t_read))
        lines.append(bench_line("lake_import_rate", "-", messages / t_import, "msg/s"))

        def query() -> int:
            return trial_metrics(connect(lake)).height

        t_query = _best(query, repeat)
        print(f"metrics query: {trials} trials in {t_query * 1e3:.0f} ms (best of {repeat}); reading the CSVs {t_read * 1e3:.0f} ms")
        lines.append(bench_line("lake_metrics_query", QUERY_TARGET, t_query, "s", t_query / t_read))
    for line in lines:
        print(line)
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--repeat", type=int, default=3, help="repetitions of the query and of the CSV baseline; the best counts (default 3)"
    )
    parser.add_argument("--jobs", type=int, default=None, help="import worker processes (default: one per core)")
    args = parser.parse_args()
    run(repeat=args.repeat, jobs=args.jobs)


if __name__ == "__main__":
    main()
