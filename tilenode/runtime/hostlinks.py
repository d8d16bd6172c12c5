"""Links to neighbours on the same host: a datagram from port to port, not a Zenoh hop.

A lone tile process puts up to four link messages a tick. Over Zenoh each one wakes the
sender's send thread, the router and the receiver's receive thread; between two tiles on one
host that is most of what a tile costs. Here every link port of a tile
(``<prefix>/link/<i>/<j>/<D>``) gets a Unix datagram socket of its own, bound to a name in
Linux's abstract namespace (no file; released when the process ends; one namespace per
network namespace, so "this host" means this network namespace). When the neighbour runs on
this host it has bound the facing port, and a link message goes from one port's socket to
the other's in one system call, waking nobody: the receiving port is read, without waiting,
when the agent drains its ports once a tick (:meth:`Subscription.drain`).

The names carry a hash of the Zenoh router's id and the key prefix
(:func:`array_tag`): only tiles of one array, behind one router, find each other's ports.
What a tile relies on stays as over Zenoh:

* A port whose neighbour is not on this host (not up yet, gone, another host) speaks over
  Zenoh: a datagram the kernel refuses (no such port) goes as a Zenoh put instead, and the
  port tries locally again after :data:`RETRY` puts (0.25 s at 100 Hz).
* While a neighbour is reached locally the tile withdraws its Zenoh subscription to the
  facing port, so the neighbour's Zenoh matching status says whether anybody else listens:
  observers (``sim record``, ``sim echo 'dms/**'``, a Foxglove bridge) get every link
  message over Zenoh while they listen, and with nobody listening none leaves the host.
  Until the subscription is gone a message may come both ways; a drain that has the local
  one drops the Zenoh copies.
* Only the facing port may speak on a port: a datagram from any other address is dropped
  and counted (``links_stray``).
* Per port, order as sent; a drain returns the newest ``capacity`` samples stamped with the
  transport's clock when drained, as Zenoh's polled subscriptions do. The kernel keeps
  10 datagrams a port (``net.unix.max_dgram_qlen``): a tile that does not drain for
  10 ticks misses the newest beyond them (the sender counts them, ``links_lost``), and
  the older shares it reads then carry their array time, which the material guard allows
  for as it does for a late Zenoh sample.
* Liveliness, the clock, patterns, commands, states and queries stay on Zenoh.

The counters go into the tile's state (``counters``, :data:`COUNTERS`): link messages sent
port to port (``links_host``), over Zenoh instead (``links_zenoh``), lost to a full port
(``links_lost``), and datagrams dropped from a stranger (``links_stray``).

With a Zenoh config file (where access control may rule who puts on link keys) or
``--links-over-zenoh``, every link goes over Zenoh: :func:`allowed`.
"""

from __future__ import annotations

import collections
import hashlib
import logging
import select
import socket
import sys
from collections.abc import Callable
from typing import Any

from tilenode.core.arrayspec import Index
from tilenode.runtime.transport import Layer, Message, Publisher, Sink, Subscription, Transport
from tilenode.runtime.zconfig import ZenohOptions
from tilenode.wire.keys import DIRECTIONS, OPPOSITE, Keys

log = logging.getLogger(__name__)

#: puts a port refused locally goes over Zenoh before it tries locally again
RETRY = 25
#: bytes: the largest datagram read (a link message is about 200)
MAX_DATAGRAM = 65536
#: rounds of one poll and a datagram from each ready port, at most, in one read of the ports
MAX_ROUNDS = 32
#: the counters a HostLinkTransport keeps (in the dict it is given: the tile's stats)
COUNTERS = ("links_host", "links_zenoh", "links_lost", "links_stray")


def array_tag(router: str, prefix: str) -> str:
    """The part of every port name that tells arrays apart: a hash of the Zenoh router's
    id and the key prefix (16 hex digits)."""
    return hashlib.blake2s(f"{router}/{prefix}".encode(), digest_size=8).hexdigest()


def port_name(tag: str, index: Index, direction: str) -> bytes:
    """The abstract socket name of port ``direction`` of the tile at ``index``."""
    return f"\0dms-link/{tag}/{index[0]}/{index[1]}/{direction}".encode()


