"""Physical parameters of the object-manipulation model (documented values).

Lengths are given in mm and converted to metres only when the MuJoCo model
is built. Masses in kg, densities in kg/m³, friction coefficients unitless.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from tilenode.errors import ParamError

#: PLA density (kg/m³); the paper's objects are printed in PLA. Treated as solid.
PLA_DENSITY = 1240.0
#: Natural rubber (Linatex) density (kg/m³) for the 1.5 mm carrier sheet.
RUBBER_DENSITY = 1000.0
#: Sliding friction of PLA on the PET film that covers plates and material.
PET_FRICTION = 0.25


#: Shapes and the sizes (mm) each takes, in order.
SHAPES: dict[str, tuple[str, ...]] = {
    "cylinder": ("diameter", "length"),  # axis along y: rolls along the row
    "disk": ("diameter", "thickness"),  # axis along z: lies flat, slides
    "cube": ("edge",),
    "box": ("x", "y", "z"),
    "sphere": ("diameter",),
}
#: Allowed ranges of the user-settable object values.
SIZE_RANGE = (1.0, 400.0)  # mm
MASS_RANGE = (0.1, 5000.0)  # g
FRICTION_RANGE = (0.0, 2.0)
RESISTANCE_RANGE = (0.0, 20.0)  # rolling / torsional friction lengths, mm


@dataclass(frozen=True)
class ObjectSpec:
    """An object to manipulate, placed with its centre over tile 0's centre.

    ``shape`` is one of :data:`SHAPES`; ``size`` gives that shape's sizes (mm).
    ``density`` kg/m³ (solid body). ``friction``: sliding friction coefficient
    of the object on the PET-covered surface; ``rolling``/``torsional``:
    MuJoCo rolling and torsional friction lengths (mm; used with ``condim``
    6 / 4). The object's values define its contacts (its geom has priority).
    Build user-defined objects with :func:`make_object` (validated).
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
        if self.shape == "box":
            return self.size[0] * self.size[1] * self.size[2]
        if self.shape == "sphere":
            return math.pi / 6.0 * self.size[0] ** 3
        d, h = self.size
        return math.pi * d * d / 4.0 * h

    @property
    def mass(self) -> float:
        """Mass in kg (a solid body of ``density``)."""
        return self.density * self.volume_mm3 * 1e-9

    @property
    def rest_height(self) -> float:
        """Height of the centre above the surface it rests on (mm)."""
        if self.shape == "disk":
            return self.size[1] / 2.0
        if self.shape == "box":
            return self.size[2] / 2.0
        return self.size[0] / 2.0

    @property
    def half_width_x(self) -> float:
        """Half extent along the travel axis x (mm)."""
        return self.size[0] / 2.0


OBJECTS: dict[str, ObjectSpec] = {
    "cylinder": ObjectSpec("cylinder", "cylinder", (40.0, 170.0), rolling=0.2, torsional=1.0,
                           condim=6),
    # the cylinder's material and diameter, long enough that lying across a diagonal it
    # bridges the corner between four tiles (its ends on two plates): see docs/world.md
    "rod": ObjectSpec("rod", "cylinder", (40.0, 300.0), rolling=0.2, torsional=1.0, condim=6),
    "disk": ObjectSpec("disk", "disk", (60.0, 5.0)),
    "cube": ObjectSpec("cube", "cube", (40.0,)),
}


