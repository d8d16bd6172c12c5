"""Pattern kinds, presets, validated partial updates and versions in force.

:func:`merge` applies a partial update (``dms/pattern/set``) and validates it;
:class:`Versioned` is a pattern with its version number and the array time it applies
from (``dms/pattern``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, TypeVar, cast

from tilenode.core.patterns.sine import SinePattern
from tilenode.core.patterns.states import StatesPattern
from tilenode.errors import ParamError

Pattern = SinePattern | StatesPattern
P = TypeVar("P", bound=Pattern)
KINDS: dict[str, type[SinePattern] | type[StatesPattern]] = {
    "sine": SinePattern,
    "states": StatesPattern,
}

#: Presets. A and B have no φ_max: it comes from the planner for the array's
#: geometry (see :mod:`tilenode.analysis.planner`); :data:`PLANNED` marks that.
PLANNED = "planned"
#: A's height runs in anti-phase with each tile's own signed tilt (``ph_h`` = π): a tile is
#: highest as it tilts away from the tile it hands over to, so the taut strip slopes
#: forward, as the paper's text describes; ``A-literal`` is its pose equation read
#: literally (``ph_h`` = 0). The reasoning and the α numbers: docs/objects.md.
PRESETS: dict[str, dict[str, Any]] = {
    "A": {"kind": "sine", "f_s": 0.25, "f_h": 0.25, "p_s": math.pi / 2, "p_h": math.pi / 2,
          "ph_h": math.pi, "h_max": 15.0, "r0": 70.0, "phi_max": PLANNED},
    "A-literal": {"kind": "sine", "f_s": 0.25, "f_h": 0.25, "p_s": math.pi / 2,
                  "p_h": math.pi / 2, "h_max": 15.0, "r0": 70.0, "phi_max": PLANNED},
    "B": {"kind": "sine", "f_s": 0.25, "f_h": 0.5, "p_s": math.pi / 2, "p_h": 0.0,
          "h_max": 15.0, "r0": 70.0, "phi_max": PLANNED},
    # The paper's Table III rows (L:D in mm).
    "S100_240": {"kind": "states", "phi_f": 5 * math.pi / 36, "phi_b": math.pi / 12,
                 "r_h": 70.0, "r_l": 40.0},
    "S150_280": {"kind": "states", "phi_f": math.pi / 6, "phi_b": math.pi / 12,
                 "r_h": 80.0, "r_l": 40.0},
    "S200_320": {"kind": "states", "phi_f": 5 * math.pi / 36, "phi_b": math.pi / 12,
                 "r_h": 85.0, "r_l": 40.0},
}
#: The paper caps the tilt of A and B at this (rad), slack allowance included.
PAPER_PHI_CAP = 5 * math.pi / 36


def with_fields(pattern: P, **changes: Any) -> P:
    """``pattern`` with ``changes`` to its fields, unchecked: the analysis sweeps set them to
    numpy arrays (one pattern, many values); :func:`merge` checks an operator's update."""
    return cast(P, dataclasses.replace(cast(Any, pattern), **changes))


def to_dict(pattern: Pattern) -> dict[str, Any]:
    """Plain-data form: ``kind`` plus every parameter."""
    d: dict[str, Any] = {"kind": pattern.kind}
    d.update(dataclasses.asdict(pattern))
    return d


def from_dict(params: dict[str, Any]) -> Pattern:
    """Build and validate a pattern from a complete parameter map (``kind`` + fields)."""
    return merge(None, params)


