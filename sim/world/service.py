"""The world process: the MuJoCo array stepped on the array clock, driven by the tiles.

Keys (see :mod:`tilenode.wire.objects`): it takes each tile's leg setpoints on
``dms/world/tile/<id>/cmd`` and publishes the measured legs on ``dms/world/tile/<id>/legs``
every tick (100 Hz), each object's pose on ``dms/object/<name>/pose`` (50 Hz) and its own
status on ``dms/world/status`` (2 Hz). Array time comes from the coordinator's
``dms/clock`` (the same estimator the tiles use); without a coordinator the world keeps
its own time from start.

Each tick the motors advance (:class:`~sim.world.tiles.TileDrives`), the plate servo
targets move linearly to where the motors put the plates by the tick's end, and MuJoCo
steps the tick. When stepping falls more than ``max_behind`` s behind array time, the
world skips ahead (counted in the status) rather than running ever later.
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sim.world.layout import WorldLayout
from sim.world.model import SEGMENT
from sim.world.physics import WorldSim, pose_to_joints
from sim.world.tiles import REST, TileDrives
from sim.world.tracking import pose_message
from tilenode.errors import ParamError
from tilenode.node.clocksync import ClockSync
from tilenode.runtime.transport import Inbox, Publisher, Transport
from tilenode.wire.keys import Keys
from tilenode.wire.messages import Clock, WorldCommand, WorldLegs, WorldStatus, decode, encode

log = logging.getLogger(__name__)

#: After an unstable step the world steps at 1/FINE of its timestep for FINE_TICKS ticks.
FINE, FINE_TICKS = 4, 200
#: A strip closure gap (mm) above which the world steps fine before anything fails: the
#: closures give 0.5–0.6 mm under the tiles' full force; a taut strip that starts to ring
#: between two saturated plates grows past 1 mm a tenth of a second before MuJoCo fails.
STRETCH_FINE = 1.0


@dataclass(frozen=True)
class WorldConfig:
    """How the world runs. Times s, rates Hz, lengths mm."""

    layout: WorldLayout
    timestep: float = 0.0025
    segment: float = SEGMENT
    rate: float = 100.0  # ticks (and leg messages) per simulated second
    pose_rate: float = 50.0
    status_rate: float = 2.0
    max_behind: float = 0.3
    settle: float = 0.5
    prefix: str = "dms"

    def __post_init__(self) -> None:
        checks = (("timestep", self.timestep, 1e-4, 0.01, "s"), ("segment", self.segment, 2.0,
                  100.0, "mm"), ("rate", self.rate, 10.0, 1000.0, "Hz"),
                  ("pose_rate", self.pose_rate, 1.0, 1000.0, "Hz"),
                  ("status_rate", self.status_rate, 0.1, 50.0, "Hz"))
        for name, v, lo, hi, unit in checks:
            if not (math.isfinite(v) and lo <= v <= hi):
                raise ParamError(name.replace("_", "-"), v, f"{lo:g} <= {name} <= {hi:g} {unit}")
        per_tick = 1.0 / (self.rate * self.timestep)
        if per_tick < 1.0 - 1e-9 or abs(per_tick - round(per_tick)) > 1e-6:
            raise ParamError("timestep", self.timestep,
                             f"a whole fraction of the tick 1/rate = {1 / self.rate:g} s "
                             f"(e.g. {1 / self.rate / 5:g}, {1 / self.rate / 4:g} or "
                             f"{1 / self.rate / 2:g} s)")


class World:
    """The world's state and its tick. ``clock`` is the local monotonic clock (s)."""

    def __init__(self, config: WorldConfig, clock: Callable[[], float] = time.monotonic) -> None:
        self.config = config
        self.clock = clock
        lay = config.layout
        self.keys = Keys(config.prefix)
        self.sim = WorldSim(lay, config.timestep, config.segment)
        self.drives = TileDrives(self.sim.ids)
        self.steps_per_tick = max(1, round(1.0 / (config.rate * config.timestep)))
        self.tick_dt = self.steps_per_tick * config.timestep
        self.sync = ClockSync()
        self.inbox = Inbox()
        self.anchor = 0.0  # array time of simulated time 0
        self._local0 = clock()
        self._epoch: int | None = None
        self.skipped = 0.0
        self.unstable = 0
        self._fine_until = 0  # ticks before this one run in substeps (after an instability)
        self.rung = 0  # times a ringing strip (STRETCH_FINE) switched to substeps
        self.ticks = 0
        self.bad_messages = 0
        self._pubs: dict[str, Publisher] = {}
        self._cmd_rows = {self.keys.world_cmd(tid): tid for tid in self.sim.ids}
        self._pose_every = max(1, round(config.rate / config.pose_rate))
        self._status_every = max(1, round(config.rate / config.status_rate))
        self._window = (clock(), time.process_time(), 0.0, 0.0)  # wall, cpu, sim, step cpu
        self._step_cpu = 0.0
        self.last_status: WorldStatus | None = None
        self._q = np.zeros((len(self.sim.ids), 6))
        self.reset()

    # ----- time ---------------------------------------------------------
    def array_time(self, now: float) -> float:
        """Array time (s) at local ``now``: the coordinator's clock if heard, else the
        world's own time since it started."""
        offset = self.sync.advance(now)
        return now - self._local0 if offset is None else now + offset

    @property
    def sim_time(self) -> float:
        """Array time (s) of the simulated state."""
        return self.anchor + self.sim.time

    # ----- set-up -------------------------------------------------------
    def reset(self) -> None:
        """Level plates at rest, strips settled, objects on their tiles."""
        rest = np.tile(np.array(REST), (len(self.sim.ids), 1))
        self.sim.reset(rest)
        self.sim.settle(self.config.settle)
        self._q = pose_to_joints(self.drives.target_poses())
        self.anchor = self.array_time(self.clock()) - self.sim.time

    def attach(self, transport: Transport) -> None:
        """Subscribe to the clock and the tiles' commands; declare the publishers."""
        k = self.keys
        transport.subscribe(k.clock, self.inbox.push)
        transport.subscribe(f"{k.prefix}/world/tile/*/cmd", self.inbox.push)
        keys = [k.world_legs(tid) for tid in self.sim.ids] + \
            [k.object_pose(n) for n in self.sim.objects] + [k.world_status]
        self._pubs = {key: transport.publisher(key) for key in keys}

    # ----- inputs -------------------------------------------------------
    def handle(self, messages: list) -> None:
        """Apply received clock messages and tile commands."""
        for msg in messages:
            try:
                tid = self._cmd_rows.get(msg.key)
                if tid is not None:
                    cmd = decode(WorldCommand, msg.payload)
                    if cmd.theta is not None:
                        self.drives.command(tid, [float(x) for x in cmd.theta])
                    else:
                        self.drives.hold(tid)
                elif msg.key == self.keys.clock:
                    c = decode(Clock, msg.payload)
                    self.sync.observe(c.t, msg.received, c.epoch)
                    if c.epoch != self._epoch:
                        self._epoch = c.epoch
                        self._reanchor(msg.received)
            except ParamError as e:
                self.bad_messages += 1
                log.debug("bad message on %s: %s", msg.key, e)

    def _reanchor(self, now: float) -> None:
        """A new time base (the first clock, or a new coordinator): simulated time carries
        on from the new array time."""
        self.sync.advance(now)
        self.anchor = self.array_time(now) - self.sim.time

    # ----- the tick -----------------------------------------------------
    def tick(self) -> None:
        """Advance one tick: motors, plate targets, physics; then publish.

        When MuJoCo reports an unstable step (a taut strip between stiff plates; MuJoCo then
        resets its data), the tick is run again from the state before it in substeps of a
        quarter of the timestep, and so are the next ``FINE_TICKS`` ticks (counted in
        :attr:`unstable`); only if that fails too is the world reset to rest. A strip that
        rings (a closure gap above ``STRETCH_FINE``) switches to substeps before it fails
        (counted in :attr:`rung`).
        """
        sim = self.sim
        c0 = time.process_time()
        q_end = pose_to_joints(self.drives.step(self.tick_dt))
        q0 = self._q
        saved = sim.save_state()
        fine = self.ticks < self._fine_until
        if not self._physics(q0, q_end, FINE if fine else 1):
            self.unstable += 1
            sim.restore_state(saved)
            self._fine_until = self.ticks + FINE_TICKS
            if fine or not self._physics(q0, q_end, FINE):
                # MuJoCo has reset its data by now (time included): start again at rest,
                # on array time
                log.warning("simulation unstable at array time %.3f s: reset to rest",
                            self.array_time(self.clock()))
                self.reset()
                q_end = self._q
        elif not fine and (gap := sim.stretch()) > STRETCH_FINE:
            self.rung += 1
            self._fine_until = self.ticks + FINE_TICKS
            log.info("strip ringing (closure gap %.2f mm) at array time %.3f s: substeps",
                     gap, self.array_time(self.clock()))
        self._q = q_end
        self._step_cpu += time.process_time() - c0
        self.ticks += 1
        self._publish()

    def _physics(self, q0: np.ndarray, q_end: np.ndarray, split: int) -> bool:
        """Step the tick with the timestep divided by ``split``; False when unstable."""
        sim = self.sim
        n = self.steps_per_tick * split
        dt = self.tick_dt / n
        v = (q_end - q0) / self.tick_dt
        with sim.timestep(dt):
            for s in range(1, n + 1):
                sim.drive(q0 + v * (s * dt), v)
                sim.step_physics()
                if sim.unstable():  # MuJoCo reset its data: stop here
                    return False
        sim.place_corners()
        return not sim.unstable() and bool(np.all(np.isfinite(sim.data.qpos)))

    def _publish(self) -> None:
        t = self.sim_time
        pubs, k = self._pubs, self.keys
        if not pubs:
            return
        theta = self.drives.measured(self.sim.plate_poses())
        speed = self.drives.speed()
        for row, tid in enumerate(self.sim.ids):
            pubs[k.world_legs(tid)].put(encode(WorldLegs(
                t=t, theta=theta[row].tolist(), speed=speed[row].tolist(),
                faults=self.drives.faults(row))))
        if self.ticks % self._pose_every == 0:
            lay = self.config.layout
            for o in self.sim.objects_state():
                pubs[k.object_pose(o.name)].put(encode(pose_message(
                    o.name, t, o.pos, o.quat, o.vel, lay.rows, lay.cols, lay.spacing,
                    lay.edge)))
        if self.ticks % self._status_every == 0:
            status = self.status()
            pubs[k.world_status].put(encode(status))

    def status(self) -> WorldStatus:
        """The status over the interval since the last call."""
        wall0, cpu0, sim0, step0 = self._window
        wall, cpu = self.clock(), time.process_time()
        sim_t = self.sim.time
        dw, dsim, dstep = wall - wall0, sim_t - sim0, self._step_cpu - step0
        self._window = (wall, cpu, sim_t, self._step_cpu)
        self.last_status = WorldStatus(
            t=self.sim_time, rtf=dsim / dw if dw > 0 else 0.0,
            capacity=dsim / dstep if dstep > 0 else 0.0,
            cpu=(cpu - cpu0) / dw if dw > 0 else 0.0,
            behind=max(0.0, self.array_time(wall) - self.sim_time), skipped=self.skipped,
            timestep=self.config.timestep, tiles=self.drives.status(),
            stretch=self.sim.stretch(), unstable=self.unstable, rung=self.rung)
        return self.last_status

    def catch_up(self, now: float, max_ticks: int = 10) -> int:
        """Run the ticks due by local ``now`` (at most ``max_ticks``); skips ahead when
        more than ``max_behind`` s behind. Returns the ticks run."""
        target = self.array_time(now)
        behind = target - self.sim_time
        if behind > self.config.max_behind:
            skip = behind - self.tick_dt
            self.anchor += skip
            self.skipped += skip
        ran = 0
        while ran < max_ticks and self.sim_time + self.tick_dt <= target + 1e-9:
            self.tick()
            ran += 1
        return ran

    async def run(self, stop: asyncio.Event, transport: Transport) -> None:
        """Serve on ``transport`` until ``stop`` is set."""
        self.attach(transport)
        self._reanchor(self.clock())
        self._window = (self.clock(), time.process_time(), self.sim.time, self._step_cpu)
        while not stop.is_set():
            self.handle(self.inbox.drain())
            now = self.clock()
            self.catch_up(now)
            # the next tick is due when array time reaches the end of the next tick
            due = self.sim_time + self.tick_dt - self.array_time(now)
            await asyncio.sleep(min(max(due, 0.0005), self.tick_dt))
