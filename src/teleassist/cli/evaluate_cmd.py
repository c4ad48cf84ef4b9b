"""`teleassist evaluate ACTION`: the science measured against recorded data, one module per job (entry-point group ``teleassist.evaluate_commands``)."""

from __future__ import annotations

from teleassist.cli import command_group

GROUP = "teleassist.evaluate_commands"

COMMAND = command_group(
    GROUP, help="measure calibration, adaptation and intent inference on recorded data (see `teleassist evaluate --help`)"
)
