"""The steering's decisions (pure: poses in, pattern updates and status out)."""

from __future__ import annotations

import itertools
import math

import pytest

from sim.world.steer import LEVEL, ROLL, SLIDE, SteerConfig, Steering, roll_axis
from tilenode.core.patterns import PRESETS, StatesPattern, merge
from tilenode.wire.objects import ObjectGoal, ObjectPose, Over

CFG = SteerConfig(rows=3, cols=3, roll_phi=0.3265)
LEVEL_Q = [1.0, 0.0, 0.0, 0.0]  # a cylinder along y
YAW90 = [math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)]  # along x


def pose(x: float, y: float, t: float = 10.0, quat=None) -> ObjectPose:
    return ObjectPose(name="obj", t=t, pos=[x, y, 90.0], quat=quat or LEVEL_Q,
                      vel=[0.0, 0.0, 0.0], over=Over(kind="tile", tiles=[[0, 0]]))


def steering(motion: str = SLIDE, now: float = 0.0) -> Steering:
    s = Steering(CFG, "obj", motion)
    for i in range(3):
        for j in range(3):
            s.tile_state((i, j), "active", now)
    return s


def upd(s: Steering, p: ObjectPose, now: float):
    """``s.update`` with every tile heard active just now."""
    for i in range(3):
        for j in range(3):
            s.tile_state((i, j), "active", now)
    return s.update(p, now)


def forward_state_time(k: int, after: float = 10.0) -> float:
    """An array time at which the tile with phase index k is early in state 0."""
    t_s = PRESETS["S100_240"].get("t_s", StatesPattern.t_s)
    m = math.ceil(after / t_s)
    m += (-(m + 3 * k)) % 6
    return m * t_s + 0.2


def test_a_goal_off_the_array_is_unreachable() -> None:
    s = steering()
    assert "not on the 3x3 array" in s.set_goal(ObjectGoal(tile=[3, 0]), 0.0)
    assert "off the array" in s.set_goal(ObjectGoal(pos=[900.0, 0.0]), 0.0)
    plan = upd(s, pose(0, 0), 0.5)
    assert plan.status.mode == "unreachable" and plan.update is None


def test_a_sliding_object_moves_along_x_first_and_starts_on_its_tiles_forward_state() -> None:
    s = steering()
    assert s.set_goal(ObjectGoal(tile=[2, 2]), 0.0) == ""
    t_bad = forward_state_time(0) + 2.5 * 5.0  # the tile would tilt it back: wait
    plan = upd(s, pose(0, 0, t_bad), 1.0)
    assert plan.update is None and "waiting" in plan.status.reason
    t_ok = forward_state_time(0)
    plan = upd(s, pose(0, 0, t_ok), 2.0)
    assert plan.update == {"preset": "S100_240", "delta": 0.0}
    assert plan.status.mode == "moving" and plan.status.reason == "along +x"
    assert plan.status.goal == [480.0, 480.0]
    assert plan.status.distance == pytest.approx(math.hypot(480, 480))


def test_a_cylinder_rolls_with_b_phased_as_the_offline_trial_starts() -> None:
    s = steering(ROLL)
    s.set_goal(ObjectGoal(tile=[2, 1]), 0.0)
    p = pose(240.0, 240.0, t=37.3)  # on tile (1, 1): phase index k = 1 along +x
    plan = s.update(p, 1.0)
    u = plan.update
    assert u is not None and u["preset"] == "B" and u["delta"] == 0.0
    pat = merge(None, u)
    t0 = p.t + 0.5  # START_LEAD: the tile under it is where tile 0 is at t = 0 offline
    b = PRESETS["B"]
    assert math.sin(2 * math.pi * pat.f_s * t0 + pat.ph_s + 1 * b["p_s"]) == \
        pytest.approx(0.0, abs=1e-9)
    assert math.sin(2 * math.pi * pat.f_h * t0 + pat.ph_h + 1 * b["p_h"]) == \
        pytest.approx(math.sin(b.get("ph_h", 0.0)), abs=1e-9)


