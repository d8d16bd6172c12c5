"""Links between agents of one process in memory (:mod:`tilenode.runtime.group`): what goes
where, the semantics a tile relies on, and the same motion grouped and ungrouped."""

from __future__ import annotations

import numpy as np
import pytest

from sim.virtual import VirtualBus
from tilenode.core.arrayspec import ArraySpec, grid_tiles
from tilenode.node.control import ACTIVE, HOLD
from tilenode.runtime.group import LocalRoutes, group_transports
from tilenode.runtime.memory import MemoryHub
from tilenode.runtime.transport import Inbox
from tilenode.wire.keys import Keys

pytestmark = pytest.mark.timeout(90)

K = Keys("dms")
SPEC = ArraySpec(tiles=grid_tiles(2, 3))  # ids 1..3 on j = 0, 4..6 on j = 1
INITIAL = {"preset": "A", "phi_max": 0.08}


def test_local_routes_are_the_links_with_both_ends_in_the_process() -> None:
    r = LocalRoutes([(0, 0), (1, 0), (0, 1)])
    assert r.ports == {K.link((0, 0), "E"), K.link((1, 0), "W"), K.link((0, 0), "N"),
                       K.link((0, 1), "S")}
    assert r.alive == {K.link_alive(i) for i in [(0, 0), (1, 0), (0, 1)]}


class _Clock:
    def __init__(self) -> None:
        self.now = 10.0

    def __call__(self) -> float:
        return self.now


def test_in_process_links_stay_in_memory_and_reach_observers_only_while_they_listen() -> None:
    clock = _Clock()
    net = MemoryHub(clock)  # stands for Zenoh
    a, b = group_transports([net.transport("a"), net.transport("b")], ["a", "b"],
                            [(0, 0), (1, 0)], hub=MemoryHub(clock))
    remote = net.transport("c")  # a tile at (2, 0) in another process
    port_ab, port_ba, port_bc = K.link((0, 0), "E"), K.link((1, 0), "W"), K.link((1, 0), "E")
    sub_b = b.subscribe(port_ab)
    sub_a = a.subscribe(port_ba)
    sub_c = remote.subscribe(port_bc)
    pub_ab, pub_ba, pub_bc = a.publisher(port_ab), b.publisher(port_ba), b.publisher(port_bc)
    seen: list[str] = []
    tap = Inbox()
    for n in range(3):
        pub_ab.put(b"ab%d" % n)
    pub_ba.put(b"ba")
    pub_bc.put(b"bc")
    clock.now = 10.5
    # in order, stamped when drained (as Zenoh's polled subscriptions are)
    got = sub_b.drain()
    assert [m.payload for m in got] == [b"ab0", b"ab1", b"ab2"]
    assert {m.received for m in got} == {10.5}
    assert [m.payload for m in sub_a.drain()] == [b"ba"]
    assert [m.payload for m in sub_c.drain()] == [b"bc"]  # across processes: the network
    # nothing of the in-process links went on the network while nobody listened there
    assert net.receivers(port_ab) == set()
    observer = net.transport("observer")
    observer.subscribe("dms/link/**", lambda m: (seen.append(m.key), tap.push(m)))
    pub_ab.put(b"ab3")
    pub_bc.put(b"bc2")
    assert seen == [port_ab, port_bc]  # an observer sees both kinds
    assert [m.payload for m in sub_b.drain()] == [b"ab3"]  # the neighbour, once


