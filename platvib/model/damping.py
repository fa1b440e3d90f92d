"""The damping rule: a damping ratio ``zeta`` on a stiffness ``k`` means ``c = 2 zeta sqrt(k m)``.

For a joint, ``m`` is the diagonal ``M_ii(q)`` of the mass matrix at the analysed
configuration; for the isolator, ``M[z_s, z_s]`` (the sprung mass); for a mount, its share of
it. One rule, both directions, scalars or arrays (broadcast elementwise), and its derivative
in the stiffness (:func:`damping_stiffness_derivative`: model updating and isolator design
differentiate through it). This module is the rule's only home: every analysis calls it, and
``tests/test_one_home.py`` fails if a copy of ``2 zeta sqrt(k m)`` appears elsewhere.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "RatedDampers",
    "SpringTable",
    "damping_coefficient",
    "damping_ratio",
    "damping_stiffness_derivative",
    "joint_damping",
    "mount_reference_mass",
    "pole",
    "reference_mass",
    "spring_table",
]


def reference_mass(mass_matrix, index: int):
    """The mass a damping ratio on DOF ``index`` refers to: ``M_ii(q)``, the diagonal of the
    mass matrix at the analysed configuration (for the isolator on ``z_s``, the sprung mass).

    The rule's choice of mass lives here: callers pass the mass matrix they have.

    Args:
        mass_matrix: ``M``, ``(n, n)``, or ``(N, n, n)`` for N configurations [kg, kg m^2].
        index: The DOF the spring acts on.

    Returns:
        A float for one configuration, else an ``(N,)`` array [kg or kg m^2].
    """
    m = np.asarray(mass_matrix, dtype=float)[..., index, index]
    return float(m) if m.ndim == 0 else m


def mount_reference_mass(sprung_mass: float, stiffness: float, total_stiffness: float) -> float:
    """The mass a mount's damping ratio refers to: its share ``m k_i / sum k`` of the sprung
    mass (:func:`reference_mass` of ``z_s``), so that mounts of one ratio damp the heave at it.

    Args:
        sprung_mass: The isolator's reference mass [kg].
        stiffness: The mount's stiffness [N/m].
        total_stiffness: The mounts' total stiffness [N/m], > 0.
    """
    return sprung_mass * stiffness / total_stiffness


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


class RatedDampers:
    """The damping rule of fixed ratios and stiffnesses, applied to new masses again and again
    (one configuration after another): :func:`damping_coefficient`'s numbers, bit for bit
    (``2 zeta`` is exact), in three array operations and into ``out`` if given.

    Args:
        ratio: Damping ratios zeta [-], one per damper.
        stiffness: Their stiffnesses k [N/m or N m/rad].
    """

    __slots__ = ("stiffness", "two_zeta")

    def __init__(self, ratio, stiffness) -> None:
        self.two_zeta = 2.0 * np.asarray(ratio, dtype=float)
        self.stiffness = np.asarray(stiffness, dtype=float)

    def __call__(self, mass: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """``2 zeta sqrt(k m)`` for masses ``m`` (one per damper) [N s/m or N m s/rad]."""
        km = self.stiffness * mass
        return np.multiply(self.two_zeta, np.sqrt(km, out=km), out=out)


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


def joint_damping(stiffness, damping: float | None, ratio: float | None, mass):
    """A spring's damping coefficient as a model file gives it: ``damping``, or from ``zeta``.

    Args:
        stiffness: Stiffness k [N/m or N m/rad].
        damping: The absolute damping [N s/m or N m s/rad], or None.
        ratio: The damping ratio zeta [-], used when ``damping`` is None.
        mass: The mass the ratio refers to, ``M_ii(q)`` [kg or kg m^2]: a scalar, or an
            array (one per configuration).

    Returns:
        ``damping`` if given (as an array of ``mass``'s shape for an array ``mass``), else
        ``2 zeta sqrt(k m)``.
    """
    if damping is not None:
        return float(damping) if np.ndim(mass) == 0 else np.full(np.shape(mass), float(damping))
    return damping_coefficient(ratio, stiffness, mass)


def damping_stiffness_derivative(stiffness, damping: float | None, ratio: float | None, mass):
    """``d c / d k`` of a spring's damper at fixed ``m`` [s].

    A damper given as ``damping`` does not change with the stiffness (0); one given as a ratio
    follows ``c = 2 zeta sqrt(k m)``, so ``d c / d k = zeta sqrt(m / k) = c / (2 k)``
    (``d c / d ln k = c / 2``).

    Args:
        stiffness: Stiffness k [N/m or N m/rad], > 0.
        damping: The absolute damping [N s/m or N m s/rad], or None.
        ratio: The damping ratio zeta [-], used when ``damping`` is None.
        mass: The mass the ratio refers to, ``M_ii(q)`` [kg or kg m^2] (scalar or array).

    Returns:
        ``d c / d k`` [s]: a float for scalar arguments, else an array of ``mass``'s shape.
    """
    if damping is not None:
        return 0.0 if np.ndim(mass) == 0 else np.zeros(np.shape(mass))
    return damping_coefficient(ratio, stiffness, mass) / (2.0 * np.asarray(stiffness, dtype=float))


@dataclass(frozen=True, eq=False)
class SpringTable:
    """The diagonal springs and dampers of a model over a list of DOFs (see :func:`spring_table`).

    Attributes:
        stiffness: Spring stiffness per DOF [N/m or N m/rad] (0: none).
        damping: Absolute damping per DOF [N s/m or N m s/rad] (0 where a ratio is given).
        ratio: Damping ratio per DOF where the file gives one (0 elsewhere).
        rated: Indices of the DOFs whose damping follows the rule (a ratio is given).
    """

    stiffness: np.ndarray
    damping: np.ndarray
    ratio: np.ndarray
    rated: np.ndarray

    def damping_diagonal(self, mass_diagonal: np.ndarray) -> np.ndarray:
        """The damping per DOF for mass diagonals ``M_ii(q)`` of one or N configurations.

        Args:
            mass_diagonal: ``M_ii`` per DOF, ``(n,)`` or ``(N, n)`` [kg or kg m^2].

        Returns:
            The damping, the shape of ``mass_diagonal`` [N s/m or N m s/rad].
        """
        m = np.asarray(mass_diagonal, dtype=float)
        c = np.broadcast_to(self.damping, m.shape).copy()
        r = self.rated
        c[..., r] = self.dampers(r)(m[..., r])
        return c

    def dampers(self, rows: np.ndarray | list[int]) -> RatedDampers:
        """The rule of the rated DOFs ``rows`` (a subset of :attr:`rated`), to apply to
        their ``M_ii(q)`` one configuration or N at a time (the per-spec plan of
        ``linearize`` keeps it: the same function as :meth:`damping_diagonal`'s).

        Args:
            rows: Indices of rated DOFs in the table.
        """
        rows = np.asarray(rows, dtype=np.intp)
        return RatedDampers(self.ratio[rows], self.stiffness[rows])


def spring_table(spec, names) -> SpringTable:
    """The joints' springs and dampers, and on a heave platform the isolator's (on ``z_s``)
    and the tyre's (on ``z_u``), over the DOFs ``names`` (any list; others are left out).

    On a rocking platform the isolator is a block of mounts (:mod:`platvib.model.platform`),
    not a diagonal spring: only the joints are in the table.

    Args:
        spec: The model (:class:`platvib.model.spec.ModelSpec`).
        names: DOF names, the order of the table.
    """
    names = list(names)
    n = len(names)
    k, c, zeta = np.zeros(n), np.zeros(n), np.zeros(n)
    rated = np.zeros(n, dtype=bool)

    def put(name: str, stiffness: float, damping: float | None, ratio: float | None) -> None:
        if name not in names:
            return
        j = names.index(name)
        k[j] = stiffness
        if damping is not None:
            c[j] = float(damping)
        elif ratio is not None:
            zeta[j] = float(ratio)
            rated[j] = True

    for joint in spec.joints:
        put(joint.name, joint.stiffness, joint.damping, joint.damping_ratio)
    iso = spec.isolator
    if iso is not None and not spec.platform.rocking:
        put("z_s", iso.stiffness, iso.damping, iso.damping_ratio)
        if iso.has_tyre:
            put("z_u", iso.tyre_stiffness, iso.tyre_damping, None)
    return SpringTable(stiffness=k, damping=c, ratio=zeta, rated=np.flatnonzero(rated))


def pole(omega, zeta):
    """The pole ``-zeta omega + j omega sqrt(1 - zeta^2)`` of a mode of natural frequency
    ``omega`` and damping ratio ``zeta < 1`` (the upper one of the conjugate pair).

    Args:
        omega: Natural frequency [rad/s] (scalar or array).
        zeta: Damping ratio (scalar or array), below 1.

    Returns:
        The complex pole(s) [1/s].
    """
    omega = np.asarray(omega, dtype=float)
    zeta = np.asarray(zeta, dtype=float)
    return omega * (-zeta + 1j * np.sqrt(1.0 - zeta * zeta))
