"""Tile geometry: the fixed mechanical parameters of one tile.

Conventions (used throughout the project):

* Base frame: origin O_B at the centre of the tile's base plate, x east,
  y north, z up. Lengths in millimetres, angles in radians.
* Legs: three origami legs of length ``leg_length`` (l = 130 mm), split equally
  by the central joint (a = l/2 = 65 mm). Leg i's base is at B_i = R·u_i with
  u_i = (cos Φ_i, sin Φ_i, 0), R = 44.01 mm, Φ = (π/3, π, 5π/3).
* Leg angle θ_i is the angle of the lower leg to the base plane, limited to
  0 ≤ θ_i ≤ 7π/18. The central joint is J_i = (R + a·cos θ_i)·u_i + a·sin θ_i·ẑ.
* End effector: a square plate of edge E_w = 150 mm whose corners sit at
  (±E_w/2, ±E_w/2, E_h) in the plate frame; E_h (not given in the paper)
  defaults to 0 mm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

from tilenode.errors import ParamError


@dataclass(frozen=True)
class TileGeometry:
    """Mechanical parameters of one tile (mm, rad)."""

    leg_length: float = 130.0
    base_radius: float = 44.01
    leg_azimuths: tuple[float, float, float] = (math.pi / 3, math.pi, 5 * math.pi / 3)
    theta_min: float = 0.0
    theta_max: float = 7 * math.pi / 18
    plate_edge: float = 150.0
    plate_height: float = 0.0

    def __post_init__(self) -> None:
        for name in ("leg_length", "base_radius", "plate_edge"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ParamError(name, v, f"{name} > 0 mm")
        if not math.isfinite(self.plate_height) or abs(self.plate_height) > 500:
            raise ParamError("plate_height", self.plate_height, "-500 <= E_h <= 500 mm")
        if not (0 <= self.theta_min < self.theta_max <= math.pi / 2):
            raise ParamError(
                "theta_max", self.theta_max, "0 <= theta_min < theta_max <= pi/2 rad"
            )

    def clamp_legs(self, theta: list[float]) -> list[float]:
        """Three leg angles (rad) clamped to [theta_min, theta_max], in plain floats (the
        per-tick path: ``np.clip`` costs more than the rest of a command); NaN passes
        through as with ``np.clip``. Angles already within the limits come back as
        ``theta`` itself (nearly every command: no new list)."""
        lo, hi = self.theta_min, self.theta_max
        a, b, c = theta
        if lo <= a <= hi and lo <= b <= hi and lo <= c <= hi:
            return theta
        return [lo if x < lo else hi if x > hi else x for x in theta]

    @cached_property
    def half_leg(self) -> float:
        """a = l/2, the length of the lower (and upper) leg segment in mm."""
        return self.leg_length / 2

    @cached_property
    def leg_units(self) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
        """(cos Φ_i, sin Φ_i) of the three leg azimuths (computed once: the kinematics ask
        every tick, and hashing the geometry to look them up cost more than using them)."""
        a0, a1, a2 = self.leg_azimuths
        return ((math.cos(a0), math.sin(a0)), (math.cos(a1), math.sin(a1)),
                (math.cos(a2), math.sin(a2)))


DEFAULT_GEOMETRY = TileGeometry()
