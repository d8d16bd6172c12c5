"""The steering's intents and the pattern updates that carry them out (pure).

An intent is what the steering wants the array to do, in a form that compares equal when
nothing changed (so an unchanged intent is not put again):

* ``("level",)``: every tile level at r0;
* ``("roll", Δ)`` / ``("slide", Δ)``: a move along Δ (rad) with the rolling pattern B (P_s
  scaled by 1/√2 along a diagonal) or the sliding 6-state cycle;
* ``("nudge", heading, slide)``: the centring tilt towards ``heading`` (rad), shaken when
  ``slide``;
* ``("pit", Δ, k, role, tilt)``: a rolling object's last tile (:mod:`sim.world.steer_roll`).

:func:`intent_update` turns one into the update for ``dms/pattern/set``; a move starts at
the phase the offline trial starts at for the tile under the object.
"""

from __future__ import annotations

import math
from typing import Any

from sim.world.steer_config import SteerConfig
from sim.world.steer_roll import path_step, pit_update
from tilenode.core.patterns import PRESETS, TWO_PI, StatesPattern
from tilenode.wire.objects import ObjectPose

ROLL, SLIDE = "roll", "slide"
#: The update that levels every tile (B's frequencies, no amplitude: at r0, not tilted).
LEVEL: dict[str, Any] = {"preset": "B", "phi_max": 0.0, "h_max": 0.0}
#: s from a move's first put to the moment its pattern is where the offline trial starts
#: (the coordinator applies a change 0.09 s after it arrives; the tiles blend over 1 s)
START_LEAD = 0.5
#: s from a 6-state move's put to its effect (the coordinator's lead and the blend's start)
STATES_LEAD = 0.3
#: Height of level tiles (mm): the presets' r0.
LEVEL_R0 = 70.0
#: An intent (see the module's docstring).
Intent = tuple


def intent_update(intent: Intent, pose: ObjectPose, c: SteerConfig) -> dict[str, Any] | None:
    """The ``dms/pattern/set`` update that starts ``intent`` now, for an object at
    ``pose``, or None when it must wait for its moment. A move starts at the phase the
    offline trial starts at, for the tile under the object: B through its phase offsets;
    the 6-state cycle (which has none) by waiting for the array time at which that tile
    is about to tilt towards Δ."""
    if intent[0] == "level":
        return dict(LEVEL)
    if intent[0] == "pit":
        return pit_update(intent[1], intent[2], intent[4], c.pit_depth)
    if intent[0] == "nudge":
        roll = not intent[2]
        return {"kind": "sine", "f_s": 0.0, "p_s": 0.0, "ph_s": math.pi / 2,
                "phi_max": c.nudge_roll if roll else c.nudge_slide, "delta": intent[1],
                "f_h": c.shake_f, "h_max": 0.0 if roll else c.shake_h, "p_h": 0.0,
                "ph_h": 0.0, "r0": LEVEL_R0}
    motion, delta = intent
    k = tile_phase_index(pose, delta, c.spacing)
    t_start = pose.t + START_LEAD
    if motion == ROLL:
        p = PRESETS["B"]
        step = path_step(delta)
        # along a diagonal the tiles on the path are √2 apart in k: P_s / √2 keeps the
        # 1D phase step from one to the next (bench/world_travel.py)
        extra = {} if step == 1.0 else {"p_s": p["p_s"] / step}
        return {"preset": "B", "delta": delta, "phi_max": c.roll_phi, **extra,
                "ph_s": _wrap(-TWO_PI * p["f_s"] * t_start - k * p["p_s"] / step +
                              p.get("ph_s", 0.0)),
                "ph_h": _wrap(-TWO_PI * p["f_h"] * t_start - k * p["p_h"] +
                              p.get("ph_h", 0.0))}
    t_s = PRESETS[c.slide_preset].get("t_s", StatesPattern.t_s)
    # tile k is in state (floor(t / t_s) + 3k) mod 6 (Table II): start while the tile
    # under the object is about to tilt towards Δ or just has (state 5, or early in
    # state 0), never while it would tilt it back (off the array, at an edge)
    at = pose.t + STATES_LEAD
    state = (math.floor(at / t_s) + 3 * round(k)) % 6
    into = at - math.floor(at / t_s) * t_s
    if state == 5 or (state == 0 and into < 0.4 * t_s):
        return {"preset": c.slide_preset, "delta": delta}
    return None


def tile_phase_index(pose: ObjectPose, delta: float, spacing: float) -> float:
    """k = i cos Δ + j sin Δ of the tile nearest the object (rounded when an integer)."""
    i, j = round(pose.pos[0] / spacing), round(pose.pos[1] / spacing)
    k = i * math.cos(delta) + j * math.sin(delta)
    return float(round(k)) if abs(k - round(k)) < 1e-9 else k


def _wrap(angle: float) -> float:
    return math.remainder(angle, TWO_PI)
