"""SIGINT and SIGTERM as a stop request, made safely, and waits that cannot sleep through one.

A Python signal handler runs in the main thread between two bytecodes, and
that may be while the thread holds a lock: a tick loop's
``threading.Event.wait(timeout)`` holds the event's own lock for a few
bytecodes every time it returns. A handler that sets that event then waits
for a lock its own thread holds, forever, and the process hangs at the very
stop it was asked for. So the handler only starts a thread, which makes the
request as soon as the main thread lets go of the lock.

The kernel may also hand a process's signal to any of its threads (Zenoh's
own, a subscription reader), and then CPython's C-level handler only marks
it pending: the Python handler runs when the main thread next executes
bytecode. A main thread blocked in one unbounded ``Event.wait()`` never
does, and sleeps through SIGTERM until it is killed (a benchmark relay did,
in ``Event.wait``). :func:`wait` waits in slices so a pending stop is acted
on within :data:`SIGNAL_SLICE_S`.
"""

from __future__ import annotations

import _thread
import signal
import threading
import time
from collections.abc import Callable

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)

SIGNAL_SLICE_S = 0.1
"""The longest a main thread blocks at once in :func:`wait`: the delay of a stop whose signal another thread took."""


def on_stop_signals(stop: Callable[[], None]) -> None:
    """Call ``stop`` on SIGINT and SIGTERM, from a new thread (see the module); main thread only, as :func:`signal.signal` requires."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, lambda *_: _thread.start_new_thread(stop, ()))


def wait(event: threading.Event, timeout_s: float | None = None) -> bool:
    """``event.wait(timeout_s)`` for a main thread: never blocked longer than :data:`SIGNAL_SLICE_S` at once (see the module).

    Returns True once the event is set, False when ``timeout_s`` (None: no limit) passed first.
    """
    if timeout_s is not None and timeout_s <= SIGNAL_SLICE_S:
        return event.wait(timeout_s)  # a tick loop's wait: one call, as before
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    while True:
        left = SIGNAL_SLICE_S if deadline is None else min(SIGNAL_SLICE_S, deadline - time.monotonic())
        if left <= 0:
            return event.is_set()
        if event.wait(left):
            return True
