"""platvib: vibration analysis of mobile manipulators.

The public API is imported lazily so that ``import platvib`` (and the command
line) stays fast: Pinocchio, python-control and matplotlib are loaded only by the
functions that need them.
"""

from __future__ import annotations

from platvib.errors import PlatvibError

__version__ = "0.1.0"

__all__ = ["PlatvibError", "__version__", "load_model", "linearize", "modes", "frf"]


def __getattr__(name: str):  # PEP 562 lazy attributes
    if name == "load_model":
        from platvib.model.spec import load_model

        return load_model
    if name == "linearize":
        from platvib.analysis.linear import linearize

        return linearize
    if name == "modes":
        from platvib.analysis.modes import modes

        return modes
    if name == "frf":
        from platvib.analysis.frf import frf

        return frf
    raise AttributeError(f"module 'platvib' has no attribute {name!r}")
