"""Isolator design: the stiffness and damping that keep the tool quiet, within a sag limit.

The search minimises the worst case, over a set of arm configurations, of

- ``peak``: the largest tool transmissibility ``|ee_z / ground|`` over a frequency grid, or
- ``rms``: the RMS tool displacement on a random floor (ISO 8608 class at a speed, or any
  :mod:`platvib.analysis.excitation` PSD) over a band,

over the isolator stiffness ``k`` and damping ratio ``zeta`` (damping
``c = 2 zeta sqrt(k M[z_s, z_s])``, the design's rule), subject to
``k_min <= k <= k_max``, ``zeta_min <= zeta <= zeta_max`` (default [0.05, 1.0]) and the
static sag of the isolator under the sprung weight ``m g / k <= max_sag``. The sag limit
is a lower bound on ``k``, so the feasible set is a box in ``(ln k, zeta)``: a coarse grid,
then bounded Nelder-Mead from the best grid points and a Brent search along every
edge of the box (where the answer usually lies), keeps the best point found.

Speed: the isolator enters the linear model only through the ``z_s`` diagonal entries of
``K`` and ``C`` (``M(q)``, the arm stiffness, the gravity stiffness and the input vectors do
not depend on it). Each configuration is linearised once at a reference isolator, its
responses to the ground and to a unit force on ``z_s`` are solved once per frequency, and
any other ``(k, c)`` follows by the Sherman-Morrison formula

``y = y0 - (E u) kappa x0_s / (1 + kappa u_s)``, ``kappa = (k - k0) + i omega (c - c0)``:

a few complex operations per configuration and frequency, no new linearisation and no
new solve. :meth:`IsolatorDesign.verification` re-linearises the answer to prove it.

A rocking platform (``motion = "heave-pitch-roll"``) has its mounts on the
``(z_s, pitch_s, roll_s)`` block: the same idea with a rank-3 Woodbury update. There the
search scales every mount together (keeping the ratios of the model's mount stiffnesses;
the total damping is shared in proportion to the mount stiffness), with ``k`` and ``c``
the totals, so that ``m g / k`` is still the heave sag (``mounts="scaled"``, the default).

Symmetric mounts (``mounts="symmetric"``, issue 5): every mount gets one stiffness and one
damping, ``k / N`` and ``c / N`` with ``N`` mounts, so the mount block is
``K = (k / N) G``, ``C = (c / N) G`` with ``G = sum_i T_i^T T_i``
(:func:`platvib.model.platform.mount_update`). ``k`` and ``c`` stay the totals (the isolator's
heave equivalent): the sag constraint ``m g / sum k`` of the sprung body and the damping
ratio keep their meaning, and the bounds ``k_min``/``k_max`` are on the total.

The ``rms3d`` objective (rocking platforms) is the tool's 3-D RMS displacement
``sqrt(rms_x^2 + rms_y^2 + rms_z^2)`` on a travelling profile over the wheels: the rear
wheels see the front wheels' profile after ``(x_front - x_i) / speed``, left and right
tracks with coherence ``gamma`` (:mod:`platvib.model.platform`). The output PSD
``S (|H_L|^2 + |H_R|^2 + 2 gamma Re H_L conj(H_R))`` equals
``S ((1 + gamma)/2 |H_L + H_R|^2 + (1 - gamma)/2 |H_L - H_R|^2)``: two input columns
(sum and difference of the tracks), solved once per configuration and frequency, then
updated by the same rank-3 Woodbury formula for any candidate. The mounts' damping follows
their stiffness in both mount searches (``C_b = K_b``), so the update is
``Delta = kappa K_b`` with one scalar ``kappa = (k - k0) + i omega (c - c0)`` per frequency:
with ``K_b B = V diag(lambda) V^-1`` decomposed once per node, a candidate costs three
scalar factors ``kappa / (1 + kappa lambda_m)`` and three rank-one terms per node.

Example:
    >>> from platvib.model.spec import load_model
    >>> from platvib.apps.isolation import design_isolator
    >>> result = design_isolator(load_model("paper"), ["default"])  # doctest: +SKIP
    >>> result.stiffness, result.damping_ratio, result.active_constraints  # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from platvib.analysis.excitation import DEFAULT_BAND_HZ, GroundPSD, check_band, iso8608, quadrature
from platvib.errors import ArgumentError, ConfigurationError, UnstableError
from platvib.model.platform import mount_matrices, plane_rows, preload_stiffness
from platvib.model.spec import Isolator, ModelSpec

#: Gravity used for the static sag when the model has gravity 0 [m/s^2].
STANDARD_GRAVITY = 9.81
#: The objectives.
OBJECTIVES = ("peak", "rms", "rms3d")
#: How a rocking platform's mounts are searched: all scaled together (the model's
#: stiffness ratios kept) or symmetric (one stiffness and one damping for every mount).
MOUNT_MODES = ("scaled", "symmetric")
#: The tool outputs of the 3-D RMS.
TOOL_AXES = ("ee_x", "ee_y", "ee_z")
#: Constraint names of :attr:`IsolatorDesign.active_constraints`.
CONSTRAINTS = ("max_sag", "k_min", "k_max", "damping_ratio_min", "damping_ratio_max")
#: Damping ratio of the reference isolator the responses are solved for.
_REFERENCE_ZETA = 0.5
#: Nodes of the RMS quadrature (Simpson in ln f; the half grid checks convergence).
RMS_POINTS = 1025
#: Most configurations one search takes (each keeps its responses on both grids).
MAX_CONFIGURATIONS = 5000

TWO_PI = 2.0 * math.pi


# --------------------------------------------------------------------------- parameters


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
            ("k_min", "--k-min"),
            ("k_max", "--k-max"),
            ("zeta_min", "--zeta-min"),
            ("zeta_max", "--zeta-max"),
            ("max_sag", "--max-sag"),
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ArgumentError(f"must be a number, got {value!r}", field=flag)
            if not math.isfinite(value) or value <= 0:
                raise ArgumentError(f"must be a finite number > 0, got {value:g}", field=flag)
        if self.k_min > self.k_max:
            raise ArgumentError(
                f"infeasible bounds: k_min {self.k_min:g} N/m > k_max {self.k_max:g} N/m",
                field="--k-min/--k-max",
            )
        if self.zeta_min > self.zeta_max:
            raise ArgumentError(
                f"infeasible bounds: zeta_min {self.zeta_min:g} > zeta_max {self.zeta_max:g}",
                field="--zeta-min/--zeta-max",
            )
        if self.zeta_max > 10.0:
            raise ArgumentError(f"must be at most 10, got {self.zeta_max:g}", field="--zeta-max")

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
                field="--max-sag/--k-max",
            )
        return lo, max(lo, self.k_max)


def damping_ratio(stiffness: float, damping: float, sprung_mass: float) -> float:
    """``zeta = c / (2 sqrt(k M[z_s, z_s]))``."""
    return float(damping) / (2.0 * math.sqrt(float(stiffness) * float(sprung_mass)))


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
                f"must be a mass > 0 [kg], got {isolator_mass!r}", field="--isolator-mass"
            )
        if iso is None:  # stiffness and damping are placeholders: the search sets them
            ratio = m / spec.platform.mass
            inertia = tuple(v * ratio for v in spec.platform.inertia)
            iso = Isolator(
                unsprung_mass=m, unsprung_inertia=inertia, stiffness=1e5, damping_ratio=0.2
            )
            if spec.platform.rocking:  # a rocking platform: one mount above each wheel
                from platvib.model.spec import Mount, isolator_from_mounts

                wheels = spec.platform.wheels
                mounts = tuple(
                    Mount(xyz=w.xyz, stiffness=1e5 / len(wheels), damping_ratio=0.2) for w in wheels
                )
                iso = isolator_from_mounts(iso, mounts, file=spec.source)
        else:
            iso = dataclasses.replace(iso, unsprung_mass=m)
    if iso is None:
        raise ArgumentError(
            "the model has no [isolator] section: give --isolator-mass KG (the unsprung mass) "
            "to add one",
            file=spec.source,
            field="isolator",
        )
    if tyre_stiffness is not None:
        kt = float(tyre_stiffness)
        if not math.isfinite(kt) or kt <= 0:
            raise ArgumentError(
                f"must be a stiffness > 0 [N/m], got {tyre_stiffness!r}", field="--tyre"
            )
        iso = dataclasses.replace(iso, tyre_stiffness=kt)
    if tyre_damping is not None:
        ct = float(tyre_damping)
        if not math.isfinite(ct) or ct < 0:
            raise ArgumentError(
                f"must be >= 0 [N s/m], got {tyre_damping!r}", field="--tyre-damping"
            )
        if iso.tyre_stiffness is None:
            raise ArgumentError("needs a tyre (--tyre N/M)", field="--tyre-damping")
        iso = dataclasses.replace(iso, tyre_damping=ct)
    return dataclasses.replace(spec, isolator=iso)


def sample_configurations(spec: ModelSpec, samples: int, seed: int = 0) -> list[tuple[str, tuple]]:
    """``samples`` arm configurations drawn uniformly within the joint ranges (seeded).

    Returns:
        ``(name, q)`` pairs named ``sample0``, ``sample1``, ...
    """
    if samples < 1 or samples > 1_000_000:
        raise ArgumentError(f"need 1 to 10^6 samples, got {samples}", field="--samples")
    rng = np.random.default_rng(seed)
    ranges = np.array([spec.joint_range(n) for n in spec.joint_names])
    qs = rng.uniform(ranges[:, 0], ranges[:, 1], size=(samples, len(ranges)))
    return [(f"sample{i}", tuple(float(v) for v in row)) for i, row in enumerate(qs)]


def resolve_configurations(
    spec: ModelSpec, configurations: Sequence | None
) -> list[tuple[str, tuple[float, ...]]]:
    """Normalise configurations: names of the model, ``(name, q)`` pairs or bare q vectors."""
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
        raise ConfigurationError("no configurations to design for", field="--configs")
    return out


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class DesignReport:
    """Figures of one isolator (or of rigid wheels) over the configurations (worst case).

    Attributes:
        label: ``rigid wheels``, ``current`` or ``recommended``.
        stiffness: Isolator stiffness [N/m] (None for rigid wheels).
        damping: Isolator damping [N s/m] (None for rigid wheels).
        damping_ratio: Isolator damping ratio on ``M[z_s, z_s]`` (None for rigid wheels).
        static_sag_m: Static isolator deflection under the sprung weight ``m g / k`` [m].
        isolator_frequency_hz: Lowest, over the configurations, natural frequency of the mode
            dominated by ``z_s`` [Hz] (None for rigid wheels).
        first_arm_frequency_hz: Lowest natural frequency of a mode dominated by an arm joint [Hz].
        peak_transmissibility: Largest ``|ee_z / ground|`` on the grid, worst configuration.
        peak_frequency_hz: Its frequency [Hz].
        peak_configuration: The configuration where it occurs.
        rms_displacement_m: Largest RMS tool (ee_z) displacement on the floor [m].
        rms_acceleration_m_s2: Largest RMS tool acceleration on the floor [m/s^2].
        rms_configuration: The configuration of the largest RMS displacement.
        rms_ee_x_m: RMS ``ee_x`` on the travelling profile [m], at ``rms_3d_configuration``
            (None for a heave model or without a speed).
        rms_ee_y_m: RMS ``ee_y`` there [m].
        rms_ee_z_m: RMS ``ee_z`` there [m].
        rms_3d_m: Largest 3-D RMS tool displacement ``sqrt(x^2 + y^2 + z^2)`` [m].
        rms_3d_configuration: The configuration where it occurs.
    """

    label: str
    stiffness: float | None
    damping: float | None
    damping_ratio: float | None
    static_sag_m: float
    isolator_frequency_hz: float | None
    first_arm_frequency_hz: float | None
    peak_transmissibility: float
    peak_frequency_hz: float
    peak_configuration: str
    rms_displacement_m: float
    rms_acceleration_m_s2: float
    rms_configuration: str
    rms_ee_x_m: float | None = None
    rms_ee_y_m: float | None = None
    rms_ee_z_m: float | None = None
    rms_3d_m: float | None = None
    rms_3d_configuration: str | None = None

    def to_dict(self) -> dict:
        """JSON-ready dict (the dataclass fields)."""
        return dataclasses.asdict(self)


@dataclass(frozen=True, eq=False)
class Tradeoff:
    """Best objective at each stiffness over the stiffness bounds (sag limit ignored).

    Attributes:
        stiffness: Stiffness values [N/m], ascending.
        static_sag_m: Static sag ``m g / k`` at each [m].
        damping_ratio: Best damping ratio at each (within the damping-ratio bounds).
        value: Best objective value at each.
        feasible: Whether each satisfies the sag limit.
    """

    stiffness: np.ndarray
    static_sag_m: np.ndarray
    damping_ratio: np.ndarray
    value: np.ndarray
    feasible: np.ndarray

    def to_dict(self) -> dict:
        """JSON-ready dict of lists."""
        return {f.name: getattr(self, f.name).tolist() for f in dataclasses.fields(self)}


@dataclass(frozen=True, eq=False)
class IsolatorDesign:
    """The recommended isolator and how it compares.

    Attributes:
        stiffness: Recommended stiffness [N/m].
        damping: Recommended damping [N s/m].
        damping_ratio: Its damping ratio on ``M[z_s, z_s]``.
        static_sag_m: Its static sag ``m g / k`` [m].
        objective: ``peak``, ``rms`` or ``rms3d``.
        value: Worst-case objective value (peak |ee_z/ground| [m/m], RMS ee_z [m] or 3-D
            RMS tool displacement [m]).
        active_constraints: Constraints the answer lies on (names of :data:`CONSTRAINTS`).
        worst_configuration: The configuration that sets the value.
        before: The current isolator (or rigid wheels if the model had none).
        after: The recommended isolator.
        rigid: Rigid wheels.
        tradeoff: Objective against static sag over the stiffness bounds.
        bounds: The constraints.
        stiffness_range: Feasible stiffness interval [N/m].
        evaluations: Objective evaluations of the search.
        problem: The prepared problem (responses of any candidate).
    """

    stiffness: float
    damping: float
    damping_ratio: float
    static_sag_m: float
    objective: str
    value: float
    active_constraints: tuple[str, ...]
    worst_configuration: str
    before: DesignReport
    after: DesignReport
    rigid: DesignReport
    tradeoff: Tradeoff
    bounds: SearchBounds
    stiffness_range: tuple[float, float]
    evaluations: int
    problem: IsolatorProblem

    @property
    def spec(self) -> ModelSpec:
        """The model with the recommended isolator."""
        return self.problem.spec_with(self.stiffness, self.damping)

    @property
    def mounts(self) -> str:
        """How the mounts were searched: ``scaled`` or ``symmetric``."""
        return self.problem.mount_mode

    @property
    def mount_stiffness(self) -> tuple[float, ...]:
        """Stiffness of each mount of the answer [N/m] (one value: the isolator, no mounts)."""
        iso = self.spec.isolator
        return tuple(m.stiffness for m in iso.mounts) if iso.mounts else (iso.stiffness,)

    @property
    def mount_damping(self) -> tuple[float, ...]:
        """Damping of each mount of the answer [N s/m]."""
        iso = self.spec.isolator
        if not iso.mounts:
            return (self.damping,)
        return tuple(self.damping * k / self.stiffness for k in self.mount_stiffness)

    def verification(self) -> float:
        """Relative difference between the fast response of the answer at the worst
        configuration and a fresh linearisation of the model with that isolator (for a
        rocking platform with a speed, the 3-D travelling-profile responses too)."""
        from platvib.analysis.frf import frf
        from platvib.analysis.linear import linearize

        p = self.problem
        i = p.names.index(self.worst_configuration)
        lin = linearize(self.spec, p.qs[i])
        fresh = frf(lin, p.output, p.frequency_hz).response[0]
        fast = p.response(self.stiffness, self.damping)[i]
        error = float(np.max(np.abs(fast - fresh)) / np.max(np.abs(fresh)))
        if p.has_tool3d:
            fresh3 = p.direct_tool_responses(lin)
            fast3 = p.tool_responses(self.stiffness, self.damping)[:, :, i]
            error = max(error, float(np.max(np.abs(fast3 - fresh3)) / np.max(np.abs(fresh3))))
        return error

    def responses(self):
        """Frequency responses at the worst configuration: rigid wheels, current (or None),
        recommended, over the objective's grid."""
        from platvib.analysis.frf import FrequencyResponse, frf
        from platvib.analysis.linear import linearize

        p = self.problem
        i = p.names.index(self.worst_configuration)
        freq = p.frequency_hz
        rigid = frf(linearize(p.spec.rigid(), p.qs[i]), p.output, freq)

        def fast(k: float, c: float) -> FrequencyResponse:
            return FrequencyResponse(
                frequency_hz=freq,
                response=p.response(k, c)[i : i + 1],
                outputs=(p.output,),
                input_name=p.input_name,
                units=("m/m",),
            )

        current = None
        if self.before.stiffness is not None:
            if p.mount_mode == "symmetric":  # the model's mounts need not be symmetric
                current = frf(linearize(p.original_spec, p.qs[i]), p.output, freq)
            else:
                current = fast(self.before.stiffness, self.before.damping)
        return rigid, current, fast(self.stiffness, self.damping)

    def to_dict(self) -> dict:
        """JSON-ready dict with the keys of ``platvib isolate --json``."""
        p = self.problem
        doc = {
            "stiffness": self.stiffness,
            "damping": self.damping,
            "damping_ratio": self.damping_ratio,
            "static_sag_m": self.static_sag_m,
            "objective": self.objective,
            "value": self.value,
            "before": self.before.to_dict(),
            "after": self.after.to_dict(),
            "active_constraints": list(self.active_constraints),
            "rigid": self.rigid.to_dict(),
            "worst_configuration": self.worst_configuration,
            "model": p.spec.name,
            "input": p.input_name,
            "output": p.output,
            "configurations": {n: list(q) for n, q in zip(p.names, p.qs)},
            "frequency_hz": [float(p.frequency_hz[0]), float(p.frequency_hz[-1])],
            "points": int(p.frequency_hz.size),
            "floor": p.psd.label,
            "rms_band_hz": list(p.band_hz),
            "rms_points": int(p.rms_frequency_hz.size),
            "rms_half_grid_change": p.rms_convergence(self.stiffness, self.damping),
            "sprung_mass_kg": p.sprung_mass,
            "sprung_weight_n": p.weight,
            "bounds": dataclasses.asdict(self.bounds),
            "stiffness_range": list(self.stiffness_range),
            "evaluations": self.evaluations,
            "tradeoff": self.tradeoff.to_dict(),
        }
        if p.rocking:
            doc["mounts"] = p.mount_mode
            doc["mount_count"] = p.mount_count
            doc["mount_stiffness"] = list(self.mount_stiffness)
            doc["mount_damping"] = list(self.mount_damping)
        if p.has_tool3d:
            a = self.after
            doc["speed"] = p.speed
            doc["track_coherence"] = p.track_coherence
            doc["rms_ee_x_m"], doc["rms_ee_y_m"] = a.rms_ee_x_m, a.rms_ee_y_m
            doc["rms_ee_z_m"], doc["rms_3d_m"] = a.rms_ee_z_m, a.rms_3d_m
            doc["rms3d_half_grid_change"] = p.tool3d_convergence(self.stiffness, self.damping)
        return doc