def test_a_cylinder_does_not_roll_along_its_axis() -> None:
    assert roll_axis(LEVEL_Q) == pytest.approx((0.0, 1.0))
    assert roll_axis(YAW90) == pytest.approx((-1.0, 0.0), abs=1e-9)
    s = steering(ROLL)
    s.set_goal(ObjectGoal(tile=[0, 2]), 0.0)
    plan = upd(s, pose(0, 0), 1.0)
    assert plan.status.mode == "unreachable" and "rolls only along x" in plan.status.reason
    assert plan.update == LEVEL
    s = steering(ROLL)  # turned 90 degrees it rolls along y
    s.set_goal(ObjectGoal(tile=[0, 2]), 0.0)
    plan = upd(s, pose(0, 0, quat=YAW90), 1.0)
    assert plan.update is not None and plan.update["delta"] == pytest.approx(math.pi / 2)


def test_a_cylinders_goal_off_its_rolling_line_is_unreachable_before_it_moves() -> None:
    # from (0, 0), rolling along x: (2, 2) is 480 mm along its axis, which no roll changes
    s = steering(ROLL)
    s.set_goal(ObjectGoal(tile=[2, 2]), 0.0)
    plan = upd(s, pose(0, 0), 1.0)
    assert plan.status.mode == "unreachable"
    assert plan.status.reason == "it rolls only along x; the goal is 480 mm away along y"
    assert plan.update == LEVEL
    # within 60 mm of its rolling line: rolled along +x
    s = steering(ROLL)
    s.set_goal(ObjectGoal(pos=[480.0, 50.0]), 0.0)
    plan = upd(s, pose(0, 0), 1.0)
    assert plan.status.mode == "moving" and plan.update["delta"] == pytest.approx(0.0)


def test_on_the_goal_tile_it_centres_then_holds_level() -> None:
    s = steering()
    s.set_goal(ObjectGoal(tile=[1, 1], id="g1"), 0.0)
    plan = upd(s, pose(240 + 50, 240 - 20), 1.0)
    assert plan.status.mode == "centring"
    u = plan.update
    assert u is not None and u["f_s"] == 0.0 and u["h_max"] > 0  # shaken, tilted
    heading = math.atan2(20, -50)
    assert abs(math.remainder(u["delta"] - heading, 2 * math.pi)) <= math.radians(7.6)
    plan = upd(s, pose(240 + 20, 240 - 5), 3.0)
    assert plan.status.mode == "holding" and plan.update == LEVEL
    assert plan.status.id == "g1"
    # it stays held out to the leave radius, then moves again
    assert upd(s, pose(240 + 38, 240), 5.0).status.mode == "holding"
    assert upd(s, pose(240 + 60, 240), 7.0).status.mode == "centring"


def test_a_tile_down_near_the_object_makes_it_stuck_and_the_array_level() -> None:
    s = steering(now=0.0)
    s.set_goal(ObjectGoal(tile=[2, 0]), 0.0)
    for i in range(3):
        for j in range(3):
            if (i, j) != (1, 0):
                s.tile_state((i, j), "hold" if (i, j) in ((0, 0), (2, 0)) else "active", 9.5)
    plan = s.update(pose(240, 0, t=20.0), 10.0)  # tile (1, 0) last heard at 0.0
    assert plan.status.mode == "stuck" and plan.update == LEVEL
    assert "tile (1,0) near the object is down" in plan.status.reason
    assert "(0,0) hold" in plan.status.reason


def test_no_progress_for_the_stuck_time_makes_it_stuck() -> None:
    s = steering()
    s.set_goal(ObjectGoal(tile=[2, 0]), 0.0)
    for t in range(0, 55, 5):
        for i in range(3):
            for j in range(3):
                s.tile_state((i, j), "active", float(t))
        plan = s.update(pose(10, 0, t=float(t)), float(t))
    assert plan.status.mode == "stuck" and "no 30 mm closer" in plan.status.reason


