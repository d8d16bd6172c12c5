"""Pixel → array-frame calibration of a camera over the array (pure numpy).

A calibration file is JSON in one of three forms (lengths mm, array frame: tile (0, 0)'s
base at the origin, x east along i, y north along j):

* ``{"points": [[u, v, x, y], ...]}``: four or more pixels (u right, v down, px) and the
  array points they show, on one plane (e.g. ArUco markers on the plates), from which the
  homography is fitted;
* ``{"homography": [[...], [...], [...]]}``: the 3 × 3 map (u, v, 1) → (x, y, 1);
* ``{"scale": mm_per_px, "origin": [x, y]}``: an orthographic top-down camera, image up
  = north: pixel (u, v) is at (x + scale·u, y − scale·v).

Optional keys: ``"z"``, the height (mm) of the plane the map holds on (default 0), and
``"camera"``, the camera's centre [x, y, z] mm; with it a point known to be at another
height (an object's centre) is corrected for parallax along the camera's ray.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from tilenode.errors import ParamError

FORMS = ('{"points": [[u, v, x, y], ...]} (4 or more), {"homography": 3x3} or '
         '{"scale": mm_per_px, "origin": [x, y]}')


def fit_homography(pixels: NDArray[np.float64], points: NDArray[np.float64]) -> NDArray:
    """The 3 × 3 homography mapping ``pixels`` (n, 2) to ``points`` (n, 2), n ≥ 4, by the
    normalised direct linear transform (least squares beyond 4 points)."""
    def norm(p: NDArray) -> NDArray:
        c = p.mean(axis=0)
        s = math.sqrt(2) / max(np.sqrt(((p - c) ** 2).sum(axis=1)).mean(), 1e-12)
        return np.array([[s, 0, -s * c[0]], [0, s, -s * c[1]], [0, 0, 1]])

    ta, tb = norm(pixels), norm(points)
    a = (ta @ np.c_[pixels, np.ones(len(pixels))].T).T
    b = (tb @ np.c_[points, np.ones(len(points))].T).T
    rows = []
    for (u, v, _), (x, y, _) in zip(a, b, strict=True):
        rows.append([-u, -v, -1, 0, 0, 0, x * u, x * v, x])
        rows.append([0, 0, 0, -u, -v, -1, y * u, y * v, y])
    _, sv, vt = np.linalg.svd(np.array(rows))
    if sv[7] < 1e-9 * sv[0]:
        raise ParamError("points", pixels.tolist(), "4 or more points, no 3 of them on one "
                         "line (in the image and on the array)")
    h = np.linalg.inv(tb) @ vt[-1].reshape(3, 3) @ ta
    return h / h[2, 2]


@dataclass(frozen=True)
class Calibration:
    """Pixel → array frame on the plane at height ``z`` mm; ``camera`` the camera centre
    (x, y, z) mm if known (for the parallax of points at other heights)."""

    homography: NDArray[np.float64]
    z: float = 0.0
    camera: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        h = np.asarray(self.homography, float)
        if h.shape != (3, 3) or not np.all(np.isfinite(h)) or abs(np.linalg.det(h)) < 1e-12:
            raise ParamError("homography", np.asarray(self.homography).tolist(),
                             "an invertible 3x3 matrix of finite numbers")
        if not math.isfinite(self.z):
            raise ParamError("z", self.z, "a finite height in mm")
        if self.camera is not None and not (
                len(self.camera) == 3 and all(math.isfinite(c) for c in self.camera)
                and self.camera[2] > self.z):
            raise ParamError("camera", self.camera, f"[x, y, z] mm with z above the plane "
                             f"z = {self.z:g} mm")

    def to_array(self, u: float, v: float, z: float | None = None) -> tuple[float, float]:
        """(x, y) mm of pixel (u, v): on the calibration plane, or, given ``z`` and a
        known camera, of the point at height ``z`` seen through that pixel."""
        p = self.homography @ np.array([u, v, 1.0])
        x, y = p[0] / p[2], p[1] / p[2]
        if z is None or self.camera is None:
            return (float(x), float(y))
        cx, cy, cz = self.camera
        k = (cz - z) / (cz - self.z)
        return (float(cx + (x - cx) * k), float(cy + (y - cy) * k))

    @classmethod
    def from_dict(cls, d: dict) -> Calibration:
        """Parse the JSON forms of the module docstring."""
        if not isinstance(d, dict):
            raise ParamError("calibration", d, FORMS)
        z = _number(d.get("z", 0.0), "z")
        cam = d.get("camera")
        if cam is not None:
            if not (isinstance(cam, list) and len(cam) == 3):
                raise ParamError("camera", cam, "[x, y, z] mm")
            cam = tuple(_number(c, "camera") for c in cam)
        if "points" in d:
            pts = d["points"]
            ok = isinstance(pts, list) and len(pts) >= 4 and all(
                isinstance(p, list) and len(p) == 4 for p in pts)
            if not ok:
                raise ParamError("points", pts, "4 or more [u, v, x, y] (px, px, mm, mm)")
            arr = np.array([[_number(c, "points") for c in p] for p in pts])
            h = fit_homography(arr[:, :2], arr[:, 2:])
        elif "homography" in d:
            try:
                h = np.array(d["homography"], dtype=float)
            except (TypeError, ValueError):
                raise ParamError("homography", d["homography"], "a 3x3 list of numbers") from None
        elif "scale" in d:
            s = _number(d["scale"], "scale")
            if not 0 < s <= 100:
                raise ParamError("scale", s, "0 < scale <= 100 mm per px")
            o = d.get("origin", [0.0, 0.0])
            if not (isinstance(o, list) and len(o) == 2):
                raise ParamError("origin", o, "[x, y] mm of pixel (0, 0)")
            ox, oy = (_number(c, "origin") for c in o)
            h = np.array([[s, 0.0, ox], [0.0, -s, oy], [0.0, 0.0, 1.0]])
        else:
            raise ParamError("calibration", sorted(d), FORMS)
        return cls(h, z, cam)

    @classmethod
    def load(cls, path: str | Path) -> Calibration:
        """Read a calibration file (JSON)."""
        try:
            text = Path(path).read_text()
        except OSError as e:
            raise ParamError("calibration", str(path), "a readable JSON file",
                             e.strerror or str(e)) from None
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise ParamError("calibration", str(path), "a JSON file of the form " + FORMS,
                             f"line {e.lineno}: {e.msg}") from None
        return cls.from_dict(data)

    def to_dict(self) -> dict:
        """The ``homography`` form (with ``z`` and ``camera``), for saving."""
        out: dict = {"homography": np.asarray(self.homography).tolist(), "z": self.z}
        if self.camera is not None:
            out["camera"] = list(self.camera)
        return out


def _number(v: object, field: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ParamError(field, v, "a finite number")
    return float(v)
