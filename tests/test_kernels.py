"""The compiled kernels (``tilenode/core/_kernels.pyx``) give the same bits as the Python
definitions in :mod:`tilenode.core.kinematics`, so a tile moves the same with or without
them; and the package takes them when they were built, unless ``TILENODE_PURE=1``."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tilenode.core import kinematics as kin

_kernels = pytest.importorskip("tilenode.core._kernels",
                               reason="the compiled kernels were not built")
_node_kernels = pytest.importorskip("tilenode.node._node_kernels",
                                    reason="the compiled kernels were not built")
PY = kin.PYTHON

angle = st.floats(-7.0, 7.0, allow_nan=False)
tilt = st.floats(-0.8, 0.8, allow_nan=False)
height = st.floats(20.0, 160.0, allow_nan=False)
pose_st = st.tuples(angle, tilt, height)
legs_st = st.tuples(*[st.floats(-0.5, 2.0, allow_nan=False)] * 3)
offset_st = st.sampled_from([(170.0, 0.0), (-170.0, 0.0), (0.0, 170.0), (0.0, -170.0),
                             (150.5, 0.0), (160.0, 12.0), (0.0, 0.0)])


def same(a: object, b: object) -> bool:
    """Equal, NaN included (a NaN only where the other has one)."""
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, tuple | list) and isinstance(b, tuple | list):
        return type(a) is type(b) and len(a) == len(b) and all(map(same, a, b))
    return a == b


def test_the_package_uses_the_compiled_kernels_when_they_were_built() -> None:
    assert kin.COMPILED
    for name in PY:
        assert getattr(kin, name) is getattr(_kernels, name)
        assert PY[name] is not getattr(_kernels, name)


@pytest.mark.timeout(60)
def test_tilenode_pure_keeps_the_python_definitions() -> None:
    code = ("from tilenode.core import kinematics as k; "
            "from tilenode.node import linkscan, tracking; "
            "from tilenode.hardware import motor; "
            "print(k.COMPILED, k.corners is k.PYTHON['corners'], "
            "linkscan.LinkScan is linkscan.PyLinkScan, "
            "tracking.follow is tracking.PYTHON['follow'], motor._kernels is None)")
    env = {**os.environ, "TILENODE_PURE": "1"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, timeout=50, check=True).stdout.split()
    assert out == ["False", "True", "True", "True", "True"]


@settings(max_examples=400, deadline=None)
@given(pose_st, pose_st, offset_st, st.sampled_from([150.0, 120.0]),
       st.sampled_from([0.0, 3.5]))
def test_corners_and_alpha_are_the_same_bits(a, b, offset, edge, hgt) -> None:
    ca, cb = PY["corners"](a, edge, hgt), PY["corners"](b, edge, hgt, offset)
    assert same(_kernels.corners(a, edge, hgt), ca)
    assert same(_kernels.corners(b, edge, hgt, offset), cb)
    plan = kin.facing_plan(offset)
    assert same(_kernels.alpha_facing(ca, cb, plan), PY["alpha_facing"](ca, cb, plan))
    assert same(_kernels.alpha_corners(ca, cb), PY["alpha_corners"](ca, cb))


@settings(max_examples=400, deadline=None)
@given(legs_st, pose_st)
def test_forward_and_inverse_are_the_same_bits(legs, pose) -> None:
    assert same(_kernels.forward(legs), PY["forward"](legs))
    assert same(_kernels.inverse(pose), PY["inverse"](pose))
    back = PY["forward"](legs)
    assert same(_kernels.inverse(back), PY["inverse"](back))


def test_edge_cases_answer_as_python() -> None:
    nan, inf = math.nan, math.inf
    for legs in [(nan, 0.1, 0.2), (inf, 0.0, 0.0), (0.0, 0.0, 0.0), (1.2, 1.2, 1.2)]:
        assert same(_kernels.forward(legs), PY["forward"](legs))
    for pose in [(0.0, 0.0, 0.0), (nan, 0.1, 70.0), (0.3, 0.2, inf), (0.0, 0.0, 300.0),
                 (1.0, math.pi, 70.0), (0.0, 0.0, -10.0)]:
        assert same(_kernels.inverse(pose), PY["inverse"](pose))
    for bad in [(inf, 0.1, 70.0), (0.1, -inf, 70.0)]:
        with pytest.raises(ValueError):
            PY["corners"](bad)
        with pytest.raises(ValueError):
            _kernels.corners(bad)
    with pytest.raises(ValueError, match="corners"):
        _kernels.alpha_corners([(0.0, 0.0, 0.0)] * 3, [(0.0, 0.0, 0.0)] * 4)


# ----- the guard's link scan --------------------------------------------------------

def _scans() -> tuple[object, object]:
    from tilenode.node.guard import EXTRAPOLATE_TICKS, _extrapolate
    from tilenode.node.linkscan import PyLinkScan
    static = {"N": (kin.facing_plan((0.0, 170.0)), (0.0, 170.0), 12.0),
              "E": (kin.facing_plan((172.5, 0.0)), (172.5, 0.0), 14.0),
              "S": (kin.facing_plan((0.0, -170.0)), (0.0, -170.0), 12.5),
              "W": (None, (-170.0, 3.0), 13.0)}  # off-axis: the full matching search
    args = (static, 150.0, 2.5, 190.0, _extrapolate, EXTRAPOLATE_TICKS)
    return PyLinkScan(*args), _node_kernels.LinkScan(*args)


near_pose = st.tuples(st.floats(-3.2, 3.2), st.floats(0.0, 0.3), st.floats(60.0, 110.0))
neighbour_st = st.fixed_dictionaries({
    "next": near_pose,
    "cmd": st.one_of(st.none(), st.just("next"), near_pose),
    "meas": st.one_of(st.just("next"), st.just("cmd"), near_pose),
    "mode": st.sampled_from(["active", "hold"]),
    "age": st.one_of(st.none(), st.floats(0.0, 0.3)),
})


@settings(max_examples=300, deadline=None)
@given(st.dictionaries(st.sampled_from(["N", "E", "S", "W", "Z"]), neighbour_st),
       st.lists(st.tuples(near_pose, st.booleans()), min_size=1, max_size=4),
       st.sampled_from([0.0, 0.02]), st.sampled_from([0.5, 1.0, 4.0]))
def test_the_link_scan_is_the_same_bits(table, poses, dt, zone) -> None:
    from tilenode.node.neighbours import Neighbour
    t = 10.0
    nbs = {}
    for d, n in table.items():
        nxt = n["next"]
        cmd = nxt if n["cmd"] == "next" else n["cmd"]
        meas = {"next": nxt, "cmd": cmd if cmd is not None else nxt}.get(n["meas"], n["meas"])
        age = n["age"]
        nbs[d] = Neighbour(nxt, meas, n["mode"], 0.0, cmd=cmd,
                           t=None if age is None else t - age)
    py, c = _scans()
    for scan in (py, c):
        scan.begin(nbs, t, dt)
    assert c.dirs == py.dirs and c.lims == py.lims
    assert "Z" not in c.dirs  # a direction without a link is not checked
    for pose, exact in poses:  # several scans a tick, lazily filled corners included
        assert same(c.scan(pose, exact, zone), py.scan(pose, exact, zone))


def test_the_guard_uses_the_compiled_link_scan() -> None:
    from tilenode.node import linkscan
    assert linkscan.LinkScan is _node_kernels.LinkScan


# ----- the legs' nominal step ----------------------------------------------------------

leg = st.floats(-0.3, 1.6, allow_nan=False)
legs3 = st.tuples(leg, leg, leg)
speed3 = st.tuples(*[st.floats(-3.0, 3.0, allow_nan=False)] * 3)


@settings(max_examples=500, deadline=None)
@given(legs3, speed3, legs3, st.one_of(st.none(), legs3), st.one_of(st.none(), speed3),
       st.sampled_from([0.01, 0.02]), st.sampled_from([1.0, 2.5]),
       st.sampled_from([5.0, 20.0]), st.floats(0.0, 1.0))
def test_follow_is_the_same_bits(theta, speed, target, prev, tspeed, dt, v_max, a_max,
                                 near) -> None:
    from tilenode.node import tracking
    assert tracking.follow is _node_kernels.follow
    # a target near the command as often as far: the landing branch and the catch-up
    target = tuple(t * near + th * (1.0 - near) for t, th in zip(target, theta, strict=True))
    args = (theta, speed, target, prev, tspeed, dt, v_max, a_max)
    got, want = _node_kernels.follow(*args), tracking.PYTHON["follow"](*args)
    assert same(got, want)
    if want[1]:
        assert got[0] is target  # the target itself, as the Python returns it


# ----- the simulated motors' free PD run ---------------------------------------------

@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(legs3, st.sampled_from([0.002, 0.01, 0.0137, 0.02, 0.05])),
                min_size=1, max_size=25),
       st.sampled_from([(None, None), (2.5, 20.0), (0.8, 4.0)]))
def test_the_motors_free_run_is_the_same_bits(steps, bounds) -> None:
    from tilenode.hardware import motor
    from tilenode.hardware.motor import MotorConfig, MotorModel
    assert motor._kernels is not None  # the compiled run is what the motors take
    speed, accel = bounds
    cfg = MotorConfig() if speed is None else MotorConfig(max_speed=speed, max_accel=accel)
    fast, ref = MotorModel([0.3, 0.3, 0.3], cfg), MotorModel([0.3, 0.3, 0.3], cfg)
    for target, dt in steps:
        for m, kernels in ((fast, motor._kernels), (ref, None)):
            with pytest.MonkeyPatch.context() as mp:
                mp.setattr(motor, "_kernels", kernels)
                m.set_target_legs(list(target))
                m.step(dt)
        assert fast.legs() == ref.legs()
        assert (fast.linear_jumps, fast.loop_substeps) == (ref.linear_jumps,
                                                            ref.loop_substeps)


def test_the_motors_follow_a_pattern_to_the_same_bits_with_jumps() -> None:
    from tilenode.hardware import motor
    from tilenode.hardware.motor import MotorModel
    fast, ref = MotorModel([0.4, 0.4, 0.4]), MotorModel([0.4, 0.4, 0.4])
    for i in range(500):  # 10 s of a 0.5 Hz swing at 50 Hz
        target = [0.6 + 0.2 * math.sin(math.pi * i / 50 + phase) for phase in (0, 2, 4)]
        for m, kernels in ((fast, motor._kernels), (ref, None)):
            with pytest.MonkeyPatch.context() as mp:
                mp.setattr(motor, "_kernels", kernels)
                m.set_target_legs(target)
                m.step(0.02)
        assert fast.legs() == ref.legs()
    assert fast.linear_jumps == ref.linear_jumps > 300  # the closed-form jumps, mostly
    assert fast.loop_substeps == ref.loop_substeps


# ----- a whole array -----------------------------------------------------------------

_ARRAY_RUN = """
import hashlib, struct
from sim.virtual import VirtualBus
from tilenode.core import kinematics
from tilenode.core.arrayspec import ArraySpec, grid_tiles
from tilenode.analysis import planner
from coordinator.book import PatternBook
from tilenode.core.patterns import PAPER_PHI_CAP, merge

