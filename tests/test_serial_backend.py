"""The serial backend against the firmware emulator on a real pty."""

from __future__ import annotations

import asyncio
import time
from types import SimpleNamespace

import numpy as np
import pytest
import serial.tools.list_ports
from serial_helpers import STOPPED, Rig, drive, network, no_leaks  # noqa: F401

from tilenode.errors import ParamError
from tilenode.hardware.backends.serial import SerialBackend, find_port
from tilenode.hardware.serialproto import (
    Config,
    Direction,
    GetState,
    Mode,
    NackCode,
    Ping,
    Pong,
    SetLegs,
    State,
)

pytestmark = pytest.mark.usefixtures("no_leaks")
A = np.array([0.5, 0.6, 0.7])
B = np.array([0.9, 0.3, 0.4])


async def test_follows_commands_and_reports_what_the_emulator_measured(tmp_path):
    async with Rig(tmp_path) as rig:
        b, tile = rig.backend, rig.em.tile
        model = tile.model
        sent: list[State] = []
        measure = tile.state

        def recording_state() -> State:  # what the emulated board measured and sent
            sent.append(measure())
            return sent[-1]

        tile.state = recording_state
        await drive(b, A, 0.25)
        moving = b.read()
        assert np.abs(moving.speed).max() > 0.5
        # mid-move, the report is exactly (float32) one of the board's recent STATEs
        recent = [(np.float32(x.theta), np.float32(x.speed)) for x in sent[-50:]]
        assert any(np.array_equal(th, moving.theta) and np.array_equal(sp, moving.speed)
                   for th, sp in recent)
        await drive(b, A, 0.5)
        s = b.read()
        assert s.connected and s.faults == ()
        assert np.allclose(s.theta, A, atol=3e-3)
        assert np.allclose(s.theta, model.theta, atol=1e-3)  # float32 + one period
        assert np.allclose(model.target, A)
        assert rig.backend.board_mode == Mode.TRACKING
        assert s.counters["crc_errors"] == 0 and s.counters["rx_frames"] > 50
        assert rig.em.tile.state().last_seq > 0


async def test_unplug_faults_then_replug_holds_from_the_measured_pose(tmp_path):
    async with Rig(tmp_path) as rig:
        b, em = rig.backend, rig.em
        await drive(b, A, 0.7)
        em.unplug()
        await drive(b, B, 0.4)  # the agent keeps commanding: dropped while unplugged
        s = b.read()
        assert not s.connected and "unplugged" in s.faults
        assert np.allclose(em.tile.model.target, A)  # B never reached the board
        em.replug()
        assert await b.wait_connected(5.0)
        await asyncio.sleep(0.3)  # no new command yet: the board holds
        s = b.read()
        assert s.connected and s.counters["reconnects"] == 1
        assert em.tile.mode is Mode.IDLE and np.abs(em.tile.model.speed).max() < STOPPED
        # the measured pose is re-read (the board's, near A), B was never applied
        assert np.allclose(s.theta, em.tile.model.theta, atol=2e-3)
        assert np.abs(s.theta - A).max() < 0.02 and np.allclose(em.tile.model.target, A)
        await drive(b, B, 0.7)  # the agent resumes
        assert np.allclose(b.read().theta, B, atol=3e-3)


async def test_corrupted_frame_storm_counts_and_control_continues(tmp_path):
    async with Rig(tmp_path) as rig:
        b, em = rig.backend, rig.em
        em.faults.corrupt, em.faults.drop = 0.3, 0.05
        await drive(b, A, 0.8)
        em.inject_noise(2000)
        await drive(b, A, 0.2)
        c = b.read().counters
        assert c["crc_errors"] + c["framing_errors"] > 20
        assert c["seq_gaps"] > 5
        assert c["board_rx_errors"] > 5
        em.faults.corrupt = em.faults.drop = 0.0
        await drive(b, A, 0.2)
        s = b.read()
        assert s.connected and np.allclose(s.theta, A, atol=5e-3)
        assert em.stats["corrupted"] > 20 and em.stats["dropped"] > 0


async def test_watchdog_stops_the_motors_when_the_host_goes_silent(tmp_path):
    async with Rig(tmp_path) as rig:
        b, model = rig.backend, rig.em.tile.model
        await drive(b, [1.2, 1.2, 1.2], 0.15)
        assert np.abs(model.speed).min() > 1.0
        t0 = time.monotonic()
        await asyncio.sleep(0.03)
        # not before the watchdog time (unless a host stall took this check past it: the
        # board's clock runs on while the process is stopped; seen once under CI's load)
        assert np.abs(model.speed).min() > 1.0 or time.monotonic() - t0 > 0.08
        while np.abs(model.speed).max() >= STOPPED and time.monotonic() - t0 < 2.0:
            await asyncio.sleep(0.005)
        stopped_after = time.monotonic() - t0
        # 100 ms watchdog + 50 ms ramp (3 rad/s at 60 rad/s²) + settling + scheduling slack
        assert stopped_after < 0.6
        for _ in range(200):  # the next STATE reports it
            s = b.read()
            if np.abs(s.speed).max() < STOPPED:
                break
            await asyncio.sleep(0.005)
        assert "watchdog" in s.faults and np.abs(s.speed).max() < STOPPED
        assert max(s.theta) < 1.19  # stopped short of the target


