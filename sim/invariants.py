"""Safety invariants checked after every tick of a :class:`sim.virtual.VirtualBus`.

:class:`InvariantChecker` is called as ``each`` by ``bus.run``; it raises
``AssertionError`` naming the tile, tick and numbers at the first violation,
and records the worst figures it saw (:attr:`InvariantChecker.worst`).

Commanded leg velocity is the step between consecutive setpoints over the tick interval
(at most 3 ticks, as the node counts it; the first setpoint after holding: from the
measured legs), commanded acceleration the change of that velocity. Checked on every live
tile:

* leg setpoints within [θ_min, θ_max] (rad);
* commanded leg speed ≤ ``max_speed`` (rad/s);
* commanded leg acceleration ≤ ``max_accel`` (rad/s²) — except on a tick where the
  controller says only a harder stop kept α within the limit (``over_accel``; counted in
  ``worst["over_accel"]``, and refused when ``allow_over_accel`` is False);
* commanded leg velocity reverses (changes sign, ignoring speeds below ``deadband`` rad/s)
  at most ``max_reversals`` times per leg in any one second;
* a tile that stops following its pattern brakes: while braking a leg never speeds up,
  and braking ends within the time ``max_speed / max_accel`` allows;
* during the ramp to rest a leg speeds up by at most ``ramp_accel`` and to at most
  ``ramp_speed`` (it may start faster, from the pattern's speed, and brake);
* nothing moves while not armed: in modes starting/inactive/fault/hold the backend is told
  to hold (no setpoint) unless the tile brakes or ramps to rest, and once held for
  ``settle`` s the measured leg speed is 0;
* α ≤ L + tolerance on every link between live tiles from the commanded poses (the
  measured pose of a tile that did not command) where at least one of the two commands,
  and, with ``meas_allowance`` mm, from the measured poses.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sim.virtual import VirtualBus
from tilenode.analysis import kinematics as kin
from tilenode.node.control import FAULT, HOLD, INACTIVE, STARTING

EPS = 1e-7


@dataclass
class _Prev:
    agent: Any
    sent: np.ndarray | None
    speed: np.ndarray | None
    held_for: float = 0.0
    now: float = 0.0
    braking_for: int = 0
    signs: list[int] = field(default_factory=lambda: [0, 0, 0])
    reversals: list[deque[float]] = field(default_factory=lambda: [deque(), deque(), deque()])


@dataclass
class InvariantChecker:
    """Stateful checker: keep one per bus and call it after every tick."""

    meas_allowance: float = 5.0  # mm of α excess allowed on measured poses (tracking lag)
    settle: float = 0.15  # s after which a held tile's legs must be still
    check_alpha: bool = True
    max_reversals: int | None = 6  # per leg in any 1 s; None: counted, not bounded
    deadband: float = 1e-3  # rad/s: slower commanded motion has no direction
    allow_over_accel: bool = True
    ticks: int = 0
    worst: dict[str, float] = field(default_factory=lambda: {
        "alpha_cmd_excess": -np.inf, "alpha_meas_excess": -np.inf, "speed": 0.0,
        "accel": 0.0, "reversals": 0, "over_accel": 0, "ramp_speed": 0.0,
        "ramp_accel": 0.0, "brake_ticks": 0})
    _prev: dict[int, _Prev] = field(default_factory=dict)

    def __call__(self, bus: VirtualBus) -> None:
        self.ticks += 1
        poses: dict[int, np.ndarray] = {}
        for tid, agent in bus.nodes.items():
            poses[tid] = self._tile(bus, tid, agent)
        for tid in list(self._prev):
            if tid not in bus.nodes:
                del self._prev[tid]
        if self.check_alpha:
            self._check_alpha(bus, poses)

    def _tile(self, bus: VirtualBus, tid: int, agent: Any) -> np.ndarray:
        cfg, g, dt = bus.control, bus.geometry, bus.dt
        b = bus.backends[tid]
        c = agent.controller
        prev = self._prev.get(tid)
        if prev is not None and prev.agent is not agent:
            prev = None  # a revived tile starts fresh
        where = f"tile {tid} t={bus.now:.3f} mode={c.mode} reason={c.reason!r}"
        meas = b.model.theta
        # the real time since the last check (a host stall gives the legs longer to move)
        elapsed = bus.now - prev.now if prev is not None else dt
        interval = min(max(elapsed, 0.25 * dt), 3 * dt)  # as the node bounds it
        kind = c.step_kind if b.commanded else ""
        sent = b.sent if b.commanded else None
        v = None
        signs = prev.signs if prev is not None else [0, 0, 0]
        revs = prev.reversals if prev is not None else [deque(), deque(), deque()]
        braking_for = 0
        if sent is not None:
            assert np.all(sent >= g.theta_min - EPS) and np.all(sent <= g.theta_max + EPS), \
                f"{where}: setpoint {sent} outside [{g.theta_min}, {g.theta_max}] rad"
            ref = prev.sent if prev is not None and prev.sent is not None else meas
            step = float(np.max(np.abs(sent - ref)))
            assert step <= 3 * dt * cfg.max_speed + 1e-6, \
                f"{where}: setpoint step {step:.4f} rad > 3 ticks at {cfg.max_speed} rad/s"
            v = (sent - ref) / interval
            speed = float(np.max(np.abs(v)))
            self.worst["speed"] = max(self.worst["speed"], speed)
            assert speed <= cfg.max_speed + 1e-6, \
                f"{where}: commanded leg speed {speed:.4f} > {cfg.max_speed} rad/s"
            v0 = prev.speed if prev is not None and prev.sent is not None else None
            if v0 is not None:
                self._accel(c, where, v, v0, interval, cfg)
                if kind == "rest":
                    self._ramp(where, v, v0, interval, cfg)
            if kind == "brake":
                braking_for = (prev.braking_for if prev is not None else 0) + 1
                self.worst["brake_ticks"] = max(self.worst["brake_ticks"], braking_for)
                assert braking_for <= math.ceil(cfg.max_speed / cfg.max_accel / dt) + 2, \
                    f"{where}: still braking after {braking_for} ticks"
                if v0 is not None:
                    assert np.all(np.abs(v) <= np.abs(v0) + 1e-6), \
                        f"{where}: a leg speeds up while braking: {v0} -> {v} rad/s"
            self._reversals(where, v, bus.now, signs, revs)
        still_mode = c.mode in (STARTING, INACTIVE, FAULT, HOLD) and kind not in (
            "brake", "rest")
        if still_mode:
            assert not b.commanded, f"{where}: setpoint {b.sent} sent while not armed"
        held_for = (prev.held_for if prev is not None else 0.0) + elapsed if \
            not b.commanded else 0.0
        if still_mode and held_for > self.settle:
            s = float(np.max(np.abs(b.model.speed)))
            assert s < 1e-3, f"{where}: legs still moving at {s:.4f} rad/s while held"
        self._prev[tid] = _Prev(agent, sent, v, held_for, bus.now, braking_for, signs, revs)
        return kin.forward(sent if sent is not None else meas, g)

    def _accel(self, c: Any, where: str, v: np.ndarray, v0: np.ndarray, interval: float,
               cfg: Any) -> None:
        acc = float(np.max(np.abs(v - v0))) / interval
        if c.over_accel:
            self.worst["over_accel"] += 1
            assert self.allow_over_accel, \
                f"{where}: α forced a stop harder than max_accel ({acc:.1f} rad/s²)"
            return
        self.worst["accel"] = max(self.worst["accel"], acc)
        assert acc <= cfg.max_accel + 1e-4, \
            f"{where}: commanded leg acceleration {acc:.2f} > {cfg.max_accel} rad/s²"

    def _ramp(self, where: str, v: np.ndarray, v0: np.ndarray, interval: float,
              cfg: Any) -> None:
        faster = np.abs(v) > np.abs(v0) + 1e-9
        self.worst["ramp_speed"] = max(self.worst["ramp_speed"], float(np.max(np.abs(v))))
        assert np.all(~faster | (np.abs(v) <= cfg.ramp_speed + 1e-6)), \
            f"{where}: ramp speed {np.abs(v).max():.4f} > {cfg.ramp_speed} rad/s"
        flipped = v * v0 < 0
        gain = np.where(flipped, np.abs(v), np.abs(v) - np.abs(v0)) / interval
        up = float(np.max(np.where(faster | flipped, gain, 0.0)))
        self.worst["ramp_accel"] = max(self.worst["ramp_accel"], up)
        assert up <= cfg.ramp_accel + 1e-4, \
            f"{where}: ramp speeds up at {up:.4f} > {cfg.ramp_accel} rad/s²"

    def _reversals(self, where: str, v: np.ndarray, now: float, signs: list[int],
                   revs: list[deque[float]]) -> None:
        for leg in range(3):
            x = float(v[leg])
            if abs(x) <= self.deadband:
                continue
            sign = 1 if x > 0 else -1
            if signs[leg] and sign != signs[leg]:
                q = revs[leg]
                q.append(now)
                while q and q[0] <= now - 1.0:
                    q.popleft()
                self.worst["reversals"] = max(self.worst["reversals"], len(q))
                assert self.max_reversals is None or len(q) <= self.max_reversals, \
                    f"{where}: leg {leg} reversed {len(q)} times in 1 s " \
                    f"(> {self.max_reversals})"
            signs[leg] = sign

    def _check_alpha(self, bus: VirtualBus, cmd: dict[int, np.ndarray]) -> None:
        g = bus.geometry
        pairs = []
        for tid, agent in bus.nodes.items():
            for d in ("E", "N"):
                s = agent.links.get(d)
                nb = bus.by_index.get(s.neighbour) if s is not None else None
                if s is not None and nb is not None and nb in bus.nodes:
                    pairs.append((tid, nb, s))
        if not pairs:
            return
        a = np.array([cmd[t] for t, _, _ in pairs])
        b = np.array([cmd[n] for _, n, _ in pairs])
        off = np.array([s.offset for _, _, s in pairs])
        lim = np.array([s.material for _, _, s in pairs]) + bus.array.tolerance
        ex_cmd = kin.alpha(a, b, off, g.plate_edge, g.plate_height) - lim
        # a pair where neither tile commands moves only as its motors run down: that is the
        # measured check's (below), not a command's
        ex_cmd = np.where([bus.backends[t].commanded or bus.backends[n].commanded
                           for t, n, _ in pairs], ex_cmd, -np.inf)
        ma = np.array([bus.pose(t) for t, _, _ in pairs])
        mb = np.array([bus.pose(n) for _, n, _ in pairs])
        ex_meas = kin.alpha(ma, mb, off, g.plate_edge, g.plate_height) - lim
        self.worst["alpha_cmd_excess"] = max(self.worst["alpha_cmd_excess"], float(ex_cmd.max()))
        self.worst["alpha_meas_excess"] = max(self.worst["alpha_meas_excess"],
                                              float(ex_meas.max()))
        i = int(np.argmax(ex_cmd))
        assert ex_cmd[i] <= 1e-6, (
            f"t={bus.now:.3f}: alpha {ex_cmd[i] + lim[i]:.3f} > L {lim[i]:g} mm on the "
            f"commanded poses of tiles {pairs[i][0]}-{pairs[i][1]} "
            f"({cmd[pairs[i][0]]}, {cmd[pairs[i][1]]}); modes "
            f"{bus.nodes[pairs[i][0]].controller.mode}/{bus.nodes[pairs[i][1]].controller.mode}")
        j = int(np.argmax(ex_meas))
        assert ex_meas[j] <= self.meas_allowance, (
            f"t={bus.now:.3f}: measured alpha {ex_meas[j] + lim[j]:.3f} > L + "
            f"{self.meas_allowance} mm on tiles {pairs[j][0]}-{pairs[j][1]}")
