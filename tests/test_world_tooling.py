"""Objects in recordings, ``sim view`` and ``sim plot`` (a synthetic recording, no Zenoh)."""

from __future__ import annotations

import json

import matplotlib.pyplot as plt
import numpy as np
import pytest
from tooling_support import grid, run_sim, states_at

from sim.tooling import plots, schemas
from sim.tooling.objects import body_y, goal_distance, recorded_views
from sim.tooling.recording import McapSink, read_all
from sim.tooling.render import latest_states
from sim.tooling.view import figure_of
from tilenode.wire.keys import Keys
from tilenode.wire.messages import ObjectPose, Over, SteerStatus, encode

TILES = grid(3, 1)
T0 = 1_700_000_000 * 10**9
K = Keys()


def _recording(path: str) -> None:
    """3 s: tiles, a disk rolling from (0, 0) to (240, 0) at 80 mm/s, its steering."""
    with open(path, "wb") as f:
        sink = McapSink(f)
        for k in range(150):
            t = k / 50.0
            ns = T0 + round(t * 1e9) + 1000
            for st in states_at(TILES, t, 1):
                sink.add_json(K.tile_state(st["id"]), st, ns)
            x = min(240.0, 80.0 * t)
            pose = ObjectPose(name="disk", t=t, pos=[x, 0.0, 72.5], quat=[1.0, 0.0, 0.0, 0.0],
                              vel=[80.0, 0.0, 0.0], over=Over(kind="tile", tiles=[[0, 0]]))
            sink.add_payload(K.object_pose("disk"), encode(pose), ns)
            if k % 10 == 0:
                st = SteerStatus(name="disk", t=t, mode="moving", goal=[240.0, 0.0],
                                 distance=240.0 - x, delta=0.0)
                sink.add_payload(K.object_steer("disk"), encode(st), ns)
        sink.close()


@pytest.fixture
def recording(tmp_path):
    path = tmp_path / "objects.mcap"
    _recording(str(path))
    return path


def test_recorded_object_poses_have_their_schema(recording):
    assert schemas.schema_name("dms/object/disk/pose", "dms") == "dms.ObjectPose"
    assert schemas.schema_name("dms/object/disk/steer", "dms") == "dms.SteerStatus"
    assert schemas.schema_name("dms/world/tile/3/legs", "dms") == "dms.WorldLegs"
    msgs = [m for m in read_all(recording) if m.key.endswith("/pose")]
    assert len(msgs) == 150 and {m.schema for m in msgs} == {"dms.ObjectPose"}
    doc = schemas.schema("dms.ObjectPose")
    assert {"name", "t", "pos", "quat", "vel", "over"} <= set(doc["properties"])


def test_view_draws_the_object_its_trail_and_goal(recording, tmp_path, capsys):
    msgs = read_all(recording)
    objs = recorded_views(msgs, "dms", T0 + int(1.5e9))
    assert [o.name for o in objs] == ["disk"] and objs[0].goal == (240.0, 0.0)
    assert objs[0].pos[0] == pytest.approx(80.0 * 1.48, abs=2.0)
    assert len(objs[0].trail) == 75 and np.all(np.diff(objs[0].trail[:, 0]) >= 0)
    assert body_y([1.0, 0.0, 0.0, 0.0]) == pytest.approx([0.0, 1.0, 0.0])
    fig, counts = figure_of(latest_states(msgs, "dms"), 240.0, 100.0, "", objs)
    try:
        gids = {a.get_gid() for a in fig.axes[0].get_lines()}
        assert {"object:disk", "trail:disk", "goal:disk"} <= gids and counts["objects"] == 1
    finally:
        plt.close(fig)
    out = tmp_path / "v.png"
    assert run_sim(["view", str(recording), "--out", str(out), "--at", "2.0"]) == 0
    assert "3 tiles, 2 strips, 1 objects" in capsys.readouterr().err
    assert out.stat().st_size > 10_000


def test_plot_draws_the_distance_to_goal_over_time(recording, tmp_path):
    msgs = read_all(recording)
    dist = goal_distance(msgs, "dms")
    t, d = dist["disk"]
    assert d[0] == pytest.approx(240.0) and d[-1] == pytest.approx(240.0 - 80.0 * 2.98)
    assert t[-1] == pytest.approx(2.98, abs=0.01)
    fig, counts = plots.figure(msgs, "dms")
    try:
        assert len(fig.axes) == 4 and counts["objects"] == 1
        assert fig.axes[3].get_ylabel() == "distance to goal (mm)"
    finally:
        plt.close(fig)
    out = tmp_path / "p.png"
    assert run_sim(["plot", str(recording), "--out", str(out)]) == 0
    assert out.stat().st_size > 10_000
    json.dumps(counts)