# --------------------------------------------------------------------------- the problem


class IsolatorProblem:
    """Per-configuration responses prepared once; any isolator ``(k, c)`` evaluated fast.

    Args:
        spec: The model, with an isolator (see :func:`prepare_spec`).
        configurations: Names of the model's configurations, ``(name, q)`` pairs or q vectors.
        objective: ``peak`` or ``rms``.
        frequency_hz: Grid of the peak objective [Hz] (default 200 log points over 1-100 Hz).
        psd: Ground PSD of the RMS figures (default ISO 8608 class C at 1 m/s).
        band_hz: Band of the RMS figures [Hz].
        rms_points: Nodes of the RMS quadrature (odd; Simpson in ln f).
        output: The tool output (``ee_z``).
        reference_stiffness: Stiffness the responses are solved at [N/m] (default the model's).
        mounts: ``scaled`` (every mount scaled together, the model's ratios kept) or
            ``symmetric`` (one stiffness and one damping for every mount; rocking platforms).
        speed: Travel speed of the travelling profile [m/s] (default the PSD's speed, if it
            has one): the 3-D RMS figures of a rocking platform.
        track_coherence: Left-right track correlation coefficient in [0, 1] (0: uncorrelated).
    """

    def __init__(
        self,
        spec: ModelSpec,
        configurations: Sequence | None = None,
        *,
        objective: str = "peak",
        frequency_hz: np.ndarray | None = None,
        psd: GroundPSD | None = None,
        band_hz: Sequence[float] = DEFAULT_BAND_HZ,
        rms_points: int = RMS_POINTS,
        output: str = "ee_z",
        reference_stiffness: float | None = None,
        mounts: str = "scaled",
        speed: float | None = None,
        track_coherence: float = 0.0,
    ):
        from platvib.analysis.linear import linearize

        if spec.isolator is None:
            raise ArgumentError(
                "the model has no [isolator] section: give --isolator-mass KG (the unsprung "
                "mass) to add one",
                file=spec.source,
                field="isolator",
            )
        if objective not in OBJECTIVES:
            raise ArgumentError(
                f"unknown objective {objective!r} (valid: {', '.join(OBJECTIVES)})",
                field="--objective",
            )
        if mounts not in MOUNT_MODES:
            raise ArgumentError(
                f"unknown mount search {mounts!r} (valid: {', '.join(MOUNT_MODES)})",
                field="--mounts",
            )
        self.rocking = bool(spec.platform.rocking)
        if not self.rocking and (objective == "rms3d" or mounts == "symmetric"):
            what = "--objective rms3d" if objective == "rms3d" else "--mounts symmetric"
            raise ArgumentError(
                f"{what} needs a rocking platform ([platform] motion = 'heave-pitch-roll' "
                "with [[isolator.mounts]]); this model only heaves",
                file=spec.source,
                field="--objective" if objective == "rms3d" else "--mounts",
            )
        if mounts == "symmetric" and not spec.isolator.mounts:
            raise ArgumentError(
                "--mounts symmetric needs [[isolator.mounts]]",
                file=spec.source,
                field="isolator.mounts",
            )
        self.mount_mode = mounts
        self.mount_count = len(spec.isolator.mounts) if spec.isolator.mounts else 1
        self.original_spec = spec
        self.objective_name = objective
        self.output = output
        self.psd = psd if psd is not None else iso8608("C", 1.0)
        self.band_hz = check_band(band_hz)
        self.psd.check_band(self.band_hz)
        if frequency_hz is None:
            frequency_hz = np.geomspace(1.0, 100.0, 200)
        self.frequency_hz = np.asarray(frequency_hz, dtype=float)
        if (
            self.frequency_hz.ndim != 1
            or self.frequency_hz.size < 1
            or np.any(self.frequency_hz <= 0)
        ):
            raise ArgumentError(
                "the frequency grid must be positive frequencies", field="--fmin/--fmax"
            )
        self.rms_frequency_hz, self.rms_weights = quadrature(self.band_hz, rms_points)
        if (rms_points - 1) % 4:
            raise ArgumentError(f"rms_points must be 4 m + 1, got {rms_points}", field="rms_points")
        self._half_weights = _half_weights(self.rms_frequency_hz)
        self.rms_psd = np.asarray(self.psd(self.rms_frequency_hz), dtype=float)
        if speed is None:
            speed = getattr(self.psd, "speed", None)
        if speed is not None:
            speed = float(speed)
            if not math.isfinite(speed) or speed <= 0:
                raise ArgumentError(f"must be a speed > 0 [m/s], got {speed:g}", field="--speed")
        if objective == "rms3d" and speed is None:
            raise ArgumentError(
                "--objective rms3d needs the travel speed of the profile", field="--speed"
            )
        self.speed = speed
        self.has_tool3d = self.rocking and speed is not None
        from platvib.analysis.responses import check_coherence

        gamma = check_coherence(track_coherence)
        if gamma.ndim:
            raise ArgumentError("the track coherence must be one number", field="--track-coherence")
        self.track_coherence = float(gamma)

        configs = resolve_configurations(spec, configurations)
        if len(configs) > MAX_CONFIGURATIONS:
            raise ArgumentError(
                f"{len(configs)} configurations exceed the cap of {MAX_CONFIGURATIONS} of an "
                "isolator search (memory); use a representative subset",
                field="--samples",
            )
        self.names = [n for n, _ in configs]
        self.qs = [tuple(q) for _, q in configs]
        self.current = spec.isolator
        self.input_name = spec.input_dof()
        self.gravity = spec.gravity if spec.gravity > 0 else STANDARD_GRAVITY

        # the reference isolator: well damped, so that no candidate cancels a large response
        probe = linearize(spec, self.qs[0])
        i_s = probe.dof_names.index("z_s")
        self.sprung_mass = float(probe.M_full[i_s, i_s])
        self.weight = self.sprung_mass * self.gravity
        k0 = float(reference_stiffness or spec.isolator.stiffness)
        c0 = 2.0 * _REFERENCE_ZETA * math.sqrt(k0 * self.sprung_mass)
        self.k_ref, self.c_ref = k0, c0
        if mounts == "symmetric":
            n_m = self.mount_count
            self.spec = spec.with_mounts(stiffness=k0 / n_m, damping=c0 / n_m)
            # K = K_rest + (k / N) G: per unit total stiffness and damping G / N
            self.index, g_mat = mount_update(linearize(self.spec, self.qs[0]))
            self.K_b = self.C_b = g_mat / n_m
        else:
            self.spec = spec.with_isolator(stiffness=k0, damping=c0)
            # where the isolator acts: K = K0 + (k - k0) K_b, C = C0 + (c - c0) C_b on the
            # free DOFs `index` (z_s; with a rocking platform z_s, pitch_s, roll_s)
            self.index, self.K_b, self.C_b = _isolator_directions(self.spec, self.qs[0], k0, c0)
        self.rank = len(self.index)
        if self.has_tool3d:
            self._track_setup()
        tool3d = []

        grids = {"peak": TWO_PI * self.frequency_hz, "rms": TWO_PI * self.rms_frequency_hz}
        self._omega = grids
        parts: dict[str, list] = {g: [] for g in grids}
        self.linear = []
        for name, q in zip(self.names, self.qs):
            lin = linearize(self.spec, q)
            _check_stable(lin, name)
            if abs(lin.M_full[i_s, i_s] - self.sprung_mass) > 1e-9 * self.sprung_mass:
                raise RuntimeError("internal: M[z_s, z_s] differs between configurations")
            self.linear.append(lin)
            rows, direct = lin.output_map([output])
            for g, omega in grids.items():
                parts[g].append(_solve_reference(lin, omega, self.index, rows[0], direct[0]))
            if self.has_tool3d:
                tool3d.append(self._solve_tracks(lin))
        # per grid: y0 (cfg, f), G = E D0^-1 U (cfg, f, r), A = U^T x0 (cfg, f, r),
        # B = U^T D0^-1 U (cfg, f, r, r)
        self._y0, self._g, self._a, self._b = ({} for _ in range(4))
        for g in grids:
            self._y0[g], self._g[g], self._a[g], self._b[g] = (
                np.array([p[j] for p in parts[g]]) for j in range(4)
            )
        if self.rank > 1:  # Delta B = dk K_b B + i omega dc C_b B: precompute both products,
            # component-first (r, r, cfg, f) so that a candidate costs elementwise operations
            self._wood = {}
            for g in grids:
                b, a = self._b[g], self._a[g]
                self._wood[g] = (
                    np.moveaxis(self.K_b @ b, (2, 3), (0, 1)).copy(),
                    np.moveaxis(self.C_b @ b, (2, 3), (0, 1)).copy(),
                    np.moveaxis(a @ self.K_b.T, 2, 0).copy(),
                    np.moveaxis(a @ self.C_b.T, 2, 0).copy(),
                    np.moveaxis(self._g[g], 2, 0).copy(),
                )
        if self.has_tool3d:
            self._tool3d_arrays(tool3d)
        self.evaluations = 0

    # ---------------------------------------------------------------- basics
    @property
    def n_configurations(self) -> int:
        """Number of configurations."""
        return len(self.names)

    def damping(self, stiffness: float, zeta: float) -> float:
        """Damping ``c = 2 zeta sqrt(k M[z_s, z_s])`` [N s/m]."""
        return 2.0 * zeta * math.sqrt(stiffness * self.sprung_mass)

    def static_sag(self, stiffness: float) -> float:
        """Static isolator deflection under the sprung weight ``m g / k`` [m]."""
        return self.weight / stiffness

    def response(self, stiffness: float, damping: float, grid: str = "peak") -> np.ndarray:
        """Complex ``ee_z / ground`` at every configuration and frequency of a grid.

        Args:
            stiffness: Isolator stiffness [N/m].
            damping: Isolator damping [N s/m].
            grid: ``peak`` (the objective's frequencies) or ``rms`` (the quadrature nodes).

        Returns:
            Shape ``(configurations, frequencies)``.
        """
        omega = self._omega[grid]
        dk, dc = stiffness - self.k_ref, damping - self.c_ref
        if self.rank == 1:  # Sherman-Morrison
            kappa = dk * self.K_b[0, 0] + 1j * omega * (dc * self.C_b[0, 0])
            a, b, g = self._a[grid][..., 0], self._b[grid][..., 0, 0], self._g[grid][..., 0]
            return self._y0[grid] - g * (kappa * a / (1.0 + kappa * b))
        # Woodbury: y = y0 - G (I + Delta B)^-1 Delta A, Delta = dk K_b + i omega dc C_b
        kb_b, cb_b, kb_a, cb_a, g = self._wood[grid]
        jwc = 1j * omega * dc
        lhs = dk * kb_b + jwc * cb_b
        for i in range(self.rank):
            lhs[i, i] += 1.0
        z = _small_solve(lhs, dk * kb_a + jwc * cb_a)
        return self._y0[grid] - np.sum(g * z, axis=0)

    def peaks(self, stiffness: float, damping: float) -> tuple[np.ndarray, np.ndarray]:
        """Peak ``|ee_z / ground|`` per configuration and its frequency [Hz]."""
        mag = np.abs(self.response(stiffness, damping))
        idx = np.argmax(mag, axis=1)
        return mag[np.arange(mag.shape[0]), idx], self.frequency_hz[idx]

    def mean_squares(
        self, stiffness: float, damping: float, power: int = 0, half: bool = False
    ) -> np.ndarray:
        """Mean square of ``d^p ee_z / dt^p`` on the floor per configuration.

        Args:
            stiffness: Isolator stiffness [N/m].
            damping: Isolator damping [N s/m].
            power: 0 displacement [m^2], 1 velocity, 2 acceleration [m^2/s^4].
            half: Use every other node (the convergence check).
        """
        h = self.response(stiffness, damping, "rms")
        w = self._half_weights if half else self.rms_weights
        return _mean_squares(h, self._omega["rms"], self.rms_psd, w, power)

    def values(self, stiffness: float, damping: float) -> np.ndarray:
        """Objective value at each configuration."""
        self.evaluations += 1
        if self.objective_name == "peak":
            return self.peaks(stiffness, damping)[0]
        if self.objective_name == "rms3d":
            return np.sqrt(self.tool_mean_squares(stiffness, damping).sum(axis=0))
        return np.sqrt(self.mean_squares(stiffness, damping))

    def objective(self, stiffness: float, zeta: float) -> float:
        """Worst-case objective over the configurations at ``(k, zeta)``."""
        return float(np.max(self.values(stiffness, self.damping(stiffness, zeta))))

    def linear_model(self, index: int, stiffness: float, damping: float):
        """The full linear model of configuration ``index`` with an isolator (no new
        linearisation: the z_s entries of K and C replaced)."""
        lin = self.linear[index]
        ix = np.ix_(self.index, self.index)
        k = lin.K.copy()
        c = lin.C.copy()
        ks = lin.K_spring.copy()
        k[ix] += (stiffness - self.k_ref) * self.K_b
        c[ix] += (damping - self.c_ref) * self.C_b
        ks[ix] += (stiffness - self.k_ref) * self.K_b
        return dataclasses.replace(lin, K=k, C=c, K_spring=ks, _cache={})

    def spec_with(self, stiffness: float, damping: float) -> ModelSpec:
        """The model with an isolator of total stiffness [N/m] and damping [N s/m]: mounts
        scaled together (``scaled``) or each mount ``k / N``, ``c / N`` (``symmetric``)."""
        if self.mount_mode == "symmetric":
            n = self.mount_count
            return self.spec.with_mounts(stiffness=stiffness / n, damping=damping / n)
        return self.spec.with_isolator(stiffness=stiffness, damping=damping)

    # ---------------------------------------------------------------- 3-D, travelling
    def _track_setup(self) -> None:
        """Wheel coefficients of the two track columns (sum and difference of the left and
        right tracks, each wheel delayed behind the front axle) and their PSD weights."""
        from platvib.model.platform import track_index, travelling_weights

        omega = self._omega_rms = TWO_PI * self.rms_frequency_hz
        delayed = travelling_weights(self.spec, omega, self.speed)  # (N, F)
        sign = np.where(track_index(self.spec) == 0, 1.0, -1.0)[:, None]
        gamma = self.track_coherence
        cols = [(0.5 * (1.0 + gamma), delayed), (0.5 * (1.0 - gamma), delayed * sign)]
        cols = [(w, c) for w, c in cols if w > 0]
        self._track_cw = np.array([w for w, _ in cols])
        self._track_coef = np.array([c for _, c in cols])  # (J, N, F)

    def _solve_tracks(self, lin):
        """Reference solves of one configuration for the track columns: ``y0`` (F, 3, J),
        ``G = E D0^-1 U`` (F, 3, r), ``A = U^T x0`` (F, r, J), ``B = U^T D0^-1 U`` (F, r, r)."""
        omega = self._omega_rms
        big_m, big_c, big_k, _ = lin.input_matrices()
        rows, direct = lin.output_map_inputs(TOOL_AXES)
        jw = 1j * omega[:, None, None]
        wheel_rhs = big_k[None] + jw * big_c[None] - (omega * omega)[:, None, None] * big_m[None]
        coef = self._track_coef
        n_cols, r = coef.shape[0], self.rank
        rhs = np.zeros((omega.size, lin.n, n_cols + r), dtype=complex)
        rhs[:, :, :n_cols] = np.einsum("fni,jif->fnj", wheel_rhs, coef)
        for j, i in enumerate(self.index):
            rhs[:, i, n_cols + j] = 1.0
        dyn = lin.K[None] + jw * lin.C[None] + (jw * jw) * lin.M[None]
        sol = np.linalg.solve(dyn, rhs)
        x0, u = sol[:, :, :n_cols], sol[:, :, n_cols:]
        y0 = np.einsum("pn,fnj->fpj", rows, x0) + np.einsum("pi,jif->fpj", direct, coef)
        g = np.einsum("pn,fnr->fpr", rows, u)
        return y0, g, x0[:, self.index, :], u[:, self.index, :]

    def _tool3d_arrays(self, parts: list) -> None:
        """Stack the per-configuration track solves component-first, ``(.., cfg, F)``."""
        y0, g, a, b = (np.array([p[j] for p in parts]) for j in range(4))
        self._t_y0 = np.moveaxis(y0, (2, 3), (0, 1)).copy()  # (3, J, cfg, F)
        self._t_g = np.moveaxis(g, (2, 3), (0, 1)).copy()  # (3, r, cfg, F)
        self._t_kb_b = np.moveaxis(self.K_b @ b, (2, 3), (0, 1)).copy()  # (r, r, cfg, F)
        self._t_cb_b = np.moveaxis(self.C_b @ b, (2, 3), (0, 1)).copy()
        self._t_kb_a = np.moveaxis(self.K_b @ a, (2, 3), (0, 1)).copy()  # (r, J, cfg, F)
        self._t_cb_a = np.moveaxis(self.C_b @ a, (2, 3), (0, 1)).copy()
        # the mounts' damping follows their stiffness (symmetric, or scaled with the damping
        # shared in proportion to the stiffness): C_b = K_b up to the finite differences
        scale = np.abs(self.K_b).max()
        self._t_same = bool(np.allclose(self.C_b, self.K_b, rtol=1e-10, atol=1e-12 * scale))
        self._t_modal = None
        if self._t_same:
            # Delta = kappa K_b with one scalar kappa = dk + i omega dc per frequency: with
            # K_b B = V diag(lambda) V^-1 (once per node), (I + kappa K_b B)^-1 kappa K_b A
            # = V diag(kappa / (1 + kappa lambda)) V^-1 K_b A, so a candidate costs r scalar
            # factors and r rank-one terms P_m = (G V)_m (V^-1 K_b A)_m per node. Used only
            # where the eigenvectors are well conditioned (else the 3x3 solve below).
            w_mat = self.K_b @ b
            lam, vec = np.linalg.eig(w_mat)
            if np.all(np.isfinite(lam)) and np.max(np.linalg.cond(vec)) < 1e6:
                gv = g @ vec  # (cfg, F, 3, r)
                vka = np.linalg.solve(vec, self.K_b @ a)  # (cfg, F, r, J)
                terms = gv[..., :, :, None] * vka[..., None, :, :]  # (cfg, F, 3, r, J)
                self._t_modal = (
                    np.moveaxis(lam, 2, 0).copy(),  # (r, cfg, F)
                    np.moveaxis(terms, (3, 2, 4), (0, 1, 2)).copy(),  # (r, 3, J, cfg, F)
                )

    def tool_responses(self, stiffness: float, damping: float) -> np.ndarray:
        """Tool ``(ee_x, ee_y, ee_z)`` responses to the track columns on the RMS grid.

        Column 0 is the sum of the left and right tracks' profiles, column 1 (if the
        coherence is below 1) their difference; each wheel sees its track delayed.

        Returns:
            Shape ``(3, columns, configurations, frequencies)`` [m/m].
        """
        if not self.has_tool3d:
            raise ArgumentError(
                "3-D tool responses need a rocking platform and a speed", field="--speed"
            )
        omega = self._omega_rms
        dk, dc = stiffness - self.k_ref, damping - self.c_ref
        if self._t_modal is not None:
            lam, terms = self._t_modal
            kappa = dk + 1j * omega * dc
            factor = kappa / (1.0 + kappa * lam)  # (r, cfg, F)
            y = self._t_y0.copy()
            for m in range(self.rank):
                y -= factor[m] * terms[m]
            return y
        if self._t_same:  # C_b = K_b: Delta = (dk + i omega dc) K_b, one product each
            kappa = dk + 1j * omega * dc
            lhs = kappa * self._t_kb_b
            rhs = kappa * self._t_kb_a
        else:
            jwc = 1j * omega * dc
            lhs = dk * self._t_kb_b + jwc * self._t_cb_b
            rhs = dk * self._t_kb_a + jwc * self._t_cb_a
        for i in range(self.rank):
            lhs[i, i] += 1.0
        z = _small_solve(lhs, rhs)  # (r, J, cfg, F)
        y = self._t_y0.copy()
        for i in range(self.rank):
            y -= self._t_g[:, i][:, None] * z[i][None]
        return y

    def _tool_ms(self, h: np.ndarray, power: int = 0, half: bool = False) -> np.ndarray:
        """Mean squares per axis from track-column responses ``(3, J, ..., F)``."""
        w = (self._half_weights if half else self.rms_weights) * self.rms_psd
        if power:
            w = w * self._omega_rms ** (2 * power)
        power2 = h.real**2 + h.imag**2
        return np.einsum("j,pj...f,f->p...", self._track_cw, power2, w)

    def tool_mean_squares(
        self, stiffness: float, damping: float, power: int = 0, half: bool = False
    ) -> np.ndarray:
        """Mean squares of the tool ``(ee_x, ee_y, ee_z)`` on the travelling profile.

        Args:
            stiffness: Total isolator stiffness [N/m].
            damping: Total isolator damping [N s/m].
            power: 0 displacement [m^2], 2 acceleration [m^2/s^4].
            half: Use every other node (the convergence check).

        Returns:
            Shape ``(3, configurations)``.
        """
        return self._tool_ms(self.tool_responses(stiffness, damping), power, half)

    def direct_tool_responses(self, lin) -> np.ndarray:
        """The track-column tool responses of one linear model, by the package's per-wheel
        responses (:func:`platvib.analysis.frf.frf_wheels`): shape ``(3, columns, frequencies)``."""
        from platvib.analysis.frf import frf_wheels

        h_w = frf_wheels(lin, TOOL_AXES, self.rms_frequency_hz)
        return np.einsum("pif,jif->pjf", h_w, self._track_coef)

    def tool3d_convergence(self, stiffness: float, damping: float) -> float:
        """Largest relative change of the 3-D mean square between the half and the full grid."""
        full = self.tool_mean_squares(stiffness, damping).sum(axis=0)
        half = self.tool_mean_squares(stiffness, damping, half=True).sum(axis=0)
        return float(np.max(np.abs(full - half) / np.maximum(full, 1e-300)))

    def _tool3d_fields(self, ms: np.ndarray) -> dict:
        """The 3-D fields of a :class:`DesignReport` from mean squares ``(3, cfg)``."""
        if ms is None:
            return {}
        total = ms.sum(axis=0)
        i = int(np.argmax(total))
        return {
            "rms_ee_x_m": float(math.sqrt(ms[0, i])),
            "rms_ee_y_m": float(math.sqrt(ms[1, i])),
            "rms_ee_z_m": float(math.sqrt(ms[2, i])),
            "rms_3d_m": float(math.sqrt(total[i])),
            "rms_3d_configuration": self.names[i],
        }

    def direct_report(self, label: str, spec: ModelSpec) -> DesignReport:
        """Before/after figures of the isolator of ``spec`` by fresh linearisations (any
        mounts, e.g. a model's unequal ones in a symmetric search), on the same grids."""
        from platvib.analysis.frf import frf
        from platvib.analysis.linear import damping_coefficient, linearize
        from platvib.analysis.modes import dominant_dofs, modes

        iso = spec.isolator
        k = iso.stiffness
        c = damping_coefficient(k, iso.damping, iso.damping_ratio, self.sprung_mass)
        omega = self._omega["rms"]
        peaks, at, rms_d, rms_a, iso_f, arm_f, ms3 = [], [], [], [], [], [], []
        for q in self.qs:
            lin = linearize(spec, q)
            h = frf(lin, self.output, self.frequency_hz).response[0]
            i = int(np.argmax(np.abs(h)))
            peaks.append(abs(h[i]))
            at.append(self.frequency_hz[i])
            hr = frf(lin, self.output, self.rms_frequency_hz).response
            rms_d.append(math.sqrt(_mean_squares(hr, omega, self.rms_psd, self.rms_weights, 0)[0]))
            rms_a.append(math.sqrt(_mean_squares(hr, omega, self.rms_psd, self.rms_weights, 2)[0]))
            res = modes(lin)
            fi, fa = _isolator_and_arm_frequency(res, dominant_dofs(res))
            iso_f.append(fi)
            arm_f.append(fa)
            if self.has_tool3d:
                ms3.append(self._tool_ms(self.direct_tool_responses(lin)))
        return self._design_report(
            label, k, c, peaks, at, rms_d, rms_a, iso_f, arm_f, np.array(ms3).T if ms3 else None
        )

    def _design_report(
        self, label, k, c, peaks, at, rms_d, rms_a, iso_f, arm_f, tool_ms
    ) -> DesignReport:
        """A :class:`DesignReport` from per-configuration figures: worst case over them."""
        ip, ir = int(np.argmax(peaks)), int(np.argmax(rms_d))
        return DesignReport(
            label=label,
            stiffness=float(k),
            damping=float(c),
            damping_ratio=damping_ratio(k, c, self.sprung_mass),
            static_sag_m=self.static_sag(k),
            isolator_frequency_hz=_min_or_none(iso_f),
            first_arm_frequency_hz=_min_or_none(arm_f),
            peak_transmissibility=float(peaks[ip]),
            peak_frequency_hz=float(at[ip]),
            peak_configuration=self.names[ip],
            rms_displacement_m=float(rms_d[ir]),
            rms_acceleration_m_s2=float(np.max(rms_a)),
            rms_configuration=self.names[ir],
            **self._tool3d_fields(tool_ms),
        )

    # ---------------------------------------------------------------- reports
    def report(self, label: str, stiffness: float, damping: float) -> DesignReport:
        """Before/after figures of one isolator over the configurations."""
        from platvib.analysis.modes import dominant_dofs, modes

        peak, at = self.peaks(stiffness, damping)
        rms_d = np.sqrt(self.mean_squares(stiffness, damping, 0))
        rms_a = np.sqrt(self.mean_squares(stiffness, damping, 2))
        iso_f, arm_f = [], []
        for i in range(self.n_configurations):
            res = modes(self.linear_model(i, stiffness, damping))
            fi, fa = _isolator_and_arm_frequency(res, dominant_dofs(res))
            iso_f.append(fi)
            arm_f.append(fa)
        tool_ms = self.tool_mean_squares(stiffness, damping) if self.has_tool3d else None
        return self._design_report(
            label, stiffness, damping, peak, at, rms_d, rms_a, iso_f, arm_f, tool_ms
        )

    def rigid_report(self) -> DesignReport:
        """The same figures for rigid wheels (the model without its isolator)."""
        from platvib.analysis.frf import frf
        from platvib.analysis.linear import linearize
        from platvib.analysis.modes import dominant_dofs, modes

        rigid = self.spec.rigid()
        peaks, at, rms_d, rms_a, arm_f, ms3 = [], [], [], [], [], []
        for q in self.qs:
            lin = linearize(rigid, q)
            if self.has_tool3d:
                ms3.append(self._tool_ms(self.direct_tool_responses(lin)))
            h = frf(lin, self.output, self.frequency_hz).response[0]
            i = int(np.argmax(np.abs(h)))
            peaks.append(abs(h[i]))
            at.append(self.frequency_hz[i])
            hr = frf(lin, self.output, self.rms_frequency_hz).response
            omega = self._omega["rms"]
            rms_d.append(math.sqrt(_mean_squares(hr, omega, self.rms_psd, self.rms_weights, 0)[0]))
            rms_a.append(math.sqrt(_mean_squares(hr, omega, self.rms_psd, self.rms_weights, 2)[0]))
            res = modes(lin)
            arm_f.append(_isolator_and_arm_frequency(res, dominant_dofs(res))[1])
        ip, ir = int(np.argmax(peaks)), int(np.argmax(rms_d))
        return DesignReport(
            label="rigid wheels",
            stiffness=None,
            damping=None,
            damping_ratio=None,
            static_sag_m=0.0,
            isolator_frequency_hz=None,
            first_arm_frequency_hz=_min_or_none(arm_f),
            peak_transmissibility=float(peaks[ip]),
            peak_frequency_hz=float(at[ip]),
            peak_configuration=self.names[ip],
            rms_displacement_m=float(rms_d[ir]),
            rms_acceleration_m_s2=float(max(rms_a)),
            rms_configuration=self.names[ir],
            **self._tool3d_fields(np.array(ms3).T if ms3 else None),
        )

    def rms_convergence(self, stiffness: float, damping: float) -> float:
        """Largest relative change of the RMS mean squares between the half and the full grid."""
        change = 0.0
        for power in (0, 2):
            full = self.mean_squares(stiffness, damping, power)
            half = self.mean_squares(stiffness, damping, power, half=True)
            change = max(change, float(np.max(np.abs(full - half) / np.maximum(full, 1e-300))))
        return change


