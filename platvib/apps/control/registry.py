"""The controllers ``platvib control`` designs, in one table (a name -> a design and two facts).

A controller kind is a name, a design function ``design(core, shaped, settings) ->
Controller`` (``core`` an :class:`~platvib.apps.control.plant.ActivePlant`, ``shaped`` its
:class:`~platvib.apps.control.plant.ShapedPlant` on the floor, ``settings`` the
:class:`~platvib.apps.control.workspace.ControlSettings`) and the facts the rest of the
package asks instead of comparing names:

- ``linear``: a linear time-invariant law (a transfer function: a sampled loop, the moving-arm
  record). The semi-active damper is not: it is evaluated by simulation.
- ``model_based``: an observer-based law with a model inside, which can be gain-scheduled over
  the workspace and designed in discrete time.

Adding a controller: write its design function in its own module, decorate it with
:func:`register_controller`, import that module in ``platvib/apps/control/__init__.py`` (so
that the table holds it), and test it. ``ControlSettings`` and the command line's
``--controller`` choices read this table. Importing this module costs nothing (no numpy).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from platvib.errors import ArgumentError

__all__ = ["ControllerKind", "controller_kind", "controller_names", "register_controller"]


@dataclass(frozen=True)
class ControllerKind:
    """One registered controller.

    Attributes:
        name: Its name (``ControlSettings.controller``, ``--controller``).
        design: ``design(core, shaped, settings) -> Controller``.
        linear: A linear time-invariant law.
        model_based: A law with a model inside (schedulable, designable in discrete time).
        summary: One line for the documentation.
    """

    name: str
    design: Callable
    linear: bool = True
    model_based: bool = False
    summary: str = ""


_TABLE: dict[str, ControllerKind] = {}


def register_controller(
    name: str, *, linear: bool = True, model_based: bool = False, summary: str = ""
) -> Callable[[Callable], Callable]:
    """Decorator: register ``design`` under ``name`` (in registration order).

    Args:
        name: The controller's name.
        linear: A linear time-invariant law.
        model_based: A law with a model inside.
        summary: One line for the documentation.

    Raises:
        ValueError: ``name`` is taken by another design function.
    """

    def decorate(design: Callable) -> Callable:
        old = _TABLE.get(name)
        if old is not None and old.design.__qualname__ != design.__qualname__:
            raise ValueError(f"controller {name!r} is registered already ({old.design})")
        _TABLE[name] = ControllerKind(name, design, linear, model_based, summary)
        return design

    return decorate


def controller_names(*, model_based: bool | None = None) -> tuple[str, ...]:
    """The registered controllers' names, in registration order.

    Args:
        model_based: Only those with (True) or without (False) a model inside; None: all.
    """
    return tuple(
        k.name for k in _TABLE.values() if model_based is None or k.model_based == model_based
    )


def controller_kind(name: str) -> ControllerKind:
    """The registered controller ``name``.

    Args:
        name: Its name.

    Raises:
        ArgumentError: no such controller (the message lists the registered ones).
    """
    kind = _TABLE.get(name)
    if kind is None:
        raise ArgumentError(
            f"unknown controller {name!r} (valid: {', '.join(_TABLE)})", field="controller"
        )
    return kind
