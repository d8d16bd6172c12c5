"""Stateful property test over the virtual bus: puts, kills, revives, coordinator death and
return, backend faults, arm/disarm, network delay and link loss, and ticks, with the safety
invariants of sim.invariants checked after every tick on every live tile (leg limits, speed
and acceleration bounds, velocity reversals per second, braking and ramp limits, α ≤ L,
nothing moves while not armed), plus: after a coordinator restart no tile is active until
re-armed.

The array starts on preset B with φ_max planned exactly to the material limit (no planning
margin), and puts switch between A and B at their limits, so neighbours are driven to
α = L once a period and across every blend between the two.

``DMS_FUZZ_EXAMPLES`` scales the number of runs (default 20 runs of up to 20 steps; N/200 runs).
Failing runs are not shrunk (it can take minutes); use the printed blob with
``@reproduce_failure`` to replay one.
"""

from __future__ import annotations

import functools
import json
import math
import os
import random

import hypothesis.strategies as st
import pytest
from alpha_support import SPEC, ahead, at_limit, peak
from hypothesis import HealthCheck, Phase, settings
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, precondition, rule

from sim.invariants import InvariantChecker
from sim.virtual import OBSERVER, VirtualBus
from tilenode.hardware.motor import MotorConfig
from tilenode.node.control import ACTIVE
from tilenode.wire import codec

# 20 runs take ~30 s of CPU; a shared, loaded machine runs them several times slower
pytestmark = pytest.mark.timeout(600)


#: array time (s) at which the array is armed and past its arm ramp in ArrayMachine.start
ARMED_AT = 2.1


@functools.cache
def start_shift() -> float:
    """s to run B ahead so that α first reaches L 0.15 s after ARMED_AT."""
    t_peak, period = peak("B")
    return (t_peak - ARMED_AT - 0.15) % period


valid_updates = st.fixed_dictionaries({}, optional={
    # frequencies with short common periods keep the coordinator's L_min check ~20 ms
    "f_s": st.sampled_from([0.125, 0.25, 0.5]), "f_h": st.sampled_from([0.125, 0.25, 0.5]),
    "phi_max": st.floats(0.0, 0.09), "h_max": st.floats(0.0, 15.0),
    "delta": st.sampled_from([0.0, math.pi / 2, math.pi, -math.pi / 2]),
})
limit_updates = st.sampled_from(["A", "B"]).map(at_limit)
invalid_updates = st.one_of(
    st.fixed_dictionaries({"phi_max": st.floats(0.3, 1.2)}),  # infeasible for L = 100 mm
    st.fixed_dictionaries({"f_s": st.sampled_from([-1.0, 11.0, math.nan, math.inf])}),
    st.fixed_dictionaries({"kind": st.sampled_from(["wave", "", "states"]),
                           "phi_f": st.floats(1.0, 2.0)}),
    # msgpack carries 64-bit integers; a bigger one cannot be put by any client
    st.dictionaries(st.text(max_size=6), st.integers(-(2**63), 2**64 - 1), max_size=3),
)


