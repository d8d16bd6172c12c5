"""The tile agent's command line builds the configuration the coordinator validates with."""

from __future__ import annotations

from collections import Counter

import pytest

from tilenode.cli import group
from tilenode.cli.agent import build_parser, make_config
from tilenode.core.arrayspec import ArraySpec, grid_tiles
from tilenode.hardware.backends.sim import SimBackend
from tilenode.node.config import (
    CLUSTER,
    border_phases,
    checkerboard_phase,
    group_phases,
)
from tilenode.runtime.agent import Agent

pytestmark = pytest.mark.timeout(30)


def test_tolerance_flag_reaches_the_tile_control() -> None:
    args = build_parser().parse_args(["--id", "2", "--index", "1,0", "--grid", "1x3",
                                      "--tolerance", "2.5", "--material", "90"])
    config = make_config(args)
    assert config.array.tolerance == 2.5 and config.control.tolerance == 2.5
    assert config.node().control.tolerance == 2.5


def test_array_file_tolerance_reaches_the_tile_control(tmp_path) -> None:
    f = tmp_path / "array.toml"
    f.write_text('[array]\nspacing = 240.0\nmaterial = 100.0\ntolerance = 1.5\n'
                 'grid = "1x2"\n')
    args = build_parser().parse_args(["--id", "1", "--index", "0,0", "--array", str(f)])
    assert make_config(args).control.tolerance == 1.5


def test_a_lone_tile_ticks_on_its_checkerboard_phase_and_a_group_spreads() -> None:
    def phase(index: str, *extra: str, alone: bool = True) -> float:
        args = build_parser().parse_args(["--id", "1", "--index", index, "--grid", "3x3",
                                          *extra])
        return Agent(make_config(args, alone=alone), SimBackend()).tick_phase

    # neighbours of (1,1) all tick half a period from it, together
    assert phase("1,1") == 0.0 and phase("0,0") == 0.0 and phase("2,2") == 0.0
    assert phase("0,1") == phase("1,0") == phase("2,1") == phase("1,2") == 0.5
    assert phase("1,0", "--tick-phase", "0.25") == 0.25  # the flag wins
    # in a group: spread by id, as the virtual bus and the loop's wake-ups expect
    assert phase("1,1", alone=False) not in (0.0, 0.5)


def test_a_groups_border_tiles_tick_together_in_clusters_and_the_rest_spread() -> None:
    array = ArraySpec(tiles=grid_tiles(10, 10))  # ids 1..10 on j = 0, 11..20 on j = 1, ...
    phases = border_phases(array, range(1, 51))  # the rows j = 0..4
    # the tiles with a link to the other process (row j = 4), none inside
    assert sorted(phases) == list(range(41, 51))
    # on their checkerboard phase: five a colour, ticking together
    assert {t: p for t, p in phases.items()} == {
        t: checkerboard_phase(array.tiles[t]) for t in range(41, 51)}
    # a longer border: clusters of at most CLUSTER a phase, within its colour's half
    wide = ArraySpec(tiles=grid_tiles(2, 40))  # 40 tiles a row
    ph = border_phases(wide, range(1, 41))
    assert len(ph) == 40
    count = Counter(ph.values())
    assert max(count.values()) == CLUSTER and len(count) == 6
    for t, p in ph.items():
        lo = checkerboard_phase(wide.tiles[t])
        assert lo <= p < lo + 0.5
    # a lone process: no border
    assert border_phases(array, range(1, 101)) == {}
    # what `tilenode group` runs: border tiles on their phase, the rest in clusters of at
    # most CLUSTER between them; --tick-phase wins
    args = group.build_parser().parse_args(["--grid", "10x10", "--tiles", "1-50"])
    ran = {c.tile_id: c.node().phase for c in group.agent_configs(args, array)}
    assert ran == group_phases(array, range(1, 51))
    assert all(ran[t] == phases[t] for t in phases)
    inside = Counter(ran[t] for t in range(1, 41))
    assert sorted(inside.values()) == [8] * 5  # 40 tiles in 5 clusters of 8, by id
    assert ran[1] == ran[8] != ran[9]
    # the clusters share the period evenly with the border's (0 and 1/2): 1/8 apart
    assert sorted({*inside, *phases.values()}) == [0.0, 0.125, 0.25, 0.375, 0.5, 0.625, 0.75]
    # a process without a border: all in clusters; over Zenoh: spread by id
    assert Counter(group_phases(array, range(1, 101)).values()).most_common(1)[0][1] == 8
    args = group.build_parser().parse_args(["--grid", "10x10", "--tiles", "1-50",
                                            "--links-over-zenoh"])
    assert len({c.node().phase for c in group.agent_configs(args, array)}) == 50
    args = group.build_parser().parse_args(["--grid", "10x10", "--tiles", "1-50",
                                            "--tick-phase", "0.25"])
    assert {c.node().phase for c in group.agent_configs(args, array)} == {0.25}