async def test_forwarding_to_a_neighbour_tile(tmp_path):
    net = network((1, Direction.E, 2), ids=(1, 2))
    async with Rig(tmp_path, net) as rig:
        b = rig.backend
        assert rig.backend.identity.neighbours == 1 << Direction.E
        src, pong = await b.forward(Ping(5), direction="E", hops=1)
        assert (src, pong.token) == (2, 5) and isinstance(pong, Pong)
        src, nack = await b.forward(SetLegs((0.4, 0.4, 0.4)), tile_id=2, hops=2)
        assert src == 2 and nack.code == NackCode.FORBIDDEN  # a neighbour only makes safer
        src, st = await b.forward(GetState(), tile_id=2)
        assert src == 2 and isinstance(st, State)
        assert np.allclose(st.theta, net.tiles[2].model.theta, atol=1e-3)
        assert np.allclose(st.theta, 0.0, atol=1e-3)
        assert np.allclose(net.tiles[1].model.theta, 0.0)
        with pytest.raises(ParamError):
            await b.forward(Ping(1))


async def test_configure_changes_the_board(tmp_path):
    async with Rig(tmp_path) as rig:
        ok = await rig.backend.configure(Config(40, 0, 80, 200, 2.0, 50.0, 200, 50))
        assert ok and rig.em.tile.model.config.watchdog == 0.2
        assert rig.em.tile.state_rate_hz == 50
        assert not await rig.backend.configure(Config(40, 0, 80, 200, -1, 50.0, 200, 50))


async def test_auto_port_by_serial_number_and_wrong_tile(tmp_path, monkeypatch):
    rig = Rig(tmp_path)
    fake = [SimpleNamespace(device="/dev/null-not", serial_number="X", vid=0x16C0, pid=0x483),
            SimpleNamespace(device=rig.em.path, serial_number="T1", vid=0x16C0, pid=0x483)]
    monkeypatch.setattr(serial.tools.list_ports, "comports", lambda: fake)
    rig.backend_kw.update(port="auto", serial_number="T1", tile_id=1)
    async with rig:
        assert rig.backend.read().connected
    rig2 = Rig(tmp_path)
    rig2.em.start()
    wrong = SerialBackend(port=rig2.em.path, tile_id=7)
    try:
        await wrong.open()
        assert not await wrong.wait_connected(0.5)
        assert "wrong_tile" in wrong.read().faults
    finally:
        await wrong.close()
        rig2.em.stop()


def test_find_port_and_parameter_errors():
    ports = [SimpleNamespace(device="/dev/a", serial_number="1", vid=0x16C0, pid=0x483),
             SimpleNamespace(device="/dev/b", serial_number="2", vid=0x16C0, pid=0x483),
             SimpleNamespace(device="/dev/c", serial_number="3", vid=0x1234, pid=0x1)]
    assert find_port(ports, serial_number="2") == "/dev/b"
    assert find_port(ports, vid_pid="1234:0001") == "/dev/c"
    with pytest.raises(LookupError, match="2 serial ports"):
        find_port(ports)  # two Teensys: ambiguous
    with pytest.raises(LookupError, match="0 serial ports"):
        find_port(ports, serial_number="9")
    with pytest.raises(ParamError, match="vid_pid"):
        SerialBackend(vid_pid="16c0-0483")
    with pytest.raises(ParamError, match="baudrate"):
        SerialBackend(port="/dev/x", baudrate=0)
    with pytest.raises(ParamError, match="tile_id"):
        SerialBackend(port="/dev/x", tile_id=70000)


async def test_missing_port_reports_unplugged_and_read_never_blocks(tmp_path):
    b = SerialBackend(port=str(tmp_path / "nothing"))
    await b.open()
    try:
        t0 = time.monotonic()
        for _ in range(200):
            s = b.read()
        assert time.monotonic() - t0 < 0.5  # 200 reads while the link thread retries
        for _ in range(200):
            if b.last_error:
                break
            await asyncio.sleep(0.005)
        s = b.read()
        assert not s.connected and s.faults == ("unplugged",) and np.all(np.isnan(s.theta))
        assert b.last_error.startswith("unplugged:") and "nothing" in b.last_error
        b.command([0.1, 0.2, 0.3])  # dropped, never raises
    finally:
        await b.close()
    await b.close()
    assert b.read().faults == ("closed",)