def _solve_reference(lin, omega: np.ndarray, index: list[int], row: np.ndarray, direct: float):
    """At each omega: output y0 = E x0 + e, G = E D0^-1 U, A = U^T x0 and B = U^T D0^-1 U,
    with x0 = D0^-1 r the response to the ground and U the unit columns of ``index``."""
    n, r = lin.n, len(index)
    jw = 1j * omega[:, None, None]
    dyn = lin.K[None] + jw * lin.C[None] + (jw * jw) * lin.M[None]
    rhs = np.zeros((omega.size, n, 1 + r), dtype=complex)
    rhs[:, :, 0] = (
        lin.b_k[None]
        + 1j * omega[:, None] * lin.b_c[None]
        - (omega * omega)[:, None] * lin.b_m[None]
    )
    for j, i in enumerate(index):
        rhs[:, i, 1 + j] = 1.0
    sol = np.linalg.solve(dyn, rhs)
    x0, u = sol[:, :, 0], sol[:, :, 1:]
    y0 = x0 @ row + direct
    g = np.einsum("n,fnr->fr", row, u)
    return y0, g, x0[:, index], u[:, index, :]


def _small_solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve stacks of small systems ``a x = b`` stored component-first: ``a`` is
    ``(r, r, ...)``, ``b`` is ``(r, ...)``. 1x1 to 3x3 by Cramer's rule in elementwise
    operations (numpy's batched LAPACK call costs more per tiny matrix), larger by LAPACK."""
    r = a.shape[0]
    if r == 1:
        return b / a[0]
    if r == 2:
        det = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
        return np.stack([b[0] * a[1, 1] - a[0, 1] * b[1], a[0, 0] * b[1] - b[0] * a[1, 0]]) / det
    if r == 3:
        c00 = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
        c01 = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
        c02 = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
        c10 = a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2]
        c11 = a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]
        c12 = a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]
        c20 = a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]
        c21 = a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2]
        c22 = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
        det = a[0, 0] * c00 + a[0, 1] * c01 + a[0, 2] * c02
        return (
            np.stack(
                [
                    c00 * b[0] + c10 * b[1] + c20 * b[2],
                    c01 * b[0] + c11 * b[1] + c21 * b[2],
                    c02 * b[0] + c12 * b[1] + c22 * b[2],
                ]
            )
            / det
        )
    am = np.moveaxis(a, (0, 1), (-2, -1))
    bm = np.moveaxis(b, 0, -1)[..., None]
    return np.moveaxis(np.linalg.solve(am, bm)[..., 0], -1, 0)


