"""Fuzzing every input key with hypothesis.

* ``dms/pattern/set`` against ``Coordinator.handle_set`` (fake publishers): each input is
  either applied (version + 1 published, the merged pattern valid) or rejected with an error
  naming field, value and allowed range; the last good pattern is kept exactly; nothing
  escapes.
* every key a tile listens on (clock, pattern, arm, tile cmd, link ports, liveliness)
  against ``Agent.step`` on the virtual bus: nothing escapes, undecodable payloads are
  counted in ``stats["bad_messages"]`` with the error in the published state, an unarmed
  array never moves, and the invariants of :mod:`sim.invariants` hold at every tick.

``DMS_FUZZ_EXAMPLES=N`` sets the number of examples per test (default: a CI budget of
2400 in total, ~45 s); e.g. ``DMS_FUZZ_EXAMPLES=100000 pytest tests/test_fuzz_inputs.py``.
"""

from __future__ import annotations

import contextlib
import json
import math
import os

import hypothesis.strategies as st
import pytest
from hypothesis import HealthCheck, example, given, settings

from sim.invariants import InvariantChecker
from sim.virtual import VirtualBus
from tilenode.core.arrayspec import ArraySpec, grid_tiles
from tilenode.core.patterns import SinePattern, Versioned
from tilenode.errors import ParamError
from tilenode.node.control import ACTIVE
from tilenode.wire import codec
from tilenode.wire.messages import Command, decode

pytestmark = pytest.mark.timeout(600)

_N = int(os.environ.get("DMS_FUZZ_EXAMPLES", "0"))


def _settings(default: int) -> settings:
    return settings(max_examples=_N or default, deadline=None, derandomize=True,
                    suppress_health_check=list(HealthCheck), database=None)


SPEC = ArraySpec(tiles=grid_tiles(2, 3))
INITIAL = {"preset": "A", "phi_max": 0.08}
FIELDS = [*SinePattern.SPECS, "kind", "preset", "phi_f", "phi_b", "r_h", "r_l"]

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.integers(-2**70, 2**70),
    st.sampled_from([0, -0.0, 1e308, -1e308, 5e-324, 10**30, 2**63, 2**64 - 1, math.pi / 2]))
scalars = st.one_of(st.none(), st.booleans(), numbers, st.text(max_size=12),
                    st.binary(max_size=12))
structures = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=4)),
    max_leaves=12)
# partial updates with known names (valid or not), a few unknown keys
pattern_updates = st.dictionaries(
    st.one_of(st.sampled_from(FIELDS), st.text(max_size=6)),
    st.one_of(numbers, st.floats(0.0, 0.12), st.sampled_from(
        [0.125, 0.25, 0.5, "A", "B", "sine", "S100_240", "nope"]), structures), max_size=4)
# frequencies with short common periods: the coordinator's L_min check of an update costs
# ~20 ms then, against ~0.5 s for two unrelated frequencies (a long cycle to sample)
valid_updates = st.fixed_dictionaries({}, optional={
    "f_s": st.sampled_from([0.125, 0.25, 0.5]), "f_h": st.sampled_from([0.125, 0.25, 0.5]),
    "phi_max": st.floats(0.0, 0.09),
    "h_max": st.floats(0.0, 15.0), "p_s": st.floats(-3.0, 3.0), "r0": st.floats(60.0, 75.0),
    "delta": st.sampled_from([0.0, math.pi / 2, -math.pi / 2, math.pi])})


def _encodings(obj: object) -> st.SearchStrategy[bytes]:
    out = []
    with contextlib.suppress(OverflowError, TypeError, ValueError):
        out.append(codec.encode(obj))
    with contextlib.suppress(TypeError, ValueError):
        out.append(json.dumps(obj, allow_nan=True).encode())  # NaN/Infinity as text too
    return st.sampled_from(out) if out else st.just(b"\xc1")


payloads = st.one_of(
    st.binary(max_size=80),
    structures.flatmap(_encodings),
    pattern_updates.flatmap(_encodings),
    valid_updates.flatmap(_encodings),
    st.sampled_from([b"", b"{", b"[]", b'"x"', b"1e999", b"{\"f_s\": NaN}", b"\xff" * 10,
                     b" " * 70_000, b"{\"f_s\": 0.3, " + b"\"x\": 1, " * 9000 + b"\"y\": 2}"]),
    st.integers(64 * 1024 + 1, 200_000).map(lambda n: b"{\"f_s\": " + b"1" * n + b"}"),
)


@pytest.fixture(scope="module")
def coordinator():
    bus = VirtualBus(SPEC, initial=INITIAL, seed=3)  # only its coordinator is used here
    return bus.coordinator


@_settings(1200)
@given(payload=payloads)
# a frequency so small that its rational approximation is 0 (once divided by zero)
@example(payload=b"\x82\xa3f_s\xcb" + bytes(7) + b"\x01\xa3f_h\xcb" + bytes(8))
def test_pattern_set_is_applied_or_rejected_cleanly(coordinator, payload: bytes) -> None:
    c = coordinator
    if c.book.active.version > 50:  # keep the pattern near the initial one
        c.book.commit(c.book.propose(INITIAL, 0.0))
    before = c.book.active.to_dict()
    puts = c.handle_set(payload, 100.0)
    keys = [p.key for p in puts]
    applied = c.keys.pattern in keys
    if applied:
        assert keys == [c.keys.pattern]
        msg = codec.decode_map(puts[-1].payload)
        v = Versioned.from_dict(msg)  # re-validates every field
        assert v.version == before["version"] + 1 and msg["epoch"] == c.epoch
        assert v.to_dict() == c.book.active.to_dict()
        c.book.check_feasible(v.pattern)
    else:
        assert keys == [c.keys.pattern_error]
        err = codec.decode_map(puts[-1].payload)
        assert {"field", "value", "allowed", "message"} <= set(err)
        assert isinstance(err["field"], str) and err["allowed"]
        assert "internal error" not in err["message"] and "is not allowed" in err["message"]
        assert err["version"] == before["version"]
        assert c.book.active.to_dict() == before  # the last good pattern, exactly


