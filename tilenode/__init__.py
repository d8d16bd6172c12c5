"""tilenode: one tile of a soft, interconnected origami tile array.

Public modules: :mod:`tilenode.kinematics` (forward/inverse kinematics, α),
:mod:`tilenode.patterns` (movement patterns), :mod:`tilenode.analysis`
(workspaces, L_min, planner), :mod:`tilenode.backends` (actuator backends).
"""

__version__ = "0.1.0"