def _isolator_directions(spec: ModelSpec, q, k0: float, c0: float):
    """Free DOFs the isolator acts on and its stiffness and damping per unit k and c.

    For the heave platform that is ``z_s`` with unit entries. For a rocking platform the
    mounts act on ``z_s, pitch_s, roll_s``; the blocks per unit total stiffness and damping
    are read off two extra linearisations (the search scales every mount together,
    keeping the ratios of the model's mounts; a total damping is shared in proportion to
    the mount stiffness).
    """
    from platvib.analysis.linear import linearize

    lin0 = linearize(spec, q)
    if not getattr(spec.platform, "rocking", False):
        return [lin0.free_names.index("z_s")], np.ones((1, 1)), np.ones((1, 1))
    lin_k = linearize(spec.with_isolator(stiffness=2.0 * k0, damping=c0), q)
    lin_c = linearize(spec.with_isolator(stiffness=k0, damping=2.0 * c0), q)
    dk = (lin_k.K - lin0.K) / k0
    dc = (lin_c.C - lin0.C) / c0
    scale = max(np.abs(dk).max(), np.abs(dc).max())
    touched = (np.abs(dk) > 1e-12 * scale) | (np.abs(dc) > 1e-12 * scale)
    index = [i for i in range(lin0.n) if touched[i].any() or touched[:, i].any()]
    ix = np.ix_(index, index)
    return index, dk[ix], dc[ix]


