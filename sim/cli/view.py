"""``sim view`` (3D picture of the array) and ``sim plot`` (experiment figure)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sim.cli.recording import positive
from tilenode.errors import ParamError
from tilenode.extras import require
from tilenode.runtime.zconfig import add_zenoh_args, options_from_args


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("view", help="3D view of the array, live or from a recording")
    p.add_argument("file", nargs="?", metavar="FILE.mcap", help="a recording (default: live)")
    p.add_argument("--from", dest="source", metavar="FILE.mcap", help="the same as FILE.mcap")
    p.add_argument("--out", metavar="FILE", help=".png/.svg/.pdf (one frame) or .gif/.mp4")
    p.add_argument("--duration", type=float, metavar="S",
                   help="live: seconds to watch before writing --out (default 2); "
                        "recording: length of the animation (default: all)")
    p.add_argument("--at", type=float, metavar="S",
                   help="recording: draw the state at S s after its start (default: the end)")
    p.add_argument("--fps", type=float, default=10.0, help="animation frames per second")
    p.add_argument("--spacing", type=float, default=240.0, metavar="MM",
                   help="tile spacing D in mm when states carry none (default 240)")
    p.add_argument("--material", type=float, metavar="MM",
                   help="material length L in mm when states carry none")
    add_zenoh_args(p)
    p.set_defaults(func=_view)

    p = sub.add_parser("plot", help="commanded vs measured φ, r and α per link from a "
                       "recording, and each steered object's distance to its goal")
    p.add_argument("file", metavar="FILE.mcap")
    p.add_argument("--out", metavar="FILE.png", help="default: FILE.png next to the recording")
    p.add_argument("--prefix", help="key prefix (default: the one stored in the recording)")
    p.set_defaults(func=_plot)


def recording_arg(args: argparse.Namespace) -> str | None:
    """The recording given as the positional FILE or as ``--from`` (the same thing)."""
    if args.file and args.source and args.file != args.source:
        raise ParamError("from", args.source, f"the same file as the positional {args.file!r}, "
                         "or only one of the two")
    return args.file or args.source


def _view(args: argparse.Namespace) -> int:
    source = recording_arg(args)
    require("matplotlib", *(["mcap"] if source else []))
    from sim.tooling import view
    from sim.tooling.render import check_out, frames, latest_states

    positive("spacing", args.spacing, 10000, "mm")
    positive("material", args.material, 10000, "mm")
    positive("fps", args.fps, 60, "Hz")
    positive("duration", args.duration)
    kind = check_out(args.out) if args.out else None
    animated = kind in ("gif", "mp4")
    if source:
        from sim.tooling.objects import recorded_views
        from sim.tooling.recording import prefix_of, read_all

        prefix = prefix_of(source)
        msgs = read_all(source)
        t0 = msgs[0].log_time if msgs else 0
        if animated:
            n = view.save_animation(
                frames(msgs, prefix, args.fps, args.duration), args.out, args.fps,
                args.spacing, args.material,
                lambda t: recorded_views(msgs, prefix, t0 + int(t * 1e9)))
            print(f"wrote {n} frames to {args.out}", file=sys.stderr)
            return 0
        until = None
        if args.at is not None and msgs:
            until = t0 + int(args.at * 1e9)
        states = latest_states(msgs, prefix, until)
        objects = recorded_views(msgs, prefix, until)
        if args.out:
            c = view.save_still(states, args.out, args.spacing, args.material,
                                Path(source).name, objects)
            print(f"wrote {args.out}: {_drawn(c)}", file=sys.stderr)
            return 0
        view.show_window(lambda: states, args.spacing, args.material,
                         get_objects=lambda: objects)
        return 0
    return _view_live(args, kind)


def _view_live(args: argparse.Namespace, kind: str | None) -> int:
    from sim.tooling import view
    from sim.tooling.objects import LiveObjects
    from tilenode.runtime.zsession import connect
    from tilenode.wire.keys import Keys

    opts = options_from_args(args)
    with connect(opts) as session:
        live = view.LiveStates(session, Keys(opts.prefix).all_states, opts.prefix)
        objects = LiveObjects(session, opts.prefix)
        try:
            if kind is None:
                view.show_window(live.snapshot, args.spacing, args.material,
                                 get_objects=objects.snapshot)
                return 0
            fps = args.fps if kind in ("gif", "mp4") else None
            snaps = view.sample_live(live, args.duration or 2.0, fps, objects=objects)
        finally:
            objects.close()
            live.close()
    drawn = live.object_frames
    if fps is None:
        c = view.save_still(snaps[-1][1], args.out, args.spacing, args.material, "live",
                            drawn[-1] if drawn else ())
        print(f"wrote {args.out}: {_drawn(c)}", file=sys.stderr)
    else:
        if not snaps:
            raise ParamError("source", "live", "tile states on the keys", "none received")
        n = view.save_animation(snaps, args.out, args.fps, args.spacing, args.material,
                                lambda t: drawn[min(len(drawn) - 1, round(t * args.fps))]
                                if drawn else ())
        print(f"wrote {n} frames to {args.out}", file=sys.stderr)
    return 0


def _drawn(counts: dict[str, int]) -> str:
    """``"10 tiles, 13 strips"`` (and objects, when there were any)."""
    text = f"{counts['plates']} tiles, {counts['strips']} strips"
    return text + (f", {counts['objects']} objects" if counts.get("objects") else "")


def _plot(args: argparse.Namespace) -> int:
    require("mcap", "matplotlib")
    from sim.tooling import plots
    from sim.tooling.recording import prefix_of, read_all

    out = args.out or str(Path(args.file).with_suffix(".png"))
    prefix = args.prefix or prefix_of(args.file)
    c = plots.save(read_all(args.file), prefix, out)
    print(f"wrote {out}: {c['tiles']} tiles, {c['links']} links", file=sys.stderr)
    return 0
