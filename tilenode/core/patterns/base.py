"""What every pattern kind shares: the phase index, common periods, parameter specs."""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tilenode.errors import ParamError

Array = NDArray[np.float64]

TWO_PI = 2.0 * math.pi
#: Longest common period (s) searched for; incommensurate frequencies are capped here.
MAX_PERIOD = 120.0
#: Largest tilt (rad) a pattern may ask for: the legs' upper limit.
THETA_MAX = 7 * math.pi / 18


def phase_index(index: tuple[int, int] | ArrayLike, delta: float) -> float | Array:
    """Phase index k of grid index (i, j) for travel direction Δ (rad).

    ``k = i·cos Δ + j·sin Δ``, snapped to the nearest integer when within 1e-9.
    """
    ij = np.asarray(index, dtype=float)
    k = ij[..., 0] * math.cos(delta) + ij[..., 1] * math.sin(delta)
    snapped = np.round(k)
    k = np.where(np.abs(k - snapped) < 1e-9, snapped, k)
    return float(k) if np.ndim(k) == 0 else k


def common_period(freqs: list[float], cap: float = MAX_PERIOD) -> float:
    """Shortest time (s) after which every oscillation with the given frequencies (Hz) repeats.

    Zero frequencies are ignored. Frequencies are treated as rationals
    (denominator ≤ 1000); when the common period exceeds ``cap``, or a positive
    frequency rounds to zero (below 0.5 mHz), the cap is returned.
    """
    fr = [Fraction(f).limit_denominator(1000) for f in freqs if f > 0]
    if any(f == 0 for f in fr):  # below 0.5 mHz: slower than any cap we use
        return cap
    if not fr:
        return 1.0
    # lcm of periods 1/f = 1 / gcd(f) for rationals: gcd(a/b, c/d) = gcd(a, c) / lcm(b, d)
    num = 0
    den = 1
    for f in fr:
        num = math.gcd(num, f.numerator)
        den = math.lcm(den, f.denominator)
    period = den / num
    return min(period, cap)


@dataclass(frozen=True)
class Spec:
    """The allowed range of one pattern parameter, and its unit."""

    lo: float
    hi: float
    unit: str
    lo_open: bool = False

    def check(self, name: str, value: Any) -> float:
        """``value`` as a float, or :class:`ParamError` naming ``name`` and the range."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParamError(name, value, self.describe(name), "must be a number")
        try:
            v = float(value)
        except OverflowError:  # an int beyond the float range
            v = math.inf
        if not math.isfinite(v):
            raise ParamError(name, value, self.describe(name), "must be finite")
        if v < self.lo or v > self.hi or (self.lo_open and v == self.lo):
            raise ParamError(name, value, self.describe(name))
        return v

    def describe(self, name: str) -> str:
        op = "<" if self.lo_open else "<="
        return f"{self.lo:g} {op} {name} <= {self.hi:g} {self.unit}"
