"""Object-manipulation simulation (MuJoCo) and the trial protocol.

* :mod:`sim.objects.specs` — objects, materials and simulation settings.
* :mod:`sim.objects.drive` — pattern → plate joint targets, strip shape (pure).
* :mod:`sim.objects.model` — the MJCF model.
* :mod:`sim.objects.physics` — stepping and recording (needs ``mujoco``).
* :mod:`sim.objects.rules` — success, invalid-cell and consecutive-success rules (pure).
* :mod:`sim.objects.runner` / :mod:`sim.objects.grid` — one trial / the grid.
* :mod:`sim.objects.plots` — figures.
"""
