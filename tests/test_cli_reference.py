"""docs/cli.md is the parsers' own help: it fails when a verb or flag changes without the reference."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from teleassist.cli.reference import render

REFERENCE = Path(__file__).resolve().parents[1] / "docs" / "cli.md"


def test_cli_reference_matches_the_parsers() -> None:
    rendered = render()
    if os.environ.get("TELEASSIST_UPDATE_GOLDEN") == "1":
        REFERENCE.write_text(rendered, encoding="utf-8")
    if not REFERENCE.exists():
        pytest.fail(f"{REFERENCE} is missing: run `python -m teleassist.cli.reference > docs/cli.md`")
    assert REFERENCE.read_text(encoding="utf-8") == rendered, (
        "docs/cli.md drifted from the parsers: run `python -m teleassist.cli.reference > docs/cli.md`"
    )


def test_cli_reference_covers_every_builtin_verb_and_subverb() -> None:
    text = render()
    for verb in ("demo", "up", "run", "simulate", "analyze", "sql", "replay", "spy", "echo", "doctor", "router"):
        assert f"## `teleassist {verb}`" in text
    for sub in ("lake info", "lake doctor", "model fit", "model fit argallab-2020", "plugins new", "pool sql"):
        assert f"`teleassist {sub}`" in text
