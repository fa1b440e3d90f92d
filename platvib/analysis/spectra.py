"""The floor spectra, in one table: a name -> ``build(value, speed) -> ground PSD``.

A ground PSD is any callable ``psd(f_hz) -> m^2/Hz`` with ``check_band(band_hz)`` (see
:mod:`platvib.analysis.excitation`, which registers the built-in ones: ``iso8608`` (value: the
class A-H), ``white`` (value: the level [m^2/Hz]) and ``csv`` (value: a CSV file, temporal or
spatial)). :func:`floor_psd` builds one by name; :func:`parse_floor` reads ``KIND:VALUE``.

Adding a floor spectrum: write it and its builder in its own module, decorate the builder with
:func:`register_spectrum`, add the module to :data:`SPECTRUM_MODULES`, and test it. Importing
this module costs nothing (no numpy); the table loads its modules when first read.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass

from platvib.errors import ArgumentError

__all__ = [
    "SPECTRUM_MODULES",
    "SpectrumKind",
    "floor_psd",
    "parse_floor",
    "register_spectrum",
    "spectrum_names",
]

#: The modules that register floor spectra (imported when the table is first read).
SPECTRUM_MODULES = ("platvib.analysis.excitation",)


@dataclass(frozen=True)
class SpectrumKind:
    """One registered floor spectrum.

    Attributes:
        name: Its name (``KIND`` of ``KIND:VALUE``).
        build: ``build(value, speed) -> psd``; ``value`` a string or a number, ``speed`` the
            travel speed [m/s] or None.
        metavar: What the value is, for help texts (``CLASS``, ``LEVEL``, ``FILE``).
        summary: One line for the documentation.
    """

    name: str
    build: Callable
    metavar: str = "VALUE"
    summary: str = ""


_TABLE: dict[str, SpectrumKind] = {}


def register_spectrum(
    name: str, *, metavar: str = "VALUE", summary: str = ""
) -> Callable[[Callable], Callable]:
    """Decorator: register ``build`` under ``name`` (in registration order).

    Args:
        name: The spectrum's name.
        metavar: What its value is, for help texts.
        summary: One line for the documentation.

    Raises:
        ValueError: ``name`` is taken by another builder.
    """

    def decorate(build: Callable) -> Callable:
        old = _TABLE.get(name)
        if old is not None and old.build.__qualname__ != build.__qualname__:
            raise ValueError(f"floor spectrum {name!r} is registered already ({old.build})")
        _TABLE[name] = SpectrumKind(name, build, metavar, summary)
        return build

    return decorate


def _table() -> dict[str, SpectrumKind]:
    for module in SPECTRUM_MODULES:
        importlib.import_module(module)
    return _TABLE


def spectrum_names() -> tuple[str, ...]:
    """The registered floor spectra's names, in registration order."""
    return tuple(_table())


def _spectrum_kind(name: str) -> SpectrumKind:
    """The registered floor spectrum ``name``.

    Args:
        name: Its name.

    Raises:
        ArgumentError: no such spectrum (the message lists the registered ones).
    """
    table = _table()
    kind = table.get(name)
    if kind is None:
        raise ArgumentError(
            f"unknown floor spectrum {name!r} (valid: {', '.join(table)})", field="floor"
        )
    return kind


def floor_psd(kind: str, value, speed: float | None = None):
    """The ground PSD of a registered spectrum.

    Args:
        kind: The spectrum's name (:func:`spectrum_names`).
        value: Its value (an ISO class, a level [m^2/Hz], a CSV path, ...).
        speed: Travel speed [m/s] (ISO classes, spatial tables), or None.

    Raises:
        ArgumentError: an unknown spectrum, or a bad value (the builder's own errors).
    """
    return _spectrum_kind(kind).build(value, speed)


def parse_floor(text: str, speed: float | None = None):
    """The ground PSD of ``"KIND:VALUE"`` (``iso8608:C``, ``white:1e-6``, ``csv:floor.csv``).

    Args:
        text: ``KIND:VALUE``.
        speed: Travel speed [m/s], or None.

    Raises:
        ArgumentError: no ``:``, an unknown spectrum, a bad value.
    """
    kind, sep, value = str(text).partition(":")
    if not sep or not value:
        raise ArgumentError(
            f"{text!r} is not KIND:VALUE (kinds: {', '.join(spectrum_names())})", field="floor"
        )
    return floor_psd(kind.strip(), value.strip(), speed)
