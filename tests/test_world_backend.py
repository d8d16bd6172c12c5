"""The world process on a transport and the tiles' world backend (in-memory hub; a 1 × 2
array at a coarse timestep so every test runs in seconds)."""

from __future__ import annotations

import asyncio
import math

import numpy as np
import pytest

pytest.importorskip("mujoco")

from sim.world.layout import make_layout
from sim.world.service import World, WorldConfig
from tilenode.analysis import kinematics as kin
from tilenode.errors import ParamError
from tilenode.hardware import backends
from tilenode.runtime.memory import MemoryHub
from tilenode.wire.keys import Keys
from tilenode.wire.messages import ObjectPose, WorldCommand, WorldLegs, WorldStatus, decode, encode

K = Keys()
TILTED = np.array([0.0, -0.15, 70.0])  # tile 1 tilts down towards −x (δ = 0, φ < 0)


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def _world(clock, objects=("cylinder@0,0",)) -> World:
    lay = make_layout("1x2", 240, 100, list(objects))
    return World(WorldConfig(layout=lay, timestep=0.005, settle=0.2), clock)


def _run(world: World, clock: FakeClock, seconds: float, every=None) -> None:
    """Advance the fake clock in 10 ms steps, letting the world catch up each time."""
    for k in range(round(seconds / 0.01)):
        clock.now += 0.01
        if every is not None:
            every(k)
        world.handle(world.inbox.drain())
        world.catch_up(clock.now)


def test_world_publishes_legs_at_its_rate_and_poses_at_50_hz() -> None:
    clock = FakeClock()
    hub = MemoryHub(clock)
    world = _world(clock)
    world.attach(hub.transport("world"))
    got: dict[str, list] = {"legs": [], "pose": [], "status": []}
    obs = hub.transport("observer")
    obs.subscribe(K.world_legs(1), lambda m: got["legs"].append(decode(WorldLegs, m.payload)))
    obs.subscribe(K.all_object_poses, lambda m: got["pose"].append(decode(ObjectPose, m.payload)))
    obs.subscribe(K.world_status, lambda m: got["status"].append(decode(WorldStatus, m.payload)))
    _run(world, clock, 2.0)
    assert 195 <= len(got["legs"]) <= 201  # 100 Hz
    poses = got["pose"]
    assert 97 <= len(poses) <= 101  # 50 Hz, above the 30 Hz a tracker must reach
    p = poses[-1]
    assert p.name == "cylinder" and p.over.kind == "tile" and p.over.tiles == [[0, 0]]
    assert math.dist(p.pos[:2], (0.0, 0.0)) < 2.0 and p.pos[2] == pytest.approx(90.0, abs=1.0)
    assert np.all(np.diff([q.t for q in poses]) > 0)  # array time runs forward
    assert len(got["status"]) == 4 and got["status"][-1].tiles == {"1": "idle", "2": "idle"}
    # at rest, the legs read the level rest pose
    rest, _ = kin.inverse(np.array([0.0, 0.0, 70.0]))
    assert np.allclose(got["legs"][-1].theta, rest, atol=2e-3)


def test_a_commanded_tilt_moves_the_plate_and_rolls_the_cylinder_downhill() -> None:
    clock = FakeClock()
    hub = MemoryHub(clock)
    world = _world(clock)
    world.attach(hub.transport("world"))
    tile = hub.transport("tile1")
    theta, ok = kin.inverse(TILTED)
    assert ok
    cmd = encode(WorldCommand(theta=theta.tolist()))
    _run(world, clock, 1.5, every=lambda k: tile.put(K.world_cmd(1), cmd))
    meas = world.sim.plate_poses()[0]
    assert meas[1] == pytest.approx(TILTED[1] * -1, abs=0.01)  # canonical: φ ≥ 0, δ = π
    assert math.cos(meas[0]) == pytest.approx(-1.0, abs=1e-3)
    x = world.sim.objects_state()[0].pos[0]
    assert x < -20.0  # rolled towards −x, down the plate
    assert world.drives.status() == {"1": "ok", "2": "idle"}
    # the tile falls silent: its motors stop on the watchdog, and say so
    _run(world, clock, 0.3)
    assert world.drives.status()["1"] == "watchdog" and world.drives.faults(0) == ["watchdog"]


