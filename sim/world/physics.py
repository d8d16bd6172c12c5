"""Stepping the world model: plate servo targets in, measured plates and objects out.

Poses are the tiles' (δ, φ, r) (rad, rad, mm) in each tile's base frame; positions out are
mm in the array frame. ``mujoco`` is imported lazily (the ``objects`` extra).
"""

from __future__ import annotations

import contextlib
import itertools
import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sim.objects import drive
from sim.world.layout import WorldLayout
from sim.world.model import (
    CORNER_GRID,
    CORNER_RANGE,
    MM,
    PLATE_JOINTS,
    SEGMENT,
    build_xml,
    corner_half,
    corner_holds,
    corner_name,
    segments,
    strip_name,
)
from tilenode.analysis import kinematics as kin

Array = NDArray[np.float64]

#: Most (mm) a corner patch's middle is lifted to keep its diagonals within the material.
CORNER_LIFT = 60.0
#: Newton steps towards that lift.
LIFT_STEPS = 3
#: Margin (mm) around an object's geoms (their boxes in plan) within which the corner patches
#: are kept in shape (an object moves a few mm per tick).
CORNER_MARGIN = 40.0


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
        import mujoco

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
        # corner patches: mocap id, height field, and the four strip side edges around each
        self._corner_mocap = np.zeros(0, dtype=int)
        self._corner_sites = np.zeros((0, 4, self.n_links + 1), dtype=int)
        self._corner_hf: list[slice] = []
        if self.n_links and corners:
            mocap, sites = [], []
            for j in range(layout.rows - 1):
                for i in range(layout.cols - 1):
                    name = corner_name(i, j)
                    mocap.append(int(m.body_mocapid[m.body(name).id]))
                    sites.append([[m.site(n).id for n in edge]
                                  for edge in corner_holds(layout, i, j, self.n_links)])
                    hf = m.hfield(name).id
                    adr = int(m.hfield_adr[hf])
                    self._corner_hf.append(slice(adr, adr + CORNER_GRID * CORNER_GRID))
            self._corner_mocap = np.array(mocap, dtype=int)
            self._corner_sites = np.array(sites, dtype=int)
        # the height fields are declared one after another: one slice writes them all
        self._corner_hf_all = slice(self._corner_hf[0].start, self._corner_hf[-1].stop) \
            if self._corner_hf else slice(0, 0)
        assert all(a.stop == b.start for a, b in itertools.pairwise(self._corner_hf))
        g = np.linspace(0.0, 1.0, CORNER_GRID)
        self._corner_u = g  # 0 at the patch's west (south) side, 1 at its east (north)
        self._corner_grid = (g - 0.5) * 2 * corner_half(layout) * MM
        self._corner_rows = np.arange(4 * len(self._corner_hf))[:, None]
        # the material across a corner: L along each side, so L·√2 along a diagonal (per
        # plan length as between the plates' corners); a bump 0 on the border lifts the
        # middle until both diagonals fit (at most CORNER_LIFT)
        gap = layout.spacing - layout.edge
        half = corner_half(layout) * MM
        self._diag_step = math.sqrt(2) * 2 * half / (CORNER_GRID - 1)
        self._diag_material = math.sqrt(2) * 2 * half * layout.material / gap
        self._corner_bump = 16 * np.outer(g * (1 - g), g * (1 - g))  # 1 in the middle
        self._bump_step = np.diff(np.diag(self._corner_bump))
        # grid heights (G·G) → the steps along both diagonals (2·(G-1)), in one product
        n_g = CORNER_GRID
        self._diag_diff = np.zeros((n_g * n_g, 2 * (n_g - 1)))
        for e, cols in enumerate((np.arange(n_g), n_g - 1 - np.arange(n_g))):
            cells = np.arange(n_g) * n_g + cols
            for i in range(n_g - 1):
                self._diag_diff[cells[i + 1], e * (n_g - 1) + i] += 1.0
                self._diag_diff[cells[i], e * (n_g - 1) + i] -= 1.0
        # whether an object can touch a corner: any of its geoms' boxes (in plan) within
        # CORNER_MARGIN of the patch; far from every object a patch is not reshaped
        self._corner_xy = np.array([((i + 0.5) * layout.spacing * MM,
                                     (j + 0.5) * layout.spacing * MM)
                                    for j in range(layout.rows - 1)
                                    for i in range(layout.cols - 1)]).reshape(-1, 2)
        self._ogeoms = np.array([g for g in range(m.ngeom) if m.geom_bodyid[g] in
                                 set(self._obody)], dtype=int)
        self._ogeom_box = m.geom_aabb[self._ogeoms].copy()  # local centre, half sizes (m)
        self._corner_reach = (corner_half(layout) + CORNER_MARGIN) * MM
        # the coordinate each edge is sampled by: x for S and N, y for W and E
        self._corner_by_x = np.array([True, True, False, False])[None, :, None]
        # Coons weights: rows of the grid along y (v), columns along x (u)
        self._corner_uw = np.stack([1 - g, g])  # (2, G)
        self._corner_vw = self._corner_uw.T.copy()  # (G, 2)
        # the four corners' heights [v][u], each the mean of the two edge ends that meet
        # there: (0,0) S start & W start, (0,1) S end & E start, (1,0) N start & W end,
        # (1,1) N end & E end
        n = self.n_links
        self._cz_e1, self._cz_k1 = np.array([[0, 0], [1, 1]]), np.array([[0, n], [0, n]])
        self._cz_e2, self._cz_k2 = np.array([[2, 3], [2, 3]]), np.array([[0, 0], [n, n]])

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
        """Shape each corner patch as the Coons surface of the four strip side edges
        around it: heights blended from the south and north edges (by y) and the west and
        east ones (by x), less the bilinear blend of the four corners, so the patch meets
        every strip's side along its length and the plates' corners where they meet.

        Skipped (unless ``force``) while no object is within ``CORNER_MARGIN`` mm of any
        corner's reach: the patches are then reshaped before anything can touch them."""
        if not self._corner_hf:
            return
        d, m = self.data, self.model
        if not force and not self._near_corner():
            return  # no object near any corner: what they look like touches nothing
        p = d.site_xpos[self._corner_sites]  # (corners, 4 edges: S N W E, n + 1, 3)
        c = len(p)
        centre = p[:, :2, ::self.n_links, :2].mean(axis=(1, 2))  # of the plates' corners
        # each edge's heights at the grid points along it: S, N by x; W, E by y
        along = np.maximum.accumulate(
            np.where(self._corner_by_x, p[..., 0], p[..., 1]).reshape(4 * c, -1), axis=-1)
        zp = p[..., 2]
        zf = zp.reshape(4 * c, -1)
        q = np.clip(centre.repeat(2, axis=1).reshape(-1, 1) + self._corner_grid,
                    along[:, :1], along[:, -1:])  # (4c, G)
        k = (q[..., None] >= along[:, None, 1:-1]).sum(axis=-1)  # segment (4c, G)
        rows = self._corner_rows
        x0, x1 = along[rows, k], along[rows, k + 1]
        z0 = zf[rows, k]
        dx = x1 - x0
        t = (q - x0) / np.where(dx > 0, dx, 1.0)
        h = (z0 + t * (zf[rows, k + 1] - z0)).reshape(c, 4, -1)  # (c, 4, G)
        # Coons: (1-v)·S(u) + v·N(u) + (1-u)·W(v) + u·E(v) less the bilinear of the corners
        corners = (zp[:, self._cz_e1, self._cz_k1] + zp[:, self._cz_e2, self._cz_k2]) / 2
        uw, vw = self._corner_uw, self._corner_vw  # (2, G), (G, 2)
        z = vw @ (h[:, :2] - corners @ uw) + h[:, 2:].transpose(0, 2, 1) @ uw
        z += self._corner_lift(z)[:, None, None] * self._corner_bump
        low = z.min(axis=(1, 2))
        d.mocap_pos[self._corner_mocap] = np.column_stack([centre, low])
        m.hfield_data[self._corner_hf_all] = np.clip(
            (z - low[:, None, None]) * (1.0 / (CORNER_RANGE * MM)), 0.0, 1.0).ravel()

    def _corner_lift(self, z: Array) -> Array:
        """How far (m) to lift each patch's middle (by :attr:`_corner_bump`, 0 on its
        border) so that neither diagonal is longer than the material across the corner:
        the blend of four sagging edges sags deeper than an inextensible sheet can.

        A diagonal's length is convex in the lift, so Newton's steps from no lift approach
        the lift that makes it fit from below (``LIFT_STEPS``)."""
        dd = (z.reshape(len(z), -1) @ self._diag_diff).reshape(len(z), 2, -1)  # (c, 2, G-1)
        db = self._bump_step  # (G-1,)
        lift = np.zeros(dd.shape[:2])
        for _ in range(LIFT_STEPS):
            rise = dd + lift[..., None] * db
            seg = np.sqrt(self._diag_step ** 2 + rise * rise)
            over = seg.sum(-1) - self._diag_material
            slope = (rise * db / seg).sum(-1)
            curve = (self._diag_step ** 2 * db * db / seg ** 3).sum(-1)
            # never past the shortest a diagonal can be (where its ends are already too far
            # apart for the material): the lesser of the steps to the fit and to the least
            step = np.where((over > 0) & (slope < 0),
                            np.minimum(-over / np.minimum(slope, -1e-9), -slope / curve), 0.0)
            lift = np.minimum(lift + step, CORNER_LIFT * MM)
        # one lift for both diagonals: the one of theirs that leaves the lesser overlength
        # (a twisted corner cannot fit both)
        rise = dd[:, None] + lift[:, :, None, None] * db  # (c, candidate, diagonal, G-1)
        over = np.sqrt(self._diag_step ** 2 + rise * rise).sum(-1).max(-1)  # (c, candidate)
        return lift[np.arange(len(lift)), over.argmin(axis=1)]

    def _near_corner(self) -> bool:
        """Whether any object's geom box (in plan) comes within ``CORNER_MARGIN`` mm of a
        corner patch."""
        if not len(self._ogeoms):
            return False
        d = self.data
        rot = d.geom_xmat[self._ogeoms].reshape(-1, 3, 3)
        box = self._ogeom_box
        centre = d.geom_xpos[self._ogeoms, :2] + (rot[:, :2] @ box[:, :3, None])[..., 0]
        half = (np.abs(rot[:, :2]) @ box[:, 3:, None])[..., 0]
        gap = np.abs(centre[:, None] - self._corner_xy[None]) - half[:, None]
        return bool((gap < self._corner_reach).all(axis=-1).any())

    def corner_heights(self, c: int) -> Array:
        """Heights (mm, array frame) of corner patch ``c``'s grid, rows along y."""
        m, d = self.model, self.data
        low = d.mocap_pos[self._corner_mocap[c], 2]
        g = CORNER_GRID
        return (low + m.hfield_data[self._corner_hf[c]].reshape(g, g) * CORNER_RANGE * MM) / MM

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
