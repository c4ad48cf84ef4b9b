"""`teleassist simulate` end to end on a tiny grid: files, columns, a valid PNG, byte-identical reruns across --jobs, errors."""

from __future__ import annotations

import io
import struct
import zlib
from pathlib import Path

import msgspec
import polars as pl
import pytest

from teleassist.cli import main
from teleassist.sim.progress import ProgressBar
from teleassist.sim.table import EPISODE_SCHEMA

TINY = [
    "simulate",
    "--preset",
    "argallab-2020",
    "--turns",
    "1",
    "--noise-ui",
    "0.1,0.5",
    "--noise-um",
    "0.3,0.7",
    "--episodes-per-cell",
    "160",
]
SUMMARY_COLUMNS = ["assistance", "noise_ui_a", "noise_um_ui", "episodes", "mean_total_steps", "sd_total_steps"]


def png_size(path: Path) -> tuple[int, int]:
    """Width and height of a PNG, after checking its signature, every chunk's CRC, and that it ends with IEND."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, kinds, size = 8, [], (0, 0)
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind, body = data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + length]
        (crc,) = struct.unpack(">I", data[pos + 8 + length : pos + 12 + length])
        assert zlib.crc32(kind + body) == crc, kind
        if kind == b"IHDR":
            size = struct.unpack(">II", body[:8])
        kinds.append(kind)
        pos += 12 + length
    assert kinds[0] == b"IHDR" and kinds[-1] == b"IEND" and b"IDAT" in kinds
    return size


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_simulate_writes_episodes_summaries_figure_and_manifest(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    code, stdout, stderr = run([*TINY, "--jobs", "1", "--seed", "3", "--out", str(out)], capsys)
    assert code == 0, stderr
    assert stderr == ""  # no progress bar when stderr is not a terminal
    assert "simulated 1,920 episodes (12 cells × 160)" in stdout and "paper finding" in stdout

    parts = sorted((out / "episodes").glob("part-*.parquet"))
    assert parts
    episodes = pl.read_parquet(out / "episodes" / "*.parquet")
    assert episodes.columns == EPISODE_SCHEMA.names and episodes.height == 1920
    assert pl.read_parquet(parts[0]).columns == EPISODE_SCHEMA.names  # every part describes itself
    assert set(episodes["seed"].unique()) == {3} and set(episodes["turns"].unique()) == {1}

    summary = pl.read_csv(out / "summary.csv")
    assert summary.columns[: len(SUMMARY_COLUMNS)] == SUMMARY_COLUMNS
    assert {"sem_total_steps", "ci95_total_steps", "success_rate", "mean_interventions"} <= set(summary.columns)
    assert summary.height == 12 and summary["episodes"].to_list() == [160] * 12
    assert summary["assistance"].to_list()[::4] == ["none", "filter", "corrective"]
    again = episodes.group_by("assistance", "noise_ui_a", "noise_um_ui").agg(m=pl.col("total_steps").mean(), sd=pl.col("total_steps").std())
    joined = summary.join(again, on=["assistance", "noise_ui_a", "noise_um_ui"])
    assert ((joined["mean_total_steps"] - joined["m"]).abs() < 1e-6).all() and (
        (joined["sd_total_steps"] - joined["sd"]).abs() < 1e-5
    ).all()

    assert set(pl.read_csv(out / "summary_by_turns.csv")["turns"]) == {1}
    assert set(pl.read_csv(out / "summary_by_epsilon.csv")["epsilon"]) == {0.5, 0.6, 0.7, 0.8, 0.9}
    comparisons = pl.read_csv(out / "comparisons.csv")
    assert comparisons.height == 4 * 3 and {"mean_difference", "sem_difference", "z"} <= set(comparisons.columns)

    width, height = png_size(out / "figure5.png")
    assert width > height > 0  # one panel per internal-model noise level, side by side

    manifest = msgspec.json.decode((out / "simulation.json").read_bytes())
    assert manifest["seed"] == 3 and manifest["episodes_per_cell"] == 160 and manifest["episodes"] == 1920
    assert manifest["grid"]["noise"] == "argallab-2020" and manifest["grid"]["turns"] == [1]


def test_reruns_are_byte_identical_across_jobs_and_from_the_manifest(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = [*TINY, "--episodes-per-cell", "2600"]  # two chunks per noise cell
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    assert run([*argv, "--jobs", "1", "--out", str(a)], capsys)[0] == 0
    assert run([*argv, "--jobs", "2", "--out", str(b)], capsys)[0] == 0
    assert (
        run(["simulate", "--grid", str(a / "simulation.json"), "--episodes-per-cell", "2600", "--jobs", "2", "--out", str(c)], capsys)[0]
        == 0
    )
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert len(files) > 8
    for other in (b, c):
        assert sorted(p.relative_to(other) for p in other.rglob("*") if p.is_file()) == files
        for f in files:
            assert (a / f).read_bytes() == (other / f).read_bytes(), f


def test_an_earlier_run_is_not_overwritten_without_force(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = [*TINY, "--episodes-per-cell", "20", "--jobs", "1", "--no-figure", "--out", str(tmp_path)]
    (tmp_path / "notes.txt").write_text("mine")
    assert run(argv, capsys)[0] == 0
    assert not (tmp_path / "figure5.png").exists()
    code, _, err = run(argv, capsys)
    assert code == 1 and err.startswith("teleassist: error: ") and "--force" in err and err.count("\n") == 1
    code, _, _ = run([*argv, "--force", "--seed", "1"], capsys)
    assert code == 0 and (tmp_path / "notes.txt").read_text() == "mine"
    assert set(pl.read_parquet(tmp_path / "episodes" / "*.parquet")["seed"].unique()) == {1}


@pytest.mark.parametrize(
    ("extra", "message", "exit_code"),
    [
        (["--noise-ui", "0.1,2"], "every noise_ui_a level must be in [0, 1]", 2),
        (["--noise", "gauss"], "unknown noise definition 'gauss'", 2),
        (["--assistance", "none,oracle"], "no assistance policy 'oracle'", 1),
        (["--episodes-per-cell", "0"], "episodes per cell must be >= 1", 2),
        (["--seed", "-1"], "seed must be in 0", 2),
        (["--jobs", "0"], "--jobs must be >= 1", 2),
        (["--noise-um", "a,b"], "--noise-um must be a comma-separated list", 2),
        (["--grid", "/nonexistent/grid.toml"], "not allowed with argument --preset", 2),
    ],
)
def test_bad_arguments_are_one_line_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], message: str, exit_code: int
) -> None:
    code, _, err = run([*TINY, "--out", str(tmp_path / "x"), *extra], capsys)
    assert code == exit_code and message in err and err.count("\n") == 1, err
    assert not (tmp_path / "x" / "episodes").exists()


def test_the_progress_bar_draws_on_a_terminal_only() -> None:
    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    tty = Terminal()
    with ProgressBar(300, label="simulate", unit="episodes", stream=tty) as bar:
        for _ in range(3):
            bar(100)
    text = tty.getvalue()
    assert text.startswith("\rsimulate [") and "300/300 episodes" in text and "100%" in text and text.endswith("\n")
    pipe = io.StringIO()
    with ProgressBar(300, stream=pipe) as bar:
        bar(300)
    assert pipe.getvalue() == ""