def test_the_stuck_clock_starts_when_the_move_does() -> None:
    """Time spent waiting for the cycle (up to a cycle: 30 s for S100_240, after a redirect
    on top of the last move's carry and a centring) is not counted as no progress."""
    t0 = 17.2  # tile (1, 0) (k = 1) is next about to tilt towards Δ at array time 40 s
    s = steering(now=t0)
    s.set_goal(ObjectGoal(tile=[0, 0]), t0)
    t = t0
    plan = upd(s, pose(250.0, 0, t=t), t)
    while plan.update is None and t < t0 + 40.0:
        assert "waiting" in plan.status.reason
        t += 0.5
        plan = upd(s, pose(250.0, 0, t=t), t)
    assert plan.update == {"preset": "S100_240", "delta": math.pi} and t - t0 > 20.0
    start = t
    while t < start + 40.0:  # no progress, but for less than 45 s of the move
        t += 5.0
        plan = upd(s, pose(250.0, 0, t=t), t)
        assert plan.status.mode == "moving", (t - t0, plan.status.reason)
    plan = upd(s, pose(250.0, 0, t=start + 46.0), start + 46.0)
    assert plan.status.mode == "stuck" and "no 30 mm closer" in plan.status.reason


def test_a_redirect_that_turns_the_move_centres_it_first() -> None:
    """Moving along +y, 41 mm off row 1's line (within the 50 mm a running move allows), a
    new goal along +x is a new start: centre on the tile (0, 1) now, rather than wait for
    the cycle while the +y move carries it on into the gap."""
    s = steering()
    s.set_goal(ObjectGoal(tile=[0, 2]), 0.0)
    t = forward_state_time(0)
    assert upd(s, pose(0, 0, t), t).update == {"preset": "S100_240", "delta": math.pi / 2}
    t += 12.0
    assert upd(s, pose(5, 199, t), t).status.mode == "moving"  # the same move: on it goes
    s.set_goal(ObjectGoal(tile=[2, 1]), t)
    plan = upd(s, pose(5, 199, t + 0.1), t + 0.1)
    assert plan.status.mode == "centring" and "tile (0,1)" in plan.status.reason
    assert plan.update is not None and plan.update["kind"] == "sine"
    assert abs(plan.update["delta"] - math.pi / 2) < 0.3  # tilted towards the tile's centre


def test_a_new_goal_redirects_and_no_goal_levels() -> None:
    s = steering(ROLL)
    s.set_goal(ObjectGoal(tile=[2, 0]), 0.0)
    assert upd(s, pose(0, 0), 1.0).update["delta"] == 0.0
    s.set_goal(ObjectGoal(pos=[-50.0, 0.0]), 1.5)
    plan = upd(s, pose(240, 0), 3.0)
    assert plan.update is not None and plan.update["delta"] == pytest.approx(math.pi)
    s.set_goal(ObjectGoal(stop=True), 4.0)
    plan = upd(s, pose(200, 0), 5.0)
    assert plan.status.mode == "idle" and plan.update == LEVEL


def moving(x: float, y: float, vx: float, t: float = 10.0) -> ObjectPose:
    p = pose(x, y, t)
    return ObjectPose(name=p.name, t=t, pos=p.pos, quat=p.quat, vel=[vx, 0.0, 0.0], over=p.over)


def test_a_static_pit_lowers_the_goal_tile_and_raises_its_neighbours() -> None:
    from sim.world.steer_roll import pit_update

    pat = merge(None, pit_update(0.0, 2.0, -0.12, 25.0))
    assert pat.period() == 1.0 and pat.max_rates() == (0.0, 0.0)  # every tile holds a pose
    for t in (0.0, 7.3):
        phi2, r2 = pat.formula(t, 2.0)
        phi1, r1 = pat.formula(t, 1.0)
        assert r2 == pytest.approx(45.0) and r1 == pytest.approx(95.0)  # mm
        assert pat.formula(t, 3.0)[1] == pytest.approx(95.0)
        assert phi2 == pytest.approx(-0.12) and phi1 == pytest.approx(-0.12)  # up along +x


