"""What an isolator search is given: its bounds, the model with an isolator, the configurations."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from platvib.errors import ArgumentError, ConfigurationError
from platvib.model.spec import Isolator, ModelSpec, Mount, isolator_from_mounts

__all__ = [
    "DEFAULT_BOUNDS",
    "SearchBounds",
    "prepare_spec",
    "resolve_configurations",
    "sample_configurations",
]


@dataclass(frozen=True)
class SearchBounds:
    """The constraints of the search.

    Attributes:
        k_min: Lowest isolator stiffness [N/m].
        k_max: Highest isolator stiffness [N/m].
        zeta_min: Lowest isolator damping ratio.
        zeta_max: Highest isolator damping ratio.
        max_sag: Largest static deflection of the isolator under the sprung weight [m].
    """

    k_min: float = 1e3
    k_max: float = 1e7
    zeta_min: float = 0.05
    zeta_max: float = 1.0
    max_sag: float = 0.02

    def __post_init__(self) -> None:
        for name, flag in (
            ("k_min", "k_min"),
            ("k_max", "k_max"),
            ("zeta_min", "zeta_min"),
            ("zeta_max", "zeta_max"),
            ("max_sag", "max_sag"),
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ArgumentError(f"must be a number, got {value!r}", field=flag)
            if not math.isfinite(value) or value <= 0:
                raise ArgumentError(f"must be a finite number > 0, got {value:g}", field=flag)
        if self.k_min > self.k_max:
            raise ArgumentError(
                f"infeasible bounds: k_min {self.k_min:g} N/m > k_max {self.k_max:g} N/m",
                field="k_min/k_max",
            )
        if self.zeta_min > self.zeta_max:
            raise ArgumentError(
                f"infeasible bounds: zeta_min {self.zeta_min:g} > zeta_max {self.zeta_max:g}",
                field="zeta_min/zeta_max",
            )
        if self.zeta_max > 10.0:
            raise ArgumentError(f"must be at most 10, got {self.zeta_max:g}", field="zeta_max")

    def stiffness_range(self, weight: float) -> tuple[float, float]:
        """The feasible stiffness interval ``[max(k_min, weight/max_sag), k_max]`` [N/m].

        Args:
            weight: Sprung weight ``m g`` [N].

        Raises:
            ArgumentError: the sag limit needs a stiffness above ``k_max``.
        """
        k_sag = weight / self.max_sag
        lo = max(self.k_min, k_sag)
        if lo > self.k_max * (1 + 1e-12):
            raise ArgumentError(
                f"infeasible bounds: a static sag <= {self.max_sag:g} m under the sprung weight "
                f"{weight:.6g} N needs k >= {k_sag:.6g} N/m, above k_max {self.k_max:g} N/m",
                field="max_sag/k_max",
            )
        return lo, max(lo, self.k_max)


#: The default bounds of a search.
DEFAULT_BOUNDS = SearchBounds()


# --------------------------------------------------------------------------- model set-up


def prepare_spec(
    spec: ModelSpec,
    *,
    isolator_mass: float | None = None,
    tyre_stiffness: float | None = None,
    tyre_damping: float | None = None,
) -> ModelSpec:
    """The model with an isolator to design (added if ``isolator_mass`` is given).

    Args:
        spec: The model.
        isolator_mass: Unsprung mass [kg]: adds an isolator to a model without one (its
            inertia scaled from the platform's by the mass ratio; on a rocking platform one
            mount above each wheel), or replaces the mass.
        tyre_stiffness: Tyre stiffness [N/m] under the unsprung mass (quarter car).
        tyre_damping: Tyre damping [N s/m].

    Raises:
        ArgumentError: no isolator and no ``isolator_mass``; bad values.
    """
    iso = spec.isolator
    if isolator_mass is not None:
        m = float(isolator_mass)
        if not math.isfinite(m) or m <= 0:
            raise ArgumentError(
                f"must be a mass > 0 [kg], got {isolator_mass!r}", field="isolator_mass"
            )
        if iso is None:  # stiffness and damping are placeholders: the search sets them
            ratio = m / spec.platform.mass
            inertia = tuple(v * ratio for v in spec.platform.inertia)
            iso = Isolator(
                unsprung_mass=m, unsprung_inertia=inertia, stiffness=1e5, damping_ratio=0.2
            )
            if spec.platform.rocking:  # a rocking platform: one mount above each wheel
                wheels = spec.platform.wheels
                mounts = tuple(
                    Mount(xyz=w.xyz, stiffness=1e5 / len(wheels), damping_ratio=0.2) for w in wheels
                )
                iso = isolator_from_mounts(iso, mounts, file=spec.source)
        else:
            iso = dataclasses.replace(iso, unsprung_mass=m)
    if iso is None:
        raise ArgumentError(
            "the model has no [isolator] section: give isolator_mass (the unsprung mass [kg]) "
            "to add one",
            file=spec.source,
            field="isolator",
        )
    if tyre_stiffness is not None:
        kt = float(tyre_stiffness)
        if not math.isfinite(kt) or kt <= 0:
            raise ArgumentError(
                f"must be a stiffness > 0 [N/m], got {tyre_stiffness!r}", field="tyre_stiffness"
            )
        iso = dataclasses.replace(iso, tyre_stiffness=kt)
    if tyre_damping is not None:
        ct = float(tyre_damping)
        if not math.isfinite(ct) or ct < 0:
            raise ArgumentError(f"must be >= 0 [N s/m], got {tyre_damping!r}", field="tyre_damping")
        if iso.tyre_stiffness is None:
            raise ArgumentError("needs a tyre (tyre_stiffness [N/m])", field="tyre_damping")
        iso = dataclasses.replace(iso, tyre_damping=ct)
    return dataclasses.replace(spec, isolator=iso)


def sample_configurations(spec: ModelSpec, samples: int, seed: int = 0) -> list[tuple[str, tuple]]:
    """``samples`` arm configurations drawn uniformly within the joint ranges (seeded).

    Args:
        spec: The model.
        samples: How many (1 to 10^6).
        seed: Seed of the generator.

    Returns:
        ``(name, q)`` pairs named ``sample0``, ``sample1``, ...
    """
    if samples < 1 or samples > 1_000_000:
        raise ArgumentError(f"need 1 to 10^6 samples, got {samples}", field="samples")
    rng = np.random.default_rng(seed)
    ranges = np.array([spec.joint_range(n) for n in spec.joint_names])
    qs = rng.uniform(ranges[:, 0], ranges[:, 1], size=(samples, len(ranges)))
    return [(f"sample{i}", tuple(float(v) for v in row)) for i, row in enumerate(qs)]


def resolve_configurations(
    spec: ModelSpec, configurations: Sequence | None
) -> list[tuple[str, tuple[float, ...]]]:
    """Normalise configurations: names of the model, ``(name, q)`` pairs or bare q vectors.

    Args:
        spec: The model.
        configurations: The configurations (None: the model's ``default``).

    Returns:
        ``(name, q)`` pairs.
    """
    if configurations is None:
        configurations = ["default"] if "default" in spec.configurations else [None]
    out = []
    for i, item in enumerate(configurations):
        if item is None:
            out.append(("default", spec.configuration(None)))
        elif isinstance(item, str):
            out.append((item, spec.configuration(item)))
        elif isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], str):
            out.append((item[0], spec.configuration(None, item[1])))
        else:
            out.append((f"q{i}", spec.configuration(None, item)))
    if not out:
        raise ConfigurationError("no configurations to design for", field="configurations")
    return out
