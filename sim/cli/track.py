"""``sim track``: a camera tracker that publishes ``dms/object/<name>/pose`` (OpenCV)."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

from sim.cli.world import add_layout_args
from tilenode.cli.common import add_log_level

if TYPE_CHECKING:  # imported where used
    from sim.tracking.tracker import Tracker


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("track", help="track mono-coloured objects with a camera (HSV) and "
                       "publish their poses on dms/object/<name>/pose (extra: tracker)")
    p.add_argument("--camera", required=True, metavar="N|FILE",
                   help="a camera index (0, 1, ...) or a video file")
    p.add_argument("--calibration", required=True, metavar="FILE.json",
                   help="pixel -> array-frame calibration (docs/world.md#tracking)")
    p.add_argument("--object", action="append", required=True, metavar="NAME:HSVLO-HSVHI",
                   help="an object and its colour, NAME:H,S,V-H,S,V[@Z_MM] in OpenCV's HSV "
                        "(H 0..179, S, V 0..255; repeatable)")
    add_layout_args(p, None, "rows x columns, for 'over'")
    p.add_argument("--rate", type=float, default=30.0, metavar="HZ",
                   help="frames per s: asked of a camera, paced for a file (default 30)")
    p.add_argument("--min-area", type=float, default=20.0, metavar="PX",
                   help="smallest blob taken for an object, px (default 20)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="s to run (default: until Ctrl-C or the file ends)")
    add_log_level(p, "WARNING")
    from tilenode.runtime.zconfig import add_zenoh_args

    add_zenoh_args(p)
    p.set_defaults(func=_run)


def tracker_from_args(args: argparse.Namespace) -> Tracker:
    """Validate the flags into a :class:`sim.tracking.tracker.Tracker`."""
    from sim.objects.specs import DEFAULT_WORLD
    from sim.tracking.calibration import Calibration
    from sim.tracking.colour import parse_object
    from sim.tracking.tracker import ArrayGeometry, Tracker
    from tilenode.analysis.planner import check_spacing
    from tilenode.core.arrayspec import parse_grid
    from tilenode.errors import ParamError

    if not 1.0 <= args.rate <= 240.0:
        raise ParamError("rate", args.rate, "1 <= rate <= 240 Hz")
    if args.duration is not None and not 0 < args.duration <= 86400:
        raise ParamError("duration", args.duration, "0 < duration <= 86400 s")
    rows, cols = parse_grid(args.grid)
    geometry = ArrayGeometry(rows, cols, check_spacing(args.spacing), DEFAULT_WORLD.plate_edge)
    return Tracker(Calibration.load(args.calibration), [parse_object(t) for t in args.object],
                   geometry, min_area=args.min_area)


def open_capture(source: str, rate: float) -> Any:  # a cv2.VideoCapture
    """A camera by index or a video file; a ParamError when it cannot be read."""
    import cv2

    from tilenode.errors import ParamError

    cap = cv2.VideoCapture(int(source)) if source.isdigit() else cv2.VideoCapture(source)
    if not cap.isOpened():
        raise ParamError("camera", source, "a camera index (0, 1, ...) or a readable video file")
    if source.isdigit():
        cap.set(cv2.CAP_PROP_FPS, rate)
    return cap


def _run(args: argparse.Namespace) -> int:
    import logging
    import time

    from sim.tracking.publisher import TrackPublisher
    from tilenode.cli.common import setup_logging
    from tilenode.extras import require
    from tilenode.runtime.zconfig import options_from_args
    from tilenode.runtime.zenoh_transport import ZenohTransport
    from tilenode.runtime.zsession import connect

    setup_logging(args.log_level)
    logging.getLogger("sim.tracking").setLevel(logging.WARNING)  # lost/found is news
    require("cv2")
    opts = options_from_args(args)
    tracker = tracker_from_args(args)
    cap = open_capture(args.camera, args.rate)
    period = 1.0 / args.rate
    frames = published = 0
    start = time.monotonic()
    try:
        with connect(opts, retry_for=5.0) as session:
            transport = ZenohTransport(session)
            pub = TrackPublisher(tracker, transport, opts.prefix, start=start)
            print(f"tracking {', '.join(o.name for o in tracker.objects)} from "
                  f"{args.camera} at {args.rate:g} Hz", flush=True)
            due = start
            while args.duration is None or time.monotonic() - start < args.duration:
                ok, frame = cap.read()
                if not ok:
                    break
                now = time.monotonic()
                pub.step(frame, now)
                frames += 1
                published = pub.published
                if not args.camera.isdigit():  # a file: pace it at the rate
                    due += period
                    time.sleep(max(0.0, due - time.monotonic()))
            transport.close()
    finally:
        cap.release()
    print(f"{frames} frames, {published} poses published", flush=True)
    return 0