def allowed(options: ZenohOptions, links_over_zenoh: bool = False) -> bool:
    """Whether a process may link to tiles on its host directly: on Linux (the abstract
    socket namespace), not with ``--links-over-zenoh``, nor with a Zenoh config file
    (access control there may rule who puts on link keys, and a local socket would bypass
    it)."""
    return sys.platform.startswith("linux") and not links_over_zenoh and \
        options.config_file is None


def router_of(session: Any) -> str | None:
    """The id of the router(s) a Zenoh session is connected to; None without one (a peer,
    or no router yet): then the process's links go over Zenoh."""
    try:
        zids = sorted(str(z) for z in session.info.routers_zid())
    except Exception as e:  # a closing session
        log.debug("routers_zid: %s", e)
        return None
    return ",".join(zids) or None


class _Port:
    """One link port: its socket, the facing port's name, and whether that neighbour was
    reached on this host at the last put (None: not tried yet)."""

    __slots__ = ("counts", "inbox", "local", "peer", "refused_for", "sock")

    def __init__(self, sock: socket.socket, peer: bytes, counts: dict[str, int]) -> None:
        self.sock, self.peer, self.counts = sock, peer, counts
        self.local: bool | None = None
        self.refused_for = 0
        #: what :meth:`_Reader.pull` read from the neighbour and no drain took yet
        self.inbox: collections.deque[bytes] = collections.deque(maxlen=16)


class _Reader:
    """The ports of one transport, read together: one poll says which have datagrams
    waiting (a read of an empty port raises, and building that exception costs several
    times the poll), and each is read into its port's inbox until none has any."""

    def __init__(self) -> None:
        self._poll = select.poll()
        self._ports: dict[int, _Port] = {}  # file descriptor → port

    def add(self, port: _Port) -> None:
        self._poll.register(port.sock, select.POLLIN)
        self._ports[port.sock.fileno()] = port

    def remove(self, fd: int) -> None:
        if self._ports.pop(fd, None) is not None:
            self._poll.unregister(fd)

    def pull(self) -> None:
        poll, ports = self._poll.poll, self._ports
        # rounds bounded: a local process flooding a port must not hold up the tick (the
        # kernel keeps 10 datagrams a port; what waits longer is read at the next tick)
        for _ in range(MAX_ROUNDS):
            ready = poll(0)
            if not ready:
                return
            for fd, _ in ready:
                port = ports[fd]
                try:
                    data, addr = port.sock.recvfrom(MAX_DATAGRAM)
                except OSError:  # closed, or an error the poll reported: never again
                    self.remove(fd)
                    continue
                if addr == port.peer:
                    port.inbox.append(data)
                else:
                    port.counts["links_stray"] += 1


class _HostPub(Publisher):
    """Sends to the facing port on this host, else (or also, while somebody else listens
    over Zenoh) puts over Zenoh."""

    __slots__ = ("_listened", "_port", "_remote", "key")

    def __init__(self, port: _Port, remote: Publisher, listened: Callable[[], bool]) -> None:
        self._port, self._remote, self._listened, self.key = port, remote, listened, remote.key

    def put(self, payload: bytes) -> None:
        port = self._port
        if port.refused_for:
            port.refused_for -= 1
            port.counts["links_zenoh"] += 1
            self._remote.put(payload)
            return
        try:
            port.sock.sendto(payload, port.peer)
        except BlockingIOError:  # its queue is full: the neighbour has not read for a while
            port.counts["links_lost"] += 1
        except OSError:  # ECONNREFUSED: no such port on this host (or the socket is closed)
            port.local = False
            port.refused_for = RETRY
            port.counts["links_zenoh"] += 1
            self._remote.put(payload)
            return
        else:
            port.counts["links_host"] += 1
        port.local = True
        if self._listened():
            self._remote.put(payload)

    def undeclare(self) -> None:
        self._remote.undeclare()


