"""The tick loop of one process: one agent, or a group sharing the process.

One coroutine runs every agent of the process: it sleeps (``time.sleep``: precise, and a
third of what a wake-up through asyncio costs on these machines) until the earliest
deadline, then runs every tick that is due, earliest first. Nothing else waits on the
event loop between ticks (the transport's threads fill the agents' inboxes, the serial
backend has its own thread), so the loop gets one pass every :data:`YIELD_PERIOD` s, for
signals, after the ticks of a wake-up: a stop is seen within that and a tick period.

Agents of a group tick in clusters spread over the period
(:func:`~tilenode.node.config.group_phases`; spread by tile id when none is given). Waking
for each tick would cost more than the tick's own work: ticks due within :data:`COALESCE`
s of each other run in one wake-up (each a little late, never early). The link messages
a group's ticks put through Zenoh (to tiles of other processes) wait until no tick is due
(at most :data:`LINK_HOLD` s) and then go one after another: a put made alone wakes
Zenoh's send thread (a system call, tens of µs here), the router's and the receiver's,
puts made together share those wake-ups. The tiles with such links tick together for
that (:func:`~tilenode.node.config.border_phases`).
"""

from __future__ import annotations

import asyncio
import contextlib
import heapq
import time

from tilenode.runtime.agent import Agent
from tilenode.runtime.held import HeldPuts
from tilenode.runtime.transport import Transport
from tilenode.runtime.zconfig import ZenohOptions

#: s between two passes of the event loop (signals, the shutdown ramp)
YIELD_PERIOD = 0.05
#: s: a group's ticks due this close together share one wake-up (a lone agent: none)
COALESCE = 0.001
#: s a state of a grouped agent may wait, so that the process's states travel together
STATE_HOLD = 0.02
#: s a group's link put to another process waits at most while ticks keep falling due
LINK_HOLD = 0.002


async def drive(agents: list[Agent], transports: list[Transport], stop: asyncio.Event) -> None:
    """Open the backends, attach each agent to its transport, tick until ``stop``, then ramp
    every live agent to rest; close everything (also on an error)."""
    live: list[tuple[Agent, Transport]] = []
    try:
        for a, t in zip(agents, transports, strict=True):
            await a.backend.open()
            live.append((a, t))
            a.attach(t)
            a.begin()
        await _ticks(live, stop)
        await asyncio.gather(*(a.shutdown() for a, _ in live))
    finally:
        for a, t in live:
            await _withdraw(a, t)


async def _withdraw(agent: Agent, transport: Transport) -> None:
    transport.close()
    with contextlib.suppress(Exception):
        await agent.backend.close()


async def _ticks(live: list[tuple[Agent, Transport]], stop: asyncio.Event) -> None:
    """Run the due ticks until ``stop``; agents that die (fault injection) leave ``live``."""
    mono = time.monotonic
    group = len(live) > 1
    coalesce = COALESCE if group else 0.0
    # a lone agent's puts leave together already (one tick's); a group's are held
    telemetry = HeldPuts(mono, STATE_HOLD) if group else None
    outbox = HeldPuts(mono, LINK_HOLD) if group else None
    holds = [h for h in (outbox, telemetry) if h is not None]  # links first, then states
    for a, _ in live:
        a.telemetry, a.outbox = telemetry, outbox
    # deadlines on the process's monotonic clock (an agent's own clock may be skewed)
    heap = [(mono() + a.due_in(), n, a, t) for n, (a, t) in enumerate(live)]
    heapq.heapify(heap)
    next_yield = mono() + YIELD_PERIOD
    while heap and not stop.is_set():
        now = mono()
        due = heap[0][0]
        # the event loop's pass rides on the wake-up of a tick that falls within
        # YIELD_PERIOD s of when it is due (a wake-up of its own costs a lone tile at 100 Hz
        # a fifth of a wake-up a tick); ticks further apart than that get passes between them
        wake = due if due <= next_yield + YIELD_PERIOD else next_yield
        wait = wake - now
        if wait > 0:
            time.sleep(max(wait, coalesce) if wake == due else wait)
            now = mono()
        while heap and heap[0][0] <= now:
            _, n, a, t = heapq.heappop(heap)
            if a.tick_due():
                heapq.heappush(heap, (mono() + a.due_in(), n, a, t))
            else:  # died: withdrawn at once, no ramp (what it put so far goes first)
                for held in holds:
                    held.flush()
                live.remove((a, t))
                await _withdraw(a, t)
        # links leave when no tick is due any more (the ticks that fell due meanwhile run
        # first, without a sleep), or once the oldest has waited LINK_HOLD s
        if outbox and (not heap or heap[0][0] > mono() or outbox.due()):
            outbox.flush()
        if telemetry is not None and telemetry.due():
            telemetry.flush()
        if mono() >= next_yield:  # after the ticks: a tick never waits for the event loop
            await asyncio.sleep(0)
            next_yield = mono() + YIELD_PERIOD
    for held in holds:
        held.flush()
    for a, _ in live:  # the ramp to rest puts at once
        a.telemetry = a.outbox = None


async def run_agents(agents: list[Agent], options: ZenohOptions, stop: asyncio.Event, *,
                     local_links: bool = True, host_links: bool = True) -> int:
    """Open one Zenoh session, run ``agents`` on it until ``stop``, close it. Returns 0.

    With ``local_links`` the links between agents of this process go in memory
    (:mod:`tilenode.runtime.group`); with ``host_links`` those to tiles of other processes
    on this host go as datagrams between the two ports (:mod:`tilenode.runtime.hostlinks`,
    when the session has a router), the others over Zenoh.
    """
    from tilenode.runtime.group import LocalRoutes, group_transports
    from tilenode.runtime.hostlinks import HostLinkTransport, router_of
    from tilenode.runtime.zenoh_transport import ZenohTransport
    from tilenode.runtime.zsession import close_session, open_session

    session = await open_session(options, stop)
    if session is None:
        return 0
    transports: list[Transport] = [ZenohTransport(session, a.clock) for a in agents]
    grouped = local_links and len(agents) > 1
    indices = [a.config.index for a in agents]
    router = router_of(session) if host_links else None
    if router is not None:
        inside = LocalRoutes(indices, options.prefix).ports if grouped else frozenset()
        transports = [HostLinkTransport(t, a.config.index, options.prefix, router, skip=inside,
                                        counters=a.node.stats)
                      for t, a in zip(transports, agents, strict=True)]
    network = ZenohTransport(session)
    if grouped:
        transports = group_transports(transports, [a.config.tile_id for a in agents],
                                      indices, options.prefix, network=network)
    try:
        await drive(agents, transports, stop)
    finally:
        network.close()
        await close_session(session)
    return 0
