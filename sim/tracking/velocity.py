"""Velocity from successive positions: the least-squares slope over a short window."""

from __future__ import annotations

from collections import deque

import numpy as np

from tilenode.errors import ParamError


class Velocity:
    """Velocity (mm/s) of a tracked point: the slope of a straight line fitted to its
    positions of the last ``window`` s (a finite difference of the window's ends when it
    holds two). Samples further apart than ``gap`` s start a new track."""

    def __init__(self, window: float = 0.15, gap: float = 0.5) -> None:
        if not 0.01 <= window <= 5.0:
            raise ParamError("velocity-window", window, "0.01 <= window <= 5 s")
        self.window = window
        self.gap = max(gap, window)
        self._samples: deque[tuple[float, float, float]] = deque()

    def update(self, t: float, x: float, y: float) -> tuple[float, float]:
        """Add the position (x, y) mm at time ``t`` s; return (vx, vy) mm/s (0 until a
        second sample)."""
        s = self._samples
        if s and not 0 < t - s[-1][0] <= self.gap:
            s.clear()
        s.append((t, x, y))
        while len(s) > 2 and t - s[0][0] > self.window + 1e-9:
            s.popleft()
        if len(s) < 2:
            return (0.0, 0.0)
        a = np.array(s)
        dt = a[:, 0] - a[:, 0].mean()
        den = float(dt @ dt)
        return (float(dt @ a[:, 1] / den), float(dt @ a[:, 2] / den))

    def reset(self) -> None:
        """Forget the track (the object was lost)."""
        self._samples.clear()
