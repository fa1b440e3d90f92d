"""The damping rule: a damping ratio ``zeta`` on a stiffness ``k`` means ``c = 2 zeta sqrt(k m)``.

For a joint, ``m`` is the diagonal ``M_ii(q)`` of the mass matrix at the analysed
configuration; for the isolator, ``M[z_s, z_s]`` (the sprung mass); for a mount, its share of
it. One rule, both directions, scalars or arrays (broadcast elementwise).
"""

from __future__ import annotations

import numpy as np

__all__ = ["damping_coefficient", "damping_ratio", "joint_damping"]


def damping_coefficient(ratio, stiffness, mass):
    """``c = 2 zeta sqrt(k m)`` [N s/m or N m s/rad].

    Args:
        ratio: Damping ratio zeta [-].
        stiffness: Stiffness k [N/m or N m/rad].
        mass: Mass or inertia m [kg or kg m^2].

    Returns:
        The damping coefficient: a float for scalar arguments, else an array.
    """
    c = 2.0 * np.asarray(ratio, dtype=float) * np.sqrt(np.multiply(stiffness, mass, dtype=float))
    return float(c) if c.ndim == 0 else c


def damping_ratio(damping, stiffness, mass):
    """``zeta = c / (2 sqrt(k m))`` [-], the inverse of :func:`damping_coefficient`.

    Args:
        damping: Damping coefficient c [N s/m or N m s/rad].
        stiffness: Stiffness k [N/m or N m/rad], > 0.
        mass: Mass or inertia m [kg or kg m^2], > 0.

    Returns:
        The damping ratio: a float for scalar arguments, else an array.
    """
    z = np.asarray(damping, dtype=float) / (
        2.0 * np.sqrt(np.asarray(stiffness, dtype=float) * np.asarray(mass, dtype=float))
    )
    return float(z) if z.ndim == 0 else z


def joint_damping(
    stiffness: float, damping: float | None, ratio: float | None, mass: float
) -> float:
    """A spring's damping coefficient as a model file gives it: ``damping``, or from ``zeta``.

    Args:
        stiffness: Stiffness k [N/m or N m/rad].
        damping: The absolute damping [N s/m or N m s/rad], or None.
        ratio: The damping ratio zeta [-], used when ``damping`` is None.
        mass: The mass the ratio refers to, ``M_ii(q)`` [kg or kg m^2].

    Returns:
        ``damping`` if given, else ``2 zeta sqrt(k m)``.
    """
    if damping is not None:
        return float(damping)
    return damping_coefficient(ratio, stiffness, mass)
