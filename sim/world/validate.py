"""The world's strips against the validated 1D strip model of :mod:`sim.objects`.

Two tiles along x held at the same poses in both models (the 1D row of
:class:`sim.objects.physics.ArraySim`, and a 1 × 2 world): after settling, the strip's
sag (how far its lowest point hangs below the lower attachment edge, mm) and its tension
(the force the closure carries, N) are compared. Same α must give the same sag and
tension, within a stated tolerance (see ``docs/world.md`` and ``tests/test_world_model.py``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim import mj
from sim.objects import drive
from sim.objects.specs import DEFAULT_WORLD, OBJECTS, WorldSpec
from sim.world.layout import make_layout
from sim.world.model import MM, SEGMENT, strip_name
from tilenode.analysis import kinematics as kin
from tilenode.core.patterns import SinePattern


@dataclass(frozen=True)
class StripReading:
    """A settled strip: α of its plates (mm), sag (mm), tension (N), closure gap (mm)."""

    alpha: float
    sag: float
    tension: float
    stretch: float


def _closure_force(mj: Any, model: Any, data: Any, eq_names: list[str]) -> float:
    """|sum of the closure constraints' forces| (N)."""
    ids = {model.equality(n).id for n in eq_names}
    rows = [i for i in range(data.nefc)
            if data.efc_type[i] == mj.mjtConstraint.mjCNSTR_EQUALITY and data.efc_id[i] in ids]
    total = np.zeros(3)
    for eid in ids:
        mine = [i for i in rows if data.efc_id[i] == eid]
        total += np.asarray(data.efc_force[mine])
    return float(np.linalg.norm(total))


def _sag(points: np.ndarray, ends_z: tuple[float, float]) -> float:
    return float(min(ends_z) - points[:, 2].min()) / MM


def still_pattern(phi0: float, r_a: float, r_b: float) -> SinePattern:
    """A frozen sine pattern: tile 0 tilted by ``phi0`` rad about y (down towards +x when
    positive) at height ``r_a`` mm, tile 1 level at ``r_b`` mm (phase index k = tile)."""
    half = (r_a - r_b) / 2
    # tilt φ0·sin(π/2 + k·π/2): φ0, 0; height r0 ± |half|·sin(±π/2 + k·π): r_a, r_b
    return SinePattern(f_s=0.0, f_h=0.0, p_s=np.pi / 2, p_h=np.pi, ph_s=np.pi / 2,
                       ph_h=np.copysign(np.pi / 2, half), phi_max=phi0, h_max=abs(half),
                       r0=(r_a + r_b) / 2)


def _poses(pattern: SinePattern) -> np.ndarray:
    return drive.poses(pattern, np.zeros(1), 2)[0]


def reference_strip(pattern: SinePattern, spacing: float, material: float,
                    world: WorldSpec = DEFAULT_WORLD, settle: float = 1.5) -> StripReading:
    """The 1D model's strip between two tiles held at ``pattern``'s poses."""
    from sim.objects.physics import ArraySim

    mujoco = mj.load()

    spec = dataclasses.replace(world, n_tiles=2)
    sim = ArraySim(OBJECTS["disk"], pattern, spacing, material, spec)
    sim.run(settle, stop_on_pass=False)
    m, d = sim.model, sim.data
    n = spec.segments(material)
    pts = np.array([d.xpos[m.body(f"s0_{i}").id] for i in range(n)] +
                   [d.site_xpos[m.site("s0_end").id]])
    ends = (float(pts[0, 2]), float(pts[-1, 2]))
    poses = _poses(pattern)
    alpha = float(kin.alpha(poses[0], poses[1], (spacing, 0.0), world.plate_edge))
    gap = float(np.linalg.norm(d.site_xpos[m.site("s0_end").id] -
                               d.site_xpos[m.site("p1_west").id])) / MM
    return StripReading(alpha, _sag(pts, ends), _closure_force(mujoco, m, d, ["close0"]), gap)


def world_strip(pattern: SinePattern, spacing: float, material: float,
                timestep: float = 0.002, segment: float = SEGMENT,
                settle: float = 1.5) -> StripReading:
    """The world's x strip between the two tiles of a 1 × 2 array at ``pattern``'s poses."""
    from sim.world.physics import WorldSim, pose_to_joints

    mujoco = mj.load()

    layout = make_layout("1x2", spacing, material)
    sim = WorldSim(layout, timestep, segment)
    rest = np.array([[0.0, 0.0, 70.0]] * 2)
    sim.reset(rest)
    poses = _poses(pattern)
    steps = max(1, round(settle / timestep))
    q0, q1 = pose_to_joints(rest), pose_to_joints(poses)
    ramp = max(1, steps // 2)
    for k in range(steps):  # a smooth blend from rest to the poses, then hold
        s = min(1.0, k / ramp)
        s = s * s * (3 - 2 * s)
        sim.drive(q0 + (q1 - q0) * s, np.zeros_like(q0))
        sim.step()
    m, d = sim.model, sim.data
    name = strip_name(1, "x")
    n = sim.n_links
    pts = np.array([d.xpos[m.body(f"{name}_{i}").id] for i in range(n)] +
                   [0.5 * (d.site_xpos[m.site(f"{name}_end0").id] +
                           d.site_xpos[m.site(f"{name}_end1").id])])
    ends = (float(pts[0, 2]), float(pts[-1, 2]))
    alpha = float(kin.alpha(poses[0], poses[1], (spacing, 0.0), layout.edge))
    force = _closure_force(mujoco, m, d, [f"{name}_close0", f"{name}_close1"])
    return StripReading(alpha, _sag(pts, ends), force, sim.stretch())
