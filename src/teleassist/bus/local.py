"""In-process hand-off between the nodes of one process (the co-located profile): one Zenoh session, no encoding between them.

Nodes built on one :class:`Hub` share its Zenoh session. A message one of
them publishes still goes out on Zenoh, encoded, to every other process (the
logger, the study app, a spy), but a node of the same process that subscribes
to its key is handed the message object itself: no encoding, no decoding, no
network and, in the common case, no thread switch. The hub's typed publishers
send to remote destinations only, so no local node gets a message twice.

Each node keeps its rules. It sees one event at a time (its turn); every
message passes its subscription's checks (:meth:`Subscription.accept
<teleassist.bus.subscription.Subscription.accept>`: session, sequence,
counters, latency); a handler's failure is logged, never raised into the
publisher. A published message is queued for every local subscriber at once,
in the subscriber's :class:`Mailbox`, and only then delivered, on the
publishing thread, to each subscriber in turn (what a handler publishes is
delivered within its own call, so the chain adapter -> inference -> policy
-> simulator runs on the thread that read the raw sample). So each
publisher's messages reach a node in the order it published them, and every
subscriber has a message queued before anything another one publishes on it
(the policy its measured action before the inference result derived from
it), as separate processes see them.

Nobody waits for a turn while holding another: a node whose turn is taken
(it is busy, or it is the publisher itself, e.g. the simulator receiving its
own heartbeats) keeps the message queued for its own dispatcher thread,
which delivers once the turn is free. So nodes that publish to each other
cannot deadlock, as long as no handler waits for another node of the
process (a query to its queryable would wait for a turn the asking thread
may hold: the control stages ask none). A node with :data:`~teleassist.bus.node.CHANNEL_CAPACITY`
messages queued has fallen far behind (seconds of input at the control
rates): further messages to it are dropped and counted
(``teleassist_bus_local_dropped_total``) instead of holding up the publisher;
what it holds is past the freshness limit already, and a stalled node's
heartbeats stop, which stops the robot.

Every message a hub publisher hands over is a shallow copy of the one it put:
a stage that publishes an object again (the simulator re-sends its control
message) re-stamps its header, and a receiver that holds the first must not see it change.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections import deque
from collections.abc import Callable
from functools import partial
from typing import TYPE_CHECKING, Any

import zenoh

from teleassist.bus.config import BusConfig
from teleassist.bus.turn import Turn

if TYPE_CHECKING:
    from teleassist.bus.events import Event
    from teleassist.bus.subscription import Subscription


class Inlet:
    """One subscription of one node, where a route hands messages: the subscription's checks, then the node's mailbox."""

    __slots__ = ("mailbox", "pattern", "sub")

    def __init__(self, pattern: str, sub: Subscription, mailbox: Mailbox) -> None:
        self.pattern, self.sub, self.mailbox = pattern, sub, mailbox


Item = tuple[Inlet, str, Any]
"""``(inlet, key_expr, msg)``: one message on its way to one subscription."""


class Mailbox:
    """The messages handed to one node in-process that it has not seen yet, in the order they were published to it.

    A publisher appends (:meth:`Route.hand_off`: or drops and counts, when
    ``capacity`` messages wait already); whoever then holds the node's turn
    delivers what waits, oldest first (:meth:`pump`): the publishing thread
    when the turn is free, else the node's dispatcher thread once it is. So a
    publisher's messages reach the node in the order it published them,
    whichever thread delivers them. Nothing is delivered before ``start``
    (the node's loop began) or after ``stop``.
    """

    def __init__(self, turn: Turn, capacity: int, log: logging.Logger, dropped: Callable[[str], None]) -> None:
        self._turn = turn
        self._try_take = partial(turn.get, False)
        """Take the node's turn if it is free, else raise ``queue.Empty`` (a C call: this runs on every message)."""
        self._capacity = capacity
        self._log = log
        self._dropped = dropped
        """``dropped(key_expr)`` counts (and reports) one message the full mailbox dropped."""
        self._pending: deque[Item] = deque()
        self._wake: queue.SimpleQueue[None] = queue.SimpleQueue()
        self._handle: Callable[[Event], None] | None = None
        self._stopping = False
        self._thread: threading.Thread | None = None

    def pump(self) -> None:
        """Deliver what waits now if the node's turn is free, else wake the dispatcher to; never waits."""
        handle = self._handle
        if handle is None:
            return  # not started (its start delivers what waits) or stopped
        try:
            self._try_take()
        except queue.Empty:  # busy, or this thread holds it (the node published this itself)
            self._wake.put(None)
            return
        try:
            self._drain(handle)
        finally:
            self._turn.give(None)

    def _drain(self, handle: Callable[[Event], None]) -> None:
        """Every waiting message through its subscription's checks to the node's handler (the caller holds the turn)."""
        pending = self._pending
        while pending:
            inlet, key_expr, msg = pending.popleft()
            try:
                event = inlet.sub.accept(key_expr, msg, time.time_ns())
                if event is not None:
                    handle(event)
            except Exception:  # a failing check or handler must not reach the publisher
                self._log.exception("in-process delivery of a message on %s failed", key_expr)
            finally:
                msg = event = None

    def start(self, handle: Callable[[Event], None], name: str) -> None:
        """Begin delivering to ``handle`` (the node's loop started), what waits already first."""
        self._stopping = False
        self._thread = threading.Thread(target=self._dispatch, args=(handle,), name=f"local:{name}", daemon=True)
        self._thread.start()
        self._handle = handle
        self._wake.put(None)

    def stop(self) -> None:
        """Deliver what waits, then nothing more; returns once the dispatcher ended."""
        self._handle = None
        self._stopping = True
        self._wake.put(None)
        if self._thread is not None:
            self._thread.join(2.0)
            self._thread = None

    def _dispatch(self, handle: Callable[[Event], None]) -> None:
        take, give = self._turn.take, self._turn.give
        while True:
            self._wake.get()
            stopping = self._stopping
            if self._pending:
                take()
                try:
                    self._drain(handle)
                finally:
                    give(None)
            if stopping:
                return


class Route:
    """The local subscribers of one published key: what its publisher hands each message to (replaced whole, never changed in place)."""

    __slots__ = ("_hub", "inlets", "key_expr")

    def __init__(self, hub: Hub, key_expr: str, inlets: tuple[Inlet, ...]) -> None:
        self._hub, self.key_expr, self.inlets = hub, key_expr, inlets

    def hand_off(self, msg: Any) -> None:
        """Queue ``msg`` for every subscriber, then deliver to each whose turn is free (see the module)."""
        inlets, key_expr = self.inlets, self.key_expr
        for inlet in inlets:  # Mailbox.put, inline (a call per message and subscriber costs more than the append)
            mailbox = inlet.mailbox
            if len(mailbox._pending) < mailbox._capacity:
                mailbox._pending.append((inlet, key_expr, msg))
            else:
                mailbox._dropped(key_expr)
        for inlet in inlets:
            inlet.mailbox.pump()

    def forget(self) -> None:
        """Its publisher is undeclared: nothing more is routed here."""
        self._hub.forget(self)


class Hub:
    """The Zenoh session the nodes of one process share, and the routes between their publishers and subscriptions.

    Open it before the nodes, close it after them (a context manager).
    """

    def __init__(self, bus: BusConfig | None = None) -> None:
        self.bus = bus or BusConfig()
        self._zs: zenoh.Session | None = None
        self._lock = threading.Lock()
        self._inlets: list[Inlet] = []
        self._routes: list[Route] = []

    def open(self) -> Hub:
        self._zs = zenoh.open(self.bus.zenoh())
        return self

    def __enter__(self) -> Hub:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def session(self) -> zenoh.Session:
        if self._zs is None:
            raise RuntimeError("hub is not open")
        return self._zs

    def close(self) -> None:
        """Close the shared session (its nodes closed theirs first). Idempotent."""
        zs, self._zs = self._zs, None
        if zs is not None:
            zs.close()

    # --- routes ------------------------------------------------------------
    def route(self, key_expr: str) -> Route:
        """The route of a publisher on ``key_expr``: kept up to date as subscriptions come and go."""
        with self._lock:
            key = zenoh.KeyExpr(key_expr)
            r = Route(self, key_expr, tuple(i for i in self._inlets if key.intersects(i.pattern)))
            self._routes.append(r)
        return r

    def join(self, inlet: Inlet) -> None:
        """Add a subscription: every route of a key its pattern matches hands to it from now on."""
        with self._lock:
            self._inlets.append(inlet)
            pattern = zenoh.KeyExpr(inlet.pattern)
            for r in self._routes:
                if pattern.intersects(r.key_expr):
                    r.inlets = (*r.inlets, inlet)

    def leave(self, mailbox: Mailbox) -> None:
        """Remove every subscription of one node (it closes)."""
        with self._lock:
            self._inlets = [i for i in self._inlets if i.mailbox is not mailbox]
            for r in self._routes:
                r.inlets = tuple(i for i in r.inlets if i.mailbox is not mailbox)

    def forget(self, route: Route) -> None:
        """Drop a publisher's route (it is undeclared)."""
        with self._lock:
            self._routes = [r for r in self._routes if r is not route]
