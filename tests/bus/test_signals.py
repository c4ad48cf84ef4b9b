"""A stop signal never deadlocks the process it stops, nor goes unnoticed by it."""

from __future__ import annotations

import subprocess
import sys
import textwrap

from teleassist.bus import BusConfig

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

# The kernel may give a process's SIGTERM to any thread; here another thread takes it on purpose
# (after the code before it installed the handlers).
SIGNAL_ON_ANOTHER_THREAD = textwrap.dedent(
    """
    import signal, threading, time

    def take_the_signal():
        time.sleep(0.3)
        signal.pthread_kill(threading.get_ident(), signal.SIGTERM)  # CPython's C handler runs on this thread
        time.sleep(60)  # and this thread runs no more bytecode

    threading.Thread(target=take_the_signal, daemon=True).start()
    t0 = time.monotonic()
    """
)

WAIT = (
    textwrap.dedent(
        """
        import threading
        from teleassist.bus import signals
        stop = threading.Event()
        signals.on_stop_signals(stop.set)
        """
    )
    + SIGNAL_ON_ANOTHER_THREAD
    + "assert signals.wait(stop)\nprint(f'{time.monotonic() - t0:.3f}')\n"
)

RUN = textwrap.dedent(
    """
    import sys
    from teleassist.bus import BusConfig, Node
    node = Node(service="t", session="s", bus=BusConfig(rendezvous=sys.argv[1]))
    node.install_signal_handlers()
    with node:
    """
) + textwrap.indent(
    SIGNAL_ON_ANOTHER_THREAD + "node.run(lambda event: None)  # no ticks: only the stop ends this\nprint(f'{time.monotonic() - t0:.3f}')\n",
    "    ",
)


def _stop_delay_s(code: str, *args: str) -> float:
    """Run ``code`` in a child and return the seconds from its start to its stop; a child that sleeps through the signal times out."""
    done = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=20)
    assert done.returncode == 0, done.stderr
    return float(done.stdout.strip())


def test_a_stop_signal_while_the_main_thread_holds_the_stop_events_lock_still_stops() -> None:
    """Setting the event inside the handler would wait forever for the lock its own thread holds (the child would time out)."""
    done = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, timeout=30)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "stopped twice"


def test_a_stop_signal_taken_by_another_thread_ends_the_main_threads_wait() -> None:
    """A plain ``Event.wait()`` there sleeps until killed: its handler is pending, and the main thread runs no bytecode to run it."""
    assert 0.3 <= _stop_delay_s(WAIT) < 2.0


def test_a_node_without_ticks_stops_on_a_signal_another_thread_took(bus: BusConfig) -> None:
    """``run`` with no ``tick_s`` (a relay, a recorder) once hung in its wait 5 s after SIGTERM."""
    assert 0.3 <= _stop_delay_s(RUN, bus.rendezvous) < 3.0
