"""The whole loop on the virtual clock (sim.world.virtual): real agents with world
backends, the coordinator, the world and the steering, on small arrays (seconds of CPU)."""

from __future__ import annotations

import json
import math

import pytest

pytest.importorskip("mujoco")

from sim.world import service
from sim.world.layout import make_layout
from sim.world.steer import SteerConfig
from sim.world.virtual import VirtualWorld

pytestmark = pytest.mark.timeout(300)
TOL = 29.0  # mm: what B with the paper's slack and S100_240 need at D=240, L=100


def _world(grid: str, obj: str, seed: int = 3) -> VirtualWorld:
    lay = make_layout(grid, 240, 100, [obj])
    sc = SteerConfig(rows=lay.rows, cols=lay.cols, roll_phi=0.3265, slide_preset="S100_240")
    vw = VirtualWorld(lay, tolerance=TOL, steer=sc, seed=seed)
    vw.run(3.0)
    return vw


def test_the_disk_is_brought_to_the_goal_tile_and_held_there() -> None:
    vw = _world("1x2", "disk@0,0")
    assert set(vw.modes().values()) == {"active"}  # armed through their world backends
    vw.put("dms/object/disk/goal", json.dumps({"tile": [1, 0]}).encode())
    t_goal = vw.latest("disk").t
    vw.run(90.0, lambda w: w.steer.steering["disk"].mode == "holding")
    assert vw.steer.steering["disk"].mode == "holding"
    t_held = vw.latest("disk").t
    assert t_held - t_goal < 80.0
    start = len(vw.poses["disk"])
    vw.run(5.0)
    stay = vw.poses["disk"][start:]
    assert stay[-1].t - t_held >= 4.9
    assert max(math.hypot(p.pos[0] - 240.0, p.pos[1]) for p in stay) <= 40.0  # mm
    assert [s.mode for s in vw.steer_log][-1] == "holding"
    assert "moving" in [s.mode for s in vw.steer_log]
    # every move went through the coordinator: its pattern versions count them
    assert vw.coordinator.book.active is not None and vw.coordinator.book.active.version >= 3
    assert vw.world.unstable == 0


def test_a_killed_tile_under_the_object_holds_its_neighbours_and_the_object_is_stuck() -> None:
    vw = _world("1x3", "disk@1,0")
    vw.put("dms/object/disk/goal", json.dumps({"tile": [2, 0]}).encode())
    vw.run(2.0)
    assert vw.latest("disk").over.tiles == [[1, 0]]
    vw.kill_tile(2)  # tile (1, 0), under the disk
    ticks = vw.world.ticks
    vw.run(4.0)
    assert vw.modes() == {1: "hold", 3: "hold"}  # its neighbours stop
    assert vw.world.ticks - ticks == pytest.approx(400, abs=2)  # the world runs on
    assert vw.world.drives.status()["2"] == "watchdog"  # nothing commands that plate
    s = vw.steer.steering["disk"]
    assert s.mode == "stuck" and "tile (1,0) near the object is down" in s.reason
    assert vw.steer_log[-1].mode == "stuck"


def _row_along_minus_x(monkeypatch: pytest.MonkeyPatch,
                       fine_at: float) -> tuple[VirtualWorld, float]:
    """The disk carried from tile (2, 0) along −x, ``STRETCH_FINE`` set to ``fine_at`` mm;
    the world and the disk's time (s) when the pattern was set."""
    monkeypatch.setattr(service, "STRETCH_FINE", fine_at)
    vw = VirtualWorld(make_layout("1x3", 240, 100, ["disk@2,0"]), tolerance=TOL)
    vw.run(3.0)
    t0 = vw.latest("disk").t
    # a heading 0.01 rad off −x: the strips between the saturated plates go taut enough
    # to ring on the way (exactly −x they stay just under STRETCH_FINE)
    vw.put("dms/pattern/set",
           json.dumps({"preset": "S100_240", "delta": math.pi + 0.01}).encode())
    vw.run(30.0, lambda w: w.latest("disk").pos[0] < -75.0)  # past (0, 0)'s far edge
    return vw, t0


def test_a_strip_that_rings_is_stepped_fine_before_the_world_fails(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The 6-state row carries the disk along −x as along +x (22.8 s over three tiles):
    a strip going taut between two saturated plates rings, and the world steps it in
    substeps (``rung``) instead of failing and restarting at rest with the disk back on
    its first tile (which it does with the substeps switched off)."""
    vw, t0 = _row_along_minus_x(monkeypatch, service.STRETCH_FINE)
    p = vw.latest("disk")
    assert p.pos[0] < -75.0 and p.t - t0 < 28.0
    assert vw.world.unstable == 0 and vw.world.rung >= 1
    status = vw.world.status()
    assert status.rung == vw.world.rung and status.unstable == 0  # what `dms/world/status` says
    off, _ = _row_along_minus_x(monkeypatch, math.inf)  # no substeps for a ringing strip
    assert off.world.rung == 0 and off.world.unstable >= 1
    assert off.latest("disk").pos[0] > 0.0  # back at rest, the disk nowhere near (0, 0)
