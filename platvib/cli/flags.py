"""The one map from the library's parameter names to the command line's flags.

The library (``platvib.model``, ``analysis``, ``apps``) names what is wrong in the words of its
Python API: ``frequency_grid(0, 1)`` raises ``fmin_hz/fmax_hz: need 0 < fmin_hz < fmax_hz``.
The command line says the same in its own words (``--fmin/--fmax: need 0 < --fmin < --fmax``):
:func:`to_flags` rewrites a message once, where :mod:`platvib.cli.main` prints it.

The rewrite, for each parameter of :data:`PARAMETER_FLAGS`:

- an error's ``field`` made of parameters (``"fmin_hz/fmax_hz"``) becomes the flags;
- in a message, ``name=True`` becomes ``--flag``, ``name='text'`` becomes ``--flag text`` and
  ``name=`` becomes ``--flag=``; a bare name with an underscore (``max_sag``) becomes the flag.
  A bare one-word name (``speed``, ``method``) is left alone: it is also an English word.

Adding a flag whose library parameter has another name: one line in :data:`PARAMETER_FLAGS`.
"""

from __future__ import annotations

import re

from platvib.errors import DataError, PlatvibError
from platvib.textsafe import terminal

__all__ = ["PARAMETER_FLAGS", "error_line", "field_flags", "to_flags"]

#: Library parameter (or attribute) name -> the flag of the command line that sets it.
PARAMETER_FLAGS: dict[str, str] = {
    # frequency grids and bands
    "fmin_hz": "--fmin",
    "fmax_hz": "--fmax",
    "band_hz": "--fmin/--fmax",
    "points": "--points",
    # ground input and floor spectrum
    "input": "--input",
    "speed": "--speed",
    "iso_class": "--iso-class",
    "road_class": "--iso-class",
    "track_coherence": "--track-coherence",
    "floor": "--floor",
    # sweeps
    "fields": "--fields",
    "grid": "--grid",
    "samples": "--samples",
    "seed": "--seed",
    "sobol": "--sobol",
    "joints": "--joints",
    "force": "--allow-large",
    "chunk_size": "--chunk",
    "workers": "--workers",
    "scheduler": "--scheduler",
    "out": "--out",
    "resume": "--resume",
    "configurations": "--configs",
    "move": "--move",
    # isolator design
    "k_min": "--k-min",
    "k_max": "--k-max",
    "zeta_min": "--zeta-min",
    "zeta_max": "--zeta-max",
    "max_sag": "--max-sag",
    "isolator_mass": "--isolator-mass",
    "tyre_stiffness": "--tyre",
    "tyre_damping": "--tyre-damping",
    "objective": "--objective",
    "mounts": "--mounts",
    # identification
    "candidates": "--candidates",
    "n_modes": "--modes",
    "n_poses": "--design",
    "rel_noise": "--noise",
    "kinds": "--params",
    # control
    "controller": "--controller",
    "schedule": "--schedule",
    "discrete": "--discrete",
    "force_rms": "--force-limit",
    "skyhook_damping": "--skyhook-damping",
    "weights": "--weight",
    "weights.force": "--weight",
    "weights.stroke": "--stroke-weight",
    "weights.objective": "--objective",
    "duration_s": "--simulate",
    # platform moves (platvib move)
    "distance": "--distance",
    "vmax": "--vmax",
    "amax": "--amax",
    "jerk": "--jerk",
    "profile": "--profile",
    "bump": "--bump",
    "road": "--road",
    "shaper": "--shaper",
    "robustness": "--robustness",
    "tolerance": "--tolerance",
    "simulate": "--simulate",
    # file outputs, feasibility, modal analysis
    "csv": "--csv",
    "feasible": "--feasible",
    "inputs": "--inputs",
    "sensors": "--sensors",
    # estimation
    "method": "--method",
    "hold": "--hold",
}

_NAMES = "|".join(re.escape(n) for n in sorted(PARAMETER_FLAGS, key=len, reverse=True))
# a name not glued to a longer identifier, a dotted path or a flag
_BOUND = r"(?<![\w.\-])(?P<name>{names})(?![\w(])"
_ASSIGNED = re.compile(
    _BOUND.format(names=_NAMES) + r"=(?:(?P<true>True)\b|'(?P<quoted>[^']*)'|(?P<plain>))"
)
_BARE = re.compile(
    _BOUND.format(names="|".join(re.escape(n) for n in PARAMETER_FLAGS if "_" in n)) + r"(?!=)"
)


def _assigned(match: re.Match) -> str:
    flag = PARAMETER_FLAGS[match["name"]]
    if match["true"] is not None:
        return flag
    if match["quoted"] is not None:
        return f"{flag} {match['quoted']}"
    return f"{flag}="


def to_flags(text: str) -> str:
    """A library message in the command line's words (see the module docstring).

    Args:
        text: The message.
    """
    text = _ASSIGNED.sub(_assigned, text)
    return _BARE.sub(lambda m: PARAMETER_FLAGS[m["name"]], text)


def field_flags(field: str | None) -> str | None:
    """An error's field in flags when it names parameters (``"fmin_hz/fmax_hz"``), else as is.

    Args:
        field: The field (a parameter, parameters joined by ``/``, or a model file's field).
    """
    if not field:
        return field
    parts = field.split("/")
    if all(p in PARAMETER_FLAGS for p in parts):
        return "/".join(PARAMETER_FLAGS[p] for p in parts)
    return field


def error_line(exc: PlatvibError) -> str:
    """The text of an error as the command line prints it: ``FILE: FIELD: MESSAGE`` in flags.

    Args:
        exc: The error.
    """
    # a field of a data file the error names (a sweep manifest's ``chunk_size``, a CSV's
    # column) is that file's word, not a parameter
    field = exc.field if exc.file and isinstance(exc, DataError) else field_flags(exc.field)
    parts = [p for p in (exc.file, field) if p]
    parts.append(to_flags(exc.message))
    # a name from the user's files (a CSV header, a configuration) is shown, never run
    return terminal(": ".join(parts))
