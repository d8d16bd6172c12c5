"""The in-memory implementation of :class:`~tilenode.runtime.transport.Transport`.

A :class:`MemoryHub` plays the router: every :class:`MemoryTransport` made from it (one per
process-like participant, named) reaches the others with Zenoh's semantics for what this
project uses — key expressions with ``*``/``**``, publishers and puts, polled and sink
subscriptions, liveliness tokens with history and a delete when a token (or its whole
transport) goes, queries answered by queryables.

Two delivery modes:

* ``deferred=False``: a put reaches its subscribers at once, on the putting thread (tiles
  sharing one process).
* ``deferred=True`` (the virtual bus): deliveries wait in the hub until :meth:`MemoryHub.flush`
  of the receiver; a message put at hub time t is released by the first flush *after* t
  (so the order in which participants run within one instant does not matter) once
  ``t + delay`` has come; ``drop(key, receiver) -> bool`` loses a delivery.

Not modelled: network delay or loss unless injected, congestion, queue overflow in the
hub, Zenoh's threads.
"""

from __future__ import annotations

import collections
import time
from collections.abc import Callable
from typing import Any

from tilenode.runtime.transport import Handle, Message, Publisher, Sink, Subscription, Transport


def _matches(expr: str, key: str) -> bool:
    """Zenoh key-expression match: ``*`` one chunk, ``**`` any number of chunks."""
    return _match(tuple(expr.split("/")), tuple(key.split("/")))


def _match(e: tuple[str, ...], k: tuple[str, ...]) -> bool:
    if not e:
        return not k
    head = e[0]
    if head == "**":
        return any(_match(e[1:], k[i:]) for i in range(len(k) + 1))
    if not k:
        return False
    return (head == "*" or head == k[0]) and _match(e[1:], k[1:])


class _Route:
    """One subscription or watcher: who receives, and into which sink."""

    __slots__ = ("expr", "owner", "sink")

    def __init__(self, expr: str, owner: str, sink: Sink) -> None:
        self.expr, self.owner, self.sink = expr, owner, sink


