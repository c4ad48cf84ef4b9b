"""One event at a time: the token a node's readers and its own thread take before they hand the service an event."""

from __future__ import annotations

import queue


class Turn(queue.SimpleQueue):  # type: ignore[type-arg]
    """Holds one token: whoever hands the service an event takes it first and gives it back after.

    A lock in all but its calls, which run on every event: SimpleQueue's get
    and put take their arguments by fast call, where ``Lock.acquire`` parses
    them as a tuple and keywords.
    """

    take = queue.SimpleQueue.get
    """Wait for the token and take it."""
    give = queue.SimpleQueue.put
    """Give the token back: ``give(None)``."""

    def __init__(self) -> None:
        super().__init__()
        self.put(None)
