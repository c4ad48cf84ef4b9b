"""SIGINT and SIGTERM as a stop request, made safely.

A Python signal handler runs in the main thread between two bytecodes, and
that may be while the thread holds a lock: a tick loop's
``threading.Event.wait(timeout)`` holds the event's own lock for a few
bytecodes every time it returns. A handler that sets that event then waits
for a lock its own thread holds, forever, and the process hangs at the very
stop it was asked for. So the handler only starts a thread, which makes the
request as soon as the main thread lets go of the lock.
"""

from __future__ import annotations

import _thread
import signal
from collections.abc import Callable

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def on_stop_signals(stop: Callable[[], None]) -> None:
    """Call ``stop`` on SIGINT and SIGTERM, from a new thread (see the module); main thread only, as :func:`signal.signal` requires."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, lambda *_: _thread.start_new_thread(stop, ()))
