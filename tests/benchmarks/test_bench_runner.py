"""benchmarks/run_all.py: every script's BENCH lines become one summary table; a script that fails is reported."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

BENCH_DIR = Path(__file__).resolve().parents[2] / "benchmarks"


def _load(name: str):  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location(f"bench_{name}", BENCH_DIR / f"{name}.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


run_all = _load("run_all")
common = _load("_common")


def test_bench_lines_parse_back() -> None:
    line = common.bench_line("pipeline_p99", "<= 2 ms", 1.234567, "ms", 1.1)
    fig = run_all.parse_bench(line, "x.py")
    assert (fig.name, fig.target, fig.measured, fig.unit, fig.ratio) == ("pipeline_p99", "<= 2 ms", "1.23457", "ms", "1.100")
    assert run_all.parse_bench("p99 = 3 ms", "x.py") is None


def test_every_benchmark_script_is_discovered() -> None:
    names = {p.name for p in run_all.scripts(None)}
    assert "run_all.py" not in names and "_common.py" not in names
    assert {"bus_latency.py", "inference.py"} <= names


def test_runs_collect_figures_and_failures(tmp_path: Path) -> None:
    good = tmp_path / "good.py"
    good.write_text(
        'print("hello")\nprint("BENCH name=a target=<=1_s measured=0.5 unit=s ratio=2.0")\nprint("BENCH name=b target=- measured=3 unit=ms ratio=-")\n'
    )
    silent = tmp_path / "silent.py"
    silent.write_text("print('no figures')\n")
    broken = tmp_path / "broken.py"
    broken.write_text("raise SystemExit(3)\n")
    hangs = tmp_path / "hangs.py"
    hangs.write_text("import time\ntime.sleep(60)\n")
    runs = [run_all.run(good, 60), run_all.run(silent, 60), run_all.run(broken, 60), run_all.run(hangs, 1.0)]
    assert [len(r.figures) for r in runs] == [2, 0, 0, 0]
    assert [r.problem for r in runs] == ["", "printed no BENCH line", "exited with code 3", "timed out after 1 s"]
    text = run_all.table(runs)
    assert "| a      | <=1 s  | 0.5 s    | 2.0   | good.py |" in text
    assert "- broken.py: exited with code 3" in text and "- hangs.py: timed out after 1 s" in text
