"""The process's tick loop (:mod:`tilenode.runtime.loop`): every due tick runs, never
before its deadline, a group's ticks share wake-ups, and a dead agent leaves the loop."""

from __future__ import annotations

import asyncio
import itertools
import time

import pytest

from tilenode.runtime import held, loop

pytestmark = pytest.mark.timeout(30)


class FakeAgent:
    """Ticks every ``period`` s from ``phase`` s on; records when each tick ran."""

    def __init__(self, period: float, phase: float, die_after: int | None = None) -> None:
        self.period, self.clock = period, time.monotonic
        self.deadline = time.monotonic() + phase
        self.ran: list[tuple[float, float]] = []  # (deadline, when it ran)
        self.die_after = die_after
        self.withdrawn = False

    def due_in(self) -> float:
        return self.deadline - self.clock()

    def tick_due(self) -> bool:
        if self.die_after is not None and len(self.ran) >= self.die_after:
            return False
        self.ran.append((self.deadline, self.clock()))
        self.deadline += self.period
        return True


class FakeTransport:
    def __init__(self, agent: FakeAgent) -> None:
        self.agent = agent

    def close(self) -> None:
        self.agent.withdrawn = True


class FakeBackend:
    async def close(self) -> None:
        pass


async def _run(agents: list[FakeAgent], seconds: float) -> float:
    """Run the loop for ``seconds`` (until the stop is seen); returns how long it ran (s)."""
    t0 = time.monotonic()
    stop = asyncio.Event()
    asyncio.get_running_loop().call_later(seconds, stop.set)
    live = [(a, FakeTransport(a)) for a in agents]
    for a in agents:
        a.backend = FakeBackend()  # type: ignore[attr-defined]
    await loop._ticks(live, stop)  # type: ignore[arg-type]
    return time.monotonic() - t0


