"""The world's MuJoCo model of a 2D array: layout checks, plate kinematics, the strips
against the validated 1D strip model, objects at rest (short runs, seconds each)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

pytest.importorskip("mujoco")

from sim.objects.runner import resolve_pattern
from sim.world.layout import make_layout, parse_placement
from sim.world.model import corner_holds, corner_name
from sim.world.physics import WorldSim, joints_to_pose, pose_to_joints
from sim.world.tracking import over
from sim.world.trial import run_prescribed
from sim.world.validate import reference_strip, still_pattern, world_strip
from tilenode.errors import ParamError

REST = np.array([0.0, 0.0, 70.0])


def test_layout_refuses_material_that_cannot_span_the_tiles_at_rest() -> None:
    with pytest.raises(ParamError) as e:
        make_layout("3x3", 240, 80, ["cylinder@0,0"])
    assert e.value.field == "material" and "D - E_w = 90 mm" in str(e.value)
    assert "cannot span" in str(e.value)
    make_layout("3x3", 240, 0)  # no material at all is a layout the paper ran
    make_layout("3x3", 240, 90)  # exactly the gap


@pytest.mark.parametrize(("objects", "field", "text"), [
    (["cylinder@3,0"], "object", "0 <= I < 3"),
    (["teapot@0,0"], "object", "cylinder"),
    (["cylinder 0 0"], "object", "OBJECT@I,J"),
    (["cylinder@0,0", "disk@0,0"], "object", "one object per tile"),
])
def test_layout_names_the_bad_object(objects: list[str], field: str, text: str) -> None:
    with pytest.raises(ParamError) as e:
        make_layout("3x3", 240, 100, objects)
    assert e.value.field == field and text in str(e.value)


def test_layout_of_a_3x3_array_has_every_neighbour_pair_once() -> None:
    lay = make_layout("3x3", 240, 100, ["cylinder@0,0", "cylinder@2,2:90"])
    links = lay.links()
    assert len(links) == 12
    assert sum(1 for *_, ax in links if ax == "x") == 6
    assert [p.name for p in lay.objects] == ["cylinder", "cylinder2"]
    assert parse_placement("disk@1,2:90") == ("disk", (1, 2), pytest.approx(math.pi / 2))


def test_plate_joints_round_trip_the_tile_pose() -> None:
    rng = np.random.default_rng(3)
    poses = np.stack([rng.uniform(-math.pi, math.pi, 50), rng.uniform(0.0, 0.4, 50),
                      rng.uniform(40, 100, 50)], axis=-1)
    back = joints_to_pose(pose_to_joints(poses))
    assert np.allclose(back[:, 1:], poses[:, 1:], atol=1e-9)
    tilted = poses[:, 1] > 1e-6
    assert np.allclose(np.cos(back[tilted, 0] - poses[tilted, 0]), 1.0, atol=1e-9)


@pytest.mark.parametrize(("x", "y", "kind", "tiles"), [
    (0, 0, "tile", [[0, 0]]), (70, -70, "tile", [[0, 0]]), (120, 0, "gap", [[0, 0], [1, 0]]),
    (480, 360, "gap", [[2, 1], [2, 2]]), (120, 120, "corner", [[0, 0], [1, 0], [0, 1], [1, 1]]),
    (-100, 0, "off", []), (600, 0, "off", []), (0, 560, "off", []),
])
def test_over_names_the_tile_gap_or_corner(x: float, y: float, kind: str, tiles: list) -> None:
    o = over(x, y, 3, 3, 240.0, 150.0)
    assert o.kind == kind and o.tiles == tiles


def test_cylinder_stays_put_on_a_level_still_array() -> None:
    lay = make_layout("3x3", 240, 100, ["cylinder@1,1"])
    sim = WorldSim(lay, 0.004)
    sim.reset(np.tile(REST, (9, 1)))
    sim.settle(0.3)
    start = sim.objects_state()[0].pos
    sim.step(round(1.5 / 0.004))
    end = sim.objects_state()[0].pos
    assert math.dist(start[:2], end[:2]) < 2.0  # mm
    assert end[2] == pytest.approx(70.0 + 20.0, abs=1.0)  # on the plate, not in a gap
    assert not sim.unstable() and sim.stretch() < 0.1


def _corner_boundary(sim: WorldSim, lay, i: int, j: int) -> list[np.ndarray]:
    m, d = sim.model, sim.data
    return [np.array([d.site_xpos[m.site(n).id] * 1e3 for n in edge])
            for edge in corner_holds(lay, i, j, sim.n_links)]


@pytest.mark.parametrize("raised", [None, (1, 1)])
def test_corner_patches_meet_the_strips_around_them_without_a_step(raised) -> None:
    """Each corner's surface runs on from the four strips' side edges: along its border
    it is at their heights (within 1 mm), inside it is the blend of them; with one tile
    raised 20 mm, the corners next to it rise on that side."""
    lay = make_layout("3x3", 240, 100)
    sim = WorldSim(lay, 0.004)
    poses = np.tile(REST, (9, 1))
    if raised is not None:
        tid = next(t for t, idx in lay.tiles.items() if idx == raised)
        poses[sorted(lay.tiles).index(tid), 2] = 90.0
    sim.reset(poses)
    sim.settle(0.3)
    sim.place_corners(force=True)  # no object: only shaped when asked
    m = sim.model
    for c, (i, j) in enumerate((i, j) for j in range(2) for i in range(2)):
        z = sim.corner_heights(c)
        s_, n_, w_, e_ = _corner_boundary(sim, lay, i, j)
        centre = np.array([(i + 0.5) * 240, (j + 0.5) * 240])
        half = m.geom_size[m.body_geomadr[m.body(corner_name(i, j)).id]][0] * 1e3
        assert half == pytest.approx(45.0 - 1.0)  # fills the 90 mm corner in plan
        grid = np.linspace(-half, half, z.shape[0])
        assert np.allclose(z[0], np.interp(centre[0] + grid, s_[:, 0], s_[:, 2]), atol=1.0)
        assert np.allclose(z[-1], np.interp(centre[0] + grid, n_[:, 0], n_[:, 2]), atol=1.0)
        assert np.allclose(z[:, 0], np.interp(centre[1] + grid, w_[:, 1], w_[:, 2]), atol=1.0)
        assert np.allclose(z[:, -1], np.interp(centre[1] + grid, e_[:, 1], e_[:, 2]), atol=1.0)
        steps = max(np.abs(np.diff(z, axis=0)).max(), np.abs(np.diff(z, axis=1)).max())
        assert steps < 12.0  # mm between grid points 11 mm apart: no cliff inside
        # no diagonal longer than the material across the corner (L·√2 per plan length)
        k = np.arange(len(z))
        for diag in (z[k, k], z[k, k[::-1]]):
            plan = math.sqrt(2) * 2 * half / (len(z) - 1)
            length = np.sum(np.sqrt(plan ** 2 + np.diff(diag) ** 2))
            assert length <= math.sqrt(2) * 2 * half * 100 / 90 + 0.5
        if raised is None:  # level tiles: a shallow bowl, 7 mm below the strips' rest sag
            assert z.min() == pytest.approx(41.4, abs=2.0)  # the Coons blend alone: 28.8
            assert z[len(z) // 2, 0] - z.min() == pytest.approx(7.4, abs=2.0)
            assert z.max() == pytest.approx(70.0, abs=2.0)  # the plates' corners
        else:  # (1, 1) up: its corner of each patch is the highest point
            k = (0 if i == 1 else -1, 0 if j == 1 else -1)
            assert z[k[1], k[0]] == pytest.approx(90.0, abs=2.0)
            assert z[k[1], k[0]] == pytest.approx(z.max())


def test_an_object_rests_on_a_corner_patch() -> None:
    lay = make_layout("3x3", 240, 100, ["disk@0,0"])
    sim = WorldSim(lay, 0.004)
    sim.reset(np.tile(REST, (9, 1)))
    sim.settle(0.3)
    qa = sim._oq[0]
    sim.data.qpos[qa:qa + 3] = np.array([120.0, 120.0, 80.0]) * 1e-3  # over corner (0, 0)
    for _ in range(15):
        sim.step(25)  # 0.1 s
    pos = sim.objects_state()[0].pos
    assert math.dist(pos[:2], (120.0, 120.0)) < 5.0
    # a flat disk (Ø60 mm, 5 mm thick) rests on the bowl at the highest point of its rim,
    # not through it on the floor
    z = sim.corner_heights(0)
    grid = np.linspace(-44.0, 44.0, z.shape[0])
    rim = []
    for a in np.linspace(0, 2 * math.pi, 32, endpoint=False):
        x, y = 30.0 * math.cos(a), 30.0 * math.sin(a)
        row = [np.interp(x, grid, z[r]) for r in range(z.shape[0])]
        rim.append(np.interp(y, grid, row))
    assert pos[2] == pytest.approx(max(rim) + 2.5, abs=3.0)
    assert pos[2] - 2.5 > z.min() + 2.0 and not sim.unstable()  # on its rim, not its middle


@pytest.mark.parametrize(("phi", "ra", "rb"), [(0.0, 70, 70), (0.15, 70, 70), (-0.15, 70, 70),
                                               (0.0, 85, 55)])
def test_slack_strip_sags_as_the_1d_strip(phi: float, ra: float, rb: float) -> None:
    pat = still_pattern(phi, ra, rb)
    ref, world = reference_strip(pat, 240, 100), world_strip(pat, 240, 100)
    assert ref.alpha == pytest.approx(world.alpha) and ref.alpha < 100.0
    assert world.sag == pytest.approx(ref.sag, abs=2.0)  # mm
    assert world.tension < 0.5 and ref.tension < 0.5  # N: only the strip's weight


@pytest.mark.parametrize(("phi", "ra", "rb"), [(-0.25, 70, 70), (-0.3, 70, 70),
                                               (-0.3, 80, 60)])
def test_taut_strip_holds_the_tiles_as_the_1d_strip(phi: float, ra: float, rb: float) -> None:
    pat = still_pattern(phi, ra, rb)
    ref, world = reference_strip(pat, 240, 100), world_strip(pat, 240, 100)
    assert world.alpha > 100.0  # the pattern asks for more than L
    assert world.tension == pytest.approx(ref.tension, rel=0.15)
    assert world.tension > 15.0  # N: the tiles pull against the taut strip
    assert world.sag < 0.5 and world.stretch < 1.5  # straight and nearly inextensible


@pytest.mark.parametrize(("grid", "obj", "delta"), [("2x3", "cylinder@0,0", 0.0),
                                                     ("3x2", "cylinder@0,0:90", math.pi / 2)])
def test_pattern_b_carries_the_cylinder_across_a_2d_array_as_across_the_1d_row(
        grid: str, obj: str, delta: float) -> None:
    # the 1D row passes the far edge at 6.64 s (sim trial --pattern B, D=240, L=100)
    pat, _ = resolve_pattern("B", 240.0, 100.0, "slack")
    res = run_prescribed(make_layout(grid, 240, 100, [obj]),
                         dataclasses.replace(pat, delta=delta), duration=9.0)
    assert res.passed_at is not None and abs(res.passed_at - 6.64) < 0.3
    along = res.end[0] * math.cos(delta) + res.end[1] * math.sin(delta)
    across = -res.end[0] * math.sin(delta) + res.end[1] * math.cos(delta)
    assert along > 2 * 240 + 75 and abs(across) < 10.0  # straight along Δ


def test_a_rod_rolls_along_the_diagonal_across_a_corner() -> None:
    """Lying across the diagonal a 300 mm rod rests on the two plates beside a corner
    (equal phase along Δ = π/4), so B carries it over the corner and on along the line."""
    pat, _ = resolve_pattern("B", 240.0, 100.0, "slack")
    diag = dataclasses.replace(pat, delta=math.pi / 4, p_s=pat.p_s / math.sqrt(2))
    res = run_prescribed(make_layout("2x2", 240, 100, ["rod@0,0:45"]), diag, duration=12.0)
    far = math.sqrt(2) * 240 + 75  # the far edge of tile (1, 1) along the diagonal (mm)
    assert res.passed_at is not None and res.passed_at < 10.0
    off = [abs(y - x) / math.sqrt(2) for x, y, _ in res.pos]
    assert max(off) < 30.0  # mm off the diagonal, all the way
    assert (res.end[0] + res.end[1]) / math.sqrt(2) > far


def test_a_corner_is_reshaped_before_an_object_reaches_it() -> None:
    """Far from every object the patches are left as they are; once an object's box comes
    within the margin they follow the strips again, before it can touch them."""
    from sim.world.corners import CORNER_MARGIN

    lay = make_layout("3x3", 240, 100, ["disk@0,0"])
    sim = WorldSim(lay, 0.004)
    sim.reset(np.tile(REST, (9, 1)))
    sim.settle(0.3)
    before = sim.corner_heights(0).copy()
    tid = next(t for t, idx in lay.tiles.items() if idx == (1, 1))
    q = pose_to_joints(np.array([0.0, 0.0, 90.0]))
    targets = sim.plate_joints()
    targets[sorted(lay.tiles).index(tid)] = q  # tile (1, 1) up 20 mm
    sim.drive(targets, np.zeros_like(targets))
    sim.step(round(0.5 / 0.004))
    assert np.allclose(sim.corner_heights(0), before)  # the disk (Ø60) is 76 mm away
    qa = sim._oq[0]
    x = 120.0 - 44.0 - 30.0 - CORNER_MARGIN + 5.0  # its rim 5 mm inside the margin
    sim.data.qpos[qa:qa + 3] = np.array([x, x, 75.0]) * 1e-3
    sim.step(1)
    after = sim.corner_heights(0)
    assert after[-1, -1] == pytest.approx(90.0, abs=2.0)  # (1, 1)'s corner of the patch
    assert after[-1, -1] - before[-1, -1] > 15.0