def test_a_cylinder_in_the_last_gap_is_caught_in_the_goal_tiles_pit_then_crept_in() -> None:
    s = steering(ROLL)
    s.set_goal(ObjectGoal(tile=[2, 0]), 0.0)
    # in the gap before the goal tile, rolling fast: caught at once (no re-plan wait)
    s.last_change = 0.9
    plan = upd(s, moving(360.0, 0.0, 300.0), 1.0)
    u = plan.update
    assert plan.status.mode == "centring" and "catching" in plan.status.reason
    pat = merge(None, u)
    assert pat.formula(0.0, 2.0) == pytest.approx((-0.12, 45.0))  # tilted up the way it came
    # resting in the corner at the goal plate's near edge: kept caught until calm (2 s)
    assert upd(s, moving(404.0, 0.0, 2.0), 2.0).update is None
    # then the plate turns towards the centre 0.01 rad a second (at once it would release
    # the object from the corner too fast to stop on the plate), still a pit
    tilts = []
    for t in range(13):
        plan = upd(s, moving(404.0, 0.0, 2.0), 4.5 + t)
        assert "catching" not in plan.status.reason and plan.update is not None
        phi, r = merge(None, plan.update).formula(0.0, 2.0)
        tilts.append(phi)
        assert r == pytest.approx(45.0)
    assert tilts[0] == pytest.approx(-0.11) and tilts[11] == pytest.approx(0.0, abs=1e-9)
    assert tilts[12] == pytest.approx(0.01)
    assert max(b - a for a, b in itertools.pairwise(tilts)) == pytest.approx(0.01)
    plan = upd(s, moving(404.0, 0.0, 2.0), 17.5)
    assert merge(None, plan.update).formula(0.0, 2.0)[0] == pytest.approx(0.015)  # the creep
    # creeping faster than 20 mm/s: the pit goes level (rolling resistance stops it)
    plan = upd(s, moving(430.0, 0.0, 30.0), 17.6)
    assert merge(None, plan.update).formula(0.0, 2.0) == pytest.approx((0.0, 45.0))
    # held in the level pit once within 25 mm and slow for half a second
    upd(s, moving(470.0, 0.0, 5.0), 19.0)
    plan = upd(s, moving(470.0, 0.0, 5.0), 19.6)
    assert plan.status.mode == "holding"
    assert s.sent == ("pit", 0.0, 2.0, "stop", 0.0)


def yawed(deg: float) -> list[float]:
    h = math.radians(deg) / 2
    return [math.cos(h), 0.0, 0.0, math.sin(h)]


@pytest.mark.parametrize(("deg", "heading"), [(0, 0.0), (90, math.pi / 2), (45, math.pi / 4),
                                              (30, math.pi / 4), (20, 0.0), (-45, 0.75 * math.pi),
                                              (180, 0.0)])
def test_a_cylinders_rolling_line_is_snapped_to_an_axis_or_a_diagonal(deg, heading) -> None:
    from sim.world.steer_roll import roll_heading

    assert roll_heading(yawed(deg)) == pytest.approx(heading)


