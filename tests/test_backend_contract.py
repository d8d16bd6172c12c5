"""One contract for every backend: the simulated one, serial + the Python emulator on a pty,
and serial + the reference firmware's host build (firmware/) on a pty."""

from __future__ import annotations

import asyncio
import dataclasses
import math

import numpy as np
import pytest
from serial_helpers import (  # noqa: F401
    STOPPED,
    FirmwareRig,
    Rig,
    TruthMotors,
    drive,
    no_leaks,
)

from tilenode.core.geometry import DEFAULT_GEOMETRY
from tilenode.errors import ParamError
from tilenode.hardware.backends import LegState
from tilenode.hardware.backends.sim import SimBackend

pytestmark = pytest.mark.usefixtures("no_leaks")
G = DEFAULT_GEOMETRY


class SimHarness:
    """SimBackend in simulated time: :meth:`run` advances the model, no sleeping."""

    def __init__(self, tmp_path) -> None:
        self.backend = SimBackend()

    async def __aenter__(self) -> SimHarness:
        await self.backend.open()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.backend.close()

    @property
    def motors(self):
        return self.backend.model

    async def run(self, seconds: float, theta=None) -> None:
        for _ in range(round(seconds / 0.02)):
            if theta is not None:
                self.backend.command(theta)
            self.backend.advance(0.02)


class SerialHarness:
    """SerialBackend on the emulator's pty, in real time."""

    def __init__(self, tmp_path) -> None:
        self.rig = Rig(tmp_path)

    async def __aenter__(self) -> SerialHarness:
        await self.rig.__aenter__()
        self.backend = self.rig.backend
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.rig.__aexit__(*exc)

    @property
    def motors(self):
        return self.rig.em.tile.model

    async def run(self, seconds: float, theta=None) -> None:
        if theta is None:
            await asyncio.sleep(seconds)
        else:
            await drive(self.backend, theta, seconds)


class FirmwareHarness(SerialHarness):
    """SerialBackend on the host-built firmware's pty, in real time."""

    def __init__(self, tmp_path) -> None:
        self.rig = FirmwareRig(tmp_path)

    @property
    def motors(self):
        return TruthMotors(self.rig.board)


@pytest.fixture(params=[SimHarness, SerialHarness, FirmwareHarness],
                ids=["sim", "serial", "firmware"])
async def harness(request, tmp_path):
    async with request.param(tmp_path) as h:
        yield h


async def test_read_returns_a_well_formed_state(harness):
    s = harness.backend.read()
    assert isinstance(s, LegState) and s.connected
    for legs in (s.theta, s.speed):  # plain floats across the interface, every backend
        assert type(legs) is tuple and len(legs) == 3 and all(type(x) is float for x in legs)
    assert np.all(np.isfinite(s.theta)) and min(s.theta) >= G.theta_min - 1e-6
    assert isinstance(s.faults, tuple) and isinstance(s.counters, dict)


async def test_beyond_limit_setpoints_never_reach_the_motors(harness):
    b = harness.backend
    sent = b.command([-0.5, 0.6, 5.0])
    assert sent == (G.theta_min, 0.6, G.theta_max)
    await harness.run(0.8, [-0.5, 0.6, 5.0])
    m = harness.motors
    assert np.allclose(m.target, sent, atol=1e-6)  # float32 on the wire
    assert np.all(m.theta >= G.theta_min) and np.all(m.theta <= G.theta_max + 1e-9)
    assert np.allclose(b.read().theta, sent, atol=5e-3)
    for bad in ([np.nan, 0.1, 0.1], [0.1, 0.2], [np.inf, 0, 0]):
        with pytest.raises(ParamError, match="theta"):
            b.command(bad)
    assert np.allclose(m.target, sent, atol=1e-6)


async def test_converges_to_a_setpoint(harness):
    target = np.array([0.3, 0.8, 0.5])
    await harness.run(1.0, target)
    s = harness.backend.read()
    assert np.allclose(s.theta, target, atol=3e-3)
    assert np.abs(s.speed).max() < 0.05


async def test_hold_stops_motion_and_stays(harness):
    b = harness.backend
    await harness.run(0.15, [1.2, 1.2, 1.2])
    assert np.abs(b.read().speed).max() > 1.0
    b.hold()
    await harness.run(0.3)
    first = b.read()
    assert np.abs(first.speed).max() < STOPPED
    assert max(first.theta) < 1.1  # stopped well short of the target
    await harness.run(0.2)
    assert np.abs(np.subtract(b.read().theta, first.theta)).max() < 3e-3


async def test_close_twice_is_safe(harness):
    await harness.backend.close()
    await harness.backend.close()


def test_sim_command_of_plain_floats_is_the_array_path() -> None:
    """Tuples and lists of three floats take a shortcut through Backend.command: the same
    clamp, the same plain floats back, and NaN or ±inf anywhere is refused with the same
    ParamError before anything reaches the model."""
    fast, slow = SimBackend(), SimBackend()
    for theta in ((-0.5, 0.6, 5.0), [0.1, 0.2, 0.3], (G.theta_max, G.theta_min, 0.7)):
        sent = fast.command(theta)
        assert type(sent) is tuple and all(type(x) is float for x in sent)
        assert sent == slow.command(np.array(theta))
        assert fast.model.target.tolist() == slow.model.target.tolist()
    before = fast.model.target.tolist()
    for bad in (math.nan, math.inf, -math.inf):
        for i in range(3):
            theta = [0.5, 0.5, 0.5]
            theta[i] = bad
            for form in (tuple(theta), theta):
                with pytest.raises(ParamError, match="theta") as fast_err:
                    fast.command(form)
                with pytest.raises(ParamError) as slow_err:
                    slow.command(np.array(theta))
                assert str(fast_err.value) == str(slow_err.value)
    assert fast.model.target.tolist() == before


def test_legstate_of_is_the_constructor() -> None:
    """LegState.of (the simulated read's shortcut) gives the fields __init__ gives, in the
    same order, with fresh counters, and is as frozen."""
    th, sp = (0.0, 0.0, 0.0), (1.0, 1.0, 1.0)
    fast = LegState.of(th, sp, False, ("watchdog",))
    slow = LegState(th, sp, False, ("watchdog",))
    assert list(vars(fast)) == list(vars(slow)) == [f.name for f in dataclasses.fields(LegState)]
    assert all(getattr(fast, k) is getattr(slow, k) for k in ("theta", "speed", "connected",
                                                              "faults"))
    assert fast.counters == {} and fast.counters is not LegState.of(th, sp).counters
    assert LegState.of(th, sp).connected is True and LegState.of(th, sp).faults == ()
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.theta = sp  # type: ignore[misc]