def _mean_squares(h, omega, psd, weights, power: int) -> np.ndarray:
    g = np.abs(np.atleast_2d(h)) ** 2 * (psd * weights)
    if power:
        g = g * omega ** (2 * power)
    return g.sum(axis=1)


def _half_weights(frequency_hz: np.ndarray) -> np.ndarray:
    """Simpson weights on every other node of a quadrature grid (zeros between)."""
    sub = frequency_hz[::2]
    h2 = (math.log(sub[-1]) - math.log(sub[0])) / (sub.size - 1)
    base = np.full(sub.size, 2.0)
    base[1::2] = 4.0
    base[0] = base[-1] = 1.0
    w = np.zeros(frequency_hz.size)
    w[::2] = base * (h2 / 3.0) * sub
    return w


def _check_stable(lin, name: str) -> None:
    try:
        np.linalg.cholesky(lin.K)
    except np.linalg.LinAlgError:
        raise UnstableError(
            f"configuration {name!r} is statically unstable "
            "(gravity stiffness exceeds the springs)",
            file=lin.spec.source,
            field="q",
        ) from None


def _isolator_and_arm_frequency(res, dominant: list[int]) -> tuple[float | None, float | None]:
    names = res.linear.free_names
    arm = set(res.linear.spec.joint_names)
    freq = res.natural_frequencies_hz
    iso = [float(freq[i]) for i, d in enumerate(dominant) if names[d] == "z_s"]
    armf = [float(freq[i]) for i, d in enumerate(dominant) if names[d] in arm]
    return (min(iso) if iso else None), (min(armf) if armf else None)


