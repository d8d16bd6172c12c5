"""The transport contract, run against both implementations: in memory and Zenoh on
loopback (two sessions: a router and a client)."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator

import pytest

from sim.spawn import free_port
from tilenode.runtime.memory import MemoryHub, _matches
from tilenode.runtime.transport import Inbox, Message, Transport

pytestmark = pytest.mark.timeout(60)


def _wait(cond: Callable[[], bool], timeout: float = 5.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.01)
    return cond()


@pytest.fixture(params=["memory", "zenoh"])
def pair(request) -> Iterator[tuple[Transport, Callable[[], Transport]]]:
    """(a, new_b): two participants; ``new_b()`` makes another one like b."""
    if request.param == "memory":
        hub = MemoryHub()
        names = iter(range(100))
        yield hub.transport("a"), lambda: hub.transport(next(names))
        return
    import zenoh

    from tilenode.runtime.zconfig import ZenohOptions
    from tilenode.runtime.zenoh_transport import ZenohTransport

    ep = f"tcp/127.0.0.1:{free_port()}"
    router = zenoh.open(ZenohOptions(mode="router", listen=(ep,), connect=()).to_config())
    sessions = [router]

    def new_b() -> Transport:
        s = zenoh.open(ZenohOptions(mode="client", connect=(ep,)).to_config())
        sessions.append(s)
        return ZenohTransport(s)

    try:
        yield ZenohTransport(router), new_b
    finally:
        for s in reversed(sessions):
            s.close()


def test_puts_reach_matching_subscriptions_in_order(pair) -> None:
    a, new_b = pair
    b = new_b()
    box = Inbox()
    b.subscribe("dms/tile/*/state", box.push)
    polled = b.subscribe("dms/link/0/0/E")
    time.sleep(0.3)  # subscriptions propagate (Zenoh)
    pub = a.publisher("dms/tile/3/state")
    for i in range(5):
        pub.put(bytes([i]))
    a.put("dms/tile/x/y/state", b"not matched")  # * is one chunk
    a.publisher("dms/link/0/0/E").put(b"link")
    assert _wait(lambda: len(box) >= 5)
    msgs = box.drain()
    assert [m.payload for m in msgs] == [bytes([i]) for i in range(5)]
    assert all(m.key == "dms/tile/3/state" and m.kind == "put" for m in msgs)
    links: list[Message] = []
    assert _wait(lambda: bool(links.extend(polled.drain()) or links))
    assert [(m.key, m.payload) for m in links] == [("dms/link/0/0/E", b"link")]


def test_a_publisher_reaches_subscribers_that_come_after_it_and_not_those_gone(pair) -> None:
    a, new_b = pair
    b = new_b()
    pub = a.publisher("dms/link/1/1/E")
    pub.put(b"before")  # nobody listens yet
    first = b.subscribe("dms/link/1/1/E")
    time.sleep(0.3)  # subscriptions propagate (Zenoh)
    pub.put(b"one")
    got: list[Message] = []
    assert _wait(lambda: bool(got.extend(first.drain()) or got))
    assert [m.payload for m in got] == [b"one"]
    first.undeclare()
    second = b.subscribe("dms/link/*/1/E")
    time.sleep(0.3)
    pub.put(b"two")
    got = []
    assert _wait(lambda: bool(got.extend(second.drain()) or got))
    assert [m.payload for m in got] == [b"two"] and first.drain() == []


def test_liveliness_history_and_delete_when_the_transport_closes(pair) -> None:
    a, new_b = pair
    b = new_b()
    b.token("dms/link/1/0/alive")
    time.sleep(0.3)
    box = Inbox()
    a.watch_alive("dms/link/*/*/alive", box.push, history=True)
    assert _wait(lambda: len(box) >= 1)
    first = box.drain()
    assert [(m.key, m.kind) for m in first] == [("dms/link/1/0/alive", "put")]
    b.close()
    assert _wait(lambda: len(box) >= 1)
    assert [(m.key, m.kind) for m in box.drain()] == [("dms/link/1/0/alive", "delete")]


def test_queries_are_answered_by_the_queryable(pair) -> None:
    a, new_b = pair
    b = new_b()
    a.serve("dms/clock/sync", lambda p: b"re:" + (p or b""))
    box = Inbox()

    def asked() -> bool:  # a query is best effort: ask again until the queryable is known
        if not len(box):
            b.query("dms/clock/sync", box.push, b"t1", timeout=0.5)
            time.sleep(0.2)
        return len(box) >= 1

    assert _wait(asked, 10.0)
    time.sleep(0.6)  # the replies to any repeated asks
    msgs = box.drain()
    assert msgs and all(m.key == "dms/clock/sync" and m.payload == b"re:t1" for m in msgs)


def test_memory_hub_defers_delivery_to_the_next_instant_and_adds_delay() -> None:
    now = [10.0]
    hub = MemoryHub(lambda: now[0], deferred=True, delay=0.02)
    a, b = hub.transport("a"), hub.transport("b")
    box: list[Message] = []
    b.subscribe("k", box.append)
    a.put("k", b"x")
    b.flush()
    assert box == []  # not in the instant it was put
    now[0] = 10.01
    b.flush()
    assert box == []  # put + 20 ms delay not yet reached
    now[0] = 10.02
    b.flush()
    assert [(m.payload, m.received) for m in box] == [(b"x", pytest.approx(10.02))]


def test_memory_hub_drop_loses_only_what_it_names() -> None:
    hub = MemoryHub(drop=lambda key, dest: dest == "b")
    a, b, c = hub.transport("a"), hub.transport("b"), hub.transport("c")
    got_b, got_c = Inbox(), Inbox()
    b.subscribe("k", got_b.push)
    c.subscribe("k", got_c.push)
    a.put("k", b"x")
    assert len(got_b) == 0 and len(got_c) == 1


@pytest.mark.parametrize(("expr", "key", "ok"), [
    ("dms/**", "dms/tile/1/state", True), ("dms/**", "dms", True),
    ("dms/*/alive", "dms/coordinator/alive", True), ("dms/*/alive", "dms/tile/1/alive", False),
    ("dms/**/alive", "dms/link/1/2/alive", True), ("dms/tile/*/state", "dms/tile/1/cmd", False),
])
def test_key_expressions_match_as_zenoh_does(expr: str, key: str, ok: bool) -> None:
    assert _matches(expr, key) is ok


def test_a_publisher_knows_whether_anyone_listens(pair) -> None:
    a, new_b = pair
    pub = a.publisher("dms/link/0/0/E")
    listened = a.listened(pub)
    time.sleep(0.3)
    assert not listened()
    b = new_b()
    sub = b.subscribe("dms/link/**")
    assert _wait(listened)
    sub.undeclare()
    assert _wait(lambda: not listened())
    other = b.subscribe("dms/link/0/0/W")  # another key: still nobody
    time.sleep(0.3)
    assert not listened()
    other.undeclare()


def test_undeclared_subscriptions_are_let_go_and_close_withdraws_the_rest(pair) -> None:
    """A tile re-declares a link subscription each time its neighbour on the host restarts:
    the transport must not hold on to the undeclared ones (a long run would grow without
    bound), and close still withdraws what is declared."""
    a, new_b = pair
    b = new_b()
    held = len(b._decls)  # type: ignore[attr-defined]
    box = Inbox()
    for _ in range(200):
        b.subscribe("dms/link/0/0/E").undeclare()
        b.subscribe("dms/link/0/0/W", box.push).undeclare()
    assert len(b._decls) == held  # type: ignore[attr-defined]
    kept = b.subscribe("dms/link/0/0/E")
    assert len(b._decls) == held + 1  # type: ignore[attr-defined]
    pub = a.publisher("dms/link/0/0/E")
    listened = a.listened(pub)
    assert _wait(listened)
    b.close()
    assert _wait(lambda: not listened())
    assert kept.drain() == []