class MemoryHub:
    """The in-memory router. ``clock`` is the hub time (s) used for stamps and deferral."""

    def __init__(self, clock: Callable[[], float] = time.monotonic, *, deferred: bool = False,
                 delay: float = 0.0, drop: Callable[[str, Any], bool] | None = None) -> None:
        self.clock = clock
        self.deferred, self.delay, self.drop = deferred, delay, drop
        self._exact: dict[str, list[_Route]] = {}
        self._wild: list[_Route] = []
        self._cache: dict[str, list[_Route]] = {}
        #: bumped whenever a subscription comes or goes (publishers keep their routes)
        self.version = 0
        self._watchers: list[_Route] = []
        self._tokens: collections.Counter[str] = collections.Counter()
        self._queryables: list[tuple[str, str, Callable[[bytes | None], bytes | None]]] = []
        self._pending: dict[Any, list[tuple[float, Sink, Message]]] = {}

    def transport(self, name: Any) -> MemoryTransport:
        """A new participant called ``name`` (a tile id, "coordinator", …)."""
        return MemoryTransport(self, name)

    # ----- routing ------------------------------------------------------
    def _routes(self, key: str) -> list[_Route]:
        r = self._cache.get(key)
        if r is None:
            r = list(self._exact.get(key, ()))
            r.extend(s for s in self._wild if _matches(s.expr, key))
            self._cache[key] = r
        return r

    def _add(self, route: _Route) -> None:
        if "*" in route.expr:
            self._wild.append(route)
        else:
            self._exact.setdefault(route.expr, []).append(route)
        self._cache.clear()
        self.version += 1

    def _remove(self, route: _Route) -> None:
        if route in self._wild:
            self._wild.remove(route)
        else:
            lst = self._exact.get(route.expr, [])
            if route in lst:
                lst.remove(route)
        self._cache.clear()
        self.version += 1

    def _send(self, owner: Any, sink: Sink, key: str, payload: bytes, kind: str = "put",
              ) -> None:
        if self.drop is not None and self.drop(key, owner):
            return
        now = self.clock()
        if not self.deferred:
            sink(Message(key, payload, now, kind))
            return
        self._pending.setdefault(owner, []).append(
            (now, sink, Message(key, payload, now + self.delay, kind)))

    def route(self, key: str, payload: bytes, kind: str = "put") -> None:
        """Deliver a put (or delete) on ``key`` to every matching subscription."""
        self._deliver(self._routes(key), key, payload, kind)

    def _deliver(self, routes: list[_Route], key: str, payload: bytes, kind: str) -> None:
        """:meth:`route` to the subscriptions ``routes`` (those matching ``key``)."""
        if self.deferred or self.drop is not None:
            for r in routes:
                self._send(r.owner, r.sink, key, payload, kind)
        elif routes:  # immediate: one message (immutable) for every subscriber
            msg = Message(key, payload, self.clock(), kind)
            for r in routes:
                r.sink(msg)

    def flush(self, owner: Any, *, same_instant: bool = False) -> None:
        """Release ``owner``'s deferred deliveries that are due (put before now, or at
        now with ``same_instant``, and ``received`` ≤ now)."""
        box = self._pending.get(owner)
        if not box:
            return
        now = self.clock()
        keep = []
        for item in box:
            sent, sink, msg = item
            if (sent < now or (same_instant and sent <= now)) and msg.received <= now:
                sink(msg)
            else:
                keep.append(item)
        self._pending[owner] = keep

    # ----- liveliness and queries ---------------------------------------------
    def _token(self, key: str, up: bool) -> None:
        before = self._tokens[key]
        self._tokens[key] += 1 if up else -1
        if self._tokens[key] <= 0:
            del self._tokens[key]
        if (before == 0) if up else (key not in self._tokens):  # first up, or last down
            for w in self._watchers:
                if _matches(w.expr, key):
                    self._send(w.owner, w.sink, key, b"", "put" if up else "delete")

    def _watch(self, route: _Route, history: bool) -> None:
        self._watchers.append(route)
        if history:
            for key in list(self._tokens):
                if _matches(route.expr, key):
                    self._send(route.owner, route.sink, key, b"")

    def _query(self, owner: Any, key: str, sink: Sink, payload: bytes | None) -> None:
        for expr, qkey, handler in list(self._queryables):
            if _matches(expr, key) or _matches(key, expr):
                reply = handler(payload)
                if reply is not None:
                    self._send(owner, sink, qkey, reply)

    def announce(self, key: str, kind: str = "put") -> None:
        """Tell the liveliness watchers of ``key`` that a token appeared (``put``) or
        vanished (``delete``), whether or not one exists (fault injection)."""
        for w in self._watchers:
            if _matches(w.expr, key):
                self._send(w.owner, w.sink, key, b"", kind)

    def receivers(self, key: str) -> set[Any]:
        """Who a put on ``key`` (or, for a liveliness key, a token change) reaches."""
        out = {r.owner for r in self._routes(key)}
        out.update(w.owner for w in self._watchers if _matches(w.expr, key))
        return out

    def alive(self, key_expr: str = "**") -> list[str]:
        """The liveliness tokens up now that match ``key_expr``."""
        return sorted(k for k in self._tokens if _matches(key_expr, k))


class _MemPub(Publisher):
    __slots__ = ("_hub", "_routes", "_version", "key")

    def __init__(self, hub: MemoryHub, key: str) -> None:
        self._hub, self.key = hub, key
        self._routes: list[_Route] = []
        self._version = -1

    def put(self, payload: bytes) -> None:
        hub = self._hub
        if self._version != hub.version:  # a subscription came or went: match again
            self._routes, self._version = hub._routes(self.key), hub.version
        hub._deliver(self._routes, self.key, bytes(payload), "put")