def _min_or_none(values: list) -> float | None:
    vals = [v for v in values if v is not None]
    return min(vals) if vals else None


# --------------------------------------------------------------------------- the search


@dataclass(frozen=True)
class SearchPoint:
    """A point of the search: worst-case objective value at stiffness [N/m] and damping ratio."""

    value: float
    stiffness: float
    zeta: float


def search(
    problem: IsolatorProblem,
    bounds: SearchBounds = SearchBounds(),
    *,
    grid: tuple[int, int] = (17, 11),
    starts: int = 2,
) -> tuple[SearchPoint, tuple[float, float]]:
    """Minimise the worst-case objective over the feasible box of ``(ln k, zeta)``.

    A coarse grid (``grid`` = stiffness x damping-ratio points, bounds included), bounded
    Nelder-Mead from the ``starts`` best grid points, and Brent searches along the four
    edges of the box near their best grid point; the best point found wins.

    Returns:
        The best point and the feasible stiffness interval [N/m].
    """
    from scipy.optimize import minimize, minimize_scalar

    k_lo, k_hi = bounds.stiffness_range(problem.weight)
    z_lo, z_hi = bounds.zeta_min, bounds.zeta_max
    span_k = math.log(k_hi) - math.log(k_lo)
    span_z = z_hi - z_lo

    def point(s: float, t: float) -> tuple[float, float]:
        s = min(max(s, 0.0), 1.0)
        t = min(max(t, 0.0), 1.0)
        k = k_lo if span_k == 0 else math.exp(math.log(k_lo) + s * span_k)
        return k, z_lo + t * span_z

    cache: dict[tuple[float, float], float] = {}

    def fun(s: float, t: float) -> float:
        key = point(s, t)
        if key not in cache:
            cache[key] = problem.objective(*key)
        return cache[key]

    nk = 1 if span_k == 0 else max(grid[0], 2)
    nz = 1 if span_z == 0 else max(grid[1], 2)
    ss = np.linspace(0.0, 1.0, nk)
    ts = np.linspace(0.0, 1.0, nz)
    table = np.array([[fun(s, t) for t in ts] for s in ss])

    candidates = []
    order = np.argsort(table, axis=None)
    ds = 1.0 / max(nk - 1, 1)
    dt = 1.0 / max(nz - 1, 1)
    if nk > 1 and nz > 1:
        for flat in order[:starts]:
            i, j = np.unravel_index(flat, table.shape)
            x0 = np.array([ss[i], ts[j]])
            simplex = np.array([x0, x0 + [ds, 0.0], x0 + [0.0, dt]])
            simplex = np.where(simplex > 1.0, simplex - 2 * np.array([ds, dt]), simplex)
            res = minimize(
                lambda x: fun(x[0], x[1]),
                x0,
                method="Nelder-Mead",
                bounds=[(0.0, 1.0), (0.0, 1.0)],
                options={
                    "initial_simplex": np.clip(simplex, 0, 1),
                    "xatol": 1e-6,
                    "fatol": 0.0,
                    "maxiter": 300,
                },
            )
            candidates.append((float(res.x[0]), float(res.x[1])))

    def edge(values: np.ndarray, coords: np.ndarray, make) -> None:
        if coords.size < 2:
            return
        j = int(np.argmin(values))
        step = coords[1] - coords[0]
        lo, hi = max(coords[j] - step, 0.0), min(coords[j] + step, 1.0)
        res = minimize_scalar(
            lambda x: fun(*make(x)), bounds=(lo, hi), method="bounded", options={"xatol": 1e-7}
        )
        candidates.append(make(float(res.x)))

    edge(table[0, :], ts, lambda t: (0.0, t))
    edge(table[-1, :], ts, lambda t: (1.0, t))
    edge(table[:, 0], ss, lambda s: (s, 0.0))
    edge(table[:, -1], ss, lambda s: (s, 1.0))

    i, j = np.unravel_index(int(np.argmin(table)), table.shape)
    best = (float(ss[i]), float(ts[j]))
    for cand in candidates:
        if fun(*cand) < fun(*best):
            best = cand
    k, z = point(*best)
    return SearchPoint(fun(*best), k, z), (k_lo, k_hi)


