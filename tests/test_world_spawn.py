"""``sim spawn --world``: coordinator, world, steering and tiles as OS processes over Zenoh
(a 1 × 2 array, to keep the machine free)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest

pytest.importorskip("mujoco")

from sim.spawn import SpawnConfig
from sim.world.live import LiveArray

pytestmark = pytest.mark.timeout(150)
TILE_ARGS = ("--neighbour-timeout", "0.5", "--clock-timeout", "0.5", "--overrun-limit", "50")


def test_spawned_world_drives_tiles_publishes_poses_and_takes_goals() -> None:
    cfg = SpawnConfig(grid="1x2", pattern=json.dumps({"preset": "B", "phi_max": 0.0,
                                                      "h_max": 0.0}),
                      tolerance=29.0, world=("disk@0,0",), tile_args=TILE_ARGS)
    with LiveArray(cfg) as live:
        assert live.monitor is not None and live.watch is not None
        assert live.monitor.wait_for(lambda m: live.all_active(), 90.0), \
            live.procs.log("tile1")[-1500:] + live.procs.log("world")[-1500:]
        states = live.monitor.snapshot()
        assert {s.backend for s in states.values()} == {"world"}
        watch = live.watch
        assert watch.wait_for(lambda w: w.status is not None, 10.0)
        n0, t0 = len(watch.path("disk")), time.monotonic()
        time.sleep(2.0)
        path = watch.path("disk")
        rate = (len(path) - n0) / (time.monotonic() - t0)
        assert rate >= 30.0, f"{rate:.1f} poses/s"  # the world sends 50 Hz
        p = path[-1]
        assert p.over.kind == "tile" and p.over.tiles == [[0, 0]]
        assert abs(p.pos[0]) < 10 and abs(p.pos[2] - 72.5) < 2.0  # on the level plate
        assert watch.status.tiles == {"1": "ok", "2": "ok"}
        env = {**os.environ, "PYTHONPATH": os.getcwd()}
        res = subprocess.run(
            [sys.executable, "-m", "coordinator", "goal", "disk", "1,0", "--connect",
             live.procs.endpoint, "--timeout", "10"],
            capture_output=True, text=True, timeout=30, env=env)
        assert res.returncode == 0, res.stderr
        assert res.stdout.startswith("disk: moving") and "mm from the goal" in res.stdout
        assert watch.wait_for(lambda w: "disk" in w.steer and w.steer["disk"].goal ==
                              [240.0, 0.0], 10.0)
        bad = subprocess.run(
            [sys.executable, "-m", "coordinator", "goal", "disk", "5,0", "--connect",
             live.procs.endpoint, "--timeout", "10"],
            capture_output=True, text=True, timeout=30, env=env)
        assert bad.returncode == 1 and "unreachable" in bad.stdout
        assert "not on the 1x2 array" in bad.stdout
        codes = live.stop()
    assert all(c == 0 for c in codes.values()), codes