class MemorySubscription(Subscription):
    def __init__(self, transport: MemoryTransport, route: _Route, polled: bool,
                 capacity: int) -> None:
        self._t, self._route = transport, route
        self._buf: collections.deque[Message] | None = \
            collections.deque(maxlen=capacity) if polled else None
        if self._buf is not None:
            route.sink = self._buf.append

    def drain(self) -> list[Message]:
        buf = self._buf
        if not buf:
            return []
        out = list(buf)
        buf.clear()
        return out

    def drain_stamped(self, clock: Callable[[], float]) -> list[Message]:
        """:meth:`drain`, each sample stamped as received at ``clock()`` (asked only when
        there is a sample)."""
        buf = self._buf
        if not buf:
            return []
        now = clock()
        out = [Message(m.key, m.payload, now, m.kind) for m in buf]
        buf.clear()
        return out

    def undeclare(self) -> None:
        self._t._decls.pop(id(self), None)
        self._t._hub._remove(self._route)


class _MemWatch(Handle):
    def __init__(self, hub: MemoryHub, route: _Route) -> None:
        self._hub, self._route = hub, route

    def undeclare(self) -> None:
        if self._route in self._hub._watchers:
            self._hub._watchers.remove(self._route)


class _MemToken(Handle):
    def __init__(self, hub: MemoryHub, key: str) -> None:
        self._hub, self.key, self._up = hub, key, True
        hub._token(key, True)

    def undeclare(self) -> None:
        if self._up:
            self._up = False
            self._hub._token(self.key, False)


class _MemQueryable(Handle):
    def __init__(self, hub: MemoryHub, entry: tuple[str, str, Any]) -> None:
        self._hub, self._entry = hub, entry
        hub._queryables.append(entry)

    def undeclare(self) -> None:
        if self._entry in self._hub._queryables:
            self._hub._queryables.remove(self._entry)


class MemoryTransport(Transport):
    """One participant of a :class:`MemoryHub`; :meth:`close` withdraws everything it
    declared (its tokens vanish, as when a process dies)."""

    def __init__(self, hub: MemoryHub, name: Any) -> None:
        self._hub, self.name = hub, name
        self.clock = hub.clock
        # what it declared, in order, withdrawn at close (an undeclared subscription leaves)
        self._decls: dict[int, Handle] = {}

    def _keep(self, h: Any) -> Any:
        self._decls[id(h)] = h
        return h

    def publisher(self, key: str, *, reliable: bool = False, express: bool = False,
                  ) -> Publisher:
        return _MemPub(self._hub, key)

    def put(self, key: str, payload: bytes, *, reliable: bool = True) -> None:
        self._hub.route(key, bytes(payload))

    def subscribe(self, key_expr: str, sink: Sink | None = None, *,
                  capacity: int = 16) -> Subscription:
        route = _Route(key_expr, self.name, sink or (lambda m: None))
        sub = MemorySubscription(self, route, sink is None, capacity)
        self._hub._add(route)
        return self._keep(sub)

    def watch_alive(self, key_expr: str, sink: Sink, *, history: bool = True) -> Handle:
        route = _Route(key_expr, self.name, sink)
        self._hub._watch(route, history)
        return self._keep(_MemWatch(self._hub, route))

    def token(self, key: str) -> Handle:
        return self._keep(_MemToken(self._hub, key))

    def query(self, key: str, sink: Sink, payload: bytes | None = None, *,
              timeout: float = 1.0) -> None:
        self._hub._query(self.name, key, sink, payload)

    def serve(self, key: str, handler: Callable[[bytes | None], bytes | None]) -> Handle:
        return self._keep(_MemQueryable(self._hub, (key, key, handler)))

    def listened(self, publisher: Publisher) -> Callable[[], bool]:
        key, hub = publisher.key, self._hub
        return lambda: bool(hub._routes(key))

    def flush(self, *, same_instant: bool = False) -> None:
        """Release this participant's due deliveries (deferred hubs only)."""
        self._hub.flush(self.name, same_instant=same_instant)

    def close(self) -> None:
        for h in reversed(list(self._decls.values())):
            h.undeclare()
        self._decls.clear()
        self._hub._pending.pop(self.name, None)
