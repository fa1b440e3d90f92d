"""The platform's own planar motion as an input: surge, sway and yaw acceleration.

The platform is driven along a prescribed planar path: surge acceleration ``ax`` and sway
``ay`` [m/s^2] of the platform frame, yaw acceleration ``alpha_z`` [rad/s^2] about the
vertical through the platform's centre of mass (the platform frame's z axis). Linearised
about rest, the free DOFs obey

    ``M q_f'' + C q_f' + K q_f = -B a(t)``,  ``a = (ax, ay, alpha_z)``,

with ``B = M_fb``, the coupling of the free DOFs with the three planar base DOFs in the mass
matrix of the same chain mounted on a virtual planar joint (Pinocchio's
``JointModelPlanar`` as the root of the generated URDF, CRBA at the analysed pose). Nothing
is derived by hand: the bodies' masses, centres of mass and inertias at the pose give ``B``.
The prescribed chain DOFs (``z_s`` on rigid wheels, ``z_u`` with an isolator, and their
pitch and roll on a rocking platform) follow the level ground and do not move; on a rocking
platform with an isolator the sprung body's pitch and roll are free, so braking pitches it
on its mounts (nose-dive) and a turn rolls it. Quadratic velocity terms (the centrifugal
load of a steady yaw rate) are second order about rest and left out: a turn's lateral load
is the sway acceleration ``ay = v * yaw_rate`` the user gives.

Outputs are relative to the platform's commanded planar motion: the free DOFs, and the
tool's deviation ``ee_x/y/z = J_tool q_f`` in the platform's axes at rest (see
docs/conventions.md, "Platform motion").
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np

from platvib.analysis.linear import LinearModel
from platvib.errors import OutputError
from platvib.model.names import TOOL_OUTPUTS
from platvib.model.spec import ModelSpec

__all__ = [
    "AXES",
    "axis_index",
    "frf_platform",
    "input_units",
    "platform_input_matrix",
    "tool_rows",
]

#: The platform's planar inputs, in the column order of :func:`platform_input_matrix`.
AXES = ("ax", "ay", "yaw")

#: Aliases accepted for an axis (the move command's ``x|y|yaw``).
_ALIASES = {"x": "ax", "y": "ay", "alpha_z": "yaw", "ax": "ax", "ay": "ay", "yaw": "yaw"}


def axis_index(axis: str) -> int:
    """Column of an axis in ``B``.

    Args:
        axis: ``ax``/``x``, ``ay``/``y`` or ``yaw``/``alpha_z``.

    Raises:
        OutputError: an unknown axis.
    """
    try:
        return AXES.index(_ALIASES[axis])
    except KeyError:
        raise OutputError(
            f"unknown platform axis {axis!r} (valid: x, y, yaw or ax, ay, alpha_z)", field="axis"
        ) from None


def input_units(axis: str) -> str:
    """Units of the input acceleration of an axis (``m/s^2`` or ``rad/s^2``).

    Args:
        axis: An axis name (see :func:`axis_index`).
    """
    return "rad/s^2" if AXES[axis_index(axis)] == "yaw" else "m/s^2"


@functools.lru_cache(maxsize=32)
def _planar(spec: ModelSpec):
    """The spec's chain on a virtual planar root joint (x, y, yaw), with its data."""
    import pinocchio as pin

    from platvib.model.multibody import build

    rb = build(spec)
    model = pin.buildModelFromXML(rb.urdf, pin.JointModelPlanar())
    if model.nv != rb.nv + 3:  # the root joint is the first, three velocities
        raise RuntimeError("internal: the planar base did not add three DOFs")
    return rb, model, model.createData()


def platform_input_matrix(lin: LinearModel) -> np.ndarray:
    """``B`` (``n x 3``) with ``M q_f'' + C q_f' + K q_f = -B (ax, ay, alpha_z)``.

    Args:
        lin: The linear model (its spec and pose; any variant, heave or rocking).

    Returns:
        The coupling rows of the free DOFs with surge, sway and yaw [kg, kg m; yaw: kg m,
        kg m^2].
    """
    import pinocchio as pin

    rb, model, data = _planar(lin.spec)
    q_arm = [lin.q[name] for name in lin.spec.joint_names]
    q = np.concatenate([[0.0, 0.0, 1.0, 0.0], rb.q_full(q_arm)])  # planar: x, y, cos, sin
    m = pin.crba(model, data, q)
    index = [3 + lin.dof_names.index(name) for name in lin.free_names]
    # CRBA fills the upper triangle: base columns 0-2 sit above every chain row
    return np.array(m[:3, index].T)


def tool_rows(lin: LinearModel, names: Sequence[str]) -> np.ndarray:
    """Rows ``E`` (``len(names) x n``) of outputs relative to the platform: ``y = E q_f``.

    A free DOF is itself; a prescribed DOF does not move (0); ``ee_x/y/z`` is the tool's
    deviation ``J_tool q_f``, ground axes at rest (the platform's axes).

    Args:
        lin: The linear model.
        names: Output names.

    Raises:
        OutputError: an unknown output name.
    """
    rows = np.zeros((len(names), lin.n))
    for i, name in enumerate(names):
        if name in lin.free_names:
            rows[i, lin.free_names.index(name)] = 1.0
        elif name in TOOL_OUTPUTS:
            rows[i] = lin.tool_jacobian[TOOL_OUTPUTS.index(name)]
        elif name not in lin.dof_names:
            valid = ", ".join(lin.dof_names + TOOL_OUTPUTS)
            raise OutputError(f"unknown output {name!r} (valid: {valid})", field="output")
    return rows


def frf_platform(
    lin: LinearModel,
    outputs: str | Sequence[str],
    frequency_hz: np.ndarray,
    axis: str,
):
    """Frequency response of outputs (relative to the platform) to a platform acceleration.

    ``H(omega) = E (K - omega^2 M + i omega C)^-1 (-B e_axis)``.

    Args:
        lin: The linear model.
        outputs: Output names: DOF names or ``ee_x``, ``ee_y``, ``ee_z``.
        frequency_hz: Frequencies [Hz].
        axis: ``ax``, ``ay`` or ``yaw``.

    Returns:
        A :class:`~platvib.analysis.frf.FrequencyResponse` per unit acceleration
        (units e.g. ``m/(m/s^2)``).
    """
    from platvib.analysis.frf import TWO_PI, FrequencyResponse, check_stable
    from platvib.analysis.peaks import mode_frequencies

    names = (outputs,) if isinstance(outputs, str) else tuple(outputs)
    freq = np.asarray(frequency_hz, dtype=float)
    check_stable(lin)
    load = -platform_input_matrix(lin)[:, axis_index(axis)]
    rows = tool_rows(lin, names)

    def exact(f_hz: np.ndarray) -> np.ndarray:
        w = TWO_PI * np.asarray(f_hz, dtype=float)
        dyn = lin.K[None] - (w * w)[:, None, None] * lin.M[None] + 1j * w[:, None, None] * lin.C
        x = np.linalg.solve(dyn, np.broadcast_to(load.astype(complex), (w.size, lin.n))[..., None])
        return np.einsum("pn,fn->pf", rows, x[..., 0])

    unit_in = input_units(axis)
    units = tuple(
        f"{lin.output_units(n).split('/')[0] if n in lin.dof_names else 'm'}/({unit_in})"
        for n in names
    )
    return FrequencyResponse(
        frequency_hz=freq,
        response=exact(freq),
        outputs=names,
        input_name=AXES[axis_index(axis)],
        units=units,
        exact=exact,
        poles=mode_frequencies(lin),
    )
