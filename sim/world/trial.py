"""Prescribed-motion trials in the world: the plates follow a pattern exactly (no tiles, no
network), as ``sim trial`` drives its 1D row, on any 2D layout and travel direction Δ.

The phase index of tile (i, j) is k = i·cos Δ + j·sin Δ, as the tiles compute it. Used
to check the world against the 1D model (same pattern, same pass time) and to show travel
along any axis without the runtime's own effects (arming ramp, blends, α guard).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sim.world.layout import WorldLayout
from sim.world.physics import WorldSim, pose_to_joints
from sim.world.tiles import REST
from tilenode.core.patterns import Pattern


@dataclass
class WorldTrial:
    """Outcome: ``passed_at`` (s) when the object's centre first passed the far edge of the
    last tile along Δ, or None; its path ``t`` (s), ``pos`` (mm) sampled at 20 Hz."""

    passed_at: float | None
    t: list[float] = field(default_factory=list)
    pos: list[tuple[float, float, float]] = field(default_factory=list)
    unstable: bool = False

    @property
    def end(self) -> tuple[float, float, float]:
        return self.pos[-1]


def phase_indices(layout: WorldLayout, ids: list[int], delta: float) -> np.ndarray:
    """k = i·cos Δ + j·sin Δ of each tile in ``ids`` order."""
    idx = np.array([layout.tiles[t] for t in ids], float)
    k = idx[:, 0] * math.cos(delta) + idx[:, 1] * math.sin(delta)
    return np.where(np.abs(k - np.round(k)) < 1e-9, np.round(k), k)


def run_prescribed(layout: WorldLayout, pattern: Pattern, duration: float = 20.0,
                   timestep: float = 0.0025, settle: float = 0.5) -> WorldTrial:
    """Run ``pattern`` (its Δ is the travel direction) on ``layout``'s first object.

    As the 1D trial: strips settle with the object held while the plates blend from level
    to the pattern's t = 0 poses; then the object is released and the pattern runs.
    """
    sim = WorldSim(layout, timestep)
    n = len(sim.ids)
    k = phase_indices(layout, sim.ids, float(pattern.delta))

    def poses(t: float) -> np.ndarray:
        return pattern.poses(np.full(n, t), k)

    level = np.tile(np.array(REST), (n, 1))
    sim.reset(level)
    q0, q1 = pose_to_joints(level), pose_to_joints(poses(0.0))
    steps = max(1, round(settle / timestep))
    held = [sim.data.qpos[a:a + 7].copy() for a in sim._oq]
    for s in range(steps):
        u = min(1.0, s / (0.6 * steps))
        sim.drive(q0 + (q1 - q0) * (u * u * (3 - 2 * u)), np.zeros_like(q0))
        for a, v, q in zip(sim._oq, sim._ov, held, strict=True):
            sim.data.qpos[a:a + 7] = q
            sim.data.qvel[v:v + 6] = 0.0
        sim.step()
    c, s_ = math.cos(float(pattern.delta)), math.sin(float(pattern.delta))
    far = float(k.max()) * layout.spacing + layout.edge / 2
    out = WorldTrial(None)
    q_prev = q1
    every = max(1, round(0.05 / timestep))
    for step in range(1, round(duration / timestep) + 1):
        t = step * timestep
        q = pose_to_joints(poses(t))
        sim.drive(q, (q - q_prev) / timestep)
        q_prev = q
        sim.step()
        o = sim.objects_state()[0]
        if step % every == 0:
            out.t.append(t)
            out.pos.append(o.pos)
        if sim.unstable():
            out.unstable = True
            break
        if o.pos[0] * c + o.pos[1] * s_ > far:
            out.passed_at = t
            out.t.append(t)
            out.pos.append(o.pos)
            break
    return out
