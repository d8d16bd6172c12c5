"""``sim steer``: bring objects to goals by feedback from their tracked poses."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from sim.cli.world import add_layout_args
from tilenode.cli.common import add_log_level

if TYPE_CHECKING:  # imported where used
    import asyncio

    from sim.world.steer import SteerConfig


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("steer", help="closed-loop object steering: goals on "
                       "dms/object/<name>/goal, pattern changes through the coordinator")
    add_layout_args(p)
    p.add_argument("--hold-radius", type=float, default=25.0, metavar="MM",
                   help="level the array within this distance of the goal (default 25)")
    p.add_argument("--roll", action="append", default=None, metavar="NAME",
                   help="an object that rolls across its axis (default: the presets "
                        "cylinder and rod, also numbered, e.g. rod2; the others slide)")
    add_log_level(p, "WARNING")
    from tilenode.runtime.zconfig import add_zenoh_args

    add_zenoh_args(p)
    p.set_defaults(func=_run)


def slide_preset(spacing: float, material: float) -> str:
    """The sliding pattern: the paper's Table III row for this array, else its first row."""
    from sim.objects.runner import default_pattern
    from tilenode.errors import ParamError

    try:
        return default_pattern("disk", spacing, material)
    except ParamError:
        return "S100_240"


def world_tolerance(spacing: float, material: float) -> float:
    """The α excess (mm) the steering's patterns need on this array: B with the paper's
    slack allowance and the sliding 6-state row (their L_min − L, rounded up; at most
    50 mm). The paper's hardware ran them on that slack; planned without it, neither pulls
    the material taut enough to carry an object (docs/objects.md)."""
    import math

    from sim.objects.runner import resolve_pattern

    need = max(resolve_pattern(p, spacing, material, "slack")[1]["lmin"]
               for p in ("B", slide_preset(spacing, material)))
    return float(min(50, max(0, math.ceil(need - material + 0.5))))


def steer_config(args: argparse.Namespace) -> SteerConfig:
    """The steering's array geometry and patterns from the flags."""
    from sim.objects.runner import resolve_pattern
    from sim.world.steer import SteerConfig
    from tilenode.analysis.planner import check_material, check_spacing
    from tilenode.core.arrayspec import parse_grid
    from tilenode.errors import ParamError

    rows, cols = parse_grid(args.grid)
    d, length = check_spacing(args.spacing), check_material(args.material)
    if not 5.0 <= args.hold_radius <= d / 2:
        raise ParamError("hold-radius", args.hold_radius, f"5 <= hold radius <= D/2 = {d / 2:g}")
    slide = slide_preset(d, length)
    _, info = resolve_pattern("B", d, length, "slack")
    return SteerConfig(rows=rows, cols=cols, spacing=d, roll_phi=float(info["phi_max"]),
                       slide_preset=slide, hold_radius=args.hold_radius,
                       leave_radius=max(40.0, args.hold_radius + 10.0))


def _run(args: argparse.Namespace) -> int:
    from sim.world.steer import ROLL
    from tilenode.cli.common import run_async, setup_logging
    from tilenode.runtime.zconfig import options_from_args

    setup_logging(args.log_level)
    opts = options_from_args(args)
    config = steer_config(args)
    motions = {name: ROLL for name in args.roll or ()}

    async def main(stop: asyncio.Event) -> int:
        from sim.world.steer_service import SteerService
        from tilenode.runtime.zenoh_transport import ZenohTransport
        from tilenode.runtime.zsession import close_session, open_session

        session = await open_session(opts, stop)
        if session is None:
            return 0
        print(f"steering on {args.grid} (D={config.spacing:g} mm): rolling B at "
              f"φ_max={config.roll_phi:.4f} rad, sliding {config.slide_preset}", flush=True)
        service = SteerService(config, opts.prefix, motions)
        try:
            await service.run(stop, ZenohTransport(session))
        finally:
            await close_session(session)
        return 0

    return run_async(main)
