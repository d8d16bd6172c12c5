"""One tick's links of the α guard: the neighbours' poses and the worst α against them. Pure.

:class:`LinkScan` is what :class:`~tilenode.node.guard.AlphaGuard` asks many times a
tick: :meth:`LinkScan.begin` takes the neighbours' poses once a tick, :meth:`LinkScan.scan`
gives the worst α (mm) per link for a candidate pose of this tile. The Python class here
is the reference; ``tilenode/node/_node_kernels.pyx`` compiles the same arithmetic to the same
bits (``tests/test_kernels.py``), and :data:`LinkScan` is that one when it was built.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

from tilenode.core.compiled import kernels
from tilenode.core.kinematics import FacingPlan, Pose, Vec, alpha_facing, corners
from tilenode.node.neighbours import Neighbour

#: per link direction: (facing plan, base offset (dx, dy) mm, α limit mm)
Static = Mapping[str, tuple[FacingPlan | None, tuple[float, float], float]]


class PyLinkScan:
    """The links of one tick (see the module doc).

    ``static`` gives each direction's facing plan, base offset and limit (L + tolerance,
    mm); ``edge``/``height`` the plate (mm); ``lever`` the most mm a plate corner moves per
    rad of tilt vector; ``extrapolate(a, b, k)`` the pose a + k·(b − a) and
    ``extrapolate_ticks`` how many ticks a late neighbour is carried on at most.
    """

    def __init__(self, static: Static, edge: float, height: float, lever: float,
                 extrapolate: Callable[[Pose, Pose, float], Pose],
                 extrapolate_ticks: float) -> None:
        self._static = dict(static)
        self._edge, self._height, self._lever = edge, height, lever
        self._extrapolate, self._ticks = extrapolate, extrapolate_ticks
        #: directions of this tick's known links, in the neighbours' order
        self.dirs: list[str] = []
        #: their α limits (mm), in the same order
        self.lims: list[float] = []
        # per link: plan, corners of the next pose, the other poses and their corners
        # (filled when needed), how far those are from the next pose (mm), offset, limit
        self._theirs: list[tuple] = []
        self._cache: dict[str, tuple[Pose, list[Vec]]] = {}  # each neighbour's last next

    def begin(self, neighbours: Mapping[str, Neighbour], t: float | None,
              dt: float) -> None:
        """This tick's neighbour poses at array time ``t`` (s; tick ``dt`` s).

        Checked per neighbour: its shared next pose, the pose it commands (the two ends of
        the step it may take this tick; a tile that just stopped commanding still shares
        its last command while its legs settle, between it and its measured pose) and its
        measured pose; and, when an active neighbour's last message is older than this
        tick (lost or late), where it would be had it gone on stepping as it did (at most
        ``extrapolate_ticks`` ahead). Corners are reused when a neighbour took the step it
        planned."""
        e, hgt = self._edge, self._height
        last, seen = self._cache, {}
        dirs, theirs, lims = [], [], []
        static, lever = self._static, self._lever
        late = dt > 0.0
        for d, nb in neighbours.items():
            st = static.get(d)
            if st is None:
                continue
            plan, offset, lim = st
            nxt, cmd, meas = nb.next_pose, nb.cmd, nb.pose
            c_next = corners(nxt, e, hgt, offset)
            seen[d] = (nxt, c_next)
            fresh = meas != nxt and meas != cmd
            if cmd is not None and cmd != nxt:
                prev = last.get(d)
                c_cmd = prev[1] if prev is not None and prev[0] == cmd else None
                others, known = ([cmd, meas], [c_cmd, None]) if fresh else ([cmd], [c_cmd])
            elif fresh:
                others, known = [meas], [None]
            else:
                others, known = [], []
            if late and nb.t is not None and t is not None and t - nb.t > 0.5 * dt and \
                    cmd is not None and nb.mode == "active":
                ahead = min((t - nb.t) / dt, self._ticks)
                others.append(self._extrapolate(cmd, nxt, ahead + 1.0))
                known.append(None)
            spread = 0.0
            if others:
                # how far any plate corner moves between nxt and p, at most (mm): the change
                # of r plus lever mm per rad of tilt vector (φ cos δ, φ sin δ); nxt's share
                # of the arithmetic is done once for all of p
                fa = nxt[1]
                fa2, fa_2, da, ra = fa * fa, 2.0 * fa, nxt[0], nxt[2]
                for p in others:
                    fb = p[1]
                    tilt2 = fa2 + fb * fb - fa_2 * fb * math.cos(da - p[0])
                    gap = abs(ra - p[2]) + lever * math.sqrt(tilt2 if tilt2 > 0.0 else 0.0)
                    if gap > spread or gap != gap:  # a NaN gap sticks: never a false bound
                        spread = gap
            dirs.append(d)
            theirs.append((plan, c_next, others, known, spread, offset, lim))
            lims.append(lim)
        self._cache, self.dirs, self._theirs, self.lims = seen, dirs, theirs, lims

    def scan(self, pose: Pose, exact: bool, zone: float) -> tuple[list[float], float]:
        """Worst α (mm) per link against every pose of that neighbour, and the headroom
        (min of limit − α, mm; +inf without links).

        A link far from its limit (by ``zone`` mm even if α against the neighbour's next
        pose grew by how far its other poses are from that one) gets that bound instead
        (α is 1-Lipschitz in the corners), unless ``exact``."""
        e, hgt = self._edge, self._height
        mine = corners(pose, e, hgt)
        out = []
        room = math.inf
        for plan, c_next, others, known, spread, offset, lim in self._theirs:
            a = alpha_facing(mine, c_next, plan)
            if not others or (not exact and lim - a - spread >= zone):
                a += spread
            else:
                for i, c in enumerate(known):
                    if c is None:
                        c = known[i] = corners(others[i], e, hgt, offset)
                    b = alpha_facing(mine, c, plan)
                    if b > a:
                        a = b
            out.append(a)
            if lim - a < room:
                room = lim - a
        return out, room


_kernels = kernels("tilenode.node._node_kernels")
#: The link scan the guard uses: the compiled one when it was built
LinkScan: type = PyLinkScan if _kernels is None else _kernels.LinkScan
