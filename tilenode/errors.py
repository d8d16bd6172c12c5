"""The project's small error tree.

Every error derives from :class:`TileError` and from the matching builtin, so
callers may catch either. Errors carry the fields a user needs to fix the
problem (the parameter, its value, what is allowed) and format them into one
readable line.
"""

from __future__ import annotations

from typing import Any


class TileError(Exception):
    """Base of every error raised by tilenode, coordinator and sim."""


class ParamError(TileError, ValueError):
    """A parameter has a wrong type or a value outside its allowed range.

    Attributes:
        field: parameter name as the user typed it (e.g. ``"f_s"``).
        value: the offending value.
        allowed: human-readable allowed range or set (e.g. ``"0 < f_s <= 5 Hz"``).
        reason: optional extra explanation.
    """

    def __init__(self, field: str, value: Any, allowed: str, reason: str = "") -> None:
        self.field = field
        self.value = value
        self.allowed = allowed
        self.reason = reason
        shown = repr(value)
        shown = shown if len(shown) <= 200 else shown[:200] + "…"  # never echo a huge payload
        name = str(field)[:100] or "''"  # an empty key in a payload is still named
        msg = f"{name}={shown} is not allowed: {allowed}"
        if reason:
            msg += f" ({reason})"
        super().__init__(msg)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form for publishing on an error key."""
        return {
            "field": self.field,
            "value": _plain(self.value),
            "allowed": self.allowed,
            "reason": self.reason,
            "message": str(self),
        }


class InfeasibleError(ParamError):
    """A pattern that is valid on its own but cannot run on this array.

    Attributes (besides :class:`ParamError`'s):
        link: the worst link, e.g. ``"(0,0)-(1,0)"``, or ``""``.
        lmin: the material length (mm) the pattern would need on that link.
        material: the material length (mm) the link has.
        best: the largest feasible value of ``field`` (``None`` if none exists).
    """

    def __init__(
        self,
        field: str,
        value: Any,
        allowed: str,
        reason: str = "",
        *,
        link: str = "",
        lmin: float | None = None,
        material: float | None = None,
        best: float | None = None,
    ) -> None:
        self.link = link
        self.lmin = lmin
        self.material = material
        self.best = best
        super().__init__(field, value, allowed, reason)

    def to_dict(self) -> dict[str, Any]:
        d = super().to_dict()
        d.update(link=self.link, lmin=self.lmin, material=self.material, best=self.best)
        return d


class UnreachableError(TileError, ValueError):
    """A pose is outside the tile's workspace (no leg solution within limits)."""


class BackendError(TileError, OSError):
    """A backend lost its device or failed an I/O operation."""


def _plain(value: Any) -> Any:
    if isinstance(value, int) and not isinstance(value, bool) and not -2**63 <= value < 2**64:
        return repr(value)  # beyond what msgpack can encode
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value if not isinstance(value, str) or len(value) <= 200 else value[:200] + "…"
    text = repr(value)
    return text if len(text) <= 200 else text[:200] + "…"
