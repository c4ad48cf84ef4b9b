"""A stop signal never deadlocks the process it stops."""

from __future__ import annotations

import subprocess
import sys
import textwrap

CHILD = textwrap.dedent(
    """
    import signal, threading
    from teleassist.bus.signals import on_stop_signals

    stop = threading.Event()
    on_stop_signals(stop.set)
    for sig in (signal.SIGTERM, signal.SIGINT):
        stop.clear()
        with stop._cond:  # what Event.wait(timeout) holds for a few bytecodes each time it returns
            signal.raise_signal(sig)  # the handler runs here, in this thread, with that lock held
        assert stop.wait(5.0), f"{sig.name} did not set the stop event"
    print("stopped twice")
    """
)


def test_a_stop_signal_while_the_main_thread_holds_the_stop_events_lock_still_stops() -> None:
    """Setting the event inside the handler would wait forever for the lock its own thread holds (the child would time out)."""
    done = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, timeout=30)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "stopped twice"