def test_in_process_liveliness_goes_with_the_agent() -> None:
    net = MemoryHub()
    a, b = group_transports([net.transport(1), net.transport(2)], [1, 2], [(0, 0), (1, 0)])
    far = net.transport(3)
    seen_b, seen_far = Inbox(), Inbox()
    b.watch_alive(K.link_alive((0, 0)), seen_b.push)
    far.watch_alive(K.link_alive((0, 0)), seen_far.push)
    a.token(K.link_alive((0, 0)))
    a.token(K.tile_alive(1))
    assert [(m.key, m.kind) for m in seen_b.drain()] == [(K.link_alive((0, 0)), "put")]
    assert [(m.key, m.kind) for m in seen_far.drain()] == [(K.link_alive((0, 0)), "put")]
    assert net.alive("dms/tile/*/alive") == [K.tile_alive(1)]  # tile tokens: the network
    a.close()  # the agent stops or dies: both its neighbours see its token go
    assert [m.kind for m in seen_b.drain()] == ["delete"]
    assert [m.kind for m in seen_far.drain()] == ["delete"]
    assert net.alive() == []


def _armed(groups: list[list[int]]) -> VirtualBus:
    bus = VirtualBus(SPEC, initial=INITIAL, groups=groups)
    bus.run(40)
    bus.arm()
    bus.run(150)
    assert set(bus.modes().values()) == {ACTIVE}, bus.modes()
    return bus


def test_grouped_and_ungrouped_arrays_move_the_same() -> None:
    """Two rows in two "processes" (links along each row in memory, across rows over the
    bus) against every tile on its own: the same commands every tick, the same pattern
    change at apply_at, and the same holds when a tile of a group dies."""
    alone, grouped = _armed([]), _armed([[1, 2, 3], [4, 5, 6]])
    # along a row in memory (tile 1 ticks before tile 2: heard in the same instant), across
    # rows over the bus (the next tick)
    assert grouped.hub.receivers(K.link((0, 0), "E")) == set()
    assert grouped.hub.receivers(K.link((0, 0), "N")) == {4}
    assert grouped.nodes[2].neighbours["W"].heard == grouped.now
    assert grouped.nodes[2].neighbours["N"].heard == grouped.now - grouped.dt
    assert alone.nodes[2].neighbours["W"].heard == alone.now - alone.dt

    def same(tick: int) -> None:
        assert alone.modes() == grouped.modes(), (tick, alone.modes(), grouped.modes())
        for tid, backend in alone.backends.items():
            other = grouped.backends[tid]
            assert backend.commanded == other.commanded and backend.held == other.held
            if backend.sent is not None and tid in alone.nodes:
                assert np.abs(backend.sent - other.sent).max() < 1e-9, (tick, tid)

    for bus in (alone, grouped):
        bus.put(bus.keys.pattern_set, b'{"f_s": 0.5}')
    versions = []
    for n in range(150):
        alone.tick()
        grouped.tick()
        same(n)
        versions.append({t: nd.controller.current.version for t, nd in alone.nodes.items()})
        assert versions[-1] == {t: nd.controller.current.version
                                for t, nd in grouped.nodes.items()}
    assert len({v[1] for v in versions}) == 2  # the change happened, on the same tick
    for bus in (alone, grouped):
        bus.kill_tile(2)  # (1, 0): neighbours 1, 3 (same row) and 5 (other row)
    for n in range(30):
        alone.tick()
        grouped.tick()
        same(n)
    assert {t: m for t, m in grouped.modes().items()} == {1: HOLD, 3: HOLD, 4: ACTIVE,
                                                          5: HOLD, 6: ACTIVE}
    assert {t: grouped.nodes[t].controller.reason for t in (1, 3, 5)} == {
        1: "neighbour E lost", 3: "neighbour W lost", 5: "neighbour S lost"}


def test_a_key_every_agent_subscribes_to_is_one_network_subscription() -> None:
    net = MemoryHub()
    network = net.transport("process")
    ts = group_transports([net.transport(i) for i in (1, 2, 3)], [1, 2, 3],
                          [(0, 0), (1, 0), (2, 0)], network=network)
    boxes = [Inbox() for _ in ts]
    subs = [t.subscribe(K.clock, b.push) for t, b in zip(ts, boxes, strict=True)]
    assert net.receivers(K.clock) == {"process"}
    coordinator = net.transport("coordinator")
    for n in range(3):
        coordinator.put(K.clock, b"c%d" % n)
    assert all([m.payload for m in b.drain()] == [b"c0", b"c1", b"c2"] for b in boxes)
    subs[0].undeclare()
    coordinator.put(K.clock, b"c3")
    assert [len(b.drain()) for b in boxes] == [0, 1, 1]
    for t in ts[1:]:
        t.close()
    assert net.receivers(K.clock) == set()  # the last one gone: unsubscribed


