"""Operator tooling: record/replay (MCAP), export, 3D view, plots, echo/hz.

Modules: :mod:`.schemas` (JSON schemas per key kind), :mod:`.recording`
(MCAP writer and reader), :mod:`.recorder` (live Zenoh → MCAP),
:mod:`.replay`, :mod:`.export`, :mod:`.scene` (pure 3D geometry of an
array), :mod:`.render` (matplotlib), :mod:`.plots`, :mod:`.topics` (echo,
hz), :mod:`.progress`.
"""