def _in(name: str, value: Any, lo: float, hi: float, unit: str, lo_open: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParamError(name, value, f"a number, {lo:g} {'<' if lo_open else '<='} {name} "
                         f"<= {hi:g} {unit}".rstrip())
    v = float(value)
    if not (math.isfinite(v) and (v > lo if lo_open else v >= lo) and v <= hi):
        raise ParamError(name, value, f"{lo:g} {'<' if lo_open else '<='} {name} <= {hi:g} "
                         f"{unit}".rstrip())
    return v


def make_object(base: ObjectSpec | None = None, *, name: str | None = None,
                shape: str | None = None, size: Sequence[float] | float | None = None,
                mass_g: float | None = None, density: float | None = None,
                friction: float | None = None, rolling: float | None = None,
                torsional: float | None = None) -> ObjectSpec:
    """A validated object: ``base`` (a preset, or none) with the given values changed.

    Sizes mm, ``mass_g`` g (sets the density of the solid body), ``density``
    kg/m³, ``rolling``/``torsional`` mm. Raises :class:`ParamError` naming the
    bad value and what is allowed.
    """
    if base is None and (shape is None or size is None):
        raise ParamError("shape", shape, "give a preset object, or a shape and its size",
                         "a user-defined object needs both")
    if shape is not None and shape not in SHAPES:
        raise ParamError("shape", shape, "one of " + ", ".join(SHAPES))
    shape_ = shape or (base.shape if base else "")
    if size is None:
        if base is None or base.shape != shape_:
            raise ParamError("size", None, f"{shape_} sizes (mm): " + ", ".join(SHAPES[shape_]))
        sizes = base.size
    else:
        raw = (size,) if isinstance(size, (int, float)) else tuple(size)
        want = SHAPES[shape_]
        if len(raw) != len(want):
            raise ParamError("size", list(raw), f"{len(want)} value(s) in mm for a {shape_}: "
                             + ", ".join(want))
        sizes = tuple(_in("size", v, *SIZE_RANGE, "mm") for v in raw)
    if mass_g is not None and density is not None:
        raise ParamError("mass_g", mass_g, "mass_g or density, not both")
    b = base or ObjectSpec("object", shape_, sizes)
    probe = dataclasses.replace(b, shape=shape_, size=sizes, density=1.0)
    dens = b.density
    if density is not None:
        dens = _in("density", density, 1.0, 25000.0, "kg/m³")
    if mass_g is not None:
        dens = _in("mass_g", mass_g, *MASS_RANGE, "g") * 1e-3 / probe.mass
    fr = b.friction if friction is None else _in("friction", friction, *FRICTION_RANGE, "",
                                                  lo_open=True)
    roll = b.rolling if rolling is None else _in("rolling", rolling, *RESISTANCE_RANGE, "mm")
    tors = b.torsional if torsional is None else _in("torsional", torsional,
                                                     *RESISTANCE_RANGE, "mm")
    condim = 6 if roll > 0 else 4 if tors > 0 else 3
    label = name or (base.name if base is not None else shape_)
    return ObjectSpec(label, shape_, sizes, dens, fr, roll, tors, condim)


#: Keys of an object TOML file → :func:`make_object` arguments.
TOML_KEYS = {"name": "name", "preset": "preset", "shape": "shape", "size_mm": "size",
             "mass_g": "mass_g", "density_kg_m3": "density", "friction": "friction",
             "rolling_mm": "rolling", "torsional_mm": "torsional"}


def load_object(path: str) -> ObjectSpec:
    """An object from a small TOML file (keys: :data:`TOML_KEYS`), validated.

    Example::

        name = "bottle"
        shape = "cylinder"
        size_mm = [60, 150]
        mass_g = 120
        friction = 0.3
        rolling_mm = 0.2
    """
    import tomllib

    try:
        with open(path, "rb") as fh:
            doc = tomllib.load(fh)
    except OSError as e:
        raise ParamError("object", path, "a readable TOML file", str(e)) from e
    except tomllib.TOMLDecodeError as e:
        raise ParamError("object", path, "a valid TOML file", str(e)) from e
    for key in doc:
        if key not in TOML_KEYS:
            raise ParamError(key, doc[key], "object file keys: " + " ".join(TOML_KEYS))
    kw = {TOML_KEYS[k]: v for k, v in doc.items()}
    base = get_object(kw.pop("preset")) if "preset" in kw else None
    if "name" in kw and not isinstance(kw["name"], str):
        raise ParamError("name", kw["name"], "a string")
    if "shape" in kw and not isinstance(kw["shape"], str):
        raise ParamError("shape", kw["shape"], "one of " + ", ".join(SHAPES))
    kw.setdefault("name", os.path.splitext(os.path.basename(path))[0])
    return make_object(base, **kw)


def get_object(name: str | ObjectSpec) -> ObjectSpec:
    """An object: a preset name, a ``.toml`` file, or an :class:`ObjectSpec` (returned as is).

    Raises :class:`ParamError` for unknown names.
    """
    if isinstance(name, ObjectSpec):
        return name
    if isinstance(name, str) and name.endswith(".toml"):
        return load_object(name)
    if name not in OBJECTS:
        raise ParamError("object", name, "one of " + ", ".join(OBJECTS) + " or a FILE.toml")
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
