"""MuJoCo stepping: prescribed plates, a free object, recorded trajectory.

The caller gives a pattern; the plate joint targets for every step are
computed up front (vectorised). Each plate joint is driven by feed-forward
(inertia × target acceleration) plus a force-limited, critically damped PD
towards the target (see :class:`sim.objects.specs.WorldSpec`), so plates
follow the pattern closely and are held back only where the inextensible
strip is taut. ``mujoco`` is imported lazily (the ``objects`` extra).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from sim import mj
from sim.objects import drive
from sim.objects.model import MM, build_xml
from sim.objects.specs import DEFAULT_WORLD, ObjectSpec, WorldSpec
from tilenode.core.patterns import Pattern

Array = NDArray[np.float64]


@dataclass
class Trajectory:
    """Recorded run. Times s; positions mm (world: tile 0's base at x = 0)."""

    t: Array
    x: Array
    z: Array
    clearance: Array  # object centre height above the surface under it (mm)
    far_edge: Array  # x of the last plate's east edge (mm)
    stretch: Array  # worst strip closure gap (mm): strip length is L + stretch
    steps: int = 0
    info: dict[str, float] = field(default_factory=dict)


def _quat_y(angle: float) -> Array:
    return np.array([math.cos(angle / 2), 0.0, math.sin(angle / 2), 0.0])


class ArraySim:
    """A row of tiles with strips of length ``material`` mm at spacing ``spacing`` mm."""

    def __init__(self, obj: ObjectSpec, pattern: Pattern, spacing: float, material: float,
                 world: WorldSpec = DEFAULT_WORLD) -> None:
        mujoco = mj.load()
        self._mj = mujoco
        self.obj, self.pattern, self.world = obj, pattern, world
        self.spacing, self.material = float(spacing), float(material)
        self.model = mujoco.MjModel.from_xml_string(build_xml(obj, spacing, material, world))
        self.data = mujoco.MjData(self.model)
        m = self.model
        n = world.n_tiles
        jid = [[m.joint(f"{p}{k}").id for p in ("px", "pz", "pr")] for k in range(n)]
        self._qadr = np.array([[m.jnt_qposadr[j] for j in row] for row in jid]).ravel()
        self._vadr = np.array([[m.jnt_dofadr[j] for j in row] for row in jid]).ravel()
        self._oq = m.jnt_qposadr[m.joint("object").id]
        self._ov = m.jnt_dofadr[m.joint("object").id]
        self._obody = m.body("object").id
        self._plates = [m.body(f"plate{k}").id for k in range(n)]
        self._segs = world.segments(material)
        self._links = [[m.body(f"s{k}_{i}").id for i in range(self._segs)]
                       for k in range(n - 1)] if self._segs else []
        self._ends = [m.site(f"s{k}_end").id for k in range(n - 1)] if self._segs else []
        self._wests = [m.site(f"p{k + 1}_west").id for k in range(n - 1)] if self._segs else []

    def _targets(self, times: Array) -> tuple[Array, Array]:
        """Plate qpos (T, 3n) in SI, and the poses (T, n, 3)."""
        pose = drive.poses(self.pattern, times, self.world.n_tiles)
        j = drive.plate_joints(pose)
        j[..., :2] *= MM
        return j.reshape(len(times), -1), pose

    def _place(self, q0: Array, pose0: Array, offset: tuple[float, float]) -> None:
        d, w = self.data, self.world
        d.qpos[self._qadr] = q0
        east, west = drive.facing_edges(pose0[None], self.spacing, w.plate_edge)
        for k in range(w.n_tiles - 1 if self._segs else 0):
            ang = drive.strip_angles(east[0, k, [0, 2]], west[0, k, [0, 2]], self.material,
                                     self._segs, float(q0[3 * k + 2]))
            for i, a in enumerate(ang):
                d.qpos[self.model.jnt_qposadr[self.model.joint(f"h{k}_{i}").id]] = a
        self._start = self._object_start(q0, offset)
        d.qpos[self._oq:self._oq + 7] = self._start
        self._mj.mj_forward(self.model, self.data)

    def _object_start(self, q0: Array, offset: tuple[float, float]) -> Array:
        x0, z0, ang = q0[0], q0[1], q0[2]
        lift = (self.obj.rest_height + 0.2) * MM
        dx = offset[0] * MM
        px = x0 + dx * math.cos(ang) + lift * math.sin(ang)
        pz = z0 - dx * math.sin(ang) + lift * math.cos(ang)
        return np.concatenate([[px, offset[1] * MM, pz], _quat_y(ang)])

    def surface_z(self, x: float) -> float:
        """Height (mm) of the top surface (plates and strips) at world x (mm); −inf in a gap."""
        d, w = self.data, self.world
        pts = []
        for k in range(w.n_tiles):
            pos = d.xpos[self._plates[k]]
            rot = d.xmat[self._plates[k]].reshape(3, 3)
            half = w.plate_edge * MM / 2
            pts.append([pos - half * rot[:, 0], pos + half * rot[:, 0]])
        xs, zs = [], []
        for k in range(w.n_tiles):
            for p in pts[k]:
                xs.append(p[0])
                zs.append(p[2])
            if self._segs and k < w.n_tiles - 1:
                for b in self._links[k][1:]:
                    xs.append(d.xpos[b][0])
                    zs.append(d.xpos[b][2])
        xs_a, zs_a = np.array(xs) / MM, np.array(zs) / MM
        order = np.argsort(xs_a, kind="stable")
        xs_a, zs_a = xs_a[order], zs_a[order]
        if not self._segs:
            for k in range(w.n_tiles):
                lo, hi = sorted((pts[k][0][0] / MM, pts[k][1][0] / MM))
                if lo <= x <= hi:
                    return float(np.interp(x, [pts[k][0][0] / MM, pts[k][1][0] / MM],
                                           [pts[k][0][2] / MM, pts[k][1][2] / MM]))
            return -math.inf
        if x < xs_a[0] or x > xs_a[-1]:
            return -math.inf
        return float(np.interp(x, xs_a, zs_a))

    def _servo(self) -> tuple[Array, Array, Array, Array]:
        """Per plate dof: kp, kv, force limit, reflected inertia (SI)."""
        w, n = self.world, self.world.n_tiles
        kp = np.tile([w.tile_kp, w.tile_kp, w.tile_kp_rot], n)
        inertia = np.tile([w.plate_mass, w.plate_mass, w.plate_inertia], n)
        limit = np.tile([w.tile_force, w.tile_force, w.tile_torque], n)
        return kp, 2.0 * np.sqrt(kp * inertia), limit, inertia

    def run(self, duration: float, offset: tuple[float, float] = (0.0, 0.0),
            stop_on_pass: bool = True) -> Trajectory:
        """Settle, release the object at the centre of tile 0 (+ ``offset`` mm), run.

        Stops early (``stop_on_pass``) once the object passes the far edge
        or lies on the floor, and always when MuJoCo reports an unstable
        step (``info["unstable_at"]``, s; NaN when stable; the state after it
        is discarded).
        """
        mj, m, d, w = self._mj, self.model, self.data, self.world
        dt = m.opt.timestep
        steps = math.ceil(duration / dt)
        times = np.arange(steps + 3) * dt
        q, pose = self._targets(times)
        v = np.gradient(q, dt, axis=0)
        a = np.gradient(v, dt, axis=0)
        far = drive.far_edge_x(pose, self.spacing, w.plate_edge)
        kp, kv, limit, inertia = self._servo()
        qa, va = self._qadr, self._vadr
        level_pose = np.zeros_like(pose[0])
        level_pose[:, 2] = pose[0, 0, 2]
        level = drive.plate_joints(level_pose)
        level[:, :2] *= MM
        level = level.ravel()
        self._place(level, level_pose, offset)
        self._start = self._object_start(q[0], offset)

        def drive_to(qr: Array, vr: Array, ar: Array) -> None:
            fb = kp * (qr - d.qpos[qa]) + kv * (vr - d.qvel[va])
            d.qfrc_applied[va] = np.clip(fb, -limit, limit) + inertia * ar

        zero = np.zeros_like(q[0])
        n_settle = max(1, round(w.settle / dt))
        for i in range(n_settle):
            # from level tiles (always spannable) to the pattern's t = 0 pose
            s_ = min(1.0, i / (0.6 * n_settle))
            blend = s_ * s_ * (3 - 2 * s_)
            drive_to(level + (q[0] - level) * blend, zero, zero)
            d.qpos[self._oq:self._oq + 7] = self._start
            d.qvel[self._ov:self._ov + 6] = 0.0
            mj.mj_step(m, d)
        every = max(1, round(1.0 / (w.record_rate * dt)))
        rec: list[tuple[float, ...]] = []
        floor_z = self.obj.rest_height + 3.0
        lag = 0.0
        n = 0
        bad = mj.mjtWarning.mjWARN_BADQACC
        d.warning[bad].number = 0
        unstable = math.nan
        for n in range(steps + 1):
            if n % every == 0 or n == steps:
                row = self._record(n * dt, far[n])
                rec.append(row)
                err = np.abs(q[n] - d.qpos[qa]).reshape(-1, 3)
                lag = max(lag, float(np.max(np.hypot(err[:, 0], err[:, 1]))) / MM)
                fell = row[2] < floor_z and not math.isfinite(row[3])
                if d.warning[bad].number > 0:
                    unstable = n * dt
                    rec.pop()
                    break
                if stop_on_pass and (row[1] > row[4] or fell):
                    break
            drive_to(q[n], v[n], a[n])
            mj.mj_step(m, d)
        arr = np.array(rec)
        return Trajectory(arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3], arr[:, 4], arr[:, 5],
                          steps=n, info={"timestep": dt, "links": float(self._segs),
                                         "max_lag_mm": lag, "unstable_at": unstable})

    def _record(self, t: float, far: float) -> tuple[float, ...]:
        d = self.data
        x, _, z = d.xpos[self._obody] / MM
        stretch = 0.0
        for e, wst in zip(self._ends, self._wests, strict=True):
            stretch = max(stretch, float(np.linalg.norm(d.site_xpos[e] - d.site_xpos[wst])) / MM)
        return (t, float(x), float(z), float(z - self.surface_z(float(x))), float(far), stretch)
