"""Sanity warnings: inputs that are valid but implausible, said in one line with the likely cause.

A model can pass every check of the model file and still be a typo: a shoulder stiffness of
``8.0`` instead of ``8000`` N m/rad gives a first mode of 0.1 Hz and a tool that sags 2 m. These
checks do not refuse anything; they return one line per oddity, which the command line
prints on stderr and adds to the ``warnings`` list of every JSON document.

Thresholds (each a constant below): a mode under 0.5 Hz, a static tool sag over 5 mm, an
isolator sag over 50 mm, joint stiffnesses (of one kind) more than 1e6 apart, a joint value
outside its range.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from platvib.analysis.conditioning import undamped_eigen
from platvib.analysis.linear import LinearModel
from platvib.analysis.modes import static_sag
from platvib.errors import PlatvibError
from platvib.model.spec import ModelSpec

__all__ = [
    "LOWEST_MODE_HZ",
    "MAX_ISOLATOR_SAG_M",
    "MAX_STIFFNESS_RATIO",
    "MAX_TOOL_SAG_M",
    "linear_warnings",
    "model_warnings",
]

#: A natural frequency below this is implausible for a manipulator on a platform [Hz].
LOWEST_MODE_HZ = 0.5
#: Static sag of the tool under gravity (joint compliance) above this is implausible [m].
MAX_TOOL_SAG_M = 5e-3
#: Static sag of the isolator under the sprung weight above this is implausible [m].
MAX_ISOLATOR_SAG_M = 50e-3
#: Ratio between the stiffest and the softest joint of one kind above this is implausible.
MAX_STIFFNESS_RATIO = 1e6


def model_warnings(spec: ModelSpec, q_arm: Sequence[float] | None = None) -> list[str]:
    """Warnings about the model file and the configuration alone (no linearisation).

    Args:
        spec: The model.
        q_arm: Arm joint values [rad or m], one per joint, or None.

    Returns:
        One line per oddity (empty when nothing is odd).
    """
    out: list[str] = []
    for kind, unit in (("revolute", "N m/rad"), ("prismatic", "N/m")):
        joints = [j for j in spec.joints if j.joint == kind]
        if len(joints) < 2:
            continue
        soft = min(joints, key=lambda j: j.stiffness)
        stiff = max(joints, key=lambda j: j.stiffness)
        ratio = stiff.stiffness / soft.stiffness
        if ratio > MAX_STIFFNESS_RATIO:
            out.append(
                f"joint stiffnesses span a ratio of {ratio:.3g} ({soft.name} {soft.stiffness:g}, "
                f"{stiff.name} {stiff.stiffness:g} {unit}): is one given in other units "
                f"(N m/rad, not N m/deg or kN m/rad)?"
            )
    if q_arm is not None:
        for joint, value in zip(spec.joints, q_arm):
            if joint.range is None:
                continue
            lo, hi = joint.range
            if not lo <= value <= hi:
                unit = "rad" if joint.joint == "revolute" else "m"
                out.append(
                    f"{joint.name} = {value:g} {unit} is outside its range [{lo:g}, {hi:g}]: "
                    f"a value in degrees, or a sign error?"
                )
    return out


def linear_warnings(lin: LinearModel) -> list[str]:
    """Warnings about a linear model: very low modes, large static sag of tool or isolator.

    Args:
        lin: The linear model at the analysed configuration.

    Returns:
        One line per oddity (empty when nothing is odd).
    """
    out: list[str] = []
    try:  # the modes' own solver: accurate where a typo makes the spectrum very wide
        w2, _ = undamped_eigen(lin.M, lin.K, lin.free_names, lin.spec.source, lin.gravity)
    except PlatvibError:  # unstable or ill-conditioned: the analysis itself refuses, saying why
        w2 = np.empty(0)
    if w2.size:
        f1 = math.sqrt(w2[0]) / (2 * math.pi)
        if f1 < LOWEST_MODE_HZ:
            out.append(
                f"the lowest natural frequency is {f1:.3g} Hz (below {LOWEST_MODE_HZ:g} Hz): "
                "is a stiffness given in the wrong units (N m/rad, not kN m/rad or N mm/rad)?"
            )
    if lin.gravity:
        out.extend(_sag_warnings(lin))
    return out


def _sag_warnings(lin: LinearModel) -> list[str]:
    out: list[str] = []
    if lin.spec.joints:
        sag = float(np.linalg.norm(static_sag(lin, joints_only=True)))
        if sag > MAX_TOOL_SAG_M:
            hint = (
                "are the joint stiffnesses in N m/rad (not kN m/rad)?"
                if sag > 20 * MAX_TOOL_SAG_M
                else "stiff enough for the task? If unexpected, check the joint stiffnesses"
            )
            out.append(
                f"the tool sags {sag * 1e3:.3g} mm under gravity (joint compliance, over "
                f"{MAX_TOOL_SAG_M * 1e3:g} mm): {hint}"
            )
    iso = lin.spec.isolator
    if iso is not None and "z_s" in lin.dof_names:
        i_s = lin.dof_names.index("z_s")
        sag = lin.M_full[i_s, i_s] * lin.spec.gravity / iso.stiffness
        if sag > MAX_ISOLATOR_SAG_M:
            out.append(
                f"the isolator sags {sag * 1e3:.3g} mm under the sprung weight "
                f"({lin.M_full[i_s, i_s]:.4g} kg on {iso.stiffness:g} N/m, over "
                f"{MAX_ISOLATOR_SAG_M * 1e3:g} mm): is its stiffness in N/m?"
            )
    return out
