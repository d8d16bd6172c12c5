"""What the α filter's tests and the array's state machine share: the 2 × 3 array, the
control period and limits, a pattern at its α limit (and when α peaks there), and the
reversal and acceleration count of a tile's setpoints."""

from __future__ import annotations

import functools
import math

import numpy as np

from coordinator.book import PatternBook
from tilenode.analysis.planner import link_lmin
from tilenode.core.arrayspec import ArraySpec, grid_tiles

SPEC = ArraySpec(tiles=grid_tiles(2, 3))  # D = 240 mm, L = 100 mm
DT = 0.01  # s
MAX_ACCEL = 40.0  # rad/s², ControlConfig.max_accel
DEADBAND = 1e-3  # rad/s: slower commanded motion has no direction


@functools.cache
def at_limit(preset: str) -> dict:
    """``preset`` with the largest feasible φ_max on SPEC (no margin): α reaches L once a
    period."""
    return {"preset": preset, "phi_max": PatternBook(SPEC, margin=0.0).planned_phi(preset)}


@functools.cache
def peak(preset: str, shift: float = 0.0) -> tuple[float, float]:
    """(array time of the largest α in a period, the period) of ``at_limit(preset)`` run
    ``shift`` s ahead (s)."""
    book = PatternBook(SPEC, margin=0.0)
    pattern = book.propose(ahead(preset, shift), 0.0).pattern
    res = link_lmin(pattern, book.links(0.0))
    return float(res.t_worst[int(res.lmin.argmax())]), res.period


def ahead(preset: str, shift: float) -> dict:
    """``at_limit(preset)`` running ``shift`` s ahead (its phases advanced)."""
    p = PatternBook(SPEC, margin=0.0).propose(at_limit(preset), 0.0).pattern
    return {**at_limit(preset), "ph_s": math.tau * p.f_s * shift,
            "ph_h": math.tau * p.f_h * shift}


def motion(setpoints: list[np.ndarray | None], dt: float = DT) -> tuple[int, float]:
    """(most reversals of one leg's commanded velocity in any 1 s, largest commanded
    acceleration in rad/s²) of one tile's setpoints, one per tick (None: held)."""
    worst_rev, worst_acc = 0, 0.0
    prev = v_prev = None
    signs = [0, 0, 0]
    times: list[list[float]] = [[], [], []]
    for i, s in enumerate(setpoints):
        if s is None:
            prev = v_prev = None
            continue
        if prev is not None:
            v = (s - prev) / dt
            if v_prev is not None:
                worst_acc = max(worst_acc, float(np.max(np.abs(v - v_prev))) / dt)
            for leg in range(3):
                if abs(v[leg]) <= DEADBAND:
                    continue
                sign = 1 if v[leg] > 0 else -1
                if signs[leg] and sign != signs[leg]:
                    times[leg].append(i * dt)
                    worst_rev = max(worst_rev, sum(1 for x in times[leg] if x > i * dt - 1.0))
                signs[leg] = sign
            v_prev = v
        prev = s
    return worst_rev, worst_acc
