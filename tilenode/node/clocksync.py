"""Array-time estimation from the coordinator's clock messages. Pure, no clocks inside.

Each clock message carries the coordinator's array time ``t`` at sending;
the agent notes its own monotonic receive time ``m``. ``t − m`` equals the
true offset minus the (non-negative) delivery delay, so the largest value
over a sliding window is the estimate least affected by delay. The offset
actually applied is slewed towards the estimate at a bounded rate, so a
correction never appears as a phase step; messages ahead of the estimate by more
than ``step_limit`` are reported (the agent holds) instead of being applied, and
messages behind it by more were only delayed (array time never runs backwards
within an epoch): they are ignored.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass


@dataclass(frozen=True)
class ClockConfig:
    """Window (number of messages), slew rate (s of offset per s), step limit (s), clock
    timeout (s) and settling time (s)."""

    window: int = 40
    slew: float = 0.005
    step_limit: float = 0.25
    timeout: float = 0.3
    settle: float = 0.3  # s after the first message during which corrections apply at once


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
        self.late = 0  # messages more than step_limit late (delayed, ignored)
        self._disagree = 0
        self._settle_until = float("-inf")
        self._exchanges: collections.deque[tuple[float, float, float]] = collections.deque(
            maxlen=16)
        # bounds() depends only on the observations: kept until the next one (the agent asks
        # for it twice a tick, for the offset and for the published uncertainty)
        self._bounds: tuple[float | None, float | None] | None = None
        # its parts, kept across one-way messages (a few a second, each changing only the
        # window's maximum): the largest sample offset (None: rescan) and the exchanges'
        # (lower, upper) bounds (None: recompute, after an exchange)
        self._sample_max: float | None = None
        self._exchange_bounds: tuple[float | None, float | None] | None = None

    @property
    def synced(self) -> bool:
        return self.offset is not None

    def observe(self, array_time: float, received: float, epoch: int | None = None) -> bool:
        """Add one clock message; returns False when three in a row are ahead of the
        estimate by more than the step limit (a jump; messages that late are only delay).

        A new ``epoch`` (a restarted coordinator) resets the estimate.
        """
        self._bounds = None
        if epoch is not None and epoch != self.epoch:
            self._samples.clear()
            self._exchanges.clear()
            self._sample_max = None
            self._exchange_bounds = None
            self.epoch = epoch
            if self.offset is not None and abs((array_time - received) - self.offset) > \
                    self.config.step_limit:
                self.jumps += 1
                self.offset = None
        self.last_message = received
        raw = array_time - received
        if self.offset is not None and raw < self.offset - self.config.step_limit:
            # late, not a jump: within an epoch array time never runs backwards, so a message
            # that says it is earlier than we think was only delayed (e.g. queued during a
            # network outage and delivered in a burst); it bounds nothing we do not know
            self.late += 1
            return True
        if self.offset is not None and raw > self.offset + self.config.step_limit:
            # ahead of us: one may be a fluke; a jump shows in several messages in a row
            self._disagree += 1
            if self._disagree < 3:
                return True
            self.jumps += 1
            self._disagree = 0
            return False
        self._disagree = 0
        samples, smax = self._samples, self._sample_max
        if smax is not None:
            # the window's maximum stays known unless the sample leaving the window was it
            self._sample_max = None if len(samples) == samples.maxlen and \
                samples[0][1] >= smax else max(smax, raw)
        samples.append((received, raw))
        if self.offset is None:
            self.offset = max(r for _, r in self._samples)
            self._last_update = received
            self._settle_until = received + self.config.settle
        return True

    def observe_exchange(self, sent: float, array_time: float, received: float) -> None:
        """A timestamped round trip: request sent at local ``sent``, answered with the
        coordinator's ``array_time``, reply received at local ``received`` (s).

        Its offset estimate is ``array_time − (sent + received)/2`` with an error of at
        most half the round trip; the exchange with the shortest round trip wins.
        """
        self._bounds = None
        self._exchange_bounds = None
        rtt = received - sent
        if not (0.0 <= rtt < 1.0):
            return
        if self._exchanges and self._exchanges[-1][2] > received:
            self._exchanges.clear()  # our clock went backwards: start again
        self._exchanges.append((rtt, array_time - 0.5 * (sent + received), received))

    def _recent_exchanges(self) -> list[tuple[float, float, float]]:
        if not self._exchanges:
            return []
        newest = self._exchanges[-1][2]
        return [e for e in self._exchanges if newest - e[2] < 4.0]

    def bounds(self) -> tuple[float | None, float | None]:
        """(lower, upper) bounds (s) on the true offset from every recent message.

        A one-way message sent at array time t and received at m proves
        offset ≥ t − m; an exchange (sent s, answered t, received m) proves
        t − m ≤ offset ≤ t − s.
        """
        if self._bounds is not None:
            return self._bounds
        smax = self._sample_max
        if smax is None and self._samples:
            smax = self._sample_max = max([r for _, r in self._samples])
        ex = self._exchange_bounds
        if ex is None:
            lows, ups = [], []
            for rtt, est, _ in self._recent_exchanges():
                lows.append(est - 0.5 * rtt)
                ups.append(est + 0.5 * rtt)
            ex = self._exchange_bounds = (max(lows) if lows else None), \
                (min(ups) if ups else None)
        ex_low, up = ex
        # the offsets are finite (the messages' times are): the maximum of the union is the
        # maximum of the parts' maxima
        low = smax if ex_low is None else ex_low if smax is None else max(smax, ex_low)
        self._bounds = low, up
        return self._bounds

    def estimate(self) -> float | None:
        """Current estimate (s): the tightest lower bound (messages are never early, and the
        least-delayed one is nearly undelayed), kept below the exchanges' upper bound."""
        low, up = self.bounds()
        if low is None:
            return up
        return low if up is None else min(low, up)

    def advance(self, now: float) -> float | None:
        """Slew the applied offset towards the estimate up to ``now``; returns the offset."""
        est = self.estimate()
        if self.offset is None or est is None:
            return self.offset
        dt = max(0.0, now - (self._last_update or now))
        self._last_update = now
        if now < self._settle_until:  # just synced, not yet moving: take the estimate as is
            self.offset = est
            return self.offset
        limit = self.config.slew * dt
        self.offset += max(-limit, min(limit, est - self.offset))
        return self.offset

    def uncertainty(self) -> float:
        """Width (s) of the interval the offset is known to lie in (inf without exchanges)."""
        low, up = self.bounds()
        if low is None or up is None:
            return float("inf")
        return max(0.0, up - low)

    def settled(self, now: float) -> bool:
        """True once the first estimate has had its settling time (safe to start moving)."""
        return self.offset is not None and now >= self._settle_until

    def stale(self, now: float, since: float = float("-inf")) -> bool:
        """True when no clock message arrived within ``timeout`` s, counting silence only
        from local time ``since`` (s) on: a listener that was itself stalled until then
        heard nothing and proves nothing about the coordinator."""
        if self.last_message is None:
            return True
        return now - max(self.last_message, since) > self.config.timeout

    def array_time(self, now: float) -> float | None:
        """Array time (s) at local monotonic ``now``, or None before the first message."""
        return None if self.offset is None else now + self.offset
