"""Forward/inverse kinematics, plate geometry and α between two tiles: the reference
(:mod:`tilenode.core.kinematics`, one pose) and the batch form
(:mod:`tilenode.analysis.kinematics`), which must agree with it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from tilenode.analysis import kinematics as kin
from tilenode.analysis import planner as analysis
from tilenode.core import kinematics as ref
from tilenode.core.geometry import TileGeometry

TH_MAX = 7 * math.pi / 18
theta_st = st.floats(0.0, TH_MAX, allow_nan=False)
pose_st = st.tuples(st.floats(-math.pi, math.pi), st.floats(0.0, 0.4), st.floats(40.0, 100.0))


def plate_normal(pose: np.ndarray) -> np.ndarray:
    return kin.plate_rotation(pose)[..., :, 2]


@pytest.mark.parametrize("theta", [0.0, 0.1, 0.5, 1.0, TH_MAX])
def test_equal_legs_are_level_at_l_sin_theta(theta: float) -> None:
    pose = kin.forward(np.full(3, theta))
    assert pose[1] == pytest.approx(0.0, abs=1e-9)
    assert pose[2] == pytest.approx(130.0 * math.sin(theta), rel=1e-12, abs=1e-12)


def test_round_trip_over_the_workspace() -> None:
    theta, pose = analysis.workspace(9)
    back, ok = kin.inverse(pose)
    assert ok.all()
    again = kin.forward(back)
    # compare plate normal and centre: δ is arbitrary when φ = 0
    assert np.allclose(plate_normal(again), plate_normal(pose), atol=1e-9)
    assert np.allclose(kin.plate_centre(again), kin.plate_centre(pose), atol=1e-9)
    assert np.allclose(back, theta, atol=1e-7)


@settings(max_examples=200, deadline=None)
@example((0.0, 0.0, 1.192092896e-07))  # near-flat pose: IK roundoff of ~2e-9 rad below 0
@given(st.tuples(theta_st, theta_st, theta_st))
def test_round_trip_property(theta: tuple[float, float, float]) -> None:
    pose = kin.forward(np.array(theta))
    back, ok = kin.inverse(pose)
    assert bool(ok)
    assert np.allclose(back, theta, atol=1e-6)
    assert 0.0 <= pose[1] <= math.pi and -math.pi <= pose[0] <= math.pi


def test_plate_centre_is_mirror_of_base_and_joints_lie_on_the_mirror() -> None:
    theta = np.array([0.3, 0.7, 1.1])
    pose = kin.forward(theta)
    n = kin.mirror_normal(pose)
    j = kin.joints(theta)
    d = j @ n
    assert np.allclose(d, pose[2] / 2)  # every joint at distance r/2 along n
    assert np.allclose(plate_normal(pose) @ [0, 0, 1], math.cos(pose[1]))


def test_paper_operating_point_reachable() -> None:
    theta, ok = kin.inverse([0.0, math.pi / 9, 70.0])
    assert ok
    assert np.allclose(kin.forward(theta), [0.0, math.pi / 9, 70.0])


@pytest.mark.parametrize("pose", [[0.0, 1.2, 70.0], [0.0, 0.0, 125.0], [0.0, 0.0, -5.0],
                                  [0.0, 0.6, 110.0], [np.nan, 0.1, 70.0]])
def test_inverse_flags_unreachable(pose: list[float]) -> None:
    theta, ok = kin.inverse(pose)
    assert not ok
    assert not kin.reachable(pose)
    assert theta.shape == (3,)


def test_out_of_limit_root_is_unreachable_but_finite() -> None:
    # level pose above l·sin(7π/18) = 122.16 mm but below l: a real root beyond the limit
    theta, ok = kin.inverse([0.0, 0.0, 125.0])
    assert not ok and np.all(np.isfinite(theta)) and np.all(theta > TH_MAX)


def test_signed_tilt_equals_opposite_azimuth() -> None:
    a = np.array([0.3, -0.2, 70.0])
    b = np.array([0.3 + math.pi, 0.2, 70.0])
    assert np.allclose(kin.inverse(a)[0], kin.inverse(b)[0])
    assert kin.alpha(a, [0, 0, 70], (240, 0)) == pytest.approx(kin.alpha(b, [0, 0, 70], (240, 0)))


def test_vectorised_shapes() -> None:
    pose = np.broadcast_to([0.1, 0.2, 70.0], (4, 5, 3))
    theta, ok = kin.inverse(pose)
    assert theta.shape == (4, 5, 3) and ok.shape == (4, 5) and ok.all()
    assert kin.forward(theta).shape == (4, 5, 3)
    assert kin.alpha(pose, pose[0, 0], (240, 0)).shape == (4, 5)
    assert kin.corners(pose).shape == (4, 5, 4, 3)


@pytest.mark.parametrize("direction", [0.0, math.pi / 2, math.pi, -math.pi / 2, 0.7])
@pytest.mark.parametrize("d", [160.0, 240.0, 400.0])
def test_level_tiles_alpha_is_spacing_minus_edge(d: float, direction: float) -> None:
    off = (d * math.cos(direction), d * math.sin(direction))
    level = [0.0, 0.0, 70.0]
    if direction in (0.0, math.pi / 2, math.pi, -math.pi / 2):
        assert kin.alpha(level, level, off) == pytest.approx(d - 150.0)
    else:  # diagonal link: facing edges are parallel but offset, α is the far corner pair
        assert kin.alpha(level, level, off) > d * abs(math.cos(direction)) - 150.0


def test_alpha_of_a_height_step() -> None:
    assert kin.alpha([0, 0, 40], [0, 0, 70], (240, 0)) == pytest.approx(math.hypot(90, 30))


@settings(max_examples=100, deadline=None)
@given(pose_st, pose_st, st.floats(160.0, 400.0))
def test_alpha_symmetries(a: tuple, b: tuple, d: float) -> None:
    pa, pb = np.array(a), np.array(b)
    ref = float(kin.alpha(pa, pb, (d, 0)))
    mirror = np.array([-1.0, 1.0, 1.0])  # reflect across the link axis (y → −y)
    assert float(kin.alpha(pa * mirror, pb * mirror, (d, 0))) == pytest.approx(ref, abs=1e-9)
    assert float(kin.alpha(pb, pa, (-d, 0))) == pytest.approx(ref, abs=1e-9)
    quarter = np.array([math.pi / 2, 0.0, 0.0])  # the square plate is 90°-symmetric
    assert float(kin.alpha(pa + quarter, pb + quarter, (0, d))) == pytest.approx(ref, abs=1e-9)
    assert ref > 0.0


def test_tilting_away_stretches_and_towards_relaxes() -> None:
    level = [0.0, 0.0, 70.0]
    away = kin.alpha([math.pi, 0.3, 70.0], level, (240, 0))
    towards = kin.alpha([0.0, 0.3, 70.0], level, (240, 0))
    assert away > 90.0 > towards


def test_increase_factor() -> None:
    assert kin.increase_factor(240) == pytest.approx((480 + 150) / 450)
    assert kin.increase_factor(150) == pytest.approx(1.0)


def test_alpha_facing_shortcut_equals_the_full_search() -> None:
    """The vectorised α takes the facing edges where they provably win; on random steep,
    overlapping, grid and diagonal pairs it equals the full 32-matching search exactly."""
    rng = np.random.default_rng(7)
    n = 20000
    pa = np.stack([rng.uniform(-3.2, 3.2, n), rng.uniform(-1.2, 1.2, n),
                   rng.uniform(0, 200, n)], -1)
    pb = np.stack([rng.uniform(-3.2, 3.2, n), rng.uniform(-1.2, 1.2, n),
                   rng.uniform(0, 200, n)], -1)
    d = rng.uniform(0, 400, n) * rng.choice([-1, 1], n)
    kind = rng.integers(0, 3, n)
    off = np.stack([np.where(kind == 1, 0.0, d),
                    np.where(kind == 0, 0.0, np.where(kind == 1, d, 0.5 * d))], -1)
    ca, cb = kin.corners(pa), kin.corners(pb)
    cb[..., :2] += off[:, None, :]
    _, short = kin._alpha_facing(ca, cb, off)
    assert 0.1 < short.mean() < 0.9  # both paths are exercised
    assert np.array_equal(kin.alpha(pa, pb, off), kin._alpha_search(ca, cb))


# ----- the batch form agrees with the reference ---------------------------------------

theta3 = st.tuples(*[st.floats(0.0, TH_MAX)] * 3)
# any representation: signed tilts, δ beyond ±π, unreachable heights
any_pose = st.tuples(st.floats(-7.0, 7.0), st.floats(-0.6, 0.6), st.floats(0.0, 135.0))
wide_pose = st.tuples(st.floats(-math.pi, math.pi), st.floats(-1.2, 1.2), st.floats(0.0, 200.0))
link_offset = st.one_of(
    st.sampled_from([1.0, -1.0]).flatmap(lambda sign: st.floats(0.0, 400.0).flatmap(
        lambda d: st.sampled_from([(sign * d, 0.0), (0.0, sign * d), (sign * d, 0.5 * d)]))),
    st.tuples(st.floats(-400.0, 400.0), st.floats(-400.0, 400.0)))
narrow = TileGeometry(theta_min=0.2, theta_max=1.0, plate_height=12.0)


@settings(max_examples=300, deadline=None)
@given(theta3, st.sampled_from([TileGeometry(), narrow]))
@example((0.0, 0.0, 2.077945657880443e-08), TileGeometry())  # φ rounds to 0, tilt does not
def test_forward_agrees(th, geometry) -> None:
    got = ref.forward(th, geometry)
    assert type(got) is tuple
    assert np.allclose(got, kin.forward(np.array(th), geometry), atol=1e-9)
    assert ref.canonical(got) == got


def test_forward_of_unknown_legs_is_nan() -> None:
    assert all(math.isnan(x) for x in ref.forward((math.nan, 0.3, 0.3)))
    assert np.isnan(kin.forward(np.array([math.nan, 0.3, 0.3]))).all()


@settings(max_examples=300, deadline=None)
@given(any_pose, st.sampled_from([TileGeometry(), narrow]))
def test_inverse_and_reachability_agree(p, geometry) -> None:
    legs, ok = ref.inverse(p, geometry)
    theta, ok_batch = kin.inverse(np.array(p), geometry)
    assert ok == bool(ok_batch) == ref.reachable(p, geometry) == bool(kin.reachable(p, geometry))
    if legs is not None:
        assert type(legs) is tuple
        assert np.allclose(legs, theta, atol=1e-9)
    else:
        assert np.isnan(theta).any()


@settings(max_examples=300, deadline=None)
@given(wide_pose, wide_pose, link_offset, st.floats(0.0, 20.0), st.floats(100.0, 200.0))
def test_corners_and_alpha_agree_with_link_offsets(pa, pb, off, height, edge) -> None:
    assert np.allclose(ref.corners(pa, edge, height), kin.corners(np.array(pa), edge, height),
                       atol=1e-9)
    moved = ref.corners(pb, edge, height, off)
    assert moved == ref.shifted(ref.corners(pb, edge, height), off)
    assert np.allclose(moved, kin.corners(np.array(pb), edge, height, off), atol=1e-9)
    assert ref.alpha(pa, pb, off, edge, height) == pytest.approx(
        float(kin.alpha(np.array(pa), np.array(pb), off, edge, height)), abs=1e-9)


def test_alpha_agrees_on_a_batch_of_grid_links() -> None:
    """One call over many links (the chunked, two-path batch α) equals the reference."""
    rng = np.random.default_rng(3)
    n = 3000
    pa = np.stack([rng.uniform(-4, 4, n), rng.uniform(-1, 1, n), rng.uniform(20, 125, n)], -1)
    pb = np.stack([rng.uniform(-4, 4, n), rng.uniform(-1, 1, n), rng.uniform(20, 125, n)], -1)
    off = np.array([(240.0, 0.0), (0.0, -200.0), (-160.0, 0.0), (170.0, 170.0)])[
        rng.integers(0, 4, n)]
    want = [ref.alpha(a, b, o) for a, b, o in zip(pa.tolist(), pb.tolist(), off.tolist(),
                                                 strict=True)]
    assert np.allclose(kin.alpha(pa, pb, off), want, atol=1e-9)


@settings(max_examples=1000, deadline=None)
@given(wide_pose, wide_pose, link_offset, st.floats(0.0, 20.0))
def test_alpha_facing_is_exactly_the_full_search(pa, pb, off, height) -> None:
    """Any poses (steep, overlapping, level), any grid or diagonal offset: bit-identical."""
    ca = ref.corners(pa, 150.0, height)
    cb = ref.shifted(ref.corners(pb, 150.0, height), off)
    want = ref.alpha_corners(ca, cb)
    got = ref.alpha_facing(ca, cb, ref.facing_plan(off))
    assert got == want or (math.isnan(got) and math.isnan(want))


def test_alpha_facing_takes_the_short_path_for_grid_neighbours(monkeypatch) -> None:
    def full_search(*args):
        raise AssertionError("fell back to the full search")

    monkeypatch.setattr(ref, "alpha_corners", full_search)
    # level neighbours 240 mm apart on each side: the facing edges decide, α = D − edge
    for off in [(240.0, 0.0), (-240.0, 0.0), (0.0, 240.0), (0.0, -240.0)]:
        plan = ref.facing_plan(off)
        assert plan is not None
        ca, cb = ref.corners((0.0, 0.0, 70.0)), ref.shifted(ref.corners((0.0, 0.0, 70.0)), off)
        assert ref.alpha_facing(ca, cb, plan) == pytest.approx(90.0, abs=1e-9)
        # and tilted as the patterns tilt them
        ca, cb = ref.corners((0.0, 0.3, 70.0)), ref.shifted(ref.corners((0.0, -0.3, 85.0)), off)
        assert 0.0 < ref.alpha_facing(ca, cb, plan) < 150.0
    assert ref.facing_plan((170.0, 170.0)) is None