def active_constraints(
    stiffness: float, zeta: float, bounds: SearchBounds, weight: float, rtol: float = 1e-6
) -> tuple[str, ...]:
    """Names of the constraints that hold with equality at ``(k, zeta)`` (to ``rtol``)."""
    active = []
    k_sag = weight / bounds.max_sag
    if k_sag >= bounds.k_min and stiffness <= k_sag * (1 + rtol):
        active.append("max_sag")
    if bounds.k_min >= k_sag and stiffness <= bounds.k_min * (1 + rtol):
        active.append("k_min")
    if stiffness >= bounds.k_max * (1 - rtol):
        active.append("k_max")
    if zeta <= bounds.zeta_min + rtol * bounds.zeta_min:
        active.append("damping_ratio_min")
    if zeta >= bounds.zeta_max * (1 - rtol):
        active.append("damping_ratio_max")
    return tuple(active)


def tradeoff(
    problem: IsolatorProblem, bounds: SearchBounds = SearchBounds(), points: int = 25
) -> Tradeoff:
    """Best objective (over the damping-ratio bounds) at stiffnesses across ``[k_min, k_max]``.

    The sag limit is not applied (it is what the curve shows): each point says how good
    an isolator of that stiffness can be, against its static sag.
    """
    from scipy.optimize import minimize_scalar

    ks = np.geomspace(bounds.k_min, bounds.k_max, max(points, 2))
    zs = (
        np.linspace(bounds.zeta_min, bounds.zeta_max, 11)
        if bounds.zeta_max > bounds.zeta_min
        else np.array([bounds.zeta_min])
    )
    best_z, best_v = [], []
    for k in ks:
        vals = np.array([problem.objective(k, z) for z in zs])
        j = int(np.argmin(vals))
        z, v = float(zs[j]), float(vals[j])
        if zs.size > 1:
            lo, hi = zs[max(j - 1, 0)], zs[min(j + 1, zs.size - 1)]
            res = minimize_scalar(
                lambda x, k=k: problem.objective(k, x),
                bounds=(lo, hi),
                method="bounded",
                options={"xatol": 1e-5},
            )
            if res.fun < v:
                z, v = float(res.x), float(res.fun)
        best_z.append(z)
        best_v.append(v)
    sag = problem.weight / ks
    return Tradeoff(
        stiffness=ks,
        static_sag_m=sag,
        damping_ratio=np.array(best_z),
        value=np.array(best_v),
        feasible=sag <= bounds.max_sag * (1 + 1e-12),
    )


