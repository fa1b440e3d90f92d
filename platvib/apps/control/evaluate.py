"""Closed-loop figures at one configuration: stability, H2 RMS on the floor, transmissibility."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from platvib.apps.control.loop import (
    METRICS,
    ClosedLoop,
    Controller,
    close_loop,
    h2_rms,
    is_stable,
)
from platvib.apps.control.plant import ActivePlant, ShapedPlant

__all__ = [
    "Figures",
    "core_loop",
    "figures",
    "frequency_response",
    "shaped_loop",
    "transmissibility",
]


@dataclass(frozen=True)
class Figures:
    """RMS figures of a closed loop on the floor (the largest actuator for force/stroke).

    Attributes:
        tool_rms_m: Tool (ee_z) displacement [m].
        tool_acc_rms_m_s2: Tool acceleration [m/s^2].
        force_rms_n: Actuator force [N].
        stroke_rms_m: Isolator deflection [m].
    """

    tool_rms_m: float
    tool_acc_rms_m_s2: float
    force_rms_n: float
    stroke_rms_m: float

    def to_dict(self) -> dict:
        """JSON-ready dict with the binding keys."""
        return {k: float(getattr(self, k)) for k in METRICS}

    @classmethod
    def worst(cls, items) -> Figures:
        """The largest of each figure over several."""
        arr = np.array([[getattr(f, k) for k in METRICS] for f in items])
        return cls(*(float(v) for v in arr.max(axis=0)))


def _signal_rows(plant):
    """``names -> (C, D, E)`` of a plant (the shaped plant has no direct ground term)."""
    if isinstance(plant, ShapedPlant):

        def rows(names):
            c, d = plant.signals(list(names))
            return c, d, np.zeros((len(names), 1))

        return rows
    return lambda names: plant.signals(list(names))


def shaped_loop(shaped: ShapedPlant, ctrl: Controller) -> ClosedLoop:
    """The closed loop on the white ground velocity.

    Args:
        shaped: The plant on the floor (:meth:`ActivePlant.shaped`).
        ctrl: The controller.
    """
    return close_loop(shaped.A, shaped.B_u, shaped.B_w, _signal_rows(shaped), ctrl)


def core_loop(plant: ActivePlant, ctrl: Controller) -> ClosedLoop:
    """The closed loop on the ground ``(x, x', x'')`` (for frequency responses).

    Args:
        plant: The plant (:class:`~platvib.apps.control.plant.ActivePlant`).
        ctrl: The controller.
    """
    return close_loop(plant.A, plant.B_u, plant.B_xi, _signal_rows(plant), ctrl)


def figures(shaped: ShapedPlant, ctrl: Controller) -> tuple[bool, Figures | None]:
    """Stability and RMS figures of a controller on a shaped plant.

    Args:
        shaped: The plant on the floor (:meth:`ActivePlant.shaped`).
        ctrl: The controller.

    Returns:
        ``(stable, figures)``; figures is None when the loop is unstable.
    """
    loop = shaped_loop(shaped, ctrl)
    if not is_stable(loop):
        return False, None
    m = shaped.core.m
    names = ["tool", "tool_acc"] + [f"force:{j}" for j in range(m)]
    names += [f"stroke:{j}" for j in range(m)]
    rms = h2_rms(loop, names, shaped.velocity_psd)
    return True, Figures(
        float(rms[0]), float(rms[1]), float(rms[2 : 2 + m].max()), float(rms[2 + m :].max())
    )


def frequency_response(loop: ClosedLoop, names, frequency_hz) -> np.ndarray:
    """Closed-loop response of signals per unit ground displacement, ``(signals, freqs)``.

    Args:
        loop: A :func:`core_loop` (exogenous input ``(x, x', x'')``).
        names: Signal names.
        frequency_hz: Frequencies [Hz].
    """
    c, d = loop.rows(list(names))
    w = 2.0 * np.pi * np.asarray(frequency_hz, dtype=float)
    n = loop.A.shape[0]
    out = np.zeros((len(names), w.size), dtype=complex)
    b = loop.B[:, :3]
    for i, om in enumerate(w):
        ground = np.array([1.0, 1j * om, -(om**2)])
        x = np.linalg.solve(1j * om * np.eye(n) - loop.A, b @ ground)
        out[:, i] = c @ x + d[:, :3] @ ground
    return out


def transmissibility(plant: ActivePlant, ctrl: Controller, frequency_hz) -> np.ndarray:
    """``ee_z / ground`` of the closed loop [m/m], complex, per frequency.

    Args:
        plant: The plant (:class:`~platvib.apps.control.plant.ActivePlant`).
        ctrl: The controller.
        frequency_hz: Frequencies [Hz].
    """
    return frequency_response(core_loop(plant, ctrl), ["tool"], frequency_hz)[0]
