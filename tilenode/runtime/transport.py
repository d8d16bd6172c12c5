"""The one transport interface: puts, subscriptions, liveliness tokens and queries.

Two implementations: :class:`~tilenode.runtime.zenoh_transport.ZenohTransport` (a Zenoh
session) and :class:`~tilenode.runtime.memory.MemoryTransport` (an in-process hub, for the
virtual bus, the tests and tiles that share a process). Everything above this interface —
the agent loop, the coordinator service, the monitor — is written once against it.

Conventions:

* Received samples are :class:`Message` named tuples stamped on arrival with the
  transport's clock (local monotonic s), handed to a *sink*: a callable that must be quick
  and never block (it runs on the transport's thread), usually :meth:`Inbox.push`.
* A subscription without a sink is *polled*: its samples wait in a small ring buffer until
  :meth:`Subscription.drain` (for high-rate keys read once a tick, such as neighbour links).
* Key expressions may use Zenoh's ``*`` (one chunk) and ``**`` (any chunks) wildcards.
"""

from __future__ import annotations

import collections
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import NamedTuple


class Message(NamedTuple):
    """One received sample: key, payload bytes, arrival time (the receiver's clock, s) and
    kind ("put" or "delete"; liveliness tokens appear as a put and vanish as a delete).

    A named tuple: every tick builds several, and a frozen dataclass costs twice as much.
    """

    key: str
    payload: bytes
    received: float
    kind: str = "put"


Sink = Callable[[Message], None]


class Publisher(ABC):
    """A declared publisher on one key."""

    key: str

    @abstractmethod
    def put(self, payload: bytes) -> None:
        """Send ``payload`` (never blocks for a best-effort publisher)."""

    def undeclare(self) -> None:  # noqa: B027 - optional hook
        """Release the publisher."""


class Handle(ABC):
    """A declared subscription, token or queryable; undeclare it to withdraw."""

    @abstractmethod
    def undeclare(self) -> None: ...


class Subscription(Handle):
    """A subscription; a polled one (declared without a sink) is read with :meth:`drain`."""

    def drain(self) -> list[Message]:
        """Samples buffered since the last drain, oldest first (polled subscriptions)."""
        return []


class Transport(ABC):
    """What a process needs from the network. ``clock`` stamps received samples (s)."""

    clock: Callable[[], float]

    @abstractmethod
    def publisher(self, key: str, *, reliable: bool = False, express: bool = False,
                  ) -> Publisher:
        """Declare a publisher. ``reliable``: a full queue on the way makes the put wait
        (commands, patterns); otherwise the sample is dropped (telemetry, links)."""

    @abstractmethod
    def put(self, key: str, payload: bytes, *, reliable: bool = True) -> None:
        """One put without declaring a publisher (commands from tools)."""

    @abstractmethod
    def subscribe(self, key_expr: str, sink: Sink | None = None, *,
                  capacity: int = 16) -> Subscription:
        """Subscribe; with no ``sink`` the subscription is polled (``capacity`` samples
        per key kept, older ones dropped)."""

    @abstractmethod
    def watch_alive(self, key_expr: str, sink: Sink, *, history: bool = True) -> Handle:
        """Liveliness of tokens matching ``key_expr``: a put when one appears, a delete
        when it vanishes; ``history`` also reports the tokens already there."""

    @abstractmethod
    def token(self, key: str) -> Handle:
        """Declare a liveliness token (withdrawn when undeclared or when the process dies)."""

    @abstractmethod
    def query(self, key: str, sink: Sink, payload: bytes | None = None, *,
              timeout: float = 1.0) -> None:
        """Ask the queryables on ``key``; each reply reaches ``sink`` as a Message on the
        replier's key. Never blocks (a query is best effort: a lost one is asked again)."""

    @abstractmethod
    def serve(self, key: str, handler: Callable[[bytes | None], bytes | None]) -> Handle:
        """Declare a queryable: ``handler(payload)`` returns the reply (None: no reply)."""

    def listened(self, publisher: Publisher) -> Callable[[], bool]:
        """A cheap check, for each put, whether any subscriber matches ``publisher``'s key
        now (a put nobody hears can be skipped). Default: always (unknown)."""
        return _always

    def in_process(self, key: str) -> bool:
        """True when a put on ``key`` reaches its subscribers without leaving the process
        (the links between the agents of a group). Default: False."""
        return False

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release everything the transport declared."""


def _always() -> bool:
    return True


class Layer(Transport):
    """A transport in front of another (``remote``) that hands it everything it does not
    change itself: the group's in-process links (:mod:`~tilenode.runtime.group`) and the
    links between the processes of one host (:mod:`~tilenode.runtime.hostlinks`) are such
    layers. :meth:`close` closes ``remote``."""

    def __init__(self, remote: Transport) -> None:
        self.remote = remote
        self.clock = remote.clock

    def publisher(self, key: str, *, reliable: bool = False, express: bool = False,
                  ) -> Publisher:
        return self.remote.publisher(key, reliable=reliable, express=express)

    def put(self, key: str, payload: bytes, *, reliable: bool = True) -> None:
        self.remote.put(key, payload, reliable=reliable)

    def subscribe(self, key_expr: str, sink: Sink | None = None, *,
                  capacity: int = 16) -> Subscription:
        return self.remote.subscribe(key_expr, sink, capacity=capacity)

    def watch_alive(self, key_expr: str, sink: Sink, *, history: bool = True) -> Handle:
        return self.remote.watch_alive(key_expr, sink, history=history)

    def token(self, key: str) -> Handle:
        return self.remote.token(key)

    def query(self, key: str, sink: Sink, payload: bytes | None = None, *,
              timeout: float = 1.0) -> None:
        self.remote.query(key, sink, payload, timeout=timeout)

    def serve(self, key: str, handler: Callable[[bytes | None], bytes | None]) -> Handle:
        return self.remote.serve(key, handler)

    def listened(self, publisher: Publisher) -> Callable[[], bool]:
        return self.remote.listened(publisher)

    def in_process(self, key: str) -> bool:
        return self.remote.in_process(key)

    def close(self) -> None:
        self.remote.close()


class Inbox:
    """A bounded, thread-safe queue of :class:`Message`, drained once per tick.

    :meth:`push` is a transport sink (``deque.append`` is atomic, so no lock and no
    wake-up: a consumer that drains every tick does not need one). When full the oldest
    message is dropped and :attr:`dropped` counts it.
    """

    def __init__(self, maxlen: int = 4096) -> None:
        self._queue: collections.deque[Message] = collections.deque(maxlen=maxlen)
        self._maxlen = maxlen
        self.dropped = 0

    def push(self, msg: Message) -> None:
        if len(self._queue) >= self._maxlen:
            self.dropped += 1
        self._queue.append(msg)

    def drain(self) -> list[Message]:
        """All queued messages, oldest first (non-blocking)."""
        out = []
        q = self._queue
        while q:
            out.append(q.popleft())
        return out

    def __len__(self) -> int:
        return len(self._queue)


def monotonic() -> float:
    """The default transport clock (local monotonic s)."""
    return time.monotonic()