def design_isolator(
    spec: ModelSpec,
    configurations: Sequence | None = None,
    *,
    objective: str = "peak",
    frequency_hz: np.ndarray | None = None,
    psd: GroundPSD | None = None,
    band_hz: Sequence[float] = DEFAULT_BAND_HZ,
    bounds: SearchBounds = SearchBounds(),
    isolator_mass: float | None = None,
    tyre_stiffness: float | None = None,
    tyre_damping: float | None = None,
    tradeoff_points: int = 25,
    grid: tuple[int, int] = (17, 11),
    mounts: str = "scaled",
    speed: float | None = None,
    track_coherence: float = 0.0,
) -> IsolatorDesign:
    """Search the isolator stiffness and damping; the Python face of ``platvib isolate``.

    Args:
        spec: The model (with an isolator, or give ``isolator_mass``).
        configurations: Configuration names, ``(name, q)`` pairs or q vectors (default
            the model's ``default``); the worst case over them is minimised.
        objective: ``peak`` (largest |ee_z/ground| on ``frequency_hz``), ``rms`` (RMS
            ee_z displacement on ``psd`` over ``band_hz``; in-phase ground on a rocking
            platform) or ``rms3d`` (rocking platforms: 3-D RMS tool displacement
            ``sqrt(rms_x^2 + rms_y^2 + rms_z^2)`` on ``psd`` as a travelling profile over
            the wheels at ``speed``).
        frequency_hz: Grid of the peak objective and of the Bode diagrams [Hz] (default
            200 log-spaced points over 1-100 Hz).
        psd: The floor (default ISO 8608 class C at 1 m/s).
        band_hz: RMS integration band [Hz].
        bounds: Stiffness, damping-ratio and sag constraints.
        isolator_mass: Unsprung mass [kg] to add an isolator to a model without one.
        tyre_stiffness: Tyre stiffness [N/m] (quarter car; the tyre is given, not searched).
        tyre_damping: Tyre damping [N s/m].
        tradeoff_points: Stiffness points of the trade-off curve (0: none).
        grid: Coarse search grid (stiffness points, damping-ratio points).
        mounts: Rocking platforms: ``scaled`` (default: every mount scaled together,
            the model's stiffness ratios kept) or ``symmetric`` (one stiffness ``k / N``
            and one damping ``c / N`` for each of the N mounts). In both, ``stiffness``,
            ``damping`` and the bounds are the totals over the mounts, and the sag is
            ``m g / sum k``.
        speed: Travel speed of the travelling profile [m/s] (default the PSD's speed).
        track_coherence: Left-right track correlation coefficient in [0, 1] (default 0:
            uncorrelated tracks).

    Returns:
        The recommended isolator with before/after figures and the trade-off.

    Raises:
        ArgumentError: no isolator and no ``isolator_mass``, infeasible bounds, bad values.
    """
    had_isolator = spec.isolator is not None
    if not isinstance(bounds, SearchBounds):
        raise ArgumentError("bounds must be a SearchBounds", field="bounds")
    work = prepare_spec(
        spec, isolator_mass=isolator_mass, tyre_stiffness=tyre_stiffness, tyre_damping=tyre_damping
    )
    from platvib.analysis.linear import linearize

    current = work.isolator
    # reject infeasible bounds before the work (M[z_s, z_s] is the sprung mass)
    configs = resolve_configurations(work, configurations)
    probe = linearize(work, configs[0][1])
    i_s = probe.dof_names.index("z_s")
    gravity = work.gravity if work.gravity > 0 else STANDARD_GRAVITY
    k_lo, k_hi = bounds.stiffness_range(float(probe.M_full[i_s, i_s]) * gravity * (1 - 1e-9))
    problem = IsolatorProblem(
        work,
        configs,
        objective=objective,
        frequency_hz=frequency_hz,
        psd=psd,
        band_hz=band_hz,
        reference_stiffness=math.sqrt(k_lo * k_hi),
        mounts=mounts,
        speed=speed,
        track_coherence=track_coherence,
    )
    best, k_range = search(problem, bounds, grid=grid)
    evaluations = problem.evaluations
    c_best = problem.damping(best.stiffness, best.zeta)
    after = problem.report("recommended", best.stiffness, c_best)
    rigid = problem.rigid_report()
    if had_isolator and problem.mount_mode == "symmetric":
        before = problem.direct_report("current", work)  # its mounts need not be symmetric
    elif had_isolator:
        from platvib.analysis.linear import damping_coefficient

        c_now = damping_coefficient(
            current.stiffness, current.damping, current.damping_ratio, problem.sprung_mass
        )
        before = problem.report("current", current.stiffness, c_now)
    else:
        before = rigid
    values = problem.values(best.stiffness, c_best)
    worst = problem.names[int(np.argmax(values))]
    trade = (
        tradeoff(problem, bounds, tradeoff_points)
        if tradeoff_points
        else Tradeoff(*(np.zeros(0),) * 4, feasible=np.zeros(0, dtype=bool))
    )
    return IsolatorDesign(
        stiffness=best.stiffness,
        damping=c_best,
        damping_ratio=best.zeta,
        static_sag_m=problem.static_sag(best.stiffness),
        objective=objective,
        value=best.value,
        active_constraints=active_constraints(best.stiffness, best.zeta, bounds, problem.weight),
        worst_configuration=worst,
        before=before,
        after=after,
        rigid=rigid,
        tradeoff=trade,
        bounds=bounds,
        stiffness_range=k_range,
        evaluations=evaluations,
        problem=problem,
    )


# --------------------------------------------------------------------------- mounts fast path


def mount_update(lin) -> tuple[list[int], np.ndarray]:
    """How symmetric mounts enter a rocking model: ``K = K_rest + k G``, ``C = C_rest + c G``.

    For ``platvib isolate`` over one mount stiffness ``k`` and damping ``c`` (every mount
    the same, :meth:`~platvib.model.spec.ModelSpec.with_mounts`): the isolator changes only the
    ``(z_s, pitch_s, roll_s)`` block, by the rank-3 matrix ``G = sum_i T_i^T T_i`` (a
    Woodbury update replaces the heave model's Sherman-Morrison one).

    Returns:
        Free-DOF indices of ``z_s, pitch_s, roll_s`` and the 3x3 ``G`` [1, m, m^2].
    """
    iso = lin.spec.isolator
    if iso is None or not lin.spec.platform.rocking:
        raise ArgumentError("needs a rocking model with an isolator", field="isolator.mounts")
    rows = plane_rows([m.xyz for m in iso.mounts])
    idx = [lin.free_names.index(n) for n in ("z_s", "pitch_s", "roll_s")]
    return idx, rows.T @ rows


def with_symmetric_mounts(lin, stiffness: float, damping: float):
    """The linear model with every mount set to one stiffness and damping, no re-linearisation.

    Only the ``(z_s, pitch_s, roll_s)`` block of ``K``, ``K_spring`` and ``C`` changes
    (``M``, the gravity stiffness and the input matrices do not depend on the mounts):
    the fast path of a mount search (``platvib isolate`` on a rocking platform). A damping
    ratio zeta of every mount is ``damping = 2 zeta sqrt(stiffness M[z_s, z_s] / N)``.

    Args:
        lin: A linear model of a rocking platform with mounts.
        stiffness: Stiffness of each mount [N/m].
        damping: Damping of each mount [N s/m].

    Returns:
        The linear model of ``lin.spec.with_mounts(stiffness=..., damping=...)``.
    """
    idx, g = mount_update(lin)
    iso = lin.spec.isolator
    i_s = lin.dof_names.index("z_s")
    k_old, c_old = mount_matrices(iso, lin.M_full[i_s, i_s])
    block = np.ix_(idx, idx)
    k, ks, c = lin.K.copy(), lin.K_spring.copy(), lin.C.copy()
    k[block] += float(stiffness) * g - k_old
    ks[block] += float(stiffness) * g - k_old
    c[block] += float(damping) * g - c_old
    spec = lin.spec.with_mounts(stiffness=stiffness, damping=damping)
    changes = {}
    if spec.gravity > 0 and len({m.stiffness for m in iso.mounts}) > 1:
        # unequal mounts before: the static mount loads (and their preload stiffness) change
        free = [lin.dof_names.index(nm) for nm in lin.free_names]
        g_all = np.zeros(len(lin.dof_names))
        g_all[free] = lin.gravity_load
        delta = preload_stiffness(spec, lin.dof_names, g_all)
        delta -= preload_stiffness(lin.spec, lin.dof_names, g_all)
        k += delta[np.ix_(free, free)]
        if lin.prescribed_names:
            b_idx = [lin.dof_names.index(nm) for nm in lin.prescribed_names]
            big_k = lin.B_k - delta[np.ix_(free, b_idx)] @ lin.P
            changes = {"B_k": big_k, "b_k": big_k @ np.ones(big_k.shape[1])}
    return dataclasses.replace(lin, spec=spec, K=k, K_spring=ks, C=c, _cache={}, **changes)