def merge(current: Pattern | None, update: Any, planned_phi: float | None = None) -> Pattern:
    """Apply a partial update to ``current`` and validate the result.

    ``update`` is a map of parameter names to numbers, optionally with
    ``"preset"`` (a name from :data:`PRESETS`, applied first) and ``"kind"``
    (``"sine"`` or ``"states"``; switching kind starts from that kind's
    defaults). ``planned_phi`` (rad) fills presets whose φ_max is planned;
    without it such presets keep the current or default φ_max.
    Raises :class:`ParamError` naming the first bad field; ``current`` is
    never modified.
    """
    if not isinstance(update, dict):
        raise ParamError("payload", type(update).__name__, "a map of parameter names to values")
    upd = dict(update)
    for key in upd:
        if not isinstance(key, str):
            raise ParamError("key", key, "parameter names are strings")
    base: dict[str, Any] = {} if current is None else to_dict(current)
    if "preset" in upd:
        name = upd.pop("preset")
        if not isinstance(name, str) or name not in PRESETS:
            raise ParamError("preset", name, "one of " + ", ".join(sorted(PRESETS)))
        preset = dict(PRESETS[name])
        if preset.get("phi_max") == PLANNED:
            if planned_phi is None:
                preset.pop("phi_max")
            else:
                preset["phi_max"] = planned_phi
        if base.get("kind") != preset["kind"]:
            base = {}
        base.update(preset)
    kind = upd.pop("kind", base.get("kind", "sine"))
    if not isinstance(kind, str) or kind not in KINDS:
        raise ParamError("kind", kind, "one of " + ", ".join(KINDS))
    cls = KINDS[kind]
    if base.get("kind") != kind:
        base = {}
    base.pop("kind", None)
    for name in upd:
        if name not in cls.SPECS:
            other = [k for k, c in KINDS.items() if name in c.SPECS]
            hint = f"it belongs to kind {other[0]!r}" if other else "unknown parameter"
            raise ParamError(name, upd[name], f"{kind} parameters: {' '.join(cls.SPECS)}", hint)
    base.update(upd)
    values = {name: spec.check(name, base[name])
              for name, spec in cls.SPECS.items() if name in base}
    pattern = cls(**values)
    check_consistent(pattern)
    return pattern


def check_consistent(pattern: Pattern) -> None:
    """Checks that involve several parameters. Raises :class:`ParamError`."""
    if isinstance(pattern, SinePattern):
        if pattern.h_max >= pattern.r0:
            raise ParamError("h_max", pattern.h_max, f"h_max < r0 = {pattern.r0:g} mm")
    else:
        move = pattern.move_time()
        if move > pattern.t_s:
            raise ParamError(
                "t_s", pattern.t_s, f"t_s >= {move:.3g} s",
                "a state change at rate_phi/rate_r takes longer than one state",
            )
        if pattern.vib_a >= min(pattern.r_h, pattern.r_l):
            raise ParamError("vib_a", pattern.vib_a, "vib_a < min(r_h, r_l) mm")


@dataclass(frozen=True)
class Versioned:
    """A pattern in force from array time ``apply_at`` (s), with its version number."""

    version: int
    apply_at: float
    pattern: Pattern = field(default_factory=SinePattern)

    def to_dict(self) -> dict[str, Any]:
        d = to_dict(self.pattern)
        d.update(version=self.version, apply_at=self.apply_at)
        return d

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Versioned:
        """Parse a ``<prefix>/pattern`` message (``epoch`` and other envelope keys ignored)."""
        version, apply_at = data.get("version"), data.get("apply_at")
        if isinstance(version, bool) or not isinstance(version, int) or not \
                0 <= version < 2**63 or isinstance(
                apply_at, bool) or not isinstance(apply_at, (int, float)) or not math.isfinite(
                _float(apply_at)):
            raise ParamError("pattern", {k: data.get(k) for k in ("version", "apply_at")},
                             "an int version in 0..2^63-1 and a finite apply_at in s")
        params = {k: v for k, v in data.items() if k not in _ENVELOPE}
        return cls(version, float(apply_at), from_dict(params))


#: Keys of a pattern message that are not pattern parameters.
_ENVELOPE = ("version", "apply_at", "epoch")


def _float(x: int | float) -> float:
    """float(x), or inf for an int beyond the float range."""
    try:
        return float(x)
    except OverflowError:
        return math.inf
