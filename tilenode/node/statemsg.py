"""The tile state message (``dms/tile/<id>/state``): what a tile publishes about itself —
mode, poses (δ, φ, r) (rad, rad, mm), leg angles (rad) and speeds (rad/s), α margins (mm),
clock offset (s), counters and the answer to the last arm request.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from tilenode.core.kinematics import Pose
from tilenode.hardware.backends.base import LegState
from tilenode.node.control import TickResult
from tilenode.wire.messages import TileState, encode

if TYPE_CHECKING:
    from tilenode.node.node import TileNode


def state_message(node: TileNode, now: float, t: float | None, leg: LegState,
                  res: TickResult | None, meas: Pose) -> bytes:
    """The encoded state of ``node`` at local ``now`` (s) and array time ``t`` (s; None
    without a clock), with the legs ``leg``, this tick's control result ``res`` (None when
    the tick did not run the control law) and the measured pose ``meas``."""
    c = node.controller
    links = node.links
    margins = [links[d].material - a for d, a in (res.alpha if res else {}).items()
               if d in links]
    sync = node.sync
    unc = sync.uncertainty()
    cfg = node.config
    return encode(TileState(
        id=cfg.tile_id, index=node._index, material=node._material, backend=cfg.backend,
        rate=cfg.control.rate_hz, t=t, mono=now,
        version=c.current.version if c.current else 0, mode=c.mode,
        cmd=list(res.cmd) if res is not None and res.cmd is not None else None,
        meas=list(meas), theta=_floats(leg.theta), speed=_floats(leg.speed),
        theta_cmd=list(c.theta_cmd) if c.theta_cmd is not None and res is not None
        and res.theta is not None else None,
        alpha=res.alpha if res else {},
        margin=min(margins) if margins else None,
        reason=c.reason if res is None or not res.reason or res.reason == c.reason
        else f"{c.reason}; {res.reason}" if c.reason else res.reason,
        applied=res.applied if res is not None else 1.0,
        error=node.last_error, lateness=node.lateness,
        offset=sync.offset, offset_err=unc if math.isfinite(unc) else None,
        faults=list(leg.faults), counters={**leg.counters, **node.stats}, k=c.k,
        arm=node.arm_answer))


def _floats(v: object) -> list[float]:
    return list(map(float, v))  # type: ignore[call-overload]
