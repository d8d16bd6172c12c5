"""Puts of a process's agents, held so that they travel together (see :class:`HeldPuts`)."""

from __future__ import annotations

import math
from collections.abc import Callable


class HeldPuts:
    """Puts of the agents of one process, held until the oldest has waited ``hold`` s (or
    the owner flushes them earlier) and then put one after another.

    A put made alone wakes Zenoh's send thread, then the router's receiving and sending
    threads and every subscriber's, once per message; puts made together share those
    wake-ups and travel in one batch. On this 2-core VM a 109-byte put costs the process
    30-31 µs in a burst of ten and 87-114 µs alone after a sleep
    (``bench/bench_zenoh_put.py``). The loop of a group holds its states this way
    (a state carries its own time stamps, so a few ms more on its way change nothing a
    tile relies on) and, for a shorter time, its links to other processes.
    """

    def __init__(self, clock: Callable[[], float], hold: float) -> None:
        """``clock``: the process's monotonic clock (s), not an agent's, which fault
        injection may skew; ``hold`` in s."""
        self.clock, self.hold = clock, hold
        self._held: list[tuple[Callable[[bytes], None], bytes]] = []
        self._since = math.inf

    def __len__(self) -> int:
        return len(self._held)

    def add(self, put: Callable[[bytes], None], payload: bytes) -> None:
        """Hold one put (``put(payload)`` later)."""
        if not self._held:
            self._since = self.clock()
        self._held.append((put, payload))

    def due(self) -> bool:
        """True once the oldest held put has waited ``hold`` s."""
        return self.clock() - self._since >= self.hold

    def flush(self) -> None:
        """Put everything held, in the order it was added."""
        held, self._held, self._since = self._held, [], math.inf
        for put, payload in held:
            put(payload)
