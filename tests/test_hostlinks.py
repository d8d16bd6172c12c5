"""Links to tiles on the same host as datagrams between the ports (tilenode.runtime.hostlinks)."""

from __future__ import annotations

import socket
import uuid

import pytest

from tilenode.runtime import hostlinks
from tilenode.runtime.hostlinks import HostLinkTransport, allowed, array_tag, port_name
from tilenode.runtime.memory import MemoryHub
from tilenode.runtime.zconfig import ZenohOptions
from tilenode.wire.keys import Keys

pytestmark = pytest.mark.timeout(30)

K = Keys("dms")
A, B = (0, 0), (1, 0)
A_E = K.link(A, "E")  # A's port towards B: what B reads
B_W = K.link(B, "W")  # B's port towards A: what A reads


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture
def pair():
    """Tiles A (0,0) and B (1,0) on this host, each on its own participant of one hub (the
    "Zenoh" of the test); a fresh router id so no other test's ports are found."""
    clock = Clock()
    hub = MemoryHub(clock)
    router = uuid.uuid4().hex
    ta = HostLinkTransport(hub.transport("a"), A, "dms", router)
    tb = HostLinkTransport(hub.transport("b"), B, "dms", router)
    yield hub, ta, tb, clock, router
    ta.close()
    tb.close()


def _wire(t: HostLinkTransport, own: str, facing: str):
    return t.publisher(own), t.subscribe(facing)


def test_a_neighbour_on_this_host_gets_each_link_message_once_and_none_leaves_the_host(
        pair) -> None:
    hub, ta, tb, clock, _ = pair
    pa, sa = _wire(ta, A_E, B_W)
    pb, sb = _wire(tb, B_W, A_E)
    # both ports start subscribed over "Zenoh" too (not yet known to be local)
    assert hub.receivers(A_E) == {"b"} and hub.receivers(B_W) == {"a"}
    pa.put(b"a1")
    pb.put(b"b1")
    clock.t = 100.01
    got_b, got_a = sb.drain(), sa.drain()
    # the local datagram wins over the Zenoh copy sent while B still listened there
    assert [(m.key, m.payload, m.received) for m in got_b] == [(A_E, b"a1", 100.01)]
    assert [m.payload for m in got_a] == [b"b1"]
    # each knows the other is here now: the Zenoh subscriptions are withdrawn
    assert hub.receivers(A_E) == set() and hub.receivers(B_W) == set()
    seen: list[bytes] = []
    hub.transport("probe").subscribe(K.everything, lambda m: seen.append(m.payload))
    # ... an observer's subscription matches, so the links are mirrored to it
    for n in range(5):
        pa.put(b"a%d" % (n + 2))
    assert [m.payload for m in sb.drain()] == [b"a2", b"a3", b"a4", b"a5", b"a6"]
    assert seen == [b"a2", b"a3", b"a4", b"a5", b"a6"]
    assert ta.counters["links_host"] == 6 and ta.counters["links_zenoh"] == 0


def test_a_neighbour_not_on_this_host_is_reached_over_zenoh_then_locally_once_it_is(
        pair) -> None:
    hub, ta, _, _clock, router = pair
    pa, sa = _wire(ta, A_E, B_W)
    far = hub.transport("far")  # B on another host: only "Zenoh" reaches it
    heard: list[bytes] = []
    far.subscribe(A_E, lambda m: heard.append(m.payload))
    far.publisher(B_W).put(b"from far")
    pa.put(b"1")
    assert heard == [b"1"] and [m.payload for m in sa.drain()] == [b"from far"]
    assert ta.counters["links_zenoh"] == 1
    # B comes up on this host (the far one is gone): A tries locally again within RETRY puts
    far.close()
    tb = HostLinkTransport(hub.transport("b"), B, "dms", router)
    try:
        sb = tb.subscribe(A_E)
        for n in range(hostlinks.RETRY + 1):
            pa.put(b"%d" % n)
        assert [m.payload for m in sb.drain()] == [b"%d" % hostlinks.RETRY]
        assert ta.counters["links_host"] == 1
        # and A, having reached B here, stops listening over "Zenoh"
        sa.drain()
        assert hub.receivers(B_W) == set()
        # B stops: A's port goes over "Zenoh" again and subscribes there again
        tb.close()
        pa.put(b"after")
        sa.drain()
        assert hub.receivers(B_W) == {"a"}
    finally:
        tb.close()


def test_only_the_facing_port_may_speak_on_a_port(pair) -> None:
    _, ta, _tb, _, router = pair
    _, sa = _wire(ta, A_E, B_W)
    stranger = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    try:
        target = port_name(array_tag(router, "dms"), A, "E")
        stranger.sendto(b"fake pose", target)  # unbound: no address
        stranger.bind(b"\0dms-test-stranger-" + uuid.uuid4().hex.encode())
        stranger.sendto(b"fake pose", target)
        assert sa.drain() == []
        assert ta.counters["links_stray"] == 2
    finally:
        stranger.close()


def test_a_flood_on_a_port_does_not_hold_up_the_drain(pair, monkeypatch) -> None:
    _, ta, _, _, router = pair
    _, sa = _wire(ta, A_E, B_W)
    flooder = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    flooder.setblocking(False)
    target = port_name(array_tag(router, "dms"), A, "E")
    sent = [0]
    real_poll = ta._reader._poll.poll

    def refilled(timeout: int) -> list:  # the flooder keeps the queue full between reads
        try:
            flooder.sendto(b"junk", target)
            sent[0] += 1
        except BlockingIOError:
            pass
        return real_poll(timeout)
    monkeypatch.setattr(ta._reader, "_poll", type("P", (), {"poll": staticmethod(refilled),
                                                            "unregister": lambda s, fd: None})())
    try:
        assert sa.drain() == []
        assert sent[0] <= hostlinks.MAX_ROUNDS + 1 and ta.counters["links_stray"] >= 1
    finally:
        flooder.close()