class _HostSub(Subscription):
    """A polled facing port: datagrams from the neighbour on this host, or the Zenoh
    subscription while that neighbour is not reached locally."""

    def __init__(self, port: _Port, reader: _Reader, key: str, clock: Callable[[], float],
                 capacity: int, declare: Callable[[], Subscription]) -> None:
        self._port, self._reader, self._key, self._clock = port, reader, key, clock
        port.inbox = collections.deque(port.inbox, maxlen=capacity)
        self._declare = declare
        self._zenoh: Subscription | None = declare()

    def drain(self) -> list[Message]:
        port = self._port
        inbox = port.inbox
        if not inbox:  # the drain of another port this tick may have read this one's
            self._reader.pull()
        got = list(inbox)
        inbox.clear()
        z = self._zenoh
        over_zenoh = z.drain() if z is not None else []
        if port.local:
            if z is not None:  # the neighbour is here: nothing for us comes over Zenoh
                z.undeclare()
                self._zenoh = None
        elif z is None and port.local is False:
            self._zenoh = self._declare()
        if got:
            now, key = self._clock(), self._key
            return [Message(key, p, now) for p in got]
        return over_zenoh

    def undeclare(self) -> None:
        if self._zenoh is not None:
            self._zenoh.undeclare()
            self._zenoh = None


class HostLinkTransport(Layer):
    """One agent's transport: its link ports to tiles on this host as datagrams, everything
    else (and the ports whose neighbour is elsewhere) on ``remote``.

    ``index`` is the agent's grid index, ``router`` the Zenoh router's id
    (:func:`router_of`); ports whose key is in ``skip`` (links kept inside the process by
    :mod:`tilenode.runtime.group`) are left to ``remote``. The :data:`COUNTERS` are kept
    in ``counters`` (the agent's ``node.stats``, so that its state carries them; a dict of
    its own by default). :meth:`close` closes the ports and ``remote``."""

    def __init__(self, remote: Transport, index: Index, prefix: str, router: str, *,
                 skip: frozenset[str] = frozenset(),
                 counters: dict[str, int] | None = None) -> None:
        super().__init__(remote)
        self._index = (int(index[0]), int(index[1]))
        self._tag = array_tag(router, prefix)
        k = Keys(prefix)
        self._own = {k.link(self._index, d): d for d in DIRECTIONS if k.link(self._index, d)
                     not in skip}
        self._facing = {k.facing(self._index, d): d for d in DIRECTIONS
                        if k.link(self._index, d) not in skip}
        self._ports: dict[str, _Port | None] = {}
        self._reader = _Reader()
        self.counters = {} if counters is None else counters
        for name in COUNTERS:
            self.counters.setdefault(name, 0)

    def _port(self, d: str) -> _Port | None:
        """Port ``d``, bound on first use; None if its name is taken (another process holds
        this grid index: that link goes over Zenoh)."""
        if d in self._ports:
            return self._ports[d]
        i, j = self._index
        di, dj = DIRECTIONS[d]
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        try:
            sock.bind(port_name(self._tag, self._index, d))
        except OSError as e:
            sock.close()
            log.warning("link port %s of tile (%d, %d) goes over Zenoh: %s", d, i, j, e)
            port = None
        else:
            sock.setblocking(False)
            port = _Port(sock, port_name(self._tag, (i + di, j + dj), OPPOSITE[d]),
                         self.counters)
            self._reader.add(port)
        self._ports[d] = port
        return port

    def publisher(self, key: str, *, reliable: bool = False, express: bool = False,
                  ) -> Publisher:
        out = self.remote.publisher(key, reliable=reliable, express=express)
        d = self._own.get(key)
        port = None if d is None else self._port(d)
        if port is None:
            return out
        return _HostPub(port, out, self.remote.listened(out))

    def subscribe(self, key_expr: str, sink: Sink | None = None, *,
                  capacity: int = 16) -> Subscription:
        d = self._facing.get(key_expr) if sink is None else None
        port = None if d is None else self._port(d)
        if port is None:
            return self.remote.subscribe(key_expr, sink, capacity=capacity)
        return _HostSub(port, self._reader, key_expr, self.clock, capacity,
                        lambda: self.remote.subscribe(key_expr, capacity=capacity))

    def close(self) -> None:
        self.remote.close()
        for p in self._ports.values():
            if p is not None:
                self._reader.remove(p.sock.fileno())
                p.sock.close()
        self._ports = {d: None for d in self._ports}
