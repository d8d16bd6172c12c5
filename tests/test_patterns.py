"""Movement patterns: formulas, state interpolation, phase index, merge validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tilenode.analysis import kinematics as kin
from tilenode.core import patterns as pt
from tilenode.core.kinematics import canonical
from tilenode.errors import ParamError


def along(pose, delta: float) -> np.ndarray:
    """Signed tilt (rad) of poses (..., 3) along the travel axis Δ."""
    tv = kin.tilt_vector(pose)
    return tv[..., 0] * math.cos(delta) + tv[..., 1] * math.sin(delta)


def test_sine_formula_and_first_tile_starts_level() -> None:
    p = pt.SinePattern(f_s=0.25, f_h=0.5, p_s=math.pi / 2, p_h=0.0, phi_max=0.2, h_max=15,
                       r0=70, delta=0.3)
    assert p.pose(0.0, 0) == (0.0, 0.0, 70.0)  # level (δ = 0 by convention)
    assert np.allclose(p.pose(1.0, 0), [0.3, 0.2, 70.0])  # quarter tilt period, half height
    assert np.allclose(p.pose(0.0, 1), [0.3, 0.2, 70.0])  # neighbour a quarter ahead
    assert np.allclose(p.pose(0.5, 0)[2], 85.0)
    t = np.linspace(0, 8, 17)
    assert p.poses(t, np.array([[0], [1], [2]])).shape == (3, 17, 3)
    # a negative tilt along Δ is the plate sloping towards Δ + π
    assert p.pose(3.0, 0) == pytest.approx((0.3 - math.pi, 0.2, 70.0))
    assert np.allclose(along(p.poses(t, 0), 0.3), 0.2 * np.sin(2 * math.pi * 0.25 * t))


@pytest.mark.parametrize(("freqs", "period"), [((0.25, 0.5), 4.0), ((0.25, 0.25), 4.0),
                                               ((1.0, 0.3), 10.0), ((0.0, 2.0), 0.5),
                                               ((5e-324, 0.0), pt.MAX_PERIOD),
                                               ((1e-4, 1.0), pt.MAX_PERIOD)])
def test_common_period(freqs: tuple[float, float], period: float) -> None:
    assert pt.common_period(list(freqs)) == pytest.approx(period)


def test_sine_period_ignores_height_without_amplitude() -> None:
    assert pt.SinePattern(f_s=1.0, f_h=0.3, h_max=0.0).period() == pytest.approx(1.0)
    assert pt.SinePattern(f_s=1.0, f_h=0.3, h_max=5.0).period() == pytest.approx(10.0)


@pytest.mark.parametrize(("ij", "delta", "k"), [((3, 5), 0.0, 3), ((3, 5), math.pi / 2, 5),
                                                ((3, 5), math.pi, -3), ((3, 5), -math.pi / 2, -5)])
def test_phase_index(ij: tuple[int, int], delta: float, k: float) -> None:
    assert pt.phase_index(ij, delta) == k
    assert float(pt.phase_index(ij, delta)).is_integer()


def test_phase_index_diagonal_and_arrays() -> None:
    assert pt.phase_index((1, 1), math.pi / 4) == pytest.approx(math.sqrt(2))
    assert np.allclose(pt.phase_index(np.array([[0, 0], [1, 0], [2, 0]]), 0.0), [0, 1, 2])


def test_states_table_of_the_paper() -> None:
    s = pt.merge(None, {"preset": "S100_240"})
    rows = s.state_poses()
    ff, fb = 5 * math.pi / 36, math.pi / 12
    expect = [(ff, 70), (-fb, 70), (0, 70), (-fb, 40), (0, 40), (ff, 70)]
    assert np.allclose(rows, expect)


def test_states_never_jump() -> None:
    s = pt.merge(None, {"preset": "S150_280", "rate_phi": 0.5, "rate_r": 20.0})
    dt = 1e-3
    t = np.arange(0.0, s.period() + 1.0, dt)
    for k in (0, 1, 2):
        q = s.poses(t, k)
        dphi = np.hypot(*np.diff(kin.tilt_vector(q), axis=0).T) / dt
        dr = np.abs(np.diff(q[:, 2])) / dt
        rphi, rr = s.max_rates()
        assert dphi.max() <= rphi * (1 + 1e-6)
        assert dr.max() <= rr * (1 + 1e-3)
        assert dphi.max() > 0.9 * rphi  # the rate is actually used


def test_states_reach_each_state_and_neighbour_is_three_states_ahead() -> None:
    s = pt.StatesPattern(vib_a=0.0)
    rows = s.state_poses()
    for n in range(6):
        end = (n + 1) * s.t_s - 1e-6  # settled at the end of the state
        assert np.allclose([along(s.pose(end, 0), s.delta), s.pose(end, 0)[2]], rows[n],
                           atol=1e-6)
        assert np.allclose(s.pose(end, 1), s.pose(end + 3 * s.t_s, 0), atol=1e-9)
        assert np.allclose([along(s.pose(end, 1), s.delta), s.pose(end, 1)[2]],
                           rows[(n + 3) % 6], atol=1e-6)


def test_states_vibration_on_r() -> None:
    s = pt.StatesPattern(vib_f=5.0, vib_a=5.0)
    t = 4.0 + 1 / 20  # settled in state 0, quarter vibration period
    assert s.pose(t, 0)[2] == pytest.approx(s.r_h + 5.0)


def test_presets_and_planned_phi() -> None:
    a = pt.merge(None, {"preset": "A"}, planned_phi=0.15)
    assert (a.f_s, a.f_h, a.p_s, a.p_h, a.h_max, a.phi_max) == (
        0.25, 0.25, math.pi / 2, math.pi / 2, 15.0, 0.15)
    b = pt.merge(None, {"preset": "B"})
    assert (b.f_h, b.p_h) == (0.5, 0.0) and b.phi_max == pt.SinePattern().phi_max
    assert pt.merge(None, {"preset": "A", "phi_max": 0.1}, planned_phi=0.3).phi_max == 0.1


def test_merge_is_partial_and_does_not_modify_current() -> None:
    cur = pt.SinePattern()
    new = pt.merge(cur, {"f_s": 0.5})
    assert new.f_s == 0.5 and cur.f_s == 1.0 and new.phi_max == cur.phi_max
    st_ = pt.merge(cur, {"kind": "states", "t_s": 4.0})
    assert isinstance(st_, pt.StatesPattern) and st_.t_s == 4.0
    assert pt.from_dict(pt.to_dict(st_)) == st_


@pytest.mark.parametrize(("update", "field"), [
    ({"bogus": 1}, "bogus"), ({"f_s": "fast"}, "f_s"), ({"f_s": True}, "f_s"),
    ({"phi_max": float("nan")}, "phi_max"), ({"f_s": -0.25}, "f_s"),
    ({"preset": "C"}, "preset"), ({"kind": "zigzag"}, "kind"), ({"t_s": 5.0}, "t_s"),
    ({"r0": 0.0}, "r0"), ({"h_max": 80.0, "r0": 70.0}, "h_max"), ({"phi_max": 1.3}, "phi_max"),
    ({"h_max": 30.0, "r0": 20.0}, "h_max"),
])
def test_merge_validation_errors(update: dict, field: str) -> None:
    with pytest.raises(ParamError) as e:
        pt.merge(None, update)
    assert e.value.field == field
    assert field in str(e.value) and "\n" not in str(e.value)


def test_merge_rejects_non_map_and_slow_state_change() -> None:
    with pytest.raises(ParamError):
        pt.merge(None, [1, 2])
    with pytest.raises(ParamError) as e:
        pt.merge(None, {"kind": "states", "t_s": 0.3, "rate_phi": 0.1})
    assert e.value.field == "t_s"


@settings(max_examples=50, deadline=None)
@given(st.floats(0.0, 0.6), st.floats(0.0, 30.0), st.floats(0.0, 2 * math.pi),
       st.floats(0.0, 100.0))
def test_sine_bounded_by_amplitudes(phi_max: float, h_max: float, p_s: float, t: float) -> None:
    p = pt.merge(None, {"phi_max": phi_max, "h_max": h_max, "p_s": p_s, "r0": 70.0})
    q = p.poses(t, np.arange(4))
    assert np.all(np.abs(q[:, 1]) <= phi_max + 1e-12)
    assert np.all(np.abs(q[:, 2] - 70.0) <= h_max + 1e-9)


@given(st.floats(0, 100), st.floats(-3, 3), st.floats(-2 * math.pi, 2 * math.pi))
def test_sine_pose_matches_poses(t, k, delta) -> None:
    p = pt.SinePattern(f_s=0.3, f_h=0.7, p_s=1.0, p_h=-0.4, h_max=10.0, delta=delta)
    got = p.pose(t, k)
    assert canonical(got) == got
    assert np.allclose(got, p.poses(t, k), atol=1e-12)


@settings(max_examples=300, deadline=None)
@given(st.floats(0, 200), st.floats(-6, 6), st.floats(0.2, 10.0), st.floats(0.0, 8.0),
       st.floats(-2 * math.pi, 2 * math.pi))
def test_states_pose_matches_poses(t, k, t_s, vib_f, delta) -> None:
    p = pt.StatesPattern(t_s=t_s, vib_f=vib_f, rate_phi=0.8, rate_r=40.0, delta=delta)
    got = p.pose(t, k)
    assert canonical(got) == got
    assert np.allclose(got, p.poses(t, k), atol=1e-9)


def test_poses_of_a_parameter_sweep_are_canonical() -> None:
    p = pt.SinePattern(delta=np.array([[-3.0], [0.0], [2.5]]), phi_max=0.2)
    q = p.poses(np.linspace(0.0, 1.0, 9), 0.0)
    assert q.shape == (3, 9, 3)
    assert np.all(q[..., 1] >= 0) and np.all((q[..., 0] > -math.pi) & (q[..., 0] <= math.pi))
    assert np.array_equal(q, kin.canonical(q))
    want = [[p_.pose(t) for t in np.linspace(0.0, 1.0, 9)]
            for p_ in (pt.SinePattern(delta=d, phi_max=0.2) for d in (-3.0, 0.0, 2.5))]
    assert np.allclose(q, want, atol=1e-12)
