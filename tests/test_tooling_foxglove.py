"""The optional Foxglove bridge: scene entities, and a live run logged into an MCAP sink."""

from __future__ import annotations

import threading
import time

import pytest
from tooling_support import client, free_port, grid, publish_run, router, states_at

fox = pytest.importorskip("foxglove")

from mcap.reader import make_reader  # noqa: E402

from sim.tooling import foxglove_bridge as fb  # noqa: E402
from sim.tooling import scene  # noqa: E402


def test_scene_entities_one_per_tile_and_strip():
    states = {str(s["id"]): s for s in states_at(grid(5, 2), 0.5, 2)}
    tiles, strips = scene.build(states, 240.0)
    ents = fb.scene_entities(tiles, strips, 1_700_000_000_123_456_789)
    assert len(ents) == 10 + 13
    assert len(fb.scene_update(tiles, strips, 0).encode()) > 5000


def test_bridge_logs_every_message_and_the_scene(tmp_path):
    path = tmp_path / "fox.mcap"
    server = fox.start_server(name="test", host="127.0.0.1", port=free_port())
    writer = fox.open_mcap(str(path))
    bridge = fb.Bridge("dms", 240.0, None)
    try:
        with router() as (port, _r), client(port) as pub, client(port) as sub_s:
            sub = sub_s.declare_subscriber("dms/**", bridge.on_sample)
            time.sleep(0.2)
            t = threading.Thread(target=publish_run, args=(pub, grid(3, 1), 0.5, 50.0, 0.2))
            t.start()
            fb.run(bridge, rate=10.0, duration=0.8)
            t.join(5)
            sub.undeclare()
            bridge.pump()
    finally:
        bridge.close()
        writer.close()
        server.stop()
    assert len(bridge.states) == 3 and bridge.scenes >= 6
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    per_channel = summary.statistics.channel_message_counts
    counts = {summary.channels[c].topic: n for c, n in per_channel.items()}
    assert counts["dms/tile/0/state"] == 25 and counts["dms/pattern"] == 2
    assert counts[fb.SCENE_TOPIC] == bridge.scenes
    schemas = {s.name for s in summary.schemas.values()}
    assert {"dms.TileState", "foxglove.SceneUpdate"} <= schemas


def test_foxglove_command_runs_for_a_duration(capsys):
    from tooling_support import run_sim, zargs

    with router() as (port, _r):
        assert run_sim(["foxglove", "--port", str(free_port()), "--duration", "0.3",
                        *zargs(port)]) == 0
        assert run_sim(["foxglove", "--port", "70000", *zargs(port)]) == 2
    err = capsys.readouterr().err
    assert "ws://127.0.0.1:" in err and "port=70000" in err
