"""The tile agent's command line builds the configuration the coordinator validates with."""

from __future__ import annotations

import pytest

from tilenode.cli.agent import build_parser, make_config
from tilenode.hardware.backends.sim import SimBackend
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
