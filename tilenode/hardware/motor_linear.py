"""The motor model's linear shortcut: one unsaturated PD substep of a leg as e' = A e.

With zero integral gains one substep of one leg is linear in e = (theta - target, speed):
e' = A e. :func:`linear_pd` gives A for a config, its cached powers and the bounds that
prove a whole free run of substeps reaches no speed or acceleration clamp, so
:class:`~tilenode.hardware.motor.MotorModel` can jump n substeps at once as A^n e. Pure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from tilenode.hardware.motor_config import MotorConfig

Array = NDArray[np.floating[Any]]

#: relative and absolute slack (of a limit) kept free for rounding: the substep loop and
#: A^n differ by far less, so a proved-free trajectory is free in the loop too
REL_SLACK, ABS_SLACK = 1e-9, 1e-11
_MAX_CACHED_POWER = 4096


@dataclass(frozen=True)
class LinearPD:
    """The unsaturated PD substep of length ``h`` (s) as e' = A e, e = (theta - target,
    speed) in (rad, rad/s), with the bounds that prove a whole free run clamp-free.

    In the substep's update order v_set = kp (tg - th), acc = kv (v_set - sp),
    sp += acc h, th += sp h, so A = [[1 - h^2 kv kp, h (1 - h kv)], [-h kv kp, 1 - h kv]].
    Each clamped quantity is a functional c e_k of the free trajectory e_k = A^k e_0, and
    |c A^k e_0| <= S_c ||W e_0|| with S_c = sup_k ||c A^k W^-1||; W is a metric in which A
    contracts (its rotation form for complex eigenvalues, a Lyapunov metric otherwise),
    and S_c is found by iterating A^k until the contraction bounds the tail below it.
    """

    a: tuple[float, float, float, float]
    w: tuple[float, float, float, float]
    #: ||W e||^2 (rad^2 in W units) up to which neither speed nor acceleration clamps
    r2_const: float
    #: sup_k ||[1, 0] A^k W^-1||: the theta excursion per unit ||W e||
    s_theta: float
    #: (c0, c1, limit): e is speed- and acceleration-clamp-free for all k exactly when
    #: |c0 u + c1 s| <= limit for each (the non-redundant rows of the maximal admissible
    #: set, a polygon); the second, exact check where the ellipse above is too small
    facets: tuple[tuple[float, float, float], ...] = ()
    powers: dict[int, tuple[float, float, float, float]] = field(
        default_factory=dict, compare=False, hash=False)
    #: the facets as (c0, c1, limit, z2_free), by z2_free ascending: a facet passes
    #: whenever ||W e||^2 < z2_free (with a margin far above rounding), see :meth:`admits_at`
    screen: tuple[tuple[float, float, float, float], ...] = field(
        init=False, compare=False, hash=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "screen", _screen(self.w, self.facets))

    def admits(self, u: float, s: float) -> bool:
        """Whether e = (u, s) (rad, rad/s) passes every facet (True without facets)."""
        # a plain loop: all() over a generator costs twice as much per facet
        for c0, c1, lim in self.facets:  # noqa: SIM110
            if not -lim <= c0 * u + c1 * s <= lim:
                return False
        return True

    def admits_at(self, u: float, s: float, z2: float) -> bool:
        """:meth:`admits` of e = (u, s) (rad, rad/s), given z2 = ||W e||^2 as computed by
        the caller: the same answer, evaluating only the facets that z2 does not clear."""
        for c0, c1, lim, z2_free in self.screen:
            if z2 < z2_free:
                return True  # this facet and every later one pass
            if not -lim <= c0 * u + c1 * s <= lim:
                return False
        return True

    def power(self, n: int) -> tuple[float, float, float, float]:
        """A^n as (a00, a01, a10, a11)."""
        p = self.powers.get(n)
        if p is None:
            a = np.array(self.a).reshape(2, 2)
            p = tuple(np.linalg.matrix_power(a, n).ravel().tolist())
            if len(self.powers) < _MAX_CACHED_POWER:
                self.powers[n] = p
        return p


def _screen(w: tuple[float, float, float, float],
            facets: tuple[tuple[float, float, float], ...],
            ) -> tuple[tuple[float, float, float, float], ...]:
    """The facets with z2_free = (limit / ||c W^-1||)^2 (1 - margin), sorted by it.

    |c e| <= ||c W^-1|| ||W e||, so ||W e||^2 < z2_free clears the facet. The rounding of
    the caller's z2 and of c e is a few ulp times cond(W) relative; the margin is kept
    orders of magnitude above it, and without a usable W every facet is evaluated."""
    wm = np.array(w, float).reshape(2, 2)
    cond = float(np.linalg.cond(wm)) if np.all(np.isfinite(wm)) else math.inf
    margin = 1e-6 + 1e3 * cond * np.finfo(float).eps
    if not facets or not margin < 0.5:
        return tuple((c0, c1, lim, -math.inf) for c0, c1, lim in facets)
    w_inv = np.linalg.inv(wm)
    out = []
    for c0, c1, lim in facets:
        norm = float(np.linalg.norm(np.array([c0, c1]) @ w_inv))
        z2_free = (lim / norm) ** 2 * (1.0 - margin) if norm > 0.0 else math.inf
        out.append((c0, c1, lim, z2_free))
    return tuple(sorted(out, key=lambda f: f[3]))


def _metric(a: Array) -> Array | None:
    """W with ||W A W^-1||_2 < 1, or None when A does not contract (unstable gains)."""
    lam, vec = np.linalg.eig(a)
    if not np.all(np.isfinite(lam)) or np.max(np.abs(lam)) >= 1.0 - 1e-12:
        return None
    if lam[0].imag != 0.0:
        v = vec[:, 0]
        return np.linalg.inv(np.column_stack([v.real, v.imag]))
    # real eigenvalues: X from A^T X A - X = -I, then ||A x||_X^2 = ||x||_X^2 - ||x||^2
    x = np.linalg.solve(np.kron(a.T, a.T) - np.eye(4), -np.eye(2).ravel()).reshape(2, 2)
    return np.linalg.cholesky(0.5 * (x + x.T)).T


def _sup(c: Array, a: Array, w_inv: Array, q: float) -> float:
    """sup over k >= 0 of ||c A^k W^-1||_2 (q = ||W A W^-1||_2 < 1 bounds the tail)."""
    m, head, best = w_inv, float(np.linalg.norm(c @ w_inv)), 0.0
    tail = head
    for _ in range(1_000_000):
        best = max(best, float(np.linalg.norm(c @ m)))
        tail *= q
        if tail <= best:
            return best
        m = a @ m
    raise RuntimeError("motor model: free-trajectory bound did not converge")


@lru_cache(maxsize=64)
def linear_pd(cfg: MotorConfig) -> LinearPD | None:
    """:class:`LinearPD` for ``cfg`` at its substep, or None when the gains do not
    contract (then every step runs substep by substep)."""
    h, kp, kv = cfg.substep, cfg.pos_kp, cfg.vel_kp
    a = np.array([[1.0 - h * h * kv * kp, h * (1.0 - h * kv)], [-h * kv * kp, 1.0 - h * kv]])
    w = _metric(a)
    if w is None:
        return None
    w_inv = np.linalg.inv(w)
    q = float(np.linalg.norm(w @ a @ w_inv, 2))
    if not q < 1.0:
        return None

    def free(limit: float) -> float:
        return max(limit * (1.0 - REL_SLACK) - ABS_SLACK, 0.0)

    rows = [(np.array([-kp, 0.0]), free(cfg.max_speed)),         # v_set before substep k
            (np.array([-kv * kp, -kv]), free(cfg.max_accel)),    # acc of substep k
            (np.array([0.0, 1.0]), free(cfg.max_speed))]         # speed (after k - 1)
    r = min(lim / _sup(c, a, w_inv, q) for c, lim in rows)
    a4, w4 = a.ravel().tolist(), w.ravel().tolist()
    return LinearPD((a4[0], a4[1], a4[2], a4[3]), (w4[0], w4[1], w4[2], w4[3]), r * r,
                    _sup(np.array([1.0, 0.0]), a, w_inv, q), _admissible(rows, a, w, q))


def _clip(poly: list[Array], c: Array, lim: float) -> list[Array]:
    """The convex polygon ``poly`` cut to c v <= lim."""
    out = []
    for i, p in enumerate(poly):
        nxt = poly[(i + 1) % len(poly)]
        fp, fn = float(c @ p) - lim, float(c @ nxt) - lim
        if fp <= 0.0:
            out.append(p)
        if fp * fn < 0.0:
            out.append(p + (nxt - p) * (fp / (fp - fn)))
    return out


def _admissible(rows: list[tuple[Array, float]], a: Array, w: Array,
                q: float) -> tuple[tuple[float, float, float], ...]:
    """Facets of {e : |c A^k e| <= limit for every row and k >= 0} (Gilbert and Tan's
    maximal output admissible set): rows for k = 0..K cut a polygon until the contraction
    bounds every later row inside it; () if that takes too long."""
    w_inv = np.linalg.inv(w)
    u_max, s_max = rows[0][1] / abs(rows[0][0][0]), rows[2][1]
    poly = [np.array(v) for v in ((u_max, s_max), (-u_max, s_max), (-u_max, -s_max),
                                  (u_max, -s_max))]
    cuts: list[tuple[Array, float]] = []
    m = np.eye(2)
    for k in range(20_000):
        for c, lim in rows:
            ck = c @ m
            poly = _clip(_clip(poly, ck, lim), -ck, lim)
            cuts.append((ck, lim))
        if len(poly) < 3:
            return ()
        m = a @ m
        if k % 16 == 15:
            reach = max(float(np.linalg.norm(w @ v)) for v in poly)
            tail = q ** (k + 1) * reach
            if all(tail * float(np.linalg.norm(c @ w_inv)) <= lim for c, lim in rows):
                break
    else:
        return ()
    tight = [(float(ck[0]), float(ck[1]), lim) for ck, lim in cuts
             if max(abs(float(ck @ v)) for v in poly) >= lim * (1.0 - 1e-9)]
    return tuple(dict.fromkeys(tight))