async def test_delay_injection_adds_latency_both_ways_and_control_still_works(tmp_path):
    import serial as pyserial

    from tilenode.hardware.serialproto import Decoder, Hello, Identify, encode

    rig = Rig(tmp_path)
    rig.em.faults.delay = 0.04
    rig.em.start()
    try:
        with pyserial.Serial(rig.em.path, timeout=0.01) as port:
            port.reset_input_buffer()
            dec = Decoder()
            t0 = time.monotonic()
            port.write(encode(Hello(), 1))
            got = []
            while not any(isinstance(f.msg, Identify) for f in got):
                got += dec.feed(port.read(64))
                assert time.monotonic() - t0 < 2.0
            assert time.monotonic() - t0 >= 0.08  # 40 ms in, 40 ms out
    finally:
        rig.em.stop()
    rig = Rig(tmp_path)
    rig.em.faults.delay = 0.02
    async with rig:
        await drive(rig.backend, A, 0.8)
        assert np.allclose(rig.backend.read().theta, A, atol=5e-3)


def test_backoff_is_exponential_jittered_and_capped():
    from tilenode.hardware.backends.serial_util import backoff_delay

    assert [backoff_delay(k, 0.999999) for k in range(4)] == pytest.approx(
        [0.05, 0.1, 0.2, 0.4], rel=1e-5)
    assert backoff_delay(0, 0.0) == pytest.approx(0.025)  # jitter: x0.5 .. x1
    assert backoff_delay(10, 0.999999) == pytest.approx(2.0, rel=1e-5)
    assert backoff_delay(10_000, 0.5) == pytest.approx(1.5)


async def test_reconnect_attempts_back_off(tmp_path):
    from tilenode.hardware.backends.serial_link import SerialLink

    calls = []

    def opener():
        calls.append(time.monotonic())
        raise FileNotFoundError("no such file")

    link = SerialLink(opener, time.monotonic, seed=3)
    link.start()
    await asyncio.sleep(1.2)
    link.stop()
    link.join(2.0)
    gaps = np.diff(calls)
    # 25-50, 50-100, 100-200, 200-400, 400-800 ms: at most 6 attempts in 1.2 s
    assert 3 <= len(calls) <= 6
    assert np.all(np.diff(gaps) > 0) and gaps[-1] > 0.1
    assert link.snapshot().faults == ("closed",) and not link.snapshot().connected


def test_cli_flags_map_to_backend_options():
    import argparse

    from tilenode.hardware.backends.serial_util import add_serial_arguments, serial_options

    p = argparse.ArgumentParser()
    add_serial_arguments(p)
    opts = serial_options(p.parse_args(["--port", "auto", "--serial-number", "T7",
                                        "--vid-pid", "16c0:0483"]))
    assert opts == {"port": "auto", "serial_number": "T7", "vid_pid": "16c0:0483",
                    "baudrate": 1_000_000}
    assert SerialBackend(**opts).serial_number == "T7"


async def test_reordered_frames_are_detected_and_stale_setpoints_refused(tmp_path):
    async with Rig(tmp_path) as rig:
        b, em = rig.backend, rig.em
        em.faults.delay, em.faults.delay_p = 0.03, 0.3  # 30 % of frames overtaken
        await drive(b, A, 1.0)
        c = b.read().counters
        assert em.stats["delayed"] > 20
        assert c["reordered"] + c["stale"] > 5      # late STATE frames, ignored
        assert c["nacks"] > 0                       # board refused overtaken SET_LEGS
        assert b.read().connected and np.allclose(b.read().theta, A, atol=5e-3)


async def test_board_reporting_on_request_only_is_polled(tmp_path):
    from tilenode.hardware.emulator import TileFirmware, TileNetwork

    net = TileNetwork()
    net.add(TileFirmware(1, state_rate_hz=0))
    async with Rig(tmp_path, net) as rig:
        await drive(rig.backend, A, 0.8)
        s = rig.backend.read()
        assert s.connected and s.faults == () and s.counters["timeouts"] == 0
        assert np.allclose(s.theta, A, atol=5e-3)


async def test_silent_board_times_out_then_reconnects(tmp_path):
    async with Rig(tmp_path) as rig:
        b, em = rig.backend, rig.em
        em.faults.drop = 1.0  # the cable is in, nothing gets through
        await asyncio.sleep(0.6)
        s = b.read()
        assert "timeout" in s.faults and s.counters["timeouts"] >= 1
        await asyncio.sleep(1.0)
        assert not b.read().connected  # gave up on the session after link_timeout
        em.faults.drop = 0.0
        assert await b.wait_connected(5.0)
        assert b.read().counters["reconnects"] == 1 and b.read().faults == ()