def test_a_group_runs_every_tick_late_by_at_most_the_coalescing_never_early() -> None:
    period = 0.02
    agents = [FakeAgent(period, 0.01 + k * period / 25) for k in range(25)]
    ran_for = asyncio.run(_run(agents, 0.5))
    for a in agents:
        # every tick due while the loop ran (the stop is seen at a pass of the event loop)
        assert ran_for / period - 2 <= len(a.ran) <= ran_for / period + 1, (len(a.ran), ran_for)
        late = [ran - due for due, ran in a.ran]
        assert min(late) >= 0.0  # never early
        # late by the 1 ms coalescing plus what this shared machine adds
        assert sorted(late)[len(late) // 2] < loop.COALESCE + 0.003, late
    # 25 phases 0.8 ms apart: ticks share wake-ups (a new one after a gap of 0.3 ms)
    stamps = sorted(ran for a in agents for _, ran in a.ran)
    wakeups = 1 + sum(b - a > 0.0003 for a, b in itertools.pairwise(stamps))
    assert wakeups < 0.8 * len(stamps), (wakeups, len(stamps))


def test_a_groups_clusters_tick_in_one_wake_up_each() -> None:
    from tilenode.core.arrayspec import ArraySpec, grid_tiles
    from tilenode.node.config import group_phases

    period = 0.02
    # the 50 tiles of the first process of a 10 × 10 array, on the phases `tilenode group`
    # gives them: 7 clusters (two of the border, five inside)
    phases = group_phases(ArraySpec(tiles=grid_tiles(10, 10)), range(1, 51))
    agents = [FakeAgent(period, 0.01 + p * period) for p in phases.values()]
    ran_for = asyncio.run(_run(agents, 0.5))
    stamps = sorted(ran for a in agents for _, ran in a.ran)
    assert len(stamps) > 0.8 * 50 * ran_for / period
    wakeups = 1 + sum(b - a > 0.0003 for a, b in itertools.pairwise(stamps))
    # one wake-up a cluster and period (the ticks of the whole group spread by id: ~20)
    assert wakeups <= 7 * (ran_for / period + 1), (wakeups, ran_for)


@pytest.mark.parametrize(("period", "passes_own"), [(0.01, False), (0.2, True)])
def test_a_lone_agent_wakes_once_a_tick_and_the_event_loop_still_gets_its_passes(
        monkeypatch: pytest.MonkeyPatch, period: float, passes_own: bool) -> None:
    """At 100 Hz the event loop's pass rides on a tick's wake-up; at 5 Hz it wakes between
    the ticks. Either way a stop set from the event loop is seen within a pass and a tick."""
    sleeps = []
    real_sleep = time.sleep
    monkeypatch.setattr(loop.time, "sleep", lambda s: (sleeps.append(s), real_sleep(s)))
    passes = []
    agent = FakeAgent(period, 0.003)

    async def main() -> float:
        async def count() -> None:
            while True:
                passes.append(time.monotonic())
                await asyncio.sleep(0)
        task = asyncio.create_task(count())
        try:
            return await _run([agent], 0.6)
        finally:
            task.cancel()
    ran_for = asyncio.run(main())
    ticks = len(agent.ran)
    assert ran_for < 0.6 + loop.YIELD_PERIOD + period + 0.3  # + a host stall
    # the event loop ran about every YIELD_PERIOD s
    gaps = [b - a for a, b in itertools.pairwise(passes)]
    assert len(passes) >= 0.6 / (loop.YIELD_PERIOD + period) and \
        sorted(gaps)[len(gaps) // 2] < loop.YIELD_PERIOD + period + 0.005, gaps
    if passes_own:
        assert len(sleeps) > ticks + 0.6 / (loop.YIELD_PERIOD + period) - 2, (len(sleeps), ticks)
    else:
        assert len(sleeps) <= ticks + 1, (len(sleeps), ticks)


def test_a_dead_agent_is_withdrawn_and_the_others_carry_on() -> None:
    alive, dying = FakeAgent(0.01, 0.005), FakeAgent(0.01, 0.007, die_after=5)
    asyncio.run(_run([alive, dying], 0.3))
    assert len(dying.ran) == 5 and dying.withdrawn
    assert len(alive.ran) >= 20 and not alive.withdrawn


class StatingAgent(FakeAgent):
    """A FakeAgent that puts a state every tick, through the loop's telemetry when given."""

    def __init__(self, period: float, phase: float, die_after: int | None = None) -> None:
        super().__init__(period, phase, die_after)
        self.telemetry = None
        self.put_at: list[tuple[float, float]] = []  # (made, put)

    def tick_due(self) -> bool:
        if not super().tick_due():
            return False
        made = self.clock()
        put = lambda _payload, made=made: self.put_at.append((made, self.clock()))  # noqa: E731
        if self.telemetry is not None:
            self.telemetry.add(put, b"state")
        else:
            put(b"state")
        return True


def test_a_groups_states_travel_together_within_the_hold() -> None:
    period = 0.02
    agents = [StatingAgent(period, 0.01 + k * period / 10) for k in range(10)]
    agents.append(StatingAgent(period, 0.013, die_after=8))
    asyncio.run(_run(agents, 0.6))
    puts = sorted(p for a in agents for _, p in a.put_at)
    assert len(puts) > 200
    # made 2 ms apart, put in bursts: one every HOLD (20 ms) or so, not one per state
    bursts = 1 + sum(b - a > 0.0005 for a, b in itertools.pairwise(puts))
    assert bursts < len(puts) / 4, (bursts, len(puts))
    waited = sorted(p - m for a in agents for m, p in a.put_at)
    assert waited[0] >= 0.0
    # held up to HOLD (20 ms) and put at the next wake-up after it (a host stall of a few
    # hundred ms may hold a few longer)
    assert waited[int(0.9 * len(waited))] < loop.STATE_HOLD + 0.01, waited[-10:]
    assert waited[len(waited) // 2] > 0.002  # held, not put at once
    for a in agents:
        assert a.put_at == sorted(a.put_at)  # each agent's states in the order made
    dying = agents[-1]
    # a dead agent's held states left before it was withdrawn: all of them
    assert dying.withdrawn and len(dying.put_at) == 8


def test_a_skewed_agent_clock_does_not_hold_a_groups_states() -> None:
    # fault injection skews an agent's clock (another host's, hours off); the hold counts
    # on the process's clock, so the group's states still go out every HOLD or so
    period = 0.02
    agents = [StatingAgent(period, 0.01 + k * period / 4) for k in range(4)]
    skewed = agents[0]
    skewed.clock = lambda: time.monotonic() + 3600.0
    skewed.deadline += 3600.0
    asyncio.run(_run(agents, 0.4))
    for a in agents:
        waited = sorted(p - m for m, p in a.put_at)
        assert len(waited) > 10 and waited[len(waited) // 2] < loop.STATE_HOLD + 0.01, \
            waited[-5:]


def test_telemetry_puts_in_order_once_the_oldest_has_waited() -> None:
    now = [0.0]
    t = held.HeldPuts(lambda: now[0], hold=0.02)
    out: list[bytes] = []
    assert not t.due()
    now[0] = 1.000
    t.add(out.append, b"a")
    now[0] = 1.015
    t.add(out.append, b"b")
    now[0] = 1.019
    assert not t.due() and out == []
    now[0] = 1.020
    assert t.due()
    t.flush()
    now[0] = 5.0
    assert out == [b"a", b"b"] and not t.due()


class LinkingAgent(FakeAgent):
    """A FakeAgent whose tick takes ``work`` s of CPU and puts a link message, through the
    loop's outbox when given (the links that leave the process)."""

    def __init__(self, period: float, phase: float, die_after: int | None = None,
                 work: float = 0.0002) -> None:
        super().__init__(period, phase, die_after)
        self.outbox = None
        self.work = work
        self.put_at: list[tuple[float, float]] = []  # (made, put)

    def tick_due(self) -> bool:
        if not super().tick_due():
            return False
        end = time.perf_counter() + self.work
        while time.perf_counter() < end:
            pass
        made = self.clock()
        put = lambda _payload, made=made: self.put_at.append((made, self.clock()))  # noqa: E731
        if self.outbox is not None:
            self.outbox.add(put, b"link")
        else:
            put(b"link")
        return True


def test_a_groups_links_out_of_the_process_go_together_once_no_tick_is_due() -> None:
    period = 0.02
    # four clusters of four tiles on one phase each (a tile's tick: 0.2 ms of CPU)
    agents = [LinkingAgent(period, 0.01 + c * 0.005 + k * 1e-5) for c in range(4)
              for k in range(4)]
    agents.append(LinkingAgent(period, 0.01 + 2e-5, die_after=6))
    asyncio.run(_run(agents, 0.6))
    puts = sorted(p for a in agents for _, p in a.put_at)
    assert len(puts) > 300
    # made 0.2 ms apart, put back to back: about one burst per cluster and period
    bursts = 1 + sum(b - a > 0.0001 for a, b in itertools.pairwise(puts))
    assert bursts < 0.4 * len(puts), (bursts, len(puts))
    waited = sorted(p - m for a in agents for m, p in a.put_at)
    assert waited[0] >= 0.0
    # held while the cluster's other ticks ran (up to 0.8 ms), not longer than LINK_HOLD
    # but for a host stall
    assert waited[len(waited) // 2] > 0.0001, waited[:10]
    assert waited[int(0.9 * len(waited))] < loop.LINK_HOLD + 0.001, waited[-10:]
    for a in agents:
        assert a.put_at == sorted(a.put_at)
    dying = agents[-1]
    assert dying.withdrawn and len(dying.put_at) == 6  # what it put left before it went
