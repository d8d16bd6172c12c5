"""The states of a process's agents, put together (see :class:`Telemetry`)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable

#: s a state of a grouped agent may wait, so that the process's states travel together
HOLD = 0.02


class Telemetry:
    """State puts of the agents of one process, held until the oldest has waited
    ``hold`` s and then put one after another.

    A put made alone wakes Zenoh's send thread, then the router's receiving and sending
    threads and every subscriber's, once per message; puts made together share those wake-ups
    and travel in one batch. On this 2-core VM, ten 516-byte puts in a row cost 38 µs of CPU
    each (publisher, router and subscriber in one process), puts 100 µs apart 99 µs each.
    States are telemetry with their own time stamps, so a few ms more on their way change
    nothing a tile relies on; link messages are never held.
    """

    def __init__(self, clock: Callable[[], float] = time.monotonic, hold: float = HOLD) -> None:
        """``clock``: the process's monotonic clock (s), not an agent's, which fault
        injection may skew."""
        self.clock, self.hold = clock, hold
        self._held: list[tuple[Callable[[bytes], None], bytes]] = []
        self._since = math.inf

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
