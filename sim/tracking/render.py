"""Camera frames of a MuJoCo world without OpenGL: one ray per pixel (``mj_multiRay``).

:class:`TopCamera` is a pinhole camera above the array looking straight down, image up
= north (+y), image right = east (+x). Every pixel's colour is the rgba of the geom its
ray hits, shaded by the surface's tilt to the light (straight down) and a little by
depth, with optional Gaussian pixel noise. Frames are ``uint8`` BGR (OpenCV's order).
The camera knows its own calibration (:meth:`TopCamera.homography`), which is what a
real camera gets from markers at known positions; a far camera with a narrow view is
close to orthographic (:meth:`TopCamera.orthographic`).

Lengths are mm in the array frame; MuJoCo's are m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sim import mj
from tilenode.errors import ParamError

MM = 1e-3
#: Colours (r, g, b in 0..1) given to the objects in layout order, unless overridden:
#: bright, mono-coloured, as the paper's PLA objects.
PALETTE = ((0.9, 0.1, 0.1), (0.1, 0.3, 0.95), (0.1, 0.8, 0.2), (0.95, 0.85, 0.1))
#: Geom groups a ray sees: all but group 3 (the strips' floor-contact spheres).
GROUPS = np.array([1, 1, 1, 0, 1, 1], dtype=np.uint8)


@dataclass(frozen=True)
class TopCamera:
    """A downward pinhole camera at ``height`` mm above the array's base plane, over
    ``centre`` (x, y) mm, ``width`` × ``rows`` px, ``mm_per_px`` on the plane ``z_ref`` mm."""

    centre: tuple[float, float]
    height: float
    width: int
    rows: int
    mm_per_px: float
    z_ref: float = 0.0

    def __post_init__(self) -> None:
        if not (self.height > self.z_ref + 1.0 and math.isfinite(self.height)):
            raise ParamError("height", self.height, f"a camera height > z_ref + 1 = "
                             f"{self.z_ref + 1:g} mm")
        if not (0.01 <= self.mm_per_px <= 100):
            raise ParamError("mm_per_px", self.mm_per_px, "0.01 <= mm per px <= 100")
        if not (8 <= self.width <= 8192 and 8 <= self.rows <= 8192):
            raise ParamError("size", (self.width, self.rows), "8..8192 px each way")

    @property
    def focal(self) -> float:
        """Focal length (px)."""
        return (self.height - self.z_ref) / self.mm_per_px

    @property
    def principal(self) -> tuple[float, float]:
        """Principal point (u, v) px (pixel centres at whole numbers)."""
        return ((self.width - 1) / 2, (self.rows - 1) / 2)

    def project(self, x: float, y: float, z: float) -> tuple[float, float]:
        """Pixel (u, v) of the array point (x, y, z) mm."""
        cu, cv = self.principal
        s = self.focal / (self.height - z)
        return (cu + s * (x - self.centre[0]), cv - s * (y - self.centre[1]))

    def homography(self, z: float = 0.0) -> NDArray[np.float64]:
        """The 3 × 3 map pixel (u, v, 1) → array (x, y, 1) mm on the plane at height z."""
        cu, cv = self.principal
        k = (self.height - z) / self.focal  # mm per px on that plane
        return np.array([[k, 0.0, self.centre[0] - k * cu],
                         [0.0, -k, self.centre[1] + k * cv],
                         [0.0, 0.0, 1.0]])

    @classmethod
    def orthographic(cls, centre: tuple[float, float], width: int, rows: int,
                     mm_per_px: float, z_ref: float = 0.0) -> TopCamera:
        """A camera 100 m up: over ±0.5 m of view a point 50 mm above ``z_ref`` is
        displaced by at most 0.25 mm, so it images like an orthographic camera."""
        return cls(centre, 1e5, width, rows, mm_per_px, z_ref)

    def directions(self) -> NDArray[np.float64]:
        """Unit ray directions (rows·width, 3), row-major from the image's top-left."""
        cu, cv = self.principal
        u, v = np.meshgrid(np.arange(self.width, dtype=float), np.arange(self.rows, dtype=float))
        d = np.stack([(u - cu) / self.focal, -(v - cv) / self.focal,
                      -np.ones_like(u)], axis=-1).reshape(-1, 3)
        return d / np.linalg.norm(d, axis=1, keepdims=True)


def object_colours(model: Any, names: list[str],
                   colours: dict[str, tuple[float, float, float]] | None = None,
                   ) -> NDArray[np.float64]:
    """rgb (ngeom, 3) of every geom: its own rgba, with each object's geoms in the
    object's colour (``colours`` by name, else :data:`PALETTE` in order)."""
    rgb = np.array(model.geom_rgba[:, :3], dtype=float)
    colours = colours or {}
    for k, name in enumerate(names):
        body = model.body(name).id
        rgb[np.asarray(model.geom_bodyid) == body] = colours.get(name, PALETTE[k % len(PALETTE)])
    return rgb


def render(model: Any, data: Any, camera: TopCamera, rgb: NDArray[np.float64], noise: float = 0.0,
           rng: np.random.Generator | None = None) -> NDArray[np.uint8]:
    """The frame (rows, width, 3) BGR uint8 that ``camera`` sees of the state ``data``.

    ``rgb`` is each geom's colour (:func:`object_colours`); ``noise`` the standard
    deviation of the pixel noise (0..255 units). Background (no hit) is black.
    """
    mujoco = mj.load()

    if not 0 <= noise <= 64:
        raise ParamError("noise", noise, "0 <= pixel noise <= 64 (0..255 units)")
    n = camera.width * camera.rows
    vec = camera.directions()
    pnt = np.array([camera.centre[0], camera.centre[1], camera.height]) * MM
    geom = np.empty(n, dtype=np.int32)
    dist = np.empty(n)
    normal = np.empty(n * 3)
    mujoco.mj_multiRay(model, data, pnt, vec.reshape(-1), GROUPS, 1, -1, geom, dist, normal,
                       n, 1e9)
    hit = geom >= 0
    col = np.zeros((n, 3))
    nz = np.abs(normal.reshape(-1, 3)[:, 2])
    # light from the camera: facing surfaces full, steep sides darker; nearer a bit brighter
    depth = np.where(hit, dist, 0.0) * vec[:, 2] * -1.0 / MM  # mm below the camera
    ref = camera.height - camera.z_ref
    shade = (0.35 + 0.65 * nz) * np.clip(1.0 + 0.002 * (ref - depth), 0.8, 1.2)
    col[hit] = rgb[geom[hit]] * shade[hit, None]
    img = col * 255.0
    if noise > 0:
        img = img + (rng or np.random.default_rng()).normal(0.0, noise, img.shape)
    out = np.clip(np.rint(img), 0, 255).astype(np.uint8).reshape(camera.rows, camera.width, 3)
    return np.ascontiguousarray(out[..., ::-1])  # BGR
