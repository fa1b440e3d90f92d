"""Applications built on the analysis: sweeps, isolator design, simulation, estimation.

Imports from :mod:`platvib.model` and :mod:`platvib.analysis` (never from plot or cli).
"""

__all__: list[str] = []
