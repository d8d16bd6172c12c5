"""State telemetry at its own rate: link messages every tick, states at ``state_rate``, and a
state at once on a change (mode, reason, version, error, arm answer). In-memory array."""

from __future__ import annotations

import collections
import itertools
import json

import pytest

from sim.virtual import VirtualBus
from tilenode.core.arrayspec import ArraySpec, grid_tiles
from tilenode.node.control import ACTIVE, HOLD
from tilenode.runtime.transport import Message
from tilenode.wire.messages import TileState, decode

pytestmark = pytest.mark.timeout(60)

SPEC = ArraySpec(tiles=grid_tiles(1, 3))  # ids 1..3 in a row
INITIAL = {"preset": "A", "phi_max": 0.08}


class Counter:
    """Every state and link message the array puts, with the bus time it was put."""

    def __init__(self, bus: VirtualBus) -> None:
        self.bus = bus
        self.states: dict[int, list[tuple[float, TileState]]] = collections.defaultdict(list)
        self.links: collections.Counter[str] = collections.Counter()
        self._t = bus.hub.transport("counter")
        self._t.subscribe(bus.keys.all_states, self._state)
        self._t.subscribe(f"{bus.keys.prefix}/link/*/*/*", lambda m: self.links.update([m.key]))

    def _state(self, m: Message) -> None:
        st = decode(TileState, m.payload)
        self.states[st.id].append((self.bus.now, st))

    def run(self, ticks: int) -> None:
        for _ in range(ticks):
            self.bus.tick()
            self._t.flush(same_instant=True)


def _armed(state_rate: float) -> tuple[VirtualBus, Counter]:
    bus = VirtualBus(SPEC, initial=INITIAL, state_rate=state_rate)
    c = Counter(bus)
    c.run(40)
    bus.arm()
    c.run(150)
    assert set(bus.modes().values()) == {ACTIVE}, bus.modes()
    return bus, c


@pytest.mark.parametrize("rate", [0.0, 100.0, 1000.0])
def test_full_rate_is_a_state_every_tick(rate: float) -> None:
    _bus, c = _armed(rate)
    c.states.clear()
    c.run(100)
    assert {t: len(v) for t, v in c.states.items()} == {1: 100, 2: 100, 3: 100}
    ticks = [s.counters["ticks"] for _, s in c.states[2]]
    assert ticks == list(range(ticks[0], ticks[0] + 100))


def test_states_at_their_rate_while_links_go_every_tick() -> None:
    bus, c = _armed(20.0)  # 100 Hz ticks
    c.states.clear()
    c.links.clear()
    c.run(200)  # 2 s
    counts = {t: len(v) for t, v in c.states.items()}
    assert all(39 <= n <= 41 for n in counts.values()), counts
    # spaced by the state period (5 ticks), each on its own tile's phase
    gaps = {round(b[0] - a[0], 6) for a, b in itertools.pairwise(c.states[2])}
    assert gaps == {0.05}, gaps
    phases = {t: round(v[0][0] % 0.05, 4) for t, v in c.states.items()}
    assert len(set(phases.values())) > 1, phases
    # tile 2 has two neighbours, each sent one link message a tick
    assert c.links[bus.keys.link((1, 0), "E")] == 200
    assert c.links[bus.keys.link((1, 0), "W")] == 200
    # the states still carry every tick's count
    ticks = [s.counters["ticks"] for _, s in c.states[1]]
    assert ticks[-1] - ticks[0] == 195


def test_a_change_is_sent_at_once_at_any_state_rate() -> None:
    bus, c = _armed(2.0)  # one state every 50 ticks
    c.states.clear()
    bus.kill_tile(2)
    c.run(1)
    for tid, d in ((1, "E"), (3, "W")):  # the tick that holds sends its state
        (when, st), = c.states[tid]
        assert when == bus.now and st.mode == HOLD and st.reason == f"neighbour {d} lost"
    c.run(20)  # then the rate again: at most one more in 0.2 s
    assert all(len(c.states[t]) <= 2 for t in (1, 3)), {t: len(c.states[t]) for t in (1, 3)}
    # an arm request the tile is not ready for: its answer (pending) is in the next state
    # the tick after the request arrives
    n = len(c.states[1])
    bus.put(bus.keys.arm, json.dumps({"op": "arm", "id": "r1"}).encode())
    c.run(2)
    assert len(c.states[1]) == n + 1
    st = c.states[1][-1][1]
    assert st.arm is not None and st.arm.id == "r1" and st.arm.result == "pending"


def test_a_new_version_is_sent_on_its_first_tick() -> None:
    bus, c = _armed(2.0)
    v0 = bus.nodes[1].controller.current.version
    c.states.clear()
    bus.put(bus.keys.pattern_set, json.dumps({"f_s": 0.5}).encode())
    c.run(40)
    current = bus.nodes[1].controller.current
    assert current.version == v0 + 1
    apply_at = current.apply_at
    for tid in (1, 2, 3):
        new = [s for _, s in c.states[tid] if s.version == v0 + 1]
        old = [s for _, s in c.states[tid] if s.version == v0]
        assert new, tid
        # the first state of the new version is the tick at apply_at (one tick of 10 ms)
        assert apply_at <= new[0].t < apply_at + 0.0100001, (tid, new[0].t, apply_at)
        assert all(s.t < apply_at for s in old)


def test_the_schedule_sends_on_its_phase_of_the_grid_and_at_once_on_a_change() -> None:
    from tilenode.node.statemsg import StateSchedule

    sched = StateSchedule(period=0.05, phase=0.3)  # 20 Hz, at 0.015 s past each 0.05 s
    sig = ("active", "", 1, "", None)
    sent = [k for k in range(100) if sched.due(k * 0.01 + 1e-9, sig)]
    # the first tick sends; then one a period, on the first deadline past the grid point
    assert sent[0] == 0
    assert [round(b - a) for a, b in itertools.pairwise(sent[1:])] == [5] * (len(sent) - 2)
    assert all((k * 0.01) % 0.05 >= 0.015 - 1e-6 for k in sent[1:])
    # a change of signature goes out at once, and the grid goes on from there
    assert sched.due(1.001, ("hold", "neighbour E lost", 1, "", None))
    assert not sched.due(1.002, ("hold", "neighbour E lost", 1, "", None))
    full = StateSchedule(period=0.0, phase=0.3)  # full rate: every tick
    assert all(full.due(k * 0.01, sig) for k in range(10))
