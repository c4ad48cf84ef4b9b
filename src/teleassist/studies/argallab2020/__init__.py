"""The 2020 study (Gopinath, Nejati Javaremi, Argall): readers for its trial logs, models, calibration and trial configurations.

The formats are described in the fixture pack's README
(``../shared/fixtures/argallab-2020/README.md``). The pack is GPL-3.0 data
of another project: it is read in place, never copied into this repository.
"""

from __future__ import annotations

import os
from pathlib import Path

FIXTURES_ENV = "TELEASSIST_ARGALLAB_2020"


def fixture_pack() -> Path | None:
    """The fixture pack folder: ``$TELEASSIST_ARGALLAB_2020`` or ``../shared/fixtures/argallab-2020`` beside the checkout; None if absent."""
    env = os.environ.get(FIXTURES_ENV)
    candidates = [Path(env)] if env else []
    candidates.append(Path(__file__).resolve().parents[4] / ".." / "shared" / "fixtures" / "argallab-2020")
    for c in candidates:
        if (c / "README.md").is_file():
            return c.resolve()
    return None
