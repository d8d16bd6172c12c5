"""Frames in, :class:`~tilenode.wire.objects.ObjectPose` messages out.

Per frame and object: the HSV blob (:mod:`sim.tracking.colour`), its centroid through the
calibration to (x, y) mm in the array frame, the velocity from successive positions
(:class:`~sim.tracking.velocity.Velocity`), a yaw from the blob's long axis, and ``over``
by the world's own rule (:func:`sim.world.tracking.over`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from sim.tracking.calibration import Calibration
from sim.tracking.colour import Blob, TrackedObject, find, hsv
from sim.tracking.velocity import Velocity
from sim.world.tracking import pose_message
from tilenode.errors import ParamError
from tilenode.wire.objects import ObjectPose


@dataclass(frozen=True)
class ArrayGeometry:
    """What ``over`` needs: rows × cols tiles at spacing D (mm), plate edge E_w (mm)."""

    rows: int
    cols: int
    spacing: float
    edge: float


@dataclass
class Observation:
    """One frame's result: the poses found, and for each object not found why."""

    t: float
    poses: list[ObjectPose] = field(default_factory=list)
    missing: dict[str, str] = field(default_factory=dict)


class Tracker:
    """Tracks ``objects`` in frames of a camera with ``calibration`` over ``geometry``.

    ``min_area`` px is the smallest blob taken for an object; ``window`` s the velocity
    fit's span.
    """

    def __init__(self, calibration: Calibration, objects: list[TrackedObject],
                 geometry: ArrayGeometry, min_area: float = 20.0, window: float = 0.15) -> None:
        if not objects:
            raise ParamError("object", [], "at least one NAME:H,S,V-H,S,V")
        names = [o.name for o in objects]
        if len(set(names)) != len(names):
            raise ParamError("object", names, "each name once")
        if not 1 <= min_area <= 1e6:
            raise ParamError("min-area", min_area, "1 <= min area <= 1e6 px")
        self.calibration = calibration
        self.objects = list(objects)
        self.geometry = geometry
        self.min_area = min_area
        self._vel = {o.name: Velocity(window) for o in objects}

    def observe(self, frame: NDArray[np.uint8], t: float) -> Observation:
        """Poses of the objects seen in ``frame`` (BGR) taken at array time ``t`` s."""
        image = hsv(frame)
        out = Observation(t)
        cal, g = self.calibration, self.geometry
        for obj in self.objects:
            blob, pixels = find(image, obj, self.min_area)
            if blob is None:
                self._vel[obj.name].reset()
                out.missing[obj.name] = (
                    f"no blob of {self.min_area:g} px or more in HSV "
                    f"{','.join(map(str, obj.low))}-{','.join(map(str, obj.high))} "
                    f"({pixels:.0f} px in range)")
                continue
            x, y = cal.to_array(blob.u, blob.v, obj.z)
            z = cal.z if obj.z is None else obj.z
            vx, vy = self._vel[obj.name].update(t, x, y)
            quat = self._quat(blob, obj.z)
            out.poses.append(pose_message(obj.name, t, (x, y, z), quat, (vx, vy, 0.0),
                                          g.rows, g.cols, g.spacing, g.edge))
        return out

    def _quat(self, blob: Blob, z: float | None) -> tuple[float, float, float, float]:
        """The yaw about z that lays the body's y axis along the blob's long axis (a
        cylinder's axis), folded to (−90°, 90°]; identity for a round blob."""
        if blob.axis is None:
            return (1.0, 0.0, 0.0, 0.0)
        # the axis's direction in the array frame: map a point 10 px along it
        du, dv = 10 * math.cos(blob.axis), -10 * math.sin(blob.axis)
        x0, y0 = self.calibration.to_array(blob.u, blob.v, z)
        x1, y1 = self.calibration.to_array(blob.u + du, blob.v + dv, z)
        yaw = math.atan2(y1 - y0, x1 - x0) - math.pi / 2
        yaw = (yaw + math.pi / 2) % math.pi - math.pi / 2  # the axis has no sign
        return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
