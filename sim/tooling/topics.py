"""``sim echo`` and ``sim hz``: decoded messages and message rates per key.

:class:`RateWindow` is the pure part of ``hz`` (as ROS 2 ``topic hz``:
average rate over the window, min/max/std of the period between messages).
"""

from __future__ import annotations

import collections
import itertools
import json
import math
from dataclasses import dataclass
from typing import Any

from sim.tooling.recording import payload_to_json


@dataclass(frozen=True)
class Rate:
    """Rate of one key over a window: Hz and the period's min/max/std (s)."""

    key: str
    rate: float
    min: float
    max: float
    std: float
    count: int

    def line(self) -> str:
        return (f"{self.key}: average rate: {self.rate:.3f} Hz  min: {self.min:.4f} s  "
                f"max: {self.max:.4f} s  std dev: {self.std:.5f} s  window: {self.count}")


class RateWindow:
    """Receive times (s, monotonic) per key, keeping the last ``window`` s."""

    def __init__(self, window: float = 5.0) -> None:
        self.window = window
        self._times: dict[str, collections.deque[float]] = {}

    def add(self, key: str, t: float) -> None:
        q = self._times.setdefault(key, collections.deque())
        q.append(t)
        self._trim(q, t)

    def _trim(self, q: collections.deque[float], now: float) -> None:
        while q and q[0] < now - self.window:
            q.popleft()

    def rates(self, now: float) -> list[Rate]:
        """Statistics per key with at least two messages in the window, sorted by key."""
        out = []
        for key in sorted(self._times):
            q = self._times[key]
            self._trim(q, now)
            if len(q) < 2:
                continue
            ts = list(q)
            periods = [b - a for a, b in itertools.pairwise(ts)]
            mean = (ts[-1] - ts[0]) / len(periods)
            var = sum((p - mean) ** 2 for p in periods) / len(periods)
            out.append(Rate(key, 1.0 / mean if mean > 0 else math.inf, min(periods),
                            max(periods), math.sqrt(var), len(ts)))
        return out


def echo_line(key: str, payload: bytes, received_wall: float, with_key: bool = True) -> str:
    """One JSON line for a message: ``{"key", "time" (wall s), "value"}`` or the value alone."""
    value, _ = payload_to_json(payload)
    doc: Any = {"key": key, "time": round(received_wall, 6), "value": value} if with_key else value
    return json.dumps(doc, separators=(",", ":"), ensure_ascii=False)
