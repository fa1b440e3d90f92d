"""The isolator problem: configurations, grids and floor prepared once; any ``(k, c)`` fast.

:class:`IsolatorProblem` checks what it is given, linearises every configuration once at a
reference isolator and hands the responses to the low-rank evaluators
(:mod:`platvib.apps.isolation.lowrank`); its methods give every figure of a candidate
(true peaks, RMS displacement, acceleration and W_k-weighted acceleration, 3-D RMS) without a
new linearisation. The search (:mod:`~platvib.apps.isolation.search`) and the reports
(:mod:`~platvib.apps.isolation.report`) only call it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from platvib.analysis.excitation import DEFAULT_BAND_HZ, GroundPSD, check_band, iso8608, quadrature
from platvib.analysis.statespace import check_stable
from platvib.apps.isolation.inputs import resolve_configurations
from platvib.apps.isolation.lowrank import LowRankEvaluator, TrackEvaluator, isolator_directions
from platvib.apps.isolation.mounts import mount_update
from platvib.apps.isolation.truepeak import PeakSet
from platvib.apps.isolation.weighting import wk_magnitude
from platvib.constants import TWO_PI
from platvib.errors import ArgumentError
from platvib.model.damping import (
    damping_coefficient,
    damping_ratio,
    joint_damping,
    reference_mass,
)
from platvib.model.spec import ModelSpec

__all__ = [
    "MAX_CONFIGURATIONS",
    "METRICS",
    "MOUNT_MODES",
    "OBJECTIVES",
    "RMS_POINTS",
    "STANDARD_GRAVITY",
    "TOOL_AXES",
    "IsolatorProblem",
]

#: Gravity used for the static sag when the model has gravity 0 [m/s^2].
STANDARD_GRAVITY = 9.81
#: The objectives: true peak transmissibility, RMS displacement, RMS acceleration, ISO 2631-1
#: W_k-weighted RMS acceleration of the tool, and the tool's 3-D RMS (rocking platforms).
OBJECTIVES = ("peak", "rms", "acc", "wk", "rms3d")
#: The report's metric of each objective (a field of ``DesignReport``).
METRICS = {
    "peak": "peak_transmissibility",
    "rms": "rms_displacement_m",
    "acc": "rms_acceleration_m_s2",
    "wk": "wk_acceleration_m_s2",
    "rms3d": "rms_3d_m",
}
#: How a rocking platform's mounts are searched: all scaled together (the model's
#: stiffness ratios kept) or symmetric (one stiffness and one damping for every mount).
MOUNT_MODES = ("scaled", "symmetric")
#: The tool outputs of the 3-D RMS.
TOOL_AXES = ("ee_x", "ee_y", "ee_z")
#: Damping ratio of the reference isolator the responses are solved for.
_REFERENCE_ZETA = 0.5
#: Nodes of the RMS quadrature (Simpson in ln f; the half grid checks convergence).
RMS_POINTS = 1025
#: Most configurations one search takes (each keeps its responses on both grids).
MAX_CONFIGURATIONS = 5000


def _check_choices(spec: ModelSpec, objective: str, mounts: str) -> None:
    """Reject a model without isolator, an unknown objective or mount search, or a rocking-only
    choice on a heave model."""
    if spec.isolator is None:
        raise ArgumentError(
            "the model has no [isolator] section: give isolator_mass (the unsprung "
            "mass [kg]) to add one",
            file=spec.source,
            field="isolator",
        )
    if objective not in OBJECTIVES:
        raise ArgumentError(
            f"unknown objective {objective!r} (valid: {', '.join(OBJECTIVES)})",
            field="objective",
        )
    if mounts not in MOUNT_MODES:
        raise ArgumentError(
            f"unknown mount search {mounts!r} (valid: {', '.join(MOUNT_MODES)})",
            field="mounts",
        )
    if not spec.platform.rocking and (objective == "rms3d" or mounts == "symmetric"):
        what = "objective='rms3d'" if objective == "rms3d" else "mounts='symmetric'"
        raise ArgumentError(
            f"{what} needs a rocking platform ([platform] motion = 'heave-pitch-roll' "
            "with [[isolator.mounts]]); this model only heaves",
            file=spec.source,
            field="objective" if objective == "rms3d" else "mounts",
        )
    if mounts == "symmetric" and not spec.isolator.mounts:
        raise ArgumentError(
            "mounts='symmetric' needs [[isolator.mounts]]",
            file=spec.source,
            field="isolator.mounts",
        )


def _check_grid(frequency_hz) -> np.ndarray:
    freq = np.asarray(np.geomspace(1.0, 100.0, 200) if frequency_hz is None else frequency_hz)
    freq = freq.astype(float)
    if freq.ndim != 1 or freq.size < 1 or np.any(freq <= 0):
        raise ArgumentError("the frequency grid must be positive frequencies", field="frequency_hz")
    return freq


def _check_speed(speed, psd, objective: str) -> float | None:
    if speed is None:
        speed = getattr(psd, "speed", None)
    if speed is not None:
        speed = float(speed)
        if not math.isfinite(speed) or speed <= 0:
            raise ArgumentError(f"must be a speed > 0 [m/s], got {speed:g}", field="speed")
    if objective == "rms3d" and speed is None:
        raise ArgumentError(
            "objective='rms3d' needs the travel speed of the profile", field="speed"
        )
    return speed


def half_weights(frequency_hz: np.ndarray) -> np.ndarray:
    """Simpson weights on every other node of a quadrature grid (zeros between).

    Args:
        frequency_hz: The quadrature nodes (log-spaced, 4 m + 1 of them) [Hz].
    """
    sub = frequency_hz[::2]
    h2 = (math.log(sub[-1]) - math.log(sub[0])) / (sub.size - 1)
    base = np.full(sub.size, 2.0)
    base[1::2] = 4.0
    base[0] = base[-1] = 1.0
    w = np.zeros(frequency_hz.size)
    w[::2] = base * (h2 / 3.0) * sub
    return w


class IsolatorProblem:
    """Per-configuration responses prepared once; any isolator ``(k, c)`` evaluated fast.

    Args:
        spec: The model, with an isolator (see :func:`~platvib.apps.isolation.prepare_spec`).
        configurations: Names of the model's configurations, ``(name, q)`` pairs or q vectors.
        objective: One of :data:`OBJECTIVES`.
        frequency_hz: Grid of the peak objective [Hz] (default 200 log points over 1-100 Hz);
            its ends are the band of the true peak.
        psd: Ground PSD of the RMS figures (default ISO 8608 class C at 1 m/s).
        band_hz: Band of the RMS figures [Hz].
        rms_points: Nodes of the RMS quadrature (4 m + 1; Simpson in ln f).
        output: The tool output (``ee_z``).
        reference_stiffness: Stiffness the responses are solved at [N/m] (default the model's).
        mounts: ``scaled`` (every mount scaled together, the model's ratios kept) or
            ``symmetric`` (one stiffness and one damping for every mount; rocking platforms).
        speed: Travel speed of the travelling profile [m/s] (default the PSD's speed, if it
            has one): the 3-D RMS figures of a rocking platform.
        track_coherence: Left-right track correlation coefficient in [0, 1] (0: uncorrelated).
        progress: Called with ``(done, total)`` configurations while they are linearised.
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
        progress=None,
    ):
        from platvib.analysis.responses import check_coherence

        _check_choices(spec, objective, mounts)
        self.rocking = bool(spec.platform.rocking)
        self.mount_mode = mounts
        self.mount_count = len(spec.isolator.mounts) if spec.isolator.mounts else 1
        self.original_spec = spec
        self.objective_name = objective
        self.output = output
        self.psd = psd if psd is not None else iso8608("C", 1.0)
        self.band_hz = check_band(band_hz)
        self.psd.check_band(self.band_hz)
        self.frequency_hz = _check_grid(frequency_hz)
        self.rms_frequency_hz, self.rms_weights = quadrature(self.band_hz, rms_points)
        if (rms_points - 1) % 4:
            raise ArgumentError(f"rms_points must be 4 m + 1, got {rms_points}", field="rms_points")
        self._half_weights = half_weights(self.rms_frequency_hz)
        self.rms_psd = np.asarray(self.psd(self.rms_frequency_hz), dtype=float)
        self.rms_wk2 = wk_magnitude(self.rms_frequency_hz) ** 2
        self.speed = _check_speed(speed, self.psd, objective)
        self.has_tool3d = self.rocking and self.speed is not None
        gamma = check_coherence(track_coherence)
        if gamma.ndim:
            raise ArgumentError("the track coherence must be one number", field="track_coherence")
        self.track_coherence = float(gamma)
        configs = resolve_configurations(spec, configurations)
        if len(configs) > MAX_CONFIGURATIONS:
            raise ArgumentError(
                f"{len(configs)} configurations exceed the cap of {MAX_CONFIGURATIONS} of an "
                "isolator search (memory); use a representative subset",
                field="configurations",
            )
        self.names = [n for n, _ in configs]
        self.qs = [tuple(q) for _, q in configs]
        self.current = spec.isolator
        self.input_name = spec.input_dof()
        self.gravity = spec.gravity if spec.gravity > 0 else STANDARD_GRAVITY
        self._reference(spec, reference_stiffness)
        self._prepare(progress)

    def _reference(self, spec: ModelSpec, reference_stiffness: float | None) -> None:
        """The reference isolator (well damped, so that no candidate cancels a large response)
        and the block it acts on."""
        from platvib.analysis.linear import linearize

        probe = linearize(spec, self.qs[0])
        self._i_s = probe.dof_names.index("z_s")
        self.sprung_mass = float(probe.M_full[self._i_s, self._i_s])
        self.weight = self.sprung_mass * self.gravity
        # the mass a damping ratio of the isolator refers to: the rule's choice
        self._damping_mass = reference_mass(probe.M_full, self._i_s)
        k0 = float(reference_stiffness or spec.isolator.stiffness)
        c0 = damping_coefficient(_REFERENCE_ZETA, k0, self._damping_mass)
        self.k_ref, self.c_ref = k0, c0
        if self.mount_mode == "symmetric":
            n_m = self.mount_count
            self.spec = spec.with_mounts(stiffness=k0 / n_m, damping=c0 / n_m)
            # K = K_rest + (k / N) G: per unit total stiffness and damping G / N
            self.index, g_mat = mount_update(linearize(self.spec, self.qs[0]))
            self.K_b = self.C_b = g_mat / n_m
        else:
            self.spec = spec.with_isolator(stiffness=k0, damping=c0)
            self.index, self.K_b, self.C_b = isolator_directions(self.spec, self.qs[0], k0, c0)
        self.rank = len(self.index)

    def _prepare(self, progress) -> None:
        """Linearise every configuration once and build the evaluators."""
        from platvib.analysis.linear import linearize

        self.linear = []
        for j, (name, q) in enumerate(zip(self.names, self.qs)):
            lin = linearize(self.spec, q)
            check_stable(lin, where=f"configuration {name!r}")
            if abs(lin.M_full[self._i_s, self._i_s] - self.sprung_mass) > 1e-9 * self.sprung_mass:
                raise RuntimeError("internal: M[z_s, z_s] differs between configurations")
            self.linear.append(lin)
            if progress is not None:
                progress(j + 1, len(self.names))
        self._omega = {"peak": TWO_PI * self.frequency_hz, "rms": TWO_PI * self.rms_frequency_hz}
        self.evaluator = LowRankEvaluator(
            self.linear, self.index, self.K_b, self.C_b, self.k_ref, self.c_ref, self.output,
            self._omega,
        )  # fmt: skip
        self.tracks = None
        if self.has_tool3d:
            self.tracks = TrackEvaluator(
                self.linear, self.evaluator, self._omega["rms"], self._track_columns(), TOOL_AXES
            )

    def _track_columns(self) -> np.ndarray:
        """Wheel coefficients of the two track columns (sum and difference of the left and
        right tracks, each wheel delayed behind the front axle), shape ``(J, wheels, F)``;
        their PSD weights go to ``_track_cw``."""
        from platvib.model.platform import track_index, travelling_weights

        delayed = travelling_weights(self.spec, self._omega["rms"], self.speed)  # (N, F)
        sign = np.where(track_index(self.spec) == 0, 1.0, -1.0)[:, None]
        gamma = self.track_coherence
        cols = [(0.5 * (1.0 + gamma), delayed), (0.5 * (1.0 - gamma), delayed * sign)]
        cols = [(w, c) for w, c in cols if w > 0]
        self._track_cw = np.array([w for w, _ in cols])
        self._track_coef = np.array([c for _, c in cols])
        return self._track_coef

    # ---------------------------------------------------------------- basics
    @property
    def n_configurations(self) -> int:
        """Number of configurations."""
        return len(self.names)

    @property
    def _t_modal(self):
        """The modal fast path of the 3-D responses (None: the 3x3 solves)."""
        return None if self.tracks is None else self.tracks.modal

    @_t_modal.setter
    def _t_modal(self, value) -> None:
        self.tracks.modal = value

    def damping(self, stiffness: float, zeta: float) -> float:
        """Damping ``c = 2 zeta sqrt(k m)`` [N s/m], ``m`` the rule's mass of ``z_s``
        (:func:`platvib.model.damping.reference_mass`: ``M[z_s, z_s]``).

        Args:
            stiffness: Isolator stiffness [N/m].
            zeta: Damping ratio.
        """
        return damping_coefficient(zeta, stiffness, self._damping_mass)

    def damping_ratio(self, stiffness: float, damping: float) -> float:
        """The damping ratio of an isolator of this stiffness and damping (inverse of
        :meth:`damping`).

        Args:
            stiffness: Isolator stiffness [N/m].
            damping: Isolator damping [N s/m].
        """
        return damping_ratio(damping, stiffness, self._damping_mass)

    def isolator_damping(self, iso) -> float:
        """The damping of an isolator as its file gives it (``damping`` or a ratio) [N s/m].

        Args:
            iso: The isolator (:class:`platvib.model.bodies.Isolator`).
        """
        return joint_damping(iso.stiffness, iso.damping, iso.damping_ratio, self._damping_mass)

    def static_sag(self, stiffness: float) -> float:
        """Static isolator deflection under the sprung weight ``m g / k`` [m].

        Args:
            stiffness: Isolator stiffness [N/m].
        """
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
        return self.evaluator.response(stiffness, damping, grid)

    def true_peaks(self, stiffness: float, damping: float) -> PeakSet:
        """True peak ``|ee_z / ground|`` over the band per configuration: the grid's largest
        samples refined with the model (:mod:`~platvib.apps.isolation.truepeak`).

        Args:
            stiffness: Isolator stiffness [N/m].
            damping: Isolator damping [N s/m].
        """
        return self.evaluator.peaks(stiffness, damping)

    def peaks(self, stiffness: float, damping: float) -> tuple[np.ndarray, np.ndarray]:
        """True peak ``|ee_z / ground|`` per configuration and its frequency [Hz].

        Args:
            stiffness: Isolator stiffness [N/m].
            damping: Isolator damping [N s/m].
        """
        found = self.true_peaks(stiffness, damping)
        return found.value, found.frequency_hz

    def mean_squares(
        self,
        stiffness: float,
        damping: float,
        power: int = 0,
        half: bool = False,
        weighted: bool = False,
    ) -> np.ndarray:
        """Mean square of ``d^p ee_z / dt^p`` on the floor per configuration.

        Args:
            stiffness: Isolator stiffness [N/m].
            damping: Isolator damping [N s/m].
            power: 0 displacement [m^2], 1 velocity, 2 acceleration [m^2/s^4].
            half: Use every other node (the convergence check).
            weighted: Apply the ISO 2631-1 W_k weighting (for ``power`` 2).
        """
        h = self.response(stiffness, damping, "rms")
        w = self._half_weights if half else self.rms_weights
        if weighted:
            w = w * self.rms_wk2
        return mean_squares(h, self._omega["rms"], self.rms_psd, w, power)

    def values(self, stiffness: float, damping: float) -> np.ndarray:
        """Objective value at each configuration.

        Args:
            stiffness: Isolator stiffness [N/m].
            damping: Isolator damping [N s/m].
        """
        name = self.objective_name
        if name == "peak":
            return self.true_peaks(stiffness, damping).value
        if name == "rms3d":
            return np.sqrt(self.tool_mean_squares(stiffness, damping).sum(axis=0))
        power = 0 if name == "rms" else 2
        return np.sqrt(self.mean_squares(stiffness, damping, power, weighted=name == "wk"))

    def objective(self, stiffness: float, zeta: float) -> float:
        """Worst-case objective over the configurations at ``(k, zeta)``.

        Args:
            stiffness: Isolator stiffness [N/m].
            zeta: Damping ratio.
        """
        return float(np.max(self.values(stiffness, self.damping(stiffness, zeta))))

    def linear_model(self, index: int, stiffness: float, damping: float):
        """The full linear model of configuration ``index`` with an isolator (no new
        linearisation: the z_s entries of K and C replaced).

        Args:
            index: Configuration index.
            stiffness: Isolator stiffness [N/m].
            damping: Isolator damping [N s/m].
        """
        return self.evaluator.linear_model(index, stiffness, damping)

    def spec_with(self, stiffness: float, damping: float) -> ModelSpec:
        """The model with an isolator of total stiffness and damping: mounts scaled together
        (``scaled``) or each mount ``k / N``, ``c / N`` (``symmetric``).

        Args:
            stiffness: Total isolator stiffness [N/m].
            damping: Total isolator damping [N s/m].
        """
        if self.mount_mode == "symmetric":
            n = self.mount_count
            return self.spec.with_mounts(stiffness=stiffness / n, damping=damping / n)
        return self.spec.with_isolator(stiffness=stiffness, damping=damping)

    def rms_convergence(self, stiffness: float, damping: float) -> float:
        """Largest relative change of the RMS mean squares between the half and the full grid.

        Args:
            stiffness: Isolator stiffness [N/m].
            damping: Isolator damping [N s/m].
        """
        change = 0.0
        for power, weighted in ((0, False), (2, False), (2, True)):
            full = self.mean_squares(stiffness, damping, power, weighted=weighted)
            half = self.mean_squares(stiffness, damping, power, half=True, weighted=weighted)
            change = max(change, float(np.max(np.abs(full - half) / np.maximum(full, 1e-300))))
        return change

    # ---------------------------------------------------------------- 3-D, travelling
    def tool_responses(self, stiffness: float, damping: float) -> np.ndarray:
        """Tool ``(ee_x, ee_y, ee_z)`` responses to the track columns on the RMS grid.

        Column 0 is the sum of the left and right tracks' profiles, column 1 (if the
        coherence is below 1) their difference; each wheel sees its track delayed.

        Args:
            stiffness: Total isolator stiffness [N/m].
            damping: Total isolator damping [N s/m].

        Returns:
            Shape ``(3, columns, configurations, frequencies)`` [m/m].
        """
        if not self.has_tool3d:
            raise ArgumentError(
                "3-D tool responses need a rocking platform and a speed", field="speed"
            )
        return self.tracks.responses(stiffness, damping)

    def tool_ms(self, h: np.ndarray, power: int = 0, half: bool = False) -> np.ndarray:
        """Mean squares per axis from track-column responses ``(3, J, ..., F)``.

        Args:
            h: Track-column responses on the RMS grid.
            power: 0 displacement [m^2], 2 acceleration [m^2/s^4].
            half: Use every other node (the convergence check).
        """
        w = (self._half_weights if half else self.rms_weights) * self.rms_psd
        if power:
            w = w * self._omega["rms"] ** (2 * power)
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
        return self.tool_ms(self.tool_responses(stiffness, damping), power, half)

    def direct_tool_responses(self, lin) -> np.ndarray:
        """The track-column tool responses of one linear model, by the package's per-wheel
        responses (:func:`platvib.analysis.frf.frf_wheels`): shape ``(3, columns, frequencies)``.

        Args:
            lin: A linear model of the rocking platform.
        """
        from platvib.analysis.frf import frf_wheels

        h_w = frf_wheels(lin, TOOL_AXES, self.rms_frequency_hz)
        return np.einsum("pif,jif->pjf", h_w, self._track_coef)

    def tool3d_convergence(self, stiffness: float, damping: float) -> float:
        """Largest relative change of the 3-D mean square between the half and the full grid.

        Args:
            stiffness: Total isolator stiffness [N/m].
            damping: Total isolator damping [N s/m].
        """
        full = self.tool_mean_squares(stiffness, damping).sum(axis=0)
        half = self.tool_mean_squares(stiffness, damping, half=True).sum(axis=0)
        return float(np.max(np.abs(full - half) / np.maximum(full, 1e-300)))


def mean_squares(h, omega, psd, weights, power: int) -> np.ndarray:
    """``sum_f |h|^2 omega^(2 p) S w`` per row: the mean square of the p-th derivative.

    Args:
        h: Responses ``(rows, F)`` (or one row).
        omega: Angular frequencies [rad/s].
        psd: Ground PSD at the nodes [m^2/Hz].
        weights: Quadrature weights [Hz] (times any weighting squared).
        power: Derivative order (0 displacement, 2 acceleration).
    """
    g = np.abs(np.atleast_2d(h)) ** 2 * (psd * weights)
    if power:
        g = g * omega ** (2 * power)
    return g.sum(axis=1)
