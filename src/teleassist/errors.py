"""Typed errors raised by the core; only the CLI turns them into messages and exit codes."""

from __future__ import annotations


class TeleassistError(Exception):
    """A failure the user can act on; its message is one sentence that says what and where."""

    exit_code: int = 1


class UsageError(TeleassistError):
    """The command line or a configuration value is wrong."""

    exit_code = 2

    def __init__(self, message: str, *, prog: str | None = None) -> None:
        super().__init__(message)
        self.prog = prog


class ConfigError(UsageError):
    """A configuration file, environment variable or flag does not validate."""


class PluginError(TeleassistError):
    """A plugin could not be found, loaded or validated; the message names the plugin."""


class LakeError(TeleassistError):
    """A lake folder or file is missing, locked by another writer, or damaged; the message names it."""
