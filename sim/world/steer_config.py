"""The steering's configuration (pure): the array's geometry, the patterns it uses and its
thresholds, for :mod:`sim.world.steer`; and what the geometry answers (a tile's centre,
whether a point is on the array, whether the tiles around a point can move an object)."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class SteerConfig:
    """Array geometry (mm), the patterns and the thresholds (mm, s)."""

    rows: int
    cols: int
    spacing: float = 240.0
    edge: float = 150.0
    roll_phi: float = 0.3265  # φ_max (rad) of the rolling pattern B (the paper's slack)
    slide_preset: str = "S100_240"
    hold_radius: float = 25.0
    leave_radius: float = 40.0
    axis_tol: float = 60.0
    centre_zone: float = 70.0  # on the goal tile (|error| on both axes): centre it
    settle_speed: float = 20.0  # mm/s: faster than this it settles on level tiles first
    lateral_tol: float = 25.0  # mm off the line of travel before it is centred first
    nudge_slide: float = 0.17  # rad: below the friction angle; the shaking lets it creep
    nudge_roll: float = 0.015  # rad: just above the rolling resistance
    shake_f: float = 5.0  # Hz of the centring shake (height oscillation)
    shake_h: float = 5.0  # mm
    stuck_time: float = 45.0
    stuck_progress: float = 30.0
    replan: float = 1.0  # s between two pattern changes
    pit_depth: float = 25.0  # mm: a rolling object's goal tile lowered, its neighbours raised
    catch_tilt: float = 0.12  # rad: the pit's tiles tilted up against the way it arrives
    catch_range: float = 165.0  # mm from the goal along the way it rolls: the last gap on
    # along a diagonal: only once over the goal plate (caught in the corner before it, its
    # ends on the two plates beside the path, it rolls back from the goal; 110 mm: 4 of 5)
    catch_range_diagonal: float = 60.0
    catch_speed: float = 60.0  # mm/s: faster than this on the goal tile, catch it again
    calm_time: float = 2.0  # s slower than settle_speed before a caught object is crept on
    creep_step: float = 0.01  # rad a replan: how fast the goal plate turns from the catch
    tile_timeout: float = 1.0  # s without a state from a tile: it is down

    def centre(self, index: tuple[int, int] | list[int]) -> tuple[float, float]:
        return (index[0] * self.spacing, index[1] * self.spacing)

    def contains(self, x: float, y: float) -> bool:
        """Whether (x, y) mm is on the array's footprint."""
        half = self.edge / 2
        return -half <= x <= (self.cols - 1) * self.spacing + half and \
            -half <= y <= (self.rows - 1) * self.spacing + half

    def blocked(self, tiles: dict[tuple[int, int], tuple[str, float]], x: float, y: float,
                now: float) -> str:
        """Why the tiles around (x, y) mm cannot move an object there at ``now`` (s): one
        of the nine around it down (no state for ``tile_timeout`` s) or not active; ""
        when they can. ``tiles`` holds each tile's (mode, s its state was heard)."""
        i0, j0 = round(x / self.spacing), round(y / self.spacing)
        near = [(i0 + di, j0 + dj) for di in (-1, 0, 1) for dj in (-1, 0, 1)
                if 0 <= i0 + di < self.cols and 0 <= j0 + dj < self.rows]
        down, holding = [], []
        for idx in near:
            mode, heard = tiles.get(idx, ("", -math.inf))
            if now - heard > self.tile_timeout:
                down.append(idx)
            elif mode != "active":
                holding.append((idx, mode))
        if down:
            return "tile " + ", ".join(f"({i},{j})" for i, j in down) + \
                " near the object is down" + (
                    "; " + ", ".join(f"({i},{j}) {m}" for (i, j), m in holding)
                    if holding else "")
        if holding:
            return ", ".join(f"tile ({i},{j}) in {m}" for (i, j), m in holding) + \
                " near the object"
        return ""
