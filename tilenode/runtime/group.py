"""Links between agents of one process in memory: the transport of grouped agents.

Agents that share a process (``tilenode group``) each get a :class:`GroupTransport`. It
sends a link port key (``<prefix>/link/<i>/<j>/<D>``) whose publisher and subscriber are
both agents of this process through the process's :class:`~tilenode.runtime.memory.MemoryHub`
(immediate delivery, on the putting thread: no serialisation hop, no Zenoh thread), and
so are the link liveliness tokens those agents watch; everything else (the clock,
patterns, commands, states, queries, links to tiles in other processes) goes through the
process's network transport (Zenoh). Subscriptions with a sink that several agents make on
the same key (the clock, patterns, arm requests) share one network subscription, whose
samples are handed to each agent's sink: one delivery into Python per sample and process,
not one per agent. Clock-sync queries (``<prefix>/clock/sync``) of agents that share the
process's clock are shared too: an agent that asks within :data:`SHARED_QUERY_INTERVAL` s
of the last network query joins it (or, if it was answered already, gets its replies), so a
process asks the coordinator a few times a second, not twice a second per agent. A sync
reply states a fact about two clocks (sent, coordinator time, received on this host's
monotonic clock), true for every agent on that clock.

The semantics are those of the network transport for what a tile relies on:

* per-key order, and polled subscriptions keep the newest ``capacity`` samples;
* received samples are stamped with the receiving agent's clock when it drains them (as
  Zenoh's polled subscriptions are), so neighbour timeouts count the same way;
* liveliness: a token is declared on the hub as well as on the network; when an agent
  stops (or dies) its transport is closed, and its in-process neighbours see the token go
  at once, as remote neighbours see it over Zenoh.

Observers see in-process link messages too: each local link publisher also holds a
network publisher on the same key and puts there while, and only while, some network
subscriber matches the key (``sim record``, ``sim echo 'dms/**'``, a Foxglove bridge;
Zenoh's matching status). With nobody listening they never leave the process.
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from tilenode.core.arrayspec import Index
from tilenode.runtime.memory import MemoryHub, MemorySubscription, MemoryTransport
from tilenode.runtime.transport import (
    Handle,
    Layer,
    Message,
    Publisher,
    Sink,
    Subscription,
    Transport,
)
from tilenode.wire.keys import DIRECTIONS, Keys

#: s within which agents of one process share a clock-sync query (a tile asks every 0.5 s)
SHARED_QUERY_INTERVAL = 0.2


class LocalRoutes:
    """Which keys stay inside a process that hosts the tiles at ``hosted`` (grid indices)."""

    def __init__(self, hosted: Iterable[Index], prefix: str = "dms") -> None:
        k = Keys(prefix)
        here = {(int(i[0]), int(i[1])) for i in hosted}
        #: link port keys whose publisher and facing subscriber are both hosted here
        self.ports: frozenset[str] = frozenset(
            k.link(idx, d) for idx in here for d, (di, dj) in DIRECTIONS.items()
            if (idx[0] + di, idx[1] + dj) in here)
        #: link liveliness keys of the hosted tiles
        self.alive: frozenset[str] = frozenset(k.link_alive(idx) for idx in here)


class _Restamped(Subscription):
    """A polled hub subscription whose samples are stamped when drained."""

    def __init__(self, sub: MemorySubscription, clock: Callable[[], float]) -> None:
        self._sub, self._clock = sub, clock

    def drain(self) -> list[Message]:
        return self._sub.drain_stamped(self._clock)

    def undeclare(self) -> None:
        self._sub.undeclare()


class _LocalPub(Publisher):
    """Puts to the hub, and to the network while a network subscriber listens."""

    __slots__ = ("_listened", "_local", "_remote", "key")

    def __init__(self, local: Publisher, remote: Publisher,
                 listened: Callable[[], bool]) -> None:
        self._local, self._remote, self._listened, self.key = local, remote, listened, local.key

    def put(self, payload: bytes) -> None:
        self._local.put(payload)
        if self._listened():
            self._remote.put(payload)

    def undeclare(self) -> None:
        self._local.undeclare()
        self._remote.undeclare()


@dataclass(slots=True)
class _SharedQuery:
    """A network query shared by agents: when it was sent (network clock, s), the sinks
    its replies go to, the replies so far."""

    sent: float
    sinks: list[Sink]
    replies: list[Message] = field(default_factory=list)


class _Fanout:
    """One network subscription per key expression, handed to every agent's sink."""

    def __init__(self, network: Transport) -> None:
        self.network = network
        # key expression → [subscription, ((sink, clock), ...)]: the tuple is replaced, never
        # changed, so a delivery on the network's thread never sees it half-way
        self._subs: dict[str, list[Any]] = {}
        self._queries: dict[str, _SharedQuery] = {}  # key → the last shared query
        self._lock = threading.Lock()

    def add(self, key_expr: str, sink: Sink, clock: Callable[[], float]) -> Handle:
        entry = self._subs.get(key_expr)
        if entry is None:
            entry = self._subs[key_expr] = [None, ()]
            net_clock = self.network.clock

            def deliver(msg: Message, entry: list[Any] = entry) -> None:
                for s, c in entry[1]:  # a group's agents share the network clock unless skewed
                    s(msg if c is net_clock else msg._replace(received=c()))
            entry[0] = self.network.subscribe(key_expr, deliver)
        item = (sink, clock)
        entry[1] = (*entry[1], item)
        return _FanoutHandle(self, key_expr, item)

    def remove(self, key_expr: str, item: tuple[Sink, Callable[[], float]]) -> None:
        entry = self._subs.get(key_expr)
        if entry is None:
            return
        entry[1] = tuple(x for x in entry[1] if x is not item)
        if not entry[1]:
            del self._subs[key_expr]
            entry[0].undeclare()


    def ask(self, key: str, sink: Sink, payload: bytes | None, timeout: float) -> None:
        """A query shared by the agents that ask within SHARED_QUERY_INTERVAL s."""
        now = self.network.clock()
        with self._lock:
            q = self._queries.get(key)
            if q is None or now - q.sent >= SHARED_QUERY_INTERVAL:
                q = self._queries[key] = _SharedQuery(now, [sink])
                replies = None
            elif not q.replies:
                q.sinks.append(sink)  # in flight: its replies go to this agent as well
                return
            else:
                replies = list(q.replies)
        if replies is not None:  # answered already: the same exchange
            for m in replies:
                sink(m)
            return
        self.network.query(key, functools.partial(self._deliver, q), payload,
                           timeout=timeout)

    def _deliver(self, q: _SharedQuery, msg: Message) -> None:
        with self._lock:
            q.replies.append(msg)
            sinks = tuple(q.sinks)
        for s in sinks:
            s(msg)


