"""Array-time estimation from the coordinator's clock messages. Pure, no clocks inside.

Each clock message carries the coordinator's array time ``t`` at sending;
the agent notes its own monotonic receive time ``m``. ``t − m`` equals the
true offset minus the (non-negative) delivery delay, so the largest value
over a sliding window is the estimate least affected by delay. The offset
actually applied is slewed towards the estimate at a bounded rate, so a
correction never appears as a phase step; a disagreement larger than
``step_limit`` is reported (the agent holds) instead of being applied.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass


@dataclass(frozen=True)
class ClockConfig:
    """Window (number of messages), slew rate (s of offset per s) and step limit (s)."""

    window: int = 40
    slew: float = 0.005
    step_limit: float = 0.25
    timeout: float = 0.3


class ClockSync:
    """Offset estimator: ``array_time = local_monotonic + offset``."""

    def __init__(self, config: ClockConfig | None = None) -> None:
        self.config = config or ClockConfig()
        self._samples: collections.deque[tuple[float, float]] = collections.deque(
            maxlen=self.config.window
        )
        self.offset: float | None = None
        self._last_update: float | None = None
        self.last_message: float | None = None
        self.epoch: int | None = None
        self.jumps = 0
        self._disagree = 0

    @property
    def synced(self) -> bool:
        return self.offset is not None

    def observe(self, array_time: float, received: float, epoch: int | None = None) -> bool:
        """Add one clock message; returns False if it disagrees by more than the step limit.

        A new ``epoch`` (a restarted coordinator) resets the estimate.
        """
        if epoch is not None and epoch != self.epoch:
            self._samples.clear()
            self.epoch = epoch
            if self.offset is not None and abs((array_time - received) - self.offset) > \
                    self.config.step_limit:
                self.jumps += 1
                self.offset = None
        self.last_message = received
        raw = array_time - received
        if self.offset is not None and abs(raw - self.offset) > self.config.step_limit:
            # one late message is only delay; a jump shows in several messages in a row
            self._disagree += 1
            if self._disagree < 3:
                return True
            self.jumps += 1
            self._disagree = 0
            return False
        self._disagree = 0
        self._samples.append((received, raw))
        if self.offset is None:
            self.offset = max(r for _, r in self._samples)
            self._last_update = received
        return True

    def estimate(self) -> float | None:
        """Current window estimate (s): the max of t − m over the window."""
        return max((r for _, r in self._samples), default=None)

    def advance(self, now: float) -> float | None:
        """Slew the applied offset towards the estimate up to ``now``; returns the offset."""
        est = self.estimate()
        if self.offset is None or est is None:
            return self.offset
        dt = max(0.0, now - (self._last_update or now))
        self._last_update = now
        limit = self.config.slew * dt
        self.offset += max(-limit, min(limit, est - self.offset))
        return self.offset

    def uncertainty(self) -> float:
        """Spread (s) between the best and the median sample in the window."""
        vals = sorted(r for _, r in self._samples)
        if len(vals) < 2:
            return float("inf")
        return vals[-1] - vals[len(vals) // 2]

    def stale(self, now: float) -> bool:
        """True when no clock message arrived within ``timeout`` s."""
        return self.last_message is None or now - self.last_message > self.config.timeout

    def array_time(self, now: float) -> float | None:
        """Array time (s) at local monotonic ``now``, or None before the first message."""
        return None if self.offset is None else now + self.offset
