"""The corner patches of a world: where four tiles meet and no strip reaches, the sheet is
a kinematic height field (:func:`sim.world.model.corner_xml`) shaped every tick from the
four strips around it.

The shape: the Coons surface of the four strips' facing side edges (each sampled at every
joint between links), so it meets every strip's side along its length and the plates'
corners where they meet; then its middle is lifted, by a bump that is 0 on the border,
until neither diagonal is longer than the material across the corner (L·√2): the blend of
four sagging edges alone sags deeper than an inextensible sheet can. Far from every
object a patch is not reshaped (nothing touches it).

Units: metres inside (MuJoCo's), the constants in mm.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim.world.layout import WorldLayout
from sim.world.model import CORNER_GRID, CORNER_RANGE, MM, corner_half, corner_holds, corner_name

Array = NDArray[np.float64]

#: Most (mm) a corner patch's middle is lifted to keep its diagonals within the material.
CORNER_LIFT = 60.0
#: Newton steps towards that lift.
LIFT_STEPS = 3
#: Margin (mm) around an object's geoms (their boxes in plan) within which the corner
#: patches are kept in shape (an object moves a few mm per tick).
CORNER_MARGIN = 40.0


class CornerPatches:
    """The corner patches of ``layout``'s model ``m`` (strips of ``n_links`` links), and
    what shapes them; ``objects`` are the object bodies' ids (whose nearness wakes them)."""

    def __init__(self, layout: WorldLayout, m: Any, n_links: int, objects: list[int]) -> None:
        g_n = CORNER_GRID
        mocap, sites, centres, self._hf = [], [], [], []
        for j in range(layout.rows - 1):
            for i in range(layout.cols - 1):
                name = corner_name(i, j)
                centres.append(((i + 0.5) * layout.spacing * MM, (j + 0.5) * layout.spacing * MM))
                mocap.append(int(m.body_mocapid[m.body(name).id]))
                sites.append([[m.site(n).id for n in edge]
                              for edge in corner_holds(layout, i, j, n_links)])
                adr = int(m.hfield_adr[m.hfield(name).id])
                self._hf.append(slice(adr, adr + g_n * g_n))
        self.count = len(mocap)
        self._mocap = np.array(mocap, dtype=int)
        self._sites = np.array(sites, dtype=int).reshape(-1, 4, n_links + 1)
        self._n = n_links
        # the height fields are declared one after another: one slice writes them all
        assert all(a.stop == b.start for a, b in itertools.pairwise(self._hf))
        self._hf_all = slice(self._hf[0].start, self._hf[-1].stop) if self._hf else slice(0, 0)
        g = np.linspace(0.0, 1.0, g_n)  # 0 at a patch's west (south) side, 1 at its east
        half = corner_half(layout) * MM
        self._grid = (g - 0.5) * 2 * half
        self._rows = np.arange(4 * self.count)[:, None]
        # the coordinate each edge is sampled by: x for S and N, y for W and E
        self._by_x = np.array([True, True, False, False])[None, :, None]
        # Coons weights: rows of the grid along y (v), columns along x (u)
        self._uw = np.stack([1 - g, g])  # (2, G)
        self._vw = self._uw.T.copy()  # (G, 2)
        # the four corners' heights [v][u], each the mean of the two edge ends that meet
        # there: (0,0) S start & W start, (0,1) S end & E start, (1,0) N start & W end,
        # (1,1) N end & E end
        n = n_links
        self._e1, self._k1 = np.array([[0, 0], [1, 1]]), np.array([[0, n], [0, n]])
        self._e2, self._k2 = np.array([[2, 3], [2, 3]]), np.array([[0, 0], [n, n]])
        # the material across a corner: L along each side, so L·√2 along a diagonal (per
        # plan length as between the plates' corners)
        gap = layout.spacing - layout.edge
        self._diag_step = math.sqrt(2) * 2 * half / (g_n - 1)
        self._diag_material = math.sqrt(2) * 2 * half * layout.material / gap
        self.bump = 16 * np.outer(g * (1 - g), g * (1 - g))  # 0 on the border, 1 in the middle
        self._bump_step = np.diff(np.diag(self.bump))
        # grid heights (G·G) → the steps along both diagonals (2·(G-1)), in one product
        self._diag_diff = np.zeros((g_n * g_n, 2 * (g_n - 1)))
        for e, cols in enumerate((np.arange(g_n), g_n - 1 - np.arange(g_n))):
            cells = np.arange(g_n) * g_n + cols
            for k in range(g_n - 1):
                self._diag_diff[cells[k + 1], e * (g_n - 1) + k] += 1.0
                self._diag_diff[cells[k], e * (g_n - 1) + k] -= 1.0
        # whether an object can touch a corner: any of its geoms' boxes within the margin
        self._xy = np.array(centres).reshape(-1, 2)  # each patch's nominal centre (m)
        bodies = set(objects)
        self._ogeoms = np.array([k for k in range(m.ngeom) if m.geom_bodyid[k] in bodies],
                                dtype=int)
        self._obox = m.geom_aabb[self._ogeoms].copy()  # local centre, half sizes (m)
        self._reach = (corner_half(layout) + CORNER_MARGIN) * MM

    def place(self, m: Any, d: Any, force: bool = False) -> None:
        """Shape every patch to the strips around it (model ``m``, data ``d``): heights
        blended from the south and north edges (by y) and the west and east ones (by x),
        less the bilinear blend of the four corners, the middle lifted to the material's
        length (:meth:`lift`). Skipped, unless ``force``, while no object comes within
        ``CORNER_MARGIN`` mm of any patch: they are reshaped before anything touches them."""
        if not self.count or (not force and not self.near(d)):
            return
        p = d.site_xpos[self._sites]  # (corners, 4 edges: S N W E, n + 1, 3)
        c = len(p)
        centre = p[:, :2, ::self._n, :2].mean(axis=(1, 2))  # of the four plates' corners
        # each edge's heights at the grid points along it: S, N by x; W, E by y
        along = np.maximum.accumulate(
            np.where(self._by_x, p[..., 0], p[..., 1]).reshape(4 * c, -1), axis=-1)
        zp = p[..., 2]
        zf = zp.reshape(4 * c, -1)
        q = np.clip(centre.repeat(2, axis=1).reshape(-1, 1) + self._grid,
                    along[:, :1], along[:, -1:])  # (4c, G)
        k = (q[..., None] >= along[:, None, 1:-1]).sum(axis=-1)  # segment (4c, G)
        rows = self._rows
        x0, x1 = along[rows, k], along[rows, k + 1]
        z0 = zf[rows, k]
        dx = x1 - x0
        t = (q - x0) / np.where(dx > 0, dx, 1.0)
        h = (z0 + t * (zf[rows, k + 1] - z0)).reshape(c, 4, -1)  # (c, 4, G)
        # Coons: (1-v)·S(u) + v·N(u) + (1-u)·W(v) + u·E(v) less the bilinear of the corners
        corners = (zp[:, self._e1, self._k1] + zp[:, self._e2, self._k2]) / 2
        z = self._vw @ (h[:, :2] - corners @ self._uw) + h[:, 2:].transpose(0, 2, 1) @ self._uw
        z += self.lift(z)[:, None, None] * self.bump
        low = z.min(axis=(1, 2))
        d.mocap_pos[self._mocap] = np.column_stack([centre, low])
        m.hfield_data[self._hf_all] = np.clip(
            (z - low[:, None, None]) * (1.0 / (CORNER_RANGE * MM)), 0.0, 1.0).ravel()

    def lift(self, z: Array) -> Array:
        """How far (m) to lift each patch's middle (by :attr:`bump`) so that neither
        diagonal of heights ``z`` (corners, G, G; m) is longer than the material across
        the corner.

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

    def near(self, d: Any) -> bool:
        """Whether any object's geom box (in plan) comes within ``CORNER_MARGIN`` mm of a
        patch."""
        if not len(self._ogeoms):
            return False
        rot = d.geom_xmat[self._ogeoms].reshape(-1, 3, 3)
        box = self._obox
        centre = d.geom_xpos[self._ogeoms, :2] + (rot[:, :2] @ box[:, :3, None])[..., 0]
        half = (np.abs(rot[:, :2]) @ box[:, 3:, None])[..., 0]
        gap = np.abs(centre[:, None] - self._xy[None]) - half[:, None]
        return bool((gap < self._reach).all(axis=-1).any())

    def heights(self, m: Any, d: Any, c: int) -> Array:
        """Heights (mm, array frame) of patch ``c``'s grid, rows along y."""
        g = CORNER_GRID
        low = d.mocap_pos[self._mocap[c], 2]
        return (low + m.hfield_data[self._hf[c]].reshape(g, g) * CORNER_RANGE * MM) / MM
