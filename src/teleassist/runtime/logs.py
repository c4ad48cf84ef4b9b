"""Structured logging: one logfmt line per event (``t=… level=… service=… msg="…" key=value``).

logfmt is greppable by humans and parsable by Loki/Vector without a schema;
extra fields come from ``log.info("...", extra={"fields": {...}})``.
"""

from __future__ import annotations

import logging
import sys
import time
from collections.abc import Iterable


def _quote(value: object) -> str:
    text = str(value)
    if text and not any(c in text for c in ' "=\n\t'):
        return text
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


class LogfmtFormatter(logging.Formatter):
    """``service`` names the process; in a process of several services (``stages``), a line of one of them names it."""

    def __init__(self, service: str, stages: Iterable[str] = ()) -> None:
        super().__init__()
        self.service = service
        self._stages = {f"teleassist.{s}": s for s in stages}

    def format(self, record: logging.LogRecord) -> str:
        t = time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(record.created)) + f".{int(record.msecs):03d}Z"
        service = self._stages.get(record.name, self.service)
        parts = [f"t={t}", f"level={record.levelname.lower()}", f"service={_quote(service)}", f"msg={_quote(record.getMessage())}"]
        for key, value in getattr(record, "fields", {}).items():
            parts.append(f"{key}={_quote(value)}")
        if record.exc_info:
            parts.append(f"exc={_quote(self.formatException(record.exc_info))}")
        return " ".join(parts)


def configure(service: str, level: str = "info", *, stages: Iterable[str] = ()) -> logging.Logger:
    """Route the ``teleassist`` loggers to stderr in logfmt; returns the service's logger (see :class:`LogfmtFormatter` for ``stages``)."""
    root = logging.getLogger("teleassist")
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(LogfmtFormatter(service, stages))
    root.handlers[:] = [handler]
    root.setLevel(level.upper())
    root.propagate = False
    return logging.getLogger(f"teleassist.{service}")
