"""The one-namespace layout: every Python package under the design card's folders is installed as teleassist.*."""

from __future__ import annotations

import importlib
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def _packages_on_disk() -> set[str]:
    found = set()
    for prefix, folder in PYPROJECT["tool"]["setuptools"]["package-dir"].items():
        base = ROOT / folder
        for init in base.rglob("__init__.py"):
            rel = init.parent.relative_to(base)
            if any(part.startswith(".") or part == "__pycache__" for part in rel.parts):
                continue
            found.add(".".join([prefix, *rel.parts]))
    return found


def test_every_package_on_disk_is_listed_in_pyproject() -> None:
    listed = set(PYPROJECT["tool"]["setuptools"]["packages"])
    assert _packages_on_disk() == listed


def test_every_listed_package_imports_from_the_source_tree() -> None:
    for name in PYPROJECT["tool"]["setuptools"]["packages"]:
        module = importlib.import_module(name)
        assert Path(module.__file__).resolve().is_relative_to(ROOT), name


def test_no_generic_top_level_import_names(tmp_path: Path) -> None:
    """Run outside the checkout so the current directory cannot put the folders on sys.path."""
    code = "import importlib.util, sys; sys.exit(any(importlib.util.find_spec(n) for n in ('schemas', 'services', 'plugins', 'analysis')))"
    assert subprocess.run([sys.executable, "-c", code], cwd=tmp_path).returncode == 0