class ArrayMachine(RuleBasedStateMachine):
    """A 2x3 array on the virtual bus."""

    @initialize()
    def start(self) -> None:
        # 2 ms motor substeps (default 1 ms) halve the plant's cost; the controller is the same
        self.bus = VirtualBus(SPEC, initial=ahead("B", start_shift()), seed=1,
                              motor=MotorConfig(substep=0.002))
        self.check = InvariantChecker()
        self.armed_since_restart = True
        self.bus.run(40, self._each)
        # start every run following B at its limit, 0.15 s before α reaches L
        self.bus.arm()
        self.bus.run(150, self._each)
        t_peak, period = peak("B", start_shift())
        node = self.bus.nodes[min(self.bus.nodes)]
        self.bus.run_until(lambda b: (t_peak - node.sync.array_time(b.now)) % period < 0.15,
                           int(period * 100), self._each)

    def _each(self, bus: VirtualBus) -> None:
        self.check(bus)
        c = bus.coordinator
        if c is not None and not self.armed_since_restart:
            for tid, a in bus.nodes.items():
                assert not (a.sync.epoch == c.epoch and a.controller.mode == ACTIVE), \
                    f"tile {tid} active after a coordinator restart without re-arm"

    @rule(update=st.one_of(limit_updates, valid_updates, limit_updates, invalid_updates),
          as_json=st.booleans())
    def put_pattern(self, update: dict, as_json: bool) -> None:
        try:
            payload = json.dumps(update, allow_nan=False).encode() if as_json else None
        except ValueError:
            payload = None
        self.bus.put(self.bus.keys.pattern_set, payload or codec.encode(update))
        self.bus.run(2, self._each)

    @precondition(lambda self: len(self.bus.nodes) > 0)
    @rule(data=st.data())
    def kill(self, data: st.DataObject) -> None:
        self.bus.kill_tile(data.draw(st.sampled_from(sorted(self.bus.nodes)), "tile"))

    @precondition(lambda self: len(self.bus.nodes) < len(SPEC.tiles))
    @rule(data=st.data())
    def revive(self, data: st.DataObject) -> None:
        dead = sorted(set(SPEC.tiles) - set(self.bus.nodes))
        self.bus.start_tile(data.draw(st.sampled_from(dead), "tile"))

    @rule(data=st.data(), fault=st.sampled_from([None, "unplugged", "watchdog"]))
    def backend_fault(self, data: st.DataObject, fault: str | None) -> None:
        """Unplug (or replug) a tile's device: it enters fault and needs a re-arm."""
        tid = data.draw(st.sampled_from(sorted(SPEC.tiles)), "tile")
        self.bus.backends[tid].inject(fault)

    @precondition(lambda self: self.bus.coordinator is not None)
    @rule()
    def coordinator_death(self) -> None:
        self.bus.kill_coordinator()

    @precondition(lambda self: self.bus.coordinator is None)
    @rule(announce=st.booleans())
    def coordinator_return(self, announce: bool) -> None:
        self.bus.start_coordinator(announce=announce)
        self.armed_since_restart = False

    @rule(arm=st.sampled_from([True, True, False]))
    def arm(self, arm: bool) -> None:
        self.bus.arm(arm)
        if arm and self.bus.coordinator is not None:
            self.armed_since_restart = True

    @rule(delay=st.sampled_from([0.0, 0.0, 0.01, 0.03]), loss=st.sampled_from([0.0, 0.1, 0.5]),
          seed=st.integers(0, 2**16))
    def network(self, delay: float, loss: float, seed: int) -> None:
        """Delay every message by ``delay`` s and lose a fraction ``loss`` of link messages."""
        rng = random.Random(seed)
        hub = self.bus.hub
        hub.delay = delay
        hub.drop = None if loss == 0 else (
            lambda key, dest: dest != OBSERVER and "/link/" in key and rng.random() < loss)

    @rule(ticks=st.integers(1, 60))
    def advance(self, ticks: int) -> None:
        self.bus.run(ticks, self._each)

    @invariant()
    def no_tile_crashed_on_input(self) -> None:
        for tid, a in self.bus.nodes.items():
            assert a.stats["bad_messages"] == 0, (tid, a.last_error)


_RUNS = max(20, int(os.environ.get("DMS_FUZZ_EXAMPLES", "0")) // 200)
ArrayMachine.TestCase.settings = settings(
    max_examples=_RUNS, stateful_step_count=20, deadline=None, derandomize=True,
    suppress_health_check=[HealthCheck.too_slow], print_blob=True,
    # shrinking a 20-step run of six agents can take minutes; the blob reproduces it
    phases=[Phase.explicit, Phase.reuse, Phase.generate])
TestArrayMachine = ArrayMachine.TestCase