class _FanoutHandle(Subscription):
    def __init__(self, fanout: _Fanout, key_expr: str, item: tuple[Sink, Any]) -> None:
        self._fanout, self._key, self._item = fanout, key_expr, item

    def undeclare(self) -> None:
        self._fanout.remove(self._key, self._item)


class _Both(Handle):
    def __init__(self, *handles: Handle) -> None:
        self._handles = handles

    def undeclare(self) -> None:
        for h in self._handles:
            h.undeclare()


class GroupTransport(Layer):
    """One grouped agent's transport: ``local`` (its participant on the process's hub) for
    the keys of ``routes``, ``remote`` (the network) for the rest. :meth:`close` closes
    both (``remote``'s opener still owns its session)."""

    def __init__(self, remote: Transport, local: MemoryTransport, routes: LocalRoutes,
                 fanout: _Fanout | None = None, shared_queries: frozenset[str] = frozenset(),
                 ) -> None:
        super().__init__(remote)
        self.local, self.routes = local, routes
        self._fanout = fanout
        # shared only on the network's own clock: a reply's receive stamp must be ours
        self._shared_queries = shared_queries if fanout is not None and \
            remote.clock is fanout.network.clock else frozenset()
        self._shared: list[Handle] = []

    def publisher(self, key: str, *, reliable: bool = False, express: bool = False,
                  ) -> Publisher:
        out = self.remote.publisher(key, reliable=reliable, express=express)
        if key not in self.routes.ports:
            return out
        return _LocalPub(self.local.publisher(key), out, self.remote.listened(out))

    def subscribe(self, key_expr: str, sink: Sink | None = None, *,
                  capacity: int = 16) -> Subscription:
        if key_expr not in self.routes.ports:
            if sink is not None and self._fanout is not None:
                h = self._fanout.add(key_expr, sink, self.clock)
                self._shared.append(h)
                return h  # type: ignore[return-value]
            return self.remote.subscribe(key_expr, sink, capacity=capacity)
        if sink is None:
            sub = self.local.subscribe(key_expr, capacity=capacity)
            assert isinstance(sub, MemorySubscription)
            return _Restamped(sub, self.clock)
        return self.local.subscribe(key_expr, self._stamping(sink), capacity=capacity)

    def watch_alive(self, key_expr: str, sink: Sink, *, history: bool = True) -> Handle:
        if key_expr in self.routes.alive:
            return self.local.watch_alive(key_expr, self._stamping(sink), history=history)
        return self.remote.watch_alive(key_expr, sink, history=history)

    def token(self, key: str) -> Handle:
        if key in self.routes.alive:
            return _Both(self.local.token(key), self.remote.token(key))
        return self.remote.token(key)

    def query(self, key: str, sink: Sink, payload: bytes | None = None, *,
              timeout: float = 1.0) -> None:
        if key in self._shared_queries:
            self._fanout.ask(key, sink, payload, timeout)  # type: ignore[union-attr]
            return
        self.remote.query(key, sink, payload, timeout=timeout)

    def in_process(self, key: str) -> bool:
        return key in self.routes.ports

    def close(self) -> None:
        for h in self._shared:
            h.undeclare()
        self._shared = []
        self.local.close()
        self.remote.close()

    def _stamping(self, sink: Sink) -> Sink:
        clock = self.clock
        return lambda m: sink(Message(m.key, m.payload, clock(), m.kind))


def group_transports(remotes: list[Transport], ids: list[object], indices: list[Index],
                     prefix: str = "dms", hub: MemoryHub | None = None,
                     network: Transport | None = None) -> list[Transport]:
    """The transports of one process's agents (tile ``ids[n]`` at ``indices[n]`` on
    ``remotes[n]``): links among them in memory on ``hub`` (a new immediate hub by default),
    the rest on their remote transport; sink subscriptions and clock-sync queries shared on
    ``network`` (the process's own transport on the same session; without it, each agent
    subscribes and asks)."""
    hub = hub or MemoryHub()
    routes = LocalRoutes(indices, prefix)
    fanout = None if network is None else _Fanout(network)
    shared = frozenset({Keys(prefix).clock_sync})
    return [GroupTransport(r, hub.transport(tid), routes, fanout, shared)
            for r, tid in zip(remotes, ids, strict=True)]