def test_a_cylinder_across_the_diagonal_rolls_along_it_with_b_at_p_s_over_root_two() -> None:
    s = steering(ROLL)
    s.set_goal(ObjectGoal(tile=[2, 2]), 0.0)
    p = pose(240.0, 240.0, t=37.3, quat=yawed(45))  # on tile (1, 1): k = √2 along Δ = π/4
    plan = upd(s, p, 1.0)
    u = plan.update
    assert plan.status.mode == "moving" and "diagonal x = y" in plan.status.reason
    assert u is not None and u["preset"] == "B" and u["delta"] == pytest.approx(math.pi / 4)
    pat = merge(None, u)
    b = PRESETS["B"]
    assert pat.p_s == pytest.approx(b["p_s"] / math.sqrt(2))
    # the tile under it starts where tile 0 starts offline (its k times the scaled P_s)
    t0 = p.t + 0.5
    assert math.sin(2 * math.pi * pat.f_s * t0 + pat.ph_s + math.sqrt(2) * pat.p_s) == \
        pytest.approx(0.0, abs=1e-9)
    # a goal off that line is said so; the other diagonal's goal is along its own line
    s = steering(ROLL)
    s.set_goal(ObjectGoal(tile=[2, 0]), 0.0)
    plan = upd(s, pose(0, 0, quat=yawed(45)), 1.0)
    assert plan.status.mode == "unreachable"
    assert plan.status.reason == ("it rolls only along the diagonal x = y; the goal is 339 mm "
                                  "off that line")
    s = steering(ROLL)
    s.set_goal(ObjectGoal(tile=[0, 2]), 0.0)
    plan = upd(s, pose(480.0, 0.0, quat=yawed(-45)), 1.0)
    assert plan.update is not None and plan.update["delta"] == pytest.approx(0.75 * math.pi)


def test_a_pit_along_the_diagonal_slopes_down_to_the_goal_tile() -> None:
    from sim.world.steer_roll import pit_update

    k = math.sqrt(2)  # phase-index step between tiles (i, j) and (i + 1, j + 1)
    pat = merge(None, pit_update(math.pi / 4, 2 * k, 0.0, 25.0))
    r = {name: pat.formula(3.0, kk)[1] for name, kk in
         (("goal", 2 * k), ("beside", 1.5 * k), ("before", k))}
    assert r["goal"] == pytest.approx(45.0) and r["before"] == pytest.approx(95.0)  # mm
    assert r["beside"] == pytest.approx(70.0)  # (2, 1) and (1, 2): half way


def test_a_rolling_line_once_chosen_is_kept_while_the_cylinder_yaws_a_little() -> None:
    from sim.world.steer_roll import roll_heading

    assert roll_heading(yawed(25)) == pytest.approx(math.pi / 4)  # alone: the diagonal
    assert roll_heading(yawed(25), keep=0.0) == 0.0  # rolling along x: still x
    assert roll_heading(yawed(-25), keep=0.0) == 0.0
    assert roll_heading(yawed(35), keep=0.0) == pytest.approx(math.pi / 4)  # turned: anew
    s = steering(ROLL)
    s.set_goal(ObjectGoal(tile=[2, 0]), 0.0)
    assert upd(s, pose(0, 0), 1.0).update["delta"] == 0.0
    s.last_change = -10.0
    plan = upd(s, pose(100.0, 0.0, quat=yawed(25)), 2.0)
    assert plan.status.mode == "moving" and plan.status.reason == "along +x"


def test_a_rolling_object_within_the_hold_but_not_calm_settles_level_and_is_not_shaken() -> None:
    """16 mm off along its axis and still moving a little: the level pit, not the shaken
    slide along its axis (which in real time threw a rod off the array's corner tile)."""
    s = steering(ROLL)
    s.set_goal(ObjectGoal(tile=[2, 0]), 0.0)
    s.last_change = -10.0
    p = ObjectPose(name="obj", t=10.0, pos=[482.0, 16.0, 65.0], quat=LEVEL_Q,
                   vel=[0.0, 10.0, 0.0], over=Over(kind="tile", tiles=[[2, 0]]))
    plan = upd(s, p, 1.0)
    assert plan.status.mode == "centring" and "settling" in plan.status.reason
    assert s.sent is not None and s.sent[0] == "pit" and s.sent[3:] == ("stop", 0.0)
    slow = ObjectPose(name="obj", t=11.0, pos=[482.0, 16.0, 65.0], quat=LEVEL_Q,
                      vel=[0.0, 2.0, 0.0], over=p.over)
    upd(s, slow, 2.0)
    assert upd(s, slow, 2.6).status.mode == "holding"  # calm for half a second: held
