"""Errors of the model core, each a :class:`~teleassist.errors.TeleassistError` whose message names the file and the field."""

from __future__ import annotations

from teleassist.errors import TeleassistError


class ModelError(TeleassistError):
    """A user model file or value is malformed or inconsistent with its interface and task."""


class StoreError(TeleassistError):
    """The model store cannot find or write what was asked."""


class FitError(TeleassistError):
    """Calibration data cannot be fitted into a model (for example a row with no answered prompt)."""


class DataError(TeleassistError):
    """A recorded log or calibration recording does not have the expected format."""
