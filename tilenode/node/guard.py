"""The α guard: which fraction of a planned leg step keeps α ≤ L + tolerance. Pure.

Each tick the controller plans a step of the leg angles from the last command
``theta_c`` to a nominal next command ``theta_nom`` (within the speed and acceleration
bounds, see :mod:`~tilenode.node.tracking`). :meth:`AlphaGuard.filter` keeps the largest
fraction s ∈ [0, 1] of that step whose pose keeps α within the limit on every link, against
every pose the neighbour may be at this tick: the next pose it shared and the pose it
commands now (the two ends of the step it may take), and its measured pose.

Three tiers, each tried only when the one before cannot be met:

1. *Barrier* (smoothness): near the limit (within ``zone`` mm of headroom
   h = L + tol − α, or the braking distance at the rate h shrinks, if larger) a step is
   taken only as far as the tile can still stop before h = 0 decelerating its legs at
   ``brake_accel``, so it slows down smoothly as it nears the limit instead of arriving at
   speed; s is found in [s_lo, 1] (bisection sped up by regula falsi: α is nearly linear
   along one tick's step), where s_lo is the smallest fraction the acceleration bound
   allows.
2. *Brake*: if even s_lo breaks the barrier but keeps h ≥ 0, brake as hard as the
   acceleration bound allows (s = s_lo).
3. *Stop*: if s_lo would put α over the limit, α wins over the acceleration bound: the
   largest s ∈ [0, s_lo) with h ≥ 0 (s = 0: stop at once), and the verdict says so.
   If not even the last command is safe any more (a neighbour moved towards it), the tile
   takes the least bad of holding it, braking and the whole step.

The search only returns fractions it has evaluated and found safe, so a non-monotone α
along the step can cost some of the step but never safety.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from tilenode.core.arrayspec import LinkSpec
from tilenode.core.geometry import TileGeometry
from tilenode.core.kinematics import Legs, Pose, alpha_facing, corners, facing_plan
from tilenode.node.linkscan import LinkScan
from tilenode.node.neighbours import Neighbour

#: ticks a late neighbour is extrapolated at most: one silent for longer is about to be
#: lost, or this tile's own process stalled (its neighbours in the process with it), and
#: neither says where it went; imagined far ahead it would be a pose nowhere near the plate
EXTRAPOLATE_TICKS = 5
#: most evaluations spent finding the edge of a step (regula falsi, see :func:`_edge`)
BISECT_STEPS = 9


@dataclass(slots=True)
class Verdict:
    """The guard's choice for one tick.

    ``theta``/``pose``: the command (rad; δ rad, φ rad, r mm); ``s`` the fraction of the
    planned step taken (1.0: all of it); ``alphas`` the worst α (mm) per link direction at
    the command; ``why`` which links limit the step and how ("" when nothing did);
    ``over_accel``: α needed a harder stop than the acceleration bound allows.
    """

    theta: Legs
    pose: Pose
    s: float = 1.0
    alphas: dict[str, float] = field(default_factory=dict)
    why: str = ""
    over_accel: bool = False


def _extrapolate(a: Pose, b: Pose, k: float) -> Pose:
    """a + k·(b − a), by tilt vector (φ cos δ, φ sin δ) and r."""
    ax, ay = a[1] * math.cos(a[0]), a[1] * math.sin(a[0])
    bx, by = b[1] * math.cos(b[0]), b[1] * math.sin(b[0])
    x, y = ax + k * (bx - ax), ay + k * (by - ay)
    return (math.atan2(y, x), math.hypot(x, y), a[2] + k * (b[2] - a[2]))


class AlphaGuard:
    """α checks of one tile against its neighbours' shared poses (see the module doc).

    ``forward`` maps leg angles (rad) to a pose; ``tolerance`` (mm) is the allowed α excess
    over each link's material L; ``brake_accel`` (rad/s²) is the leg deceleration the
    approach to the limit is planned with, ``zone`` (mm) the least headroom at which the
    approach is checked.
    """

    def __init__(self, links: Mapping[str, LinkSpec], geometry: TileGeometry,
                 forward: Callable[[Legs], Pose], tolerance: float = 0.0,
                 brake_accel: float = 20.0, zone: float = 1.0) -> None:
        self.links = links
        self.geometry = geometry
        self.forward = forward
        self.brake_accel = brake_accel
        self.zone = zone
        self._last_h = math.inf
        self._plans = {d: facing_plan(ln.offset) for d, ln in links.items()}
        # per direction: its facing plan, base offset and limit, what the scan needs
        static = {d: (self._plans[d], ln.offset, ln.material + tolerance)
                  for d, ln in links.items()}
        # mm a plate corner moves per rad of tilt vector, at most: the centre (r/2 ≤ a) and
        # the corner's lever (half-diagonal, plate height)
        lever = geometry.half_leg + geometry.plate_edge / math.sqrt(2.0) + abs(
            geometry.plate_height)
        #: this tick's links: their directions (``dirs``) and limits (``lims``, mm)
        self._links = LinkScan(static, geometry.plate_edge, geometry.plate_height, lever,
                               _extrapolate, EXTRAPOLATE_TICKS)

    # ----- per tick -----------------------------------------------------
    def begin(self, neighbours: Mapping[str, Neighbour], t: float | None = None,
              dt: float = 0.0) -> None:
        """Take this tick's neighbour poses at array time ``t`` (s); see
        :meth:`LinkScan.begin <tilenode.node.linkscan.PyLinkScan.begin>`."""
        self._links.begin(neighbours, t, dt)

    @property
    def active(self) -> bool:
        """True when some linked neighbour is known this tick."""
        return bool(self._links.dirs)

    def worst(self, pose: Pose, exact: bool = False) -> list[float]:
        """Worst α (mm) per link of this tick against every pose of that neighbour.

        A link far from its limit (by ``zone`` mm even if α against the neighbour's next
        pose grew by how far its other poses are from that one) gets that bound instead
        (α is 1-Lipschitz in the corners), unless ``exact``."""
        return self._scan(pose, exact)[0]

    def _scan(self, pose: Pose, exact: bool) -> tuple[list[float], float]:
        """:meth:`worst` and its :meth:`headroom` (mm), in one pass over the links."""
        return self._links.scan(pose, exact, self.zone)

    def headroom(self, worst: list[float]) -> float:
        """min over links of L + tolerance − α (mm); +inf without neighbours."""
        h = math.inf
        for a, lim in zip(worst, self._links.lims, strict=True):
            if lim - a < h:
                h = lim - a
        return h

    def alphas(self, worst: list[float]) -> dict[str, float]:
        """Direction → worst α (mm), from a :meth:`worst` list of this tick."""
        dirs = self._links.dirs
        # zip(strict=True)'s check by hand: a keyword argument makes zip a third of a µs
        # slower, and this runs every tick
        if len(worst) != len(dirs):
            raise ValueError(f"{len(worst)} alphas for {len(dirs)} links")
        return dict(zip(dirs, worst))  # noqa: B905 (lengths checked above)

    def limiting(self, worst: list[float], below: float) -> str:
        """Directions whose headroom is under ``below`` mm, comma-separated."""
        dirs = self._links.dirs
        return ",".join(d for d, a, lim in zip(dirs, worst, self._links.lims, strict=True)
                        if lim - a < below) or ",".join(dirs)

    def measured(self, pose: Pose, neighbours: Mapping[str, Neighbour]) -> dict[str, float]:
        """α (mm) per link between ``pose`` and each neighbour's measured pose (what a tile
        that does not command reports)."""
        g = self.geometry
        e, h = g.plate_edge, g.plate_height
        mine = corners(pose, e, h)
        return {d: alpha_facing(mine, corners(nb.pose, e, h, self.links[d].offset),
                                self._plans[d])
                for d, nb in neighbours.items() if d in self.links}

    # ----- the filter ---------------------------------------------------
    def filter(self, theta_c: Legs, pose_c: Pose, theta_nom: Legs, pose_nom: Pose | None,
               floor_of_step: Callable[[], float], dt: float,
               speed: Legs = (0.0, 0.0, 0.0)) -> Verdict:
        """The largest safe fraction of the step ``theta_c`` → ``theta_nom`` (rad).

        ``pose_nom`` is forward(theta_nom) when the caller has it (None: computed);
        ``floor_of_step()`` gives the smallest fraction the acceleration bound allows (asked
        only when the whole step is not taken); ``dt`` (s) is the tick and ``speed`` the
        legs' commanded speed before the step (rad/s).
        """
        if pose_nom is None:
            pose_nom = self.forward(theta_nom)
        if not self._links.dirs:
            self._last_h = math.inf
            return Verdict(theta_nom, pose_nom)
        w_nom, h_nom = self._scan(pose_nom, False)
        last, self._last_h = self._last_h, h_nom
        if h_nom >= self.zone and h_nom >= last:
            return Verdict(theta_nom, pose_nom, 1.0, self.alphas(w_nom))
        step = (theta_nom[0] - theta_c[0], theta_nom[1] - theta_c[1],
                theta_nom[2] - theta_c[2])
        reach = max(abs(step[0]), abs(step[1]), abs(step[2]))  # rad this tick
        # the zone grows with the braking distance at the rate the headroom shrank since
        # the last tick: α·rate × stopping time / 2, with some to spare
        rate = last - h_nom if h_nom < last < math.inf else 0.0  # mm a tick
        zone = max(self.zone, rate + rate * reach / (self.brake_accel * dt * dt))
        if h_nom >= zone:
            return Verdict(theta_nom, pose_nom, 1.0, self.alphas(w_nom))
        w_nom, h_nom = self._scan(pose_nom, True)
        w_cur, h_cur = self._scan(pose_c, True)
        # how fast the step approaches the limit: this step or, if worse, the next one at
        # the same acceleration (a step along the limit that curves into it, or speeds up
        # into it, is an approach as well)
        ahead = (theta_c[0] + 3.0 * step[0] - speed[0] * dt,
                 theta_c[1] + 3.0 * step[1] - speed[1] * dt,
                 theta_c[2] + 3.0 * step[2] - speed[2] * dt)
        approach = max(h_cur - h_nom,
                       h_nom - self._scan(self.forward(ahead), True)[1])
        if h_nom >= 0.0 and approach <= 0.0:  # the step does not approach the limit
            return Verdict(theta_nom, pose_nom, 1.0, self.alphas(w_nom))
        # the barrier: after the step the tile must still be able to stop before the limit
        # braking at brake_accel: α changes by `approach` mm per `reach` rad of legs
        decel = approach / reach * self.brake_accel if reach > 0.0 else math.inf

        def room(s: float, h: float) -> float:  # ≥ 0: s of the step leaves time to stop
            return min(h, dt * _stop_speed(max(h, 0.0), decel, dt) - s * approach)

        if room(1.0, h_nom) >= 0.0:
            return Verdict(theta_nom, pose_nom, 1.0, self.alphas(w_nom))
        s_lo = floor_of_step()

        def at(s: float) -> tuple[Legs, Pose, list[float], float]:
            th = (theta_c[0] + s * step[0], theta_c[1] + s * step[1], theta_c[2] + s * step[2])
            p = self.forward(th)
            w, hp = self._scan(p, True)
            return th, p, w, hp

        links = self.limiting(w_nom, zone)
        lo = at(s_lo) if s_lo > 0.0 else (theta_c, pose_c, w_cur, h_cur)
        if room(s_lo, lo[3]) >= 0.0:  # 1. the barrier within the acceleration bound
            th, p, w, s = _edge(at, room, s_lo, lo, 1.0, room(1.0, h_nom))
            return Verdict(th, p, s, self.alphas(w), f"alpha near L on {links}: slowed")
        if lo[3] >= 0.0:  # 2. brake as hard as allowed
            return Verdict(lo[0], lo[1], s_lo, self.alphas(lo[2]),
                           f"alpha near L on {links}: braking")
        links = self.limiting(lo[2], 0.0)
        if h_cur >= 0.0:  # 3. α wins over the acceleration bound
            th, p, w, s = _edge(at, _itself, 0.0, (theta_c, pose_c, w_cur, h_cur), s_lo,
                                lo[3])
            what = "stopped at once" if s == 0.0 else "braked harder than max_accel"
            return Verdict(th, p, s, self.alphas(w), f"alpha at L on {links}: {what}",
                           s < s_lo)
        # not even the last command is safe now (a neighbour moved towards it): the least
        # bad of holding it, braking and the whole step
        options = [(h_cur, 0.0, theta_c, pose_c, w_cur), (lo[3], s_lo, lo[0], lo[1], lo[2]),
                   (h_nom, 1.0, theta_nom, pose_nom, w_nom)]
        _, s, th, p, w = max(options, key=lambda o: o[0])
        return Verdict(th, p, s, self.alphas(w),
                       f"alpha over L on {links}: no pose clear of the neighbour's step, "
                       + ("holding" if s == 0.0 else "taking the least bad"), s < s_lo)


Evaluation = tuple[Legs, Pose, list[float], float]  # legs, pose, worst α per link, headroom


def _itself(s: float, h: float) -> float:
    return h


def _edge(at: Callable[[float], Evaluation], room: Callable[[float, float], float], lo: float,
          lo_eval: Evaluation, hi: float, room_hi: float) -> tuple[Legs, Pose, list[float],
                                                                   float]:
    """The largest evaluated s in [lo, hi) with room(s, headroom) ≥ 0, given that ``lo``
    (evaluated: ``lo_eval``) has room and ``hi`` has not (``room_hi`` < 0).

    Regula falsi with the Illinois correction: α is nearly linear along one tick's step,
    so a few evaluations find the edge to ~2⁻¹⁰ of the step; at most BISECT_STEPS, each
    kept inside the bracket. Only fractions found to have room are returned."""
    best, f_lo, f_hi, side = lo_eval, room(lo, lo_eval[3]), room_hi, 0
    for _ in range(BISECT_STEPS):
        width = hi - lo
        guess = width * f_lo / (f_lo - f_hi) if f_lo > f_hi else 0.5 * width
        if guess < width * 2.0 ** -10 and side:
            break  # the edge is within 2⁻¹⁰ of the step above lo
        s = lo + min(max(guess, width / 64.0), width * 63.0 / 64.0)
        ev = at(s)
        f = room(s, ev[3])
        if f >= 0.0:
            lo, f_lo, best = s, f, ev
            if side > 0:
                f_hi *= 0.5
            side = 1
        else:
            hi, f_hi = s, f
            if side < 0:
                f_lo *= 0.5
            side = -1
    return best[0], best[1], best[2], lo


def _stop_speed(h: float, decel: float, dt: float) -> float:
    """The rate (mm/s) from which slowing by ``decel``·dt a tick stops within ``h`` mm."""
    if decel == math.inf:
        return math.inf
    q = decel * dt
    return q * (math.sqrt(0.25 + 2.0 * h / (q * dt)) - 0.5)