def test_agents_of_a_process_share_clock_sync_queries() -> None:
    """Agents on the process's clock asking within SHARED_QUERY_INTERVAL s share one query
    to the coordinator, and each gets its replies; an agent on a skewed clock asks alone."""
    from tilenode.runtime.group import SHARED_QUERY_INTERVAL

    clock = _Clock()
    net = MemoryHub(clock)
    asked: list[bytes | None] = []
    coordinator = net.transport("coordinator")
    coordinator.serve(K.clock_sync, lambda p: (asked.append(p), b"reply%d" % len(asked))[1])
    skewed = net.transport(4)
    skewed.clock = lambda: clock.now + 5.0  # an agent with clock faults injected
    ts = group_transports([net.transport(1), net.transport(2), net.transport(3), skewed],
                          [1, 2, 3, 4], [(0, 0), (1, 0), (2, 0), (3, 0)],
                          network=net.transport("process"))
    boxes = [Inbox() for _ in ts]
    for t, b in zip(ts[:3], boxes, strict=False):
        t.query(K.clock_sync, b.push, b"t1")
        clock.now += 0.01
    assert asked == [b"t1"]  # one network query for three agents
    assert [[m.payload for m in b.drain()] for b in boxes[:3]] == [[b"reply1"]] * 3
    clock.now += SHARED_QUERY_INTERVAL
    ts[1].query(K.clock_sync, boxes[1].push, b"t2")
    assert len(asked) == 2 and [m.payload for m in boxes[1].drain()] == [b"reply2"]
    # a skewed agent's receive stamps are not the process's: it is never shared
    ts[3].query(K.clock_sync, boxes[3].push, b"t3")
    assert asked[-1] == b"t3" and len(asked) == 3


def test_an_agents_links_out_of_the_process_wait_in_the_outbox_the_rest_go_at_once() -> None:
    from tilenode.hardware.backends.sim import SimBackend
    from tilenode.node.config import TickOutput
    from tilenode.runtime.agent import Agent, AgentConfig
    from tilenode.runtime.held import HeldPuts

    clock = _Clock()
    net = MemoryHub(clock)  # stands for Zenoh
    t1, _ = group_transports([net.transport(1), net.transport(2)], [1, 2],
                             [(0, 0), (1, 0)], hub=MemoryHub(clock))
    agent = Agent(AgentConfig(tile_id=1, index=(0, 0), array=SPEC), SimBackend(), clock)
    agent.attach(t1)
    east, north = K.link((0, 0), "E"), K.link((0, 0), "N")  # to tile 2 (here), 4 (away)
    got_e, got_n = Inbox(), Inbox()
    t1.local.subscribe(east, got_e.push)
    net.transport(4).subscribe(north, got_n.push)
    agent.outbox = HeldPuts(clock, hold=0.002)
    agent._send(TickOutput(None, False, [(east, b"e"), (north, b"n")], []))
    assert [m.payload for m in got_e.drain()] == [b"e"]  # in memory: at once
    assert got_n.drain() == [] and len(agent.outbox) == 1  # leaving: waits
    agent.outbox.flush()
    assert [m.payload for m in got_n.drain()] == [b"n"]
    agent.outbox = None  # alone in its process: everything at once
    agent._send(TickOutput(None, False, [(north, b"n2")], []))
    assert [m.payload for m in got_n.drain()] == [b"n2"]
    t1.close()
