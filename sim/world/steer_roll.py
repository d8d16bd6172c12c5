"""Rolling objects (pure): which way a cylinder rolls, and the static "pit" patterns that
park it on its last tile.

A cylinder on a level plate is held only by its rolling resistance (0.2 mm on a 20 mm
radius: 0.01 rad), so it keeps most of the speed the rolling pattern gives it (up to
0.5 m/s) and crosses the goal tile, at an edge off the array, in the second a pattern
change takes to reach the plates. A level array is no better: its gaps are troughs (the
material sags about 20 mm), the only places a cylinder stops.

So for the last tile the array is set to a static shape (a sine pattern with no
frequency: every tile holds one pose), a *pit*: the goal tile's column (or row) lowered by
``pit_depth`` and its neighbours raised as much, so the material on either side of the
goal tile slopes down to it and a cylinder that arrives on it cannot roll back into the
gap or, when there is a neighbour beyond, on past it. Three tilts of the same pit:

* catch: every tile tilted up towards the way the object is going (``catch_tilt``), so it
  rolls down the last gap's material and stops against the goal tile's rising plate,
  in the corner at the plate's near edge, even at an edge of the array;
* stop: no tilt; the goal tile is level, walled on the side it came from;
* creep: every tile tilted ``nudge_roll`` (just above the rolling resistance) towards the
  goal's centre, so the object rolls there slowly. The tiles turn from the catch to it
  by ``creep_step`` a replan: turned at once, the flattening corner releases the object
  at over 100 mm/s, which a level plate does not stop.

Along Δ the pattern's phase index is k = i cos Δ + j sin Δ: tiles with the goal's k form
the bottom of the pit, the tiles one step before and after it on the path (k ± 1 along
an axis, k ± √2 along a diagonal) its walls. A cylinder lying across a diagonal rolls
along it: :func:`roll_heading` snaps its rolling line to a multiple of π/4.
"""

from __future__ import annotations

import math
from typing import Any

#: Height of the pit's middle (mm): the presets' r0.
PIT_R0 = 70.0
CATCH, STOP, CREEP = "catch", "stop", "creep"
#: The directions a rolling line is snapped to are multiples of this (rad).
QUARTER = math.pi / 4
#: A rolling line once chosen is kept while the object's axis is within this of it (rad).
LINE_KEEP = math.radians(30)


def pit_update(delta: float, k_goal: float, tilt: float, depth: float) -> dict[str, Any]:
    """The ``dms/pattern/set`` update of a static pit along ``delta`` (rad): tiles with
    phase index ``k_goal`` at r0 − ``depth`` (mm), the tiles one step before and after it
    along Δ (k_goal ± :func:`path_step`) at r0 + ``depth``, every tile tilted ``tilt`` rad
    (signed: > 0 down towards Δ)."""
    p_h = math.pi / path_step(delta)
    return {"kind": "sine", "delta": delta, "f_s": 0.0, "p_s": 0.0,
            "ph_s": math.copysign(math.pi / 2, tilt) if tilt else math.pi / 2,
            "phi_max": abs(tilt), "f_h": 0.0, "p_h": p_h, "h_max": depth,
            # sin(ph_h + k·p_h) = −1 at k = k_goal and +1 one step either side
            "ph_h": math.remainder(-math.pi / 2 - k_goal * p_h, 2 * math.pi),
            "r0": PIT_R0}


def path_step(delta: float) -> float:
    """The phase-index step (k = i cos Δ + j sin Δ) between neighbouring tiles on a path
    along ``delta`` (a multiple of π/4 rad): 1 along a grid axis, √2 along a diagonal
    (tile (i, j) to (i ± 1, j ± 1))."""
    return math.sqrt(2.0) if abs(math.sin(2.0 * delta)) > 0.5 else 1.0


def axis_errors(ex: float, ey: float, heading: float) -> tuple[float, float]:
    """The error (ex, ey) mm split into its part along ``heading`` (rad: the way a
    rolling object rolls, across its axis) and its part along the axis (towards
    heading + π/2)."""
    c, s = math.cos(heading), math.sin(heading)
    return ex * c + ey * s, -ex * s + ey * c


def roll_delta(heading: float, error: float) -> float:
    """Δ (rad, in (−π, π]) of a roll along the line ``heading`` towards a signed ``error``."""
    if error > 0:
        return heading
    return heading + math.pi if heading <= 0 else heading - math.pi


def phase_index(index: tuple[float, float], delta: float) -> float:
    """k = i cos Δ + j sin Δ, rounded when it is an integer."""
    k = index[0] * math.cos(delta) + index[1] * math.sin(delta)
    return float(round(k)) if abs(k - round(k)) < 1e-9 else k


def pit_intent(delta: float, k_goal: float, role: str, tilt: float) -> tuple:
    """The steering intent of a pit: ("pit", Δ rad, k of the goal, role, signed tilt rad)."""
    return ("pit", delta, k_goal, role, tilt)


def creep_tilt(error_along: float, nudge: float) -> float:
    """Signed tilt (rad, along the pit's Δ) that rolls the object towards its goal when the
    goal is ``error_along`` mm ahead along Δ."""
    return math.copysign(nudge, error_along)


def roll_axis(quat: list[float] | tuple[float, ...]) -> tuple[float, float]:
    """Horizontal unit direction (x, y) of a cylinder's axis (its body y axis)."""
    w, x, y, z = quat
    ax, ay = 2 * (x * y - w * z), 1 - 2 * (x * x + z * z)
    n = math.hypot(ax, ay)
    return (0.0, 1.0) if n < 1e-9 else (ax / n, ay / n)


def roll_heading(quat: list[float] | tuple[float, ...], keep: float | None = None) -> float:
    """The line (rad, in [0, π)) a cylinder with orientation ``quat`` rolls along: the
    direction across its axis, snapped to a grid axis or a diagonal (a multiple of π/4),
    the directions the array's patterns carry it along. ``keep``, the line chosen before,
    is kept while the direction is within :data:`LINE_KEEP` of it: a cylinder that yaws a
    little on the way is still rolled along its line."""
    ax, ay = roll_axis(quat)
    raw = math.atan2(-ax, ay)
    if keep is not None and abs(math.remainder(raw - keep, math.pi)) <= LINE_KEEP:
        return keep
    return (round(raw / QUARTER) % 4) * QUARTER


def heading_name(heading: float) -> str:
    """``x``, ``y`` or the diagonal a rolling line ``heading`` (rad, [0, π)) lies along."""
    return ("x", "the diagonal x = y", "y", "the diagonal x = -y")[round(heading / QUARTER) % 4]