spec = ArraySpec(tiles=grid_tiles(2, 3))
base = merge(None, {"preset": "B"}, planned_phi=0.0)
limit = planner.plan(base, PatternBook(spec).links(0.0), "phi_max", 0.0, PAPER_PHI_CAP)
bus = VirtualBus(spec, initial={"preset": "B", "phi_max": limit.value}, delay=0.003)
h = hashlib.sha256()
def each(b):
    for tid in sorted(b.backends):
        m = b.backends[tid].model
        h.update(struct.pack("9d", *m.theta, *m.speed, *m.target))
bus.run(40)
bus.arm()
bus.run(300, each)
bus.kill_tile(2)  # its neighbours go on with where it was going (extrapolated), then hold
bus.run(100, each)
print(kinematics.COMPILED, h.hexdigest(), sorted(set(bus.modes().values())))
"""


@pytest.mark.timeout(120)
def test_an_array_at_the_material_limit_moves_the_same_with_and_without_the_kernels() -> None:
    outs = []
    for pure in ("0", "1"):
        env = {**os.environ, "TILENODE_PURE": pure}
        r = subprocess.run([sys.executable, "-c", _ARRAY_RUN], env=env, capture_output=True,
                           text=True, timeout=100, check=True)
        outs.append(r.stdout.split(maxsplit=1))
    (c_on, run_on), (c_off, run_off) = outs
    assert (c_on, c_off) == ("True", "False")
    assert run_on == run_off
    assert "hold" in run_on  # the killed tile's neighbours held: the late path ran too


@pytest.mark.timeout(120)
def test_without_a_c_compiler_the_build_goes_on_without_the_kernels(tmp_path) -> None:
    pytest.importorskip("Cython", reason="Cython is in the test extra")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = {**os.environ, "CC": "/bin/false"}  # every compile fails
    r = subprocess.run([sys.executable, "setup.py", "-q", "build_ext", "--build-lib",
                        str(tmp_path / "lib"), "--build-temp", str(tmp_path / "tmp")],
                       cwd=root, env=env, capture_output=True, text=True, timeout=100)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "failed" in (r.stdout + r.stderr).lower()  # setuptools says which it skipped
    assert not list((tmp_path / "lib").rglob("*.so"))
    env["CC"] = os.environ.get("CC", "cc")  # and with one, both kernels are built
    r = subprocess.run([sys.executable, "setup.py", "-q", "build_ext", "--build-lib",
                        str(tmp_path / "lib"), "--build-temp", str(tmp_path / "tmp")],
                       cwd=root, env=env, capture_output=True, text=True, timeout=100)
    assert r.returncode == 0, r.stderr[-2000:]
    assert sorted(p.name.split(".")[0] for p in (tmp_path / "lib").rglob("*.so")) == [
        "_kernels", "_motor_kernels", "_node_kernels"]