# ----- tiles ---------------------------------------------------------------------------
def _bus(arm: bool) -> tuple[VirtualBus, InvariantChecker]:
    bus = VirtualBus(SPEC, initial=INITIAL, seed=5)
    chk = InvariantChecker()
    bus.run(40, chk)  # arming needs a steady heartbeat for agent.STEADY = 0.3 s
    if arm:
        bus.arm()
        bus.run(120, chk)
        assert set(bus.modes().values()) == {ACTIVE}
    return bus, chk


def _tile_keys(bus: VirtualBus) -> list[str]:
    k = bus.keys
    return [k.clock, k.pattern, k.arm, k.tile_cmd(2), k.tile_cmd(5), k.link((0, 0), "E"),
            k.link((2, 0), "W"), k.link((1, 1), "S"), k.link_alive((0, 0)),
            k.link_alive((1, 1))]


_ops = st.sampled_from(["arm", "disarm", "hold", "forward", "x"])
commands = st.fixed_dictionaries({"op": _ops}, optional={
    "dir": st.sampled_from("NESWX"), "hops": st.integers(-1, 3), "id": st.text(max_size=4),
    "reason": st.text(max_size=8), "cmd": st.fixed_dictionaries({"op": _ops}),
    "arm": st.booleans()})
forwards = st.fixed_dictionaries({"op": st.just("forward"), "dir": st.sampled_from("NESWX"),
                                  "hops": st.integers(-1, 3), "cmd": commands})

tile_messages = st.tuples(
    st.integers(0, 9), st.one_of(payloads, st.fixed_dictionaries({}, optional={
        "t": numbers, "seq": numbers, "epoch": st.integers(0, 3), "op": st.sampled_from(
            ["arm", "disarm", "hold", "forward", "x"]), "arm": st.booleans(), "meas": st.lists(
            numbers, max_size=4), "next": st.lists(st.floats(-1, 80), min_size=3, max_size=3),
        "mode": st.text(max_size=6), "version": numbers, "apply_at": numbers,
        "kind": st.just("sine"), "phi_max": st.floats(0, 1.2), "dir": st.sampled_from("NESWX"),
        "hops": st.integers(-1, 3), "cmd": st.one_of(structures, commands),
        "fwd": st.one_of(structures, forwards)}).flatmap(_encodings)),
    st.sampled_from(["put", "delete"]))


def _arming(key: str, payload: bytes, bus: VirtualBus) -> bool:
    """An arm on the operator's keys: the only input that may make a tile active."""
    k = bus.keys
    if key not in (k.arm, k.tile_cmd(2), k.tile_cmd(5)):
        return False
    try:
        return decode(Command, payload).action == "arm"
    except ParamError:
        return False


def _fuzz_tiles(bus: VirtualBus, chk: InvariantChecker, msg: tuple[int, bytes, str],
                armed: bool) -> None:
    i, payload, kind = msg
    key = _tile_keys(bus)[i]
    alive = key.endswith("/alive")
    before = {t: a.stats["bad_messages"] for t, a in bus.nodes.items()}
    receivers = bus.hub.receivers(key)
    if alive:
        bus.route(key, payload, kind)
    else:
        bus.put(key, payload)
    bus.run(2, chk)  # the invariants, every tick
    try:
        d = codec.decode_map(payload)
        undecodable = False
        forwards = d.get("op") == "forward" or "fwd" in d  # may reach other tiles
    except ParamError:
        undecodable = forwards = False
    for t, a in bus.nodes.items():
        grew = a.stats["bad_messages"] - before[t]
        if t in receivers and undecodable and not alive:
            assert grew == 1 and bus.state(t)["error"].startswith(key + ":"), (t, key)
        elif (t not in receivers or alive) and not forwards:
            assert grew == 0, (t, key, a.last_error)
    arming = _arming(key, payload, bus)
    if not armed and not arming:  # a forwarded arm on a link port included
        assert ACTIVE not in bus.modes().values(), (key, payload)
    if alive and kind == "delete":  # the tile is not really gone: its token comes back
        bus.route(key, b"", "put")
    if not armed and (arming or ACTIVE in bus.modes().values()):
        bus.arm(False)  # also cancels an arm still pending
        bus.run(1, chk)
    if armed and set(bus.modes().values()) != {ACTIVE}:
        bus.arm()
        bus.run(3, chk)


@pytest.fixture(scope="module")
def unarmed():
    return _bus(arm=False)


@pytest.fixture(scope="module")
def armed():
    return _bus(arm=True)


@_settings(600)
@given(msg=tile_messages)
def test_tiles_survive_any_input_unarmed(unarmed, msg) -> None:
    _fuzz_tiles(*unarmed, msg, armed=False)


@_settings(600)
@given(msg=tile_messages)
def test_tiles_survive_any_input_armed(armed, msg) -> None:
    _fuzz_tiles(*armed, msg, armed=True)
