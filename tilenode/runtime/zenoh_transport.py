"""The Zenoh implementation of :class:`~tilenode.runtime.transport.Transport`.

Wraps an open ``zenoh.Session`` (opened with :func:`tilenode.runtime.zsession.open_session`).
Sinks run on Zenoh's own threads (:func:`~tilenode.runtime.bridge.direct`): they must be
quick. Polled subscriptions read Zenoh's ring buffers with no Python thread at all.
Queryable handlers run on Zenoh's Python thread, because a reply is reliable and a
congested link can hold it up.
"""

from __future__ import annotations

import functools
import logging
import time
from collections.abc import Callable
from typing import Any

from tilenode.runtime.bridge import direct
from tilenode.runtime.transport import Handle, Message, Publisher, Sink, Subscription, Transport

log = logging.getLogger(__name__)


class _Pub(Publisher):
    __slots__ = ("_pub", "key")

    def __init__(self, pub: Any, key: str) -> None:
        self._pub, self.key = pub, key
        self.put = pub.put  # type: ignore[method-assign]  # the hot path: no extra frame

    def put(self, payload: bytes) -> None:  # replaced per instance in __init__
        self._pub.put(payload)

    def undeclare(self) -> None:
        _undeclare(self._pub)


class _Decl(Subscription):
    def __init__(self, obj: Any) -> None:
        self._obj = obj
        #: set by the transport that keeps this declaration: drops it from the kept ones
        self.forget: Callable[[], None] | None = None

    def undeclare(self) -> None:
        if self.forget is not None:
            self.forget()
        _undeclare(self._obj)


class _Polled(_Decl):
    def __init__(self, sub: Any, clock: Callable[[], float], key_expr: str) -> None:
        super().__init__(sub)
        self._sub, self._clock = sub, clock
        # an exact key names every sample: no key expression to build per sample
        self._key = None if "*" in key_expr else key_expr

    def drain(self) -> list[Message]:
        out: list[Message] = []
        now = self._clock()
        key = self._key
        try:
            while (s := self._sub.try_recv()) is not None:
                out.append(Message(key or str(s.key_expr), s.payload.to_bytes(), now))
        except Exception:  # undeclared with a lost session: nothing to read
            pass
        return out


def _undeclare(obj: Any) -> None:
    try:
        obj.undeclare()
    except Exception as e:  # already gone with a lost session
        log.debug("undeclare: %s", e)


class ZenohTransport(Transport):
    """A transport over one open Zenoh session (not closed by :meth:`close`: the opener
    owns the session, so several transports may share one)."""

    def __init__(self, session: Any, clock: Callable[[], float] = time.monotonic) -> None:
        import zenoh

        self.session = session
        self.clock = clock
        self._cc = zenoh.CongestionControl
        # what this transport declared, in order, withdrawn at close; a subscription
        # undeclared before (e.g. re-declared at each neighbour restart) leaves it
        self._decls: dict[int, Any] = {}

    def _keep(self, obj: Any) -> Any:
        decls = self._decls
        decls[id(obj)] = obj
        if isinstance(obj, _Decl):
            obj.forget = functools.partial(decls.pop, id(obj), None)
        return obj

    def publisher(self, key: str, *, reliable: bool = False, express: bool = False,
                  ) -> Publisher:
        cc = self._cc.BLOCK if reliable else self._cc.DROP
        return self._keep(_Pub(self.session.declare_publisher(
            key, congestion_control=cc, express=express), key))

    def listened(self, publisher: Publisher) -> Callable[[], bool]:
        """Zenoh's matching status of ``publisher``, kept by a matching listener."""
        pub = getattr(publisher, "_pub", None)
        if pub is None:
            return super().listened(publisher)
        status = pub.matching_status  # a MatchingStatus (its stub says bool)
        flag = [bool(getattr(status, "matching", status))]

        def on_status(status: Any) -> None:
            flag[0] = bool(status.matching)

        self._keep(_Decl(pub.declare_matching_listener(direct(on_status))))
        return lambda: flag[0]

    def put(self, key: str, payload: bytes, *, reliable: bool = True) -> None:
        self.session.put(key, payload,
                         congestion_control=self._cc.BLOCK if reliable else self._cc.DROP)

    def _stamper(self, sink: Sink) -> Callable[[Any], None]:
        clock = self.clock

        def on_sample(sample: Any) -> None:
            kind = "delete" if str(sample.kind).endswith("DELETE") else "put"
            # stamped here, on arrival, not when the consumer gets round to it
            sink(Message(str(sample.key_expr), sample.payload.to_bytes(), clock(), kind))
        return on_sample

    def subscribe(self, key_expr: str, sink: Sink | None = None, *,
                  capacity: int = 16) -> Subscription:
        import zenoh

        if sink is None:
            sub = self.session.declare_subscriber(key_expr, zenoh.handlers.RingChannel(capacity))
            return self._keep(_Polled(sub, self.clock, key_expr))
        return self._keep(_Decl(self.session.declare_subscriber(
            key_expr, direct(self._stamper(sink)))))

    def watch_alive(self, key_expr: str, sink: Sink, *, history: bool = True) -> Handle:
        return self._keep(_Decl(self.session.liveliness().declare_subscriber(
            key_expr, direct(self._stamper(sink)), history=history)))

    def token(self, key: str) -> Handle:
        return self._keep(_Decl(self.session.liveliness().declare_token(key)))

    def query(self, key: str, sink: Sink, payload: bytes | None = None, *,
              timeout: float = 1.0) -> None:
        clock = self.clock

        def on_reply(reply: Any) -> None:
            s = reply.ok
            if s is not None:
                sink(Message(str(s.key_expr), s.payload.to_bytes(), clock()))

        try:
            # DROP: a query is reliable (BLOCK) by default, and a BLOCK send waits for room
            # in a full send queue, e.g. towards a coordinator whose link is down; a
            # control loop must never wait on the network
            self.session.get(key, direct(on_reply), payload=payload, timeout=timeout,
                             congestion_control=self._cc.DROP)
        except Exception as e:  # a closing session: the caller asks again later
            log.debug("query %s: %s", key, e)

    def serve(self, key: str, handler: Callable[[bytes | None], bytes | None]) -> Handle:
        def on_query(query: Any) -> None:
            reply = handler(query.payload.to_bytes() if query.payload else None)
            if reply is not None:
                query.reply(key, reply)
        return self._keep(_Decl(self.session.declare_queryable(key, on_query)))

    def close(self) -> None:
        for obj in reversed(list(self._decls.values())):
            obj.undeclare()
        self._decls.clear()
