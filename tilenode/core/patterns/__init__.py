"""Movement patterns: pure functions of array time t (s) and phase index k.

Two kinds, each with :meth:`pose` ``(t, k) -> Pose`` on plain floats (the agents' tick)
and :meth:`poses` on numpy arrays (batch analysis), both returning canonical poses
(see :mod:`tilenode.core.kinematics`, "Pose convention"):

* ``sine`` (:class:`SinePattern`, the paper's sinusoidal pattern): a signed tilt along
  the travel axis Δ, ``φ_max · sin(2π f_s t + ph_s + k·P_s)``, and a height
  ``r0 + h_max · sin(2π f_h t + ph_h + k·P_h)``. A negative tilt slopes the plate
  towards Δ + π: its canonical pose is ``(Δ + π, |φ|, r)``.
* ``states`` (:class:`StatesPattern`, the paper's 6-state cycle, Table II), each state
  change interpolated at bounded rates, with a vibration on r.

The phase index of a tile at grid index (i, j) is its step count along the travel axis:
``k = i·cos Δ + j·sin Δ`` (i for Δ = 0, j for Δ = π/2, −i for Δ = π; fractional for
diagonal Δ). :func:`merge` validates partial updates, :class:`Versioned` carries a
pattern's version and the array time it applies from.
"""

from tilenode.core.patterns.base import (
    MAX_PERIOD,
    THETA_MAX,
    TWO_PI,
    Spec,
    common_period,
    phase_index,
)
from tilenode.core.patterns.sine import SinePattern
from tilenode.core.patterns.states import STATE_TABLE, StatesPattern
from tilenode.core.patterns.versioned import (
    KINDS,
    PAPER_PHI_CAP,
    PLANNED,
    PRESETS,
    Pattern,
    Versioned,
    check_consistent,
    from_dict,
    merge,
    to_dict,
    with_fields,
)

__all__ = [
    "KINDS", "MAX_PERIOD", "PAPER_PHI_CAP", "PLANNED", "PRESETS", "STATE_TABLE", "THETA_MAX",
    "TWO_PI", "Pattern", "SinePattern", "Spec", "StatesPattern", "Versioned",
    "check_consistent", "common_period", "from_dict", "merge", "phase_index", "to_dict",
    "with_fields",
]
