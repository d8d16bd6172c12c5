"""The tile state message (``dms/tile/<id>/state``): what a tile publishes about itself —
mode, poses (δ, φ, r) (rad, rad, mm), leg angles (rad) and speeds (rad/s), α margins (mm),
clock offset (s), counters and the answer to the last arm request.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from tilenode.core.kinematics import Pose
from tilenode.hardware.backends.base import Array, LegState
from tilenode.node.arming import ArmRequest
from tilenode.node.clocksync import ClockSync
from tilenode.node.config import NodeConfig
from tilenode.node.control import Controller, TickResult
from tilenode.wire.messages import TileState, encode

_F64 = np.dtype(np.float64)
_NO_ALPHA: dict[str, float] = {}


class StateSource(Protocol):
    """What a state message is made of: the parts of a tile node
    (:class:`~tilenode.node.node.TileNode`) it reads."""

    config: NodeConfig
    controller: Controller
    sync: ClockSync
    arming: ArmRequest
    stats: dict[str, int]
    last_error: str
    lateness: float  # s
    material: dict[str, float]  # mm per link direction
    grid_index: list[int]


class StateSchedule:
    """When a tile sends its state: every tick at full rate (``period`` 0); else once a
    ``period`` (s) on the tile's ``phase`` (a fraction of it) of the period's grid, chosen
    by the tick's deadline (so how late a tick ran does not decide whether it is seen),
    and at once whenever the signature of what a tool may be waiting for changes (mode,
    reason, pattern version, error, arm answer)."""

    __slots__ = ("_next", "_sig", "period", "phase")

    def __init__(self, period: float, phase: float) -> None:
        self.period, self.phase = period, phase
        self._next = float("-inf")
        self._sig: tuple[object, ...] | None = None

    def due(self, deadline: float, sig: tuple[object, ...]) -> bool:
        """Whether the tick due at local ``deadline`` (s), with signature ``sig``, sends."""
        period = self.period
        if period and deadline < self._next and sig == self._sig:
            return False
        self._sig = sig
        if period:
            phase = self.phase
            self._next = (math.floor(deadline / period - phase) + 1 + phase) * period
        return True


def state_message(node: StateSource, now: float, t: float | None, leg: LegState,
                  res: TickResult | None, meas: Pose) -> bytes:
    """The encoded state of ``node`` at local ``now`` (s) and array time ``t`` (s; None
    without a clock), with the legs ``leg``, this tick's control result ``res`` (None when
    the tick did not run the control law) and the measured pose ``meas``."""
    c = node.controller
    sup = c.sup
    versions = c.versions
    cur = versions.current
    reason = sup.reason
    if res is None:
        alpha, margin, applied, cmd, theta_cmd = _NO_ALPHA, None, 1.0, None, None
    else:
        alpha, applied = res.alpha, res.applied
        margin = None
        if alpha:
            material = node.material  # per link direction, as node.links holds
            for d, a in alpha.items():
                if d in material:
                    m = material[d] - a
                    if margin is None or m < margin:
                        margin = m
        cmd = res.cmd
        theta_cmd = c.theta_cmd if res.theta is not None else None
        if res.reason and res.reason != reason:
            reason = f"{reason}; {res.reason}" if reason else res.reason
    sync = node.sync
    unc = sync.uncertainty()
    cfg = node.config
    stats = node.stats
    counters = leg.counters
    # the struct only lives until it is encoded below, so the node's own dict may go in
    return encode(TileState(
        id=cfg.tile_id, index=node.grid_index, material=node.material, backend=cfg.backend,
        rate=cfg.control.rate_hz, t=t, mono=now,
        version=cur.version if cur else 0, mode=sup.mode,
        cmd=None if cmd is None else list(cmd), meas=list(meas),
        theta=_floats(leg.theta), speed=_floats(leg.speed),
        theta_cmd=None if theta_cmd is None else list(theta_cmd),
        alpha=alpha, margin=margin, reason=reason, applied=applied,
        error=node.last_error, lateness=node.lateness,
        offset=sync.offset, offset_err=unc if math.isfinite(unc) else None,
        faults=list(leg.faults), counters={**counters, **stats} if counters else stats,
        k=versions.k(cur), arm=node.arming.answer))


def _floats(v: Array | Sequence[float]) -> list[float]:
    """``v`` (leg angles, rad, or speeds, rad/s) as a list of Python floats."""
    if type(v) is np.ndarray and v.dtype is _F64 and v.ndim == 1:
        # the same floats as float() of each item, at a tenth of the cost
        return v.tolist()
    return list(map(float, v))
