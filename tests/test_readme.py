"""The READMEs are tested: every relative link resolves and every `teleassist` command line parses.

A README that names a flag the tool no longer has, or a file that moved, is the
first thing a newcomer trips over; these tests keep the documents honest as the
code changes.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from teleassist.cli import build_parser
from teleassist.errors import UsageError

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", ROOT / "deploy" / "README.md", ROOT / "plugins" / "README.md"]
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")
FENCE = re.compile(r"^```[a-z]*\n(.*?)^```", re.S | re.M)


def _relative_links(doc: Path) -> list[str]:
    return [t for t in LINK.findall(doc.read_text(encoding="utf-8")) if "://" not in t and not t.startswith("mailto:")]


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(doc: Path) -> None:
    links = _relative_links(doc)
    missing = [t for t in links if not (doc.parent / t).exists()]
    assert not missing, f"{doc.relative_to(ROOT)} links to missing files: {missing}"


def _command_lines(doc: Path) -> list[str]:
    """`teleassist ...` lines of the shell blocks, comments stripped, continuations joined."""
    text = doc.read_text(encoding="utf-8")
    lines: list[str] = []
    for block in FENCE.findall(text):
        block = block.replace("\\\n", " ")
        for raw in block.splitlines():
            line = raw.split("  #", 1)[0].strip()
            line = re.sub(r"^(?:[A-Z_][A-Z0-9_]*=\S+\s+)+", "", line)  # leading VAR=value assignments
            if line.startswith("teleassist ") and "|" not in line and "..." not in line:
                lines.append(line)
    return lines


def test_the_readme_shows_the_two_commands_of_a_fresh_machine() -> None:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "make demo" in text and "make test" in text
    makefile = (ROOT / "Makefile").read_text(encoding="utf-8")
    assert re.search(r"^demo:", makefile, re.M) and re.search(r"^test:", makefile, re.M)


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_teleassist_command_line_parses(doc: Path) -> None:
    lines = _command_lines(doc)
    parser = build_parser()
    bad: list[str] = []
    for line in lines:
        argv = shlex.split(line)[1:]
        try:
            parser.parse_args(argv)
        except UsageError as exc:
            bad.append(f"{line}: {exc}")
        except SystemExit:  # --help and friends
            pass
    assert not bad, "\n".join(bad)
    if doc.name == "README.md" and doc.parent == ROOT:
        assert len(lines) >= 30, f"only {len(lines)} command lines found: the extraction is broken"