def test_world_skips_ahead_when_it_falls_behind_array_time() -> None:
    clock = FakeClock()
    world = _world(clock, ())
    world.attach(MemoryHub(clock).transport("world"))
    clock.now += 2.0  # a 2 s stall
    world.catch_up(clock.now)
    assert world.skipped == pytest.approx(2.0 - world.tick_dt, abs=0.02)
    assert abs(world.array_time(clock.now) - world.sim_time) < 0.02


def test_world_config_names_a_bad_setting() -> None:
    lay = make_layout("1x2", 240, 100)
    with pytest.raises(ParamError) as e:
        WorldConfig(layout=lay, timestep=0.05)
    assert e.value.field == "timestep"
    with pytest.raises(ParamError):
        WorldConfig(layout=lay, timestep=0.004, rate=200.0)  # a tick shorter than a step


def test_world_command_needs_theta_or_hold() -> None:
    with pytest.raises(ParamError) as e:
        decode(WorldCommand, b"{}")
    assert e.value.field == "theta"
    assert decode(WorldCommand, b'{"hold": true}').hold


@pytest.mark.timeout(60)
def test_world_backend_reads_the_world_and_reports_it_lost() -> None:
    async def main() -> None:
        hub = MemoryHub()
        world = _world(hub.clock)
        stop = asyncio.Event()
        backend = backends.create("world", tile_id=1, transport=hub.transport("tile1"),
                                  timeout=0.3, wait=5.0)
        state = backend.read()
        assert not state.connected and state.faults == ("no world",)
        task = asyncio.create_task(world.run(stop, hub.transport("world")))
        await backend.open()
        assert backend.read().connected
        theta, _ = kin.inverse(TILTED)
        for _ in range(100):  # 1 s of commands at 100 Hz
            backend.command(theta)
            await asyncio.sleep(0.01)
        state = backend.read()
        assert state.connected and state.faults == ()
        for legs in (state.theta, state.speed):  # plain floats, as from every backend
            assert type(legs) is tuple and len(legs) == 3 and all(type(x) is float for x in legs)
        assert np.allclose(state.theta, theta, atol=0.02)  # where the plate is
        stop.set()
        await task
        await asyncio.sleep(0.5)
        state = backend.read()
        assert not state.connected and state.faults == ("world lost",)
        assert np.allclose(state.theta, theta, atol=0.02)  # the last known legs
        await backend.close()

    asyncio.run(main())


def test_sim_world_refuses_a_layout_whose_material_cannot_span(capsys) -> None:
    from sim.cli import main

    assert main(["world", "--grid", "3x3", "--spacing", "240", "--material", "80",
                 "--object", "cylinder@0,0"]) == 2
    err = capsys.readouterr().err
    assert "sim world: error: material=80.0 is not allowed" in err and "cannot span" in err


def test_an_unstable_world_starts_again_at_rest_on_array_time() -> None:
    clock = FakeClock()
    world = _world(clock)
    world.attach(MemoryHub(clock).transport("world"))
    _run(world, clock, 0.5)
    world.sim.data.qvel[6] = 1e12  # a strip link spinning: MuJoCo cannot step this
    _run(world, clock, 0.3)
    assert world.unstable == 1
    assert abs(world.array_time(clock.now) - world.sim_time) < 0.02  # no jump in time
    assert world.skipped < 0.05
    pos = world.sim.objects_state()[0].pos
    assert math.dist(pos[:2], (0.0, 0.0)) < 2.0 and pos[2] == pytest.approx(90.0, abs=1.0)
