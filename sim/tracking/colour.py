"""HSV colour segmentation of mono-coloured objects in a camera frame (OpenCV).

An object is a name and a range of HSV in OpenCV's units (H 0..179, S and V 0..255),
written ``NAME:H,S,V-H,S,V`` (low-high), optionally ``@Z`` with the height (mm) of its
centre above the base plane (for parallax, :mod:`sim.tracking.calibration`). A low hue
above the high one wraps through red (``170,120,80-10,255,255``). ``cv2`` is imported
where it is used (the ``tracker`` extra).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from tilenode.errors import ParamError

_SPEC = re.compile(r"^([A-Za-z][\w-]*):([^@]+)-([^@-]+)(?:@(.+))?$")
SPEC_FORM = "NAME:H,S,V-H,S,V[@Z_MM], e.g. disk:0,150,80-10,255,255@72 (H 0..179, S, V 0..255)"
#: Largest H, S, V (OpenCV's 8-bit HSV).
HSV_MAX = (179, 255, 255)


@dataclass(frozen=True)
class TrackedObject:
    """An object to track: its name, its HSV range (low, high) and the height (mm) of its
    centre (None: report it on the calibration plane)."""

    name: str
    low: tuple[int, int, int]
    high: tuple[int, int, int]
    z: float | None = None

    def __post_init__(self) -> None:
        for bound in (self.low, self.high):
            if len(bound) != 3 or not all(0 <= c <= m for c, m in zip(bound, HSV_MAX,
                                                                       strict=True)):
                raise ParamError(f"object {self.name}", bound,
                                 "H 0..179, S 0..255, V 0..255")
        if self.low[1] > self.high[1] or self.low[2] > self.high[2]:
            raise ParamError(f"object {self.name}", (self.low, self.high),
                             "low S and V at most the high ones (only H may wrap)")


def parse_object(text: str) -> TrackedObject:
    """``"disk:0,150,80-10,255,255@72"`` → :class:`TrackedObject`."""
    m = _SPEC.match(text.strip())
    if m is None:
        raise ParamError("object", text, SPEC_FORM)

    def triple(s: str) -> tuple[int, int, int]:
        parts = s.split(",")
        if len(parts) != 3 or not all(p.strip().isdigit() for p in parts):
            raise ParamError("object", text, SPEC_FORM)
        return tuple(int(p) for p in parts)  # type: ignore[return-value]

    z = None
    if m.group(4) is not None:
        try:
            z = float(m.group(4))
        except ValueError:
            raise ParamError("object", text, SPEC_FORM) from None
        if not math.isfinite(z):
            raise ParamError("object", text, "a finite height @Z in mm")
    return TrackedObject(m.group(1), triple(m.group(2)), triple(m.group(3)), z)


@dataclass(frozen=True)
class Blob:
    """Where an object's pixels are: centroid (u, v) px, area px, and the direction of
    its long axis in the image (rad from +u towards −v, i.e. anticlockwise on screen),
    None when the blob is round (no axis)."""

    u: float
    v: float
    area: float
    axis: float | None


def hsv(frame: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """A BGR frame in OpenCV's HSV."""
    import cv2

    if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
        raise ParamError("frame", f"{frame.dtype} {frame.shape}", "uint8 BGR (rows, cols, 3)")
    return np.asarray(cv2.cvtColor(frame, cv2.COLOR_BGR2HSV), np.uint8)


def mask(image_hsv: NDArray[np.uint8], obj: TrackedObject) -> NDArray[np.uint8]:
    """The 0/255 mask of the pixels in ``obj``'s range, opened by a 3 × 3 kernel (single
    noisy pixels dropped)."""
    import cv2

    lo, hi = np.array(obj.low, np.uint8), np.array(obj.high, np.uint8)
    if obj.low[0] <= obj.high[0]:
        m = cv2.inRange(image_hsv, lo, hi)
    else:  # hue wraps through 0
        m = cv2.bitwise_or(
            cv2.inRange(image_hsv, lo, np.array([179, *obj.high[1:]], np.uint8)),
            cv2.inRange(image_hsv, np.array([0, *obj.low[1:]], np.uint8), hi))
    return np.asarray(cv2.morphologyEx(m, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)), np.uint8)


def find(image_hsv: NDArray[np.uint8], obj: TrackedObject, min_area: float = 20.0,
         ) -> tuple[Blob | None, float]:
    """The largest connected blob of ``obj``'s colour (None below ``min_area`` px) and
    the number of pixels in range."""
    import cv2

    m = mask(image_hsv, obj)
    total = float(cv2.countNonZero(m))
    if total < min_area:
        return None, total
    _, labels, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
    best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    if stats[best, cv2.CC_STAT_AREA] < min_area:
        return None, total
    mo = cv2.moments((labels == best).astype(np.uint8), binaryImage=True)
    u, v = mo["m10"] / mo["m00"], mo["m01"] / mo["m00"]
    a, b, c = mo["mu20"], mo["mu11"], mo["mu02"]
    spread = math.hypot(a - c, 2 * b)
    big, small = (a + c + spread) / 2, (a + c - spread) / 2  # the moments' eigenvalues
    axis = -0.5 * math.atan2(2 * b, a - c) if big > 1.2 * small else None
    return Blob(u, v, mo["m00"], axis), total
