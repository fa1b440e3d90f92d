"""Linear analysis of a model: the linear model, modes, frequency responses, excitation, batches.

Imports from :mod:`platvib.model` only (never from apps, plot or cli).
"""

__all__: list[str] = []