def test_another_array_on_this_host_is_not_a_neighbour(pair) -> None:
    _, ta, _, _, router = pair
    pa, _ = _wire(ta, A_E, B_W)
    for n, (other_router, prefix) in enumerate(((uuid.uuid4().hex, "dms"), (router, "other"))):
        # the tile at B's index in another array (behind another router, or another prefix)
        t = HostLinkTransport(MemoryHub().transport("x"), B, prefix, other_router)
        try:
            sub = t.subscribe(Keys(prefix).facing(B, "W"))
            pa.put(b"p")
            assert sub.drain() == []
            assert ta.counters["links_host"] == 0 and ta.counters["links_zenoh"] == n + 1
        finally:
            t.close()
        ta._ports["E"].refused_for = 0  # try locally at the next put


def test_a_port_that_is_not_read_keeps_what_fits_and_counts_the_rest(pair) -> None:
    _, ta, tb, _, _ = pair
    pa, _ = _wire(ta, A_E, B_W)
    sb = tb.subscribe(A_E, capacity=4)
    for n in range(30):
        pa.put(b"%d" % n)
    got = [int(m.payload) for m in sb.drain()]
    counts = ta.counters
    # the kernel's queue took the first ones; the drain keeps the newest 4 of those, in order
    assert got == sorted(got) and len(got) == 4
    assert counts["links_lost"] == 30 - counts["links_host"] and counts["links_lost"] > 0
    pa.put(b"fresh")
    assert [m.payload for m in sb.drain()] == [b"fresh"]


def test_a_taken_port_name_leaves_that_link_to_zenoh(pair) -> None:
    hub, _ta, _, _, router = pair
    squatter = HostLinkTransport(hub.transport("dup"), B, "dms", router)
    try:
        squatter.subscribe(A_E)  # binds B's W port
        tb = HostLinkTransport(hub.transport("b"), B, "dms", router)
        try:
            sub = tb.subscribe(A_E)
            assert tb._ports["W"] is None  # the name is taken
            hub.transport("a2").publisher(A_E).put(b"over zenoh")
            assert [m.payload for m in sub.drain()] == [b"over zenoh"]
        finally:
            tb.close()
    finally:
        squatter.close()


def test_links_stay_on_zenoh_with_a_config_file_or_when_asked(monkeypatch) -> None:
    assert allowed(ZenohOptions())
    monkeypatch.setattr(hostlinks.sys, "platform", "darwin")  # no abstract sockets there
    assert not allowed(ZenohOptions())
    monkeypatch.undo()
    assert not allowed(ZenohOptions(), links_over_zenoh=True)
    assert not allowed(ZenohOptions(config_file="operator.json5"))


def _bound_ports() -> set[str]:
    """The link ports bound on this host (the abstract names in /proc/net/unix)."""
    with open("/proc/net/unix") as f:
        return {line.split()[-1] for line in f if "@dms-link/" in line}


@pytest.mark.timeout(120)
@pytest.mark.parametrize("over_zenoh", [False, True], ids=["host", "links-over-zenoh"])
def test_tile_processes_on_one_host_link_port_to_port_and_observers_still_see_every_link(
        over_zenoh: bool) -> None:
    import time

    from faultkit import MOVING, all_active, in_phase, links_seen

    from sim.monitor import Monitor
    from sim.spawn import ArrayProcesses, SpawnConfig

    before = _bound_ports()
    procs = ArrayProcesses(SpawnConfig(
        grid="1x3", pattern=MOVING, state_rate=0,
        tile_args=("--neighbour-timeout", "0.5", "--clock-timeout", "1.0",
                   "--overrun-limit", "100", *(["--links-over-zenoh"] if over_zenoh else []))))
    with procs, Monitor(procs.endpoint, history=5000) as mon:
        assert mon.wait_for(lambda m: all_active(m, 3), 60), {
            t: (s["mode"], s["reason"]) for t, s in mon.snapshot().items()}
        ports = {"/".join(p.split("/")[-3:]) for p in _bound_ports() - before}
        assert ports == (set() if over_zenoh else {"0/0/E", "1/0/W", "1/0/E", "2/0/W"})
        t0 = max(s["t"] for s in mon.snapshot().values())
        # 100 Hz over 2 s: 70-130 Hz on average, also with a host stall of 0.3 s in them
        seen = links_seen(mon, 2.0)
        for key in (mon.keys.link((0, 0), "E"), mon.keys.link((1, 0), "W")):
            assert 140 < seen.get(key, 0) < 260, seen
        before_counts = {tid: mon.latest[tid]["counters"] for tid in range(1, 4)}
        time.sleep(2.0)
        for tid in range(1, 4):  # in those 2 s every link message went port to port
            c, c0 = mon.latest[tid]["counters"], before_counts[tid]
            if over_zenoh:
                assert "links_host" not in c, c
                continue
            ports = 2 if tid == 2 else 1
            assert 140 * ports < c["links_host"] - c0["links_host"] < 260 * ports, (c0, c)
            assert c["links_zenoh"] == c0["links_zenoh"] and c["links_lost"] == 0, (c0, c)
        for tid in range(1, 4):  # past the ramp from rest onto the pattern
            n, err = in_phase(mon, tid, t0 + 1.0)
            assert n > 100 and err < 1e-6, (tid, n, err)
            assert mon.latest[tid]["mode"] == "active"
    assert all(c == 0 for c in procs.stop().values())
    assert _bound_ports() <= before  # the ports went with the processes
