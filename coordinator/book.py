"""The coordinator's pure core: validate a pattern update and version it.

No I/O, no clocks: the service passes the array time in.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Any

from tilenode.analysis import planner as analysis
from tilenode.core.arrayspec import ArraySpec
from tilenode.core.geometry import DEFAULT_GEOMETRY, TileGeometry
from tilenode.core.patterns import (
    PAPER_PHI_CAP,
    PLANNED,
    PRESETS,
    TWO_PI,
    Pattern,
    SinePattern,
    StatesPattern,
    Versioned,
    merge,
)
from tilenode.errors import InfeasibleError, ParamError
from tilenode.wire import codec


class PatternBook:
    """The active pattern and the rules for changing it.

    A change applies ``lead`` s (array time) after its put arrived, so a user sees it take
    effect a fixed delay after asking; if validation took so long that fewer than
    ``min_lead`` s would be left for every tile to receive it, it applies ``min_lead`` s
    after validation ends instead.

    Presets A and B get the largest φ_max that keeps ``margin`` mm of α below the limit
    (:data:`~tilenode.analysis.planner.DEFAULT_MARGIN`; 0: exactly to the limit); an
    explicit φ_max is accepted up to the limit + tolerance, as any other value.
    """

    def __init__(self, array: ArraySpec, geometry: TileGeometry = DEFAULT_GEOMETRY,
                 lead: float = 0.09, rows_hint: int = 3, min_lead: float = 0.05,
                 margin: float = analysis.DEFAULT_MARGIN) -> None:
        if isinstance(margin, bool) or not isinstance(margin, (int, float)) or not (
                0.0 <= margin <= 100.0):
            raise ParamError("margin", margin, "0 <= margin <= 100 mm")
        self.array = array
        self.geometry = geometry
        self.margin = float(margin)
        self.lead = lead
        self.min_lead = min(min_lead, lead)
        self.rows_hint = rows_hint
        self.active: Versioned | None = None
        self._planned: dict[tuple[str, float], float] = {}
        self._links: dict[float, tuple[analysis.Link, ...]] = {}

    def links(self, delta: float) -> tuple[analysis.Link, ...]:
        """Links to validate: the array's, or a row of ``rows_hint`` tiles along Δ (cached
        per Δ: the array does not change)."""
        if delta in self._links:
            return self._links[delta]
        links = self.array.links(delta) if self.array.tiles else []
        if not links:
            links = analysis.chain_links(self.array.spacing, self.rows_hint, delta,
                                         self.array.material)
        # links with the same phase indices, offset and material need the same L_min
        unique: dict[tuple, analysis.Link] = {}
        for ln in links:
            unique.setdefault((ln.k_a, ln.k_b, ln.offset, ln.material), ln)
        if len(self._links) >= 64:
            self._links.clear()
        self._links[delta] = tuple(unique.values())
        return self._links[delta]

    def planned_phi(self, preset: str, delta: float = 0.0) -> float:
        """φ_max (rad) the planner allows for preset A/B on this array, ``margin`` mm of α
        below the limit (cached)."""
        key = (preset, delta)
        if key not in self._planned:
            base = merge(None, {"preset": preset, "delta": delta})
            res = analysis.plan(base, self.links(delta), "phi_max", 0.0, PAPER_PHI_CAP,
                                self.geometry, self.array.tolerance, margin=self.margin)
            self._planned[key] = res.value
        return self._planned[key]

    def propose(self, update: Any, now: float | Callable[[], float],
                received: float | None = None) -> Versioned:
        """Validate ``update`` against the active pattern; return the next version.

        ``now`` is the array time (s), or a function giving it, read after the
        validation; ``received`` the array time the update arrived (default: ``now``
        before validating). ``apply_at`` is ``lead`` s after ``received``, and at least
        ``min_lead`` s after the answer is ready.

        Raises :class:`ParamError` (or :class:`InfeasibleError`) and leaves the
        active pattern unchanged.
        """
        def time_now() -> float:
            return now() if callable(now) else now

        if received is None:
            received = time_now()
        current = self.active.pattern if self.active else None
        planned = None
        if isinstance(update, dict) and isinstance(update.get("preset"), str) and \
                PRESETS.get(update["preset"], {}).get("phi_max") == PLANNED and \
                "phi_max" not in update:
            delta = update.get("delta", 0.0)
            if codec.finite(delta):
                planned = self.planned_phi(update["preset"], float(delta))
        pattern = merge(current, update, planned_phi=planned)
        self.check_feasible(pattern)
        apply_at = max(received + self.lead, time_now() + self.min_lead)
        if self.active is not None and isinstance(update, dict):
            pattern = _phase_continuous(self.active.pattern, pattern, apply_at, update)
        version = (self.active.version if self.active else 0) + 1
        return Versioned(version, apply_at, pattern)

    def commit(self, v: Versioned) -> None:
        self.active = v

    def check_feasible(self, pattern: Pattern) -> None:
        """Raise InfeasibleError unless every pose is reachable and L_min ≤ L on every link."""
        links = self.links(float(pattern.delta))
        ok, res = analysis.feasible(pattern, links, self.geometry, self.array.tolerance)
        if bool(ok):
            return
        excess = [float(lm - ln.material) for lm, ln in zip(res.lmin, links, strict=True)]
        worst = max(range(len(links)), key=lambda i: excess[i])
        field = "phi_max" if isinstance(pattern, SinePattern) else "phi_f"
        best = self._best(pattern, links, field)
        ln = links[worst]
        if not bool(res.reachable.all()):
            raise InfeasibleError(
                field, getattr(pattern, field),
                f"every pose reachable (largest feasible {field} = "
                f"{'none' if best is None else f'{best:.4f}'} rad)",
                "the cycle leaves the tile workspace", link=ln.name,
                lmin=float(res.lmin[worst]), material=ln.material, best=best)
        raise InfeasibleError(
            field, getattr(pattern, field),
            f"L_min <= L on every link (largest feasible {field} = "
            f"{'none' if best is None else f'{best:.4f}'} rad)",
            f"link {ln.name} needs L >= {res.lmin[worst]:.1f} mm, has {ln.material:g} mm",
            link=ln.name, lmin=float(res.lmin[worst]), material=ln.material, best=best,
        )

    def _best(self, pattern: Pattern, links: Sequence[analysis.Link], field: str) -> float | None:
        try:
            return analysis.plan(pattern, links, field, 0.0, float(getattr(pattern, field)),
                                 self.geometry, self.array.tolerance).value
        except ParamError:
            return None


def _phase_continuous(old: Pattern, new: Pattern, at: float, update: dict[str, Any]) -> Pattern:
    """Choose ph_s/ph_h so a frequency change keeps the oscillation phase at ``at``."""
    if not (isinstance(old, SinePattern) and isinstance(new, SinePattern)):
        return new
    changes = {}
    if "ph_s" not in update and new.f_s != old.f_s:
        phase = TWO_PI * old.f_s * at + old.ph_s
        changes["ph_s"] = math.remainder(phase - TWO_PI * new.f_s * at, TWO_PI)
    if "ph_h" not in update and new.f_h != old.f_h:
        phase = TWO_PI * old.f_h * at + old.ph_h
        changes["ph_h"] = math.remainder(phase - TWO_PI * new.f_h * at, TWO_PI)
    return dataclasses.replace(new, **changes) if changes else new


__all__ = ["PatternBook", "StatesPattern"]
