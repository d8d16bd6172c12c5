"""Stepping the world model: plate servo targets in, measured plates and objects out.

Poses are the tiles' (δ, φ, r) (rad, rad, mm) in each tile's base frame; positions out are
mm in the array frame. ``mujoco`` is imported lazily (the ``objects`` extra).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sim import mj
from sim.objects import drive
from sim.world.corners import CornerPatches
from sim.world.layout import WorldLayout
from sim.world.model import (
    MM,
    PLATE_JOINTS,
    SEGMENT,
    build_xml,
    segments,
    strip_name,
)
from tilenode.analysis import kinematics as kin

Array = NDArray[np.float64]


def pose_to_joints(pose: Array) -> Array:
    """Plate joint values (..., 6): slides (m, base frame) and Z-Y-X hinge angles (rad)
    of plates at ``pose`` (..., 3)."""
    centre = kin.plate_centre(pose) * MM
    rot = kin.plate_rotation(pose)
    out = np.empty((*centre.shape[:-1], 6))
    out[..., :3] = centre
    out[..., 3] = np.arctan2(rot[..., 1, 0], rot[..., 0, 0])
    out[..., 4] = np.arcsin(np.clip(-rot[..., 2, 0], -1.0, 1.0))
    out[..., 5] = np.arctan2(rot[..., 2, 1], rot[..., 2, 2])
    return out


def joints_to_pose(q: Array) -> Array:
    """Poses (..., 3) of plates with joint values ``q`` (..., 6): the tilt from the plate
    normal, r from the centre's distance to the base (what a tile's encoders would read
    if the plate were on its 3-dof manifold; the twist about the normal is dropped)."""
    a, b, c = q[..., 3], q[..., 4], q[..., 5]
    # third column of Rz(a)·Ry(b)·Rx(c): the plate normal
    nx = np.cos(a) * np.sin(b) * np.cos(c) + np.sin(a) * np.sin(c)
    ny = np.sin(a) * np.sin(b) * np.cos(c) - np.cos(a) * np.sin(c)
    nz = np.cos(b) * np.cos(c)
    out = np.empty((*q.shape[:-1], 3))
    tilt = np.hypot(nx, ny)
    out[..., 0] = np.where(tilt > 1e-12, np.arctan2(ny, nx), 0.0)
    out[..., 1] = np.arctan2(tilt, nz)
    out[..., 2] = np.linalg.norm(q[..., :3], axis=-1) / MM
    return out


@dataclass
class ObjectState:
    """One object: position (mm, array frame), orientation (w, x, y, z), linear velocity
    (mm/s)."""

    name: str
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float]
    vel: tuple[float, float, float]


class WorldSim:
    """The MuJoCo model of ``layout`` and its state. Tiles are rows in id order
    (:attr:`ids`)."""

    def __init__(self, layout: WorldLayout, timestep: float = 0.0025,
                 segment: float = SEGMENT, corners: bool = True) -> None:
        mujoco = mj.load()
        self._mj = mujoco
        self.layout = layout
        self.segment = segment
        self.model = m = mujoco.MjModel.from_xml_string(
            build_xml(layout, timestep, segment, corners=corners))
        self.data = mujoco.MjData(m)
        self.ids = sorted(layout.tiles)
        names = [[f"{j}{tid}" for j in PLATE_JOINTS] for tid in self.ids]
        self._qadr = np.array([[m.jnt_qposadr[m.joint(n).id] for n in row] for row in names])
        self._vadr = np.array([[m.jnt_dofadr[m.joint(n).id] for n in row] for row in names])
        self._act = np.array([[m.actuator(f"a_{n}").id for n in row] for row in names])
        self._kp = -m.actuator_biasprm[self._act, 1]
        self._kv = -m.actuator_biasprm[self._act, 2]
        self.n_links = segments(layout, segment)
        self.objects = [p.name for p in layout.objects]
        self._oq = [m.jnt_qposadr[m.joint(n).id] for n in self.objects]
        self._ov = [m.jnt_dofadr[m.joint(n).id] for n in self.objects]
        self._obody = [m.body(n).id for n in self.objects]
        self._closures = [(m.site(f"{strip_name(ids_a, ax)}_end{e}").id,
                           m.site(f"p{ids_b}_{'W' if ax == 'x' else 'S'}{e}").id)
                          for ids_a, ids_b, ax in self._link_ids() for e in (0, 1)] \
            if self.n_links else []
        self._q_target = np.zeros((len(self.ids), 6))
        self.corners = CornerPatches(layout, m, self.n_links, self._obody) \
            if self.n_links and corners else None

    def _link_ids(self) -> list[tuple[int, int, str]]:
        by_index = {idx: tid for tid, idx in self.layout.tiles.items()}
        return [(by_index[a], by_index[b], ax) for a, b, ax in self.layout.links()]

    @property
    def time(self) -> float:
        """Simulated time (s)."""
        return float(self.data.time)

    # ----- set-up -------------------------------------------------------
    def reset(self, poses: Array) -> None:
        """Plates at ``poses`` (n, 3), which must be level and equal (the tiles at rest):
        strips hang as a V between them; objects on their tiles' centres."""
        mj, m, d = self._mj, self.model, self.data
        mj.mj_resetData(m, d)
        q = pose_to_joints(np.asarray(poses, float))
        d.qpos[self._qadr] = q
        self._q_target = q.copy()
        self.drive(q, np.zeros_like(q))
        w = self.layout.world
        gap = self.layout.spacing - w.plate_edge
        if self.n_links:
            ang = drive.strip_angles(np.array([0.0, 0.0]), np.array([gap, 0.0]),
                                     self.layout.material, self.n_links, 0.0)
            for ta, _, ax in self._link_ids():
                for k, a in enumerate(ang):
                    d.qpos[m.jnt_qposadr[m.joint(f"{strip_name(ta, ax)}_b{k}").id]] = a
        by_index = {idx: row for row, idx in enumerate(self.layout.tiles[t] for t in self.ids)}
        for p, qa in zip(self.layout.objects, self._oq, strict=True):
            row = by_index[p.tile]
            bx, by = self.layout.base(p.tile)
            top = q[row, 2] / MM
            lift = p.spec.rest_height + 0.2
            d.qpos[qa:qa + 3] = np.array([bx + p.offset[0], by + p.offset[1], top + lift]) * MM
            d.qpos[qa + 3:qa + 7] = (math.cos(p.yaw / 2), 0.0, 0.0, math.sin(p.yaw / 2))
        mj.mj_forward(m, d)
        self.place_corners(force=True)

    def settle(self, duration: float = 0.5) -> None:
        """Let the strips settle for ``duration`` s with the objects held where they are
        (the V a strip starts in is not its rest shape); then release them at rest."""
        d = self.data
        held = [d.qpos[qa:qa + 7].copy() for qa in self._oq]
        for _ in range(max(1, round(duration / self.model.opt.timestep))):
            for qa, va, q in zip(self._oq, self._ov, held, strict=True):
                d.qpos[qa:qa + 7] = q
                d.qvel[va:va + 6] = 0.0
            self.step()
        self._mj.mj_forward(self.model, d)

    # ----- stepping -----------------------------------------------------
    def drive(self, q_target: Array, v_target: Array) -> None:
        """Servo targets: joint values (n, 6) and their rates (n, 6) (SI)."""
        self._q_target = q_target
        self.data.ctrl[self._act] = self._kp * q_target + self._kv * v_target

    def step(self, n: int = 1) -> None:
        """Advance ``n`` timesteps with the current servo targets."""
        self._mj.mj_step(self.model, self.data, nstep=n)
        self.place_corners()  # after the steps: the corners move as slowly as the strips

    def step_physics(self) -> None:
        """One timestep, the corner patches left where they are (see :meth:`step`)."""
        self._mj.mj_step(self.model, self.data)

    def place_corners(self, force: bool = False) -> None:
        """Shape the corner patches to the strips around them (see
        :meth:`sim.world.corners.CornerPatches.place`; skipped while no object is near a
        corner, unless ``force``)."""
        if self.corners is not None:
            self.corners.place(self.model, self.data, force)

    def corner_heights(self, c: int) -> Array:
        """Heights (mm, array frame) of corner patch ``c``'s grid, rows along y."""
        if self.corners is None:
            raise ValueError("this world has no corner patches")
        return self.corners.heights(self.model, self.data, c)

    def save_state(self) -> np.ndarray:
        """The full simulation state (to :meth:`restore_state` after an unstable step)."""
        mj = self._mj
        spec = mj.mjtState.mjSTATE_INTEGRATION
        out = np.empty(mj.mj_stateSize(self.model, spec))
        mj.mj_getState(self.model, self.data, out, spec)
        return out

    def restore_state(self, state: np.ndarray) -> None:
        """Back to a :meth:`save_state`; MuJoCo's warnings cleared."""
        mj = self._mj
        mj.mj_setState(self.model, self.data, state, mj.mjtState.mjSTATE_INTEGRATION)
        w = mj.mjtWarning
        for k in (w.mjWARN_BADQPOS, w.mjWARN_BADQVEL, w.mjWARN_BADQACC):
            self.data.warning[k].number = 0
        mj.mj_forward(self.model, self.data)

    @contextlib.contextmanager
    def timestep(self, dt: float) -> Iterator[None]:
        """Step with timestep ``dt`` s inside the block."""
        old = self.model.opt.timestep
        self.model.opt.timestep = dt
        try:
            yield
        finally:
            self.model.opt.timestep = old

    def unstable(self) -> bool:
        """True once MuJoCo reported a bad position, velocity or acceleration (it has then
        reset its data: the state is not the one stepped from)."""
        w = self._mj.mjtWarning
        return any(self.data.warning[k].number > 0
                   for k in (w.mjWARN_BADQPOS, w.mjWARN_BADQVEL, w.mjWARN_BADQACC))

    # ----- readings -----------------------------------------------------
    def plate_joints(self) -> Array:
        """Joint values (n, 6) of the plates (SI)."""
        return self.data.qpos[self._qadr].copy()

    def plate_poses(self) -> Array:
        """Measured poses (n, 3) of the plates (δ, φ, r)."""
        return joints_to_pose(self.plate_joints())

    def plate_lag(self) -> Array:
        """Distance (n,) mm between each plate centre and its servo target."""
        q = self.data.qpos[self._qadr]
        return np.linalg.norm(q[:, :3] - self._q_target[:, :3], axis=-1) / MM

    def objects_state(self) -> list[ObjectState]:
        """Every object's position, orientation and velocity."""
        d = self.data
        out = []
        for name, qa, va in zip(self.objects, self._oq, self._ov, strict=True):
            pos = d.qpos[qa:qa + 3] / MM
            quat = d.qpos[qa + 3:qa + 7]
            vel = d.qvel[va:va + 3] / MM
            out.append(ObjectState(name, (float(pos[0]), float(pos[1]), float(pos[2])),
                                   tuple(float(x) for x in quat),  # type: ignore[arg-type]
                                   (float(vel[0]), float(vel[1]), float(vel[2]))))
        return out

    def stretch(self) -> float:
        """Worst closure gap (mm) of the strips: each strip is L plus at most this long."""
        d = self.data
        if not self._closures:
            return 0.0
        a = d.site_xpos[[c[0] for c in self._closures]]
        b = d.site_xpos[[c[1] for c in self._closures]]
        return float(np.max(np.linalg.norm(a - b, axis=-1))) / MM
