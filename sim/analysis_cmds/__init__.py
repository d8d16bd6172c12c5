"""The ``sim`` analysis subcommands: workspace, alpha-map, lmin, plan.

Each module exposes ``register(subparsers)``; :mod:`sim.cmd_analysis`
registers them all. Computation lives in :mod:`tilenode.analysis` and
:mod:`sim.analysis_cmds.sweep`; figures in :mod:`sim.plots`.
"""
