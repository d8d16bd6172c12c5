"""Physical parameters of the object-manipulation model (documented values).

Lengths are given in mm and converted to metres only when the MuJoCo model
is built. Masses in kg, densities in kg/m³, friction coefficients unitless.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tilenode.errors import ParamError

#: PLA density (kg/m³); the paper's objects are printed in PLA. Treated as solid.
PLA_DENSITY = 1240.0
#: Natural rubber (Linatex) density (kg/m³) for the 1.5 mm carrier sheet.
RUBBER_DENSITY = 1000.0
#: Sliding friction of PLA on the PET film that covers plates and material.
PET_FRICTION = 0.25


@dataclass(frozen=True)
class ObjectSpec:
    """An object to manipulate. ``shape``: cylinder (axis along y), disk (axis z), cube.

    ``size`` = (diameter, length) mm for cylinder/disk, (edge,) mm for the cube.
    ``rolling``/``torsional``: MuJoCo rolling and torsional friction lengths
    (mm; used with ``condim`` 6 / 4): the rolling resistance of PLA on the
    PET-covered rubber sheet.
    """

    name: str
    shape: str
    size: tuple[float, ...]
    density: float = PLA_DENSITY
    friction: float = PET_FRICTION
    rolling: float = 0.0
    torsional: float = 0.0
    condim: int = 3

    @property
    def volume_mm3(self) -> float:
        """Volume in mm³."""
        if self.shape == "cube":
            return self.size[0] ** 3
        d, h = self.size
        return math.pi * d * d / 4.0 * h

    @property
    def mass(self) -> float:
        """Mass in kg (solid PLA)."""
        return self.density * self.volume_mm3 * 1e-9

    @property
    def rest_height(self) -> float:
        """Height of the centre above the surface it rests on (mm)."""
        if self.shape == "cylinder":
            return self.size[0] / 2.0
        if self.shape == "disk":
            return self.size[1] / 2.0
        return self.size[0] / 2.0

    @property
    def half_width_x(self) -> float:
        """Half extent along the travel axis x (mm)."""
        return self.size[0] / 2.0


OBJECTS: dict[str, ObjectSpec] = {
    "cylinder": ObjectSpec("cylinder", "cylinder", (40.0, 170.0), rolling=0.2, torsional=1.0,
                           condim=6),
    "disk": ObjectSpec("disk", "disk", (60.0, 5.0)),
    "cube": ObjectSpec("cube", "cube", (40.0,)),
}


def get_object(name: str) -> ObjectSpec:
    """Look an object up by name; raises :class:`ParamError` for unknown names."""
    if name not in OBJECTS:
        raise ParamError("object", name, "one of " + ", ".join(OBJECTS))
    return OBJECTS[name]


@dataclass(frozen=True)
class WorldSpec:
    """Array and simulation settings (mm, s, kg).

    ``plate_thickness``/``strip_thickness`` are the *collision* thicknesses:
    thicker than the real parts (PLA plate, 1.5 mm rubber) so that thin
    contacts cannot tunnel; the top surfaces are at the true position.

    Tiles: each plate joint follows the pattern with feed-forward plus a
    force-limited PD servo (``tile_kp`` N/m, ``tile_force`` N on x and z;
    ``tile_kp_rot`` N·m/rad, ``tile_torque`` N·m on the tilt), critically
    damped on the reflected inertia ``plate_mass`` kg / ``plate_inertia``
    kg·m². This is the tile's compliance and stall: where a pattern asks for
    α > L, the inextensible strip holds the plates back instead of stretching.
    """

    n_tiles: int = 3
    plate_edge: float = 150.0
    plate_thickness: float = 10.0
    plate_mass: float = 20.0
    plate_inertia: float = 1.0
    tile_kp: float = 2.0e4
    tile_force: float = 30.0
    tile_kp_rot: float = 500.0
    tile_torque: float = 3.0
    strip_thickness: float = 10.0
    strip_real_thickness: float = 1.5
    strip_segment: float = 10.0
    strip_damping: float = 2e-4
    strip_density: float = RUBBER_DENSITY
    friction: float = PET_FRICTION
    timestep: float = 0.002
    settle: float = 0.5
    record_rate: float = 50.0

    def segments(self, material: float) -> int:
        """Number of links (even, ≥ 2) for a strip of length ``material`` mm."""
        if material <= 0:
            return 0
        n = math.ceil(material / self.strip_segment)
        return max(2, n + (n % 2))


DEFAULT_WORLD = WorldSpec()
