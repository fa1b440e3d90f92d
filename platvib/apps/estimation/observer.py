"""The streaming stiffness observer and its settings."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from platvib.apps.estimation.data import MIN_SAMPLES
from platvib.apps.estimation.filter import (
    _GAP,
    _UNIFORM,
    EKF_HOLDS,
    HALF_WIDTH,
    ChangeDetector,
    ImpedanceEKF,
    LeanEKF,
    cubic_terms,
    force_pieces,
    reconstruction_weights,
    reopen_parameters,
    reset_motion,
)
from platvib.apps.estimation.results import QUANTITIES, Estimate, _derived_scalar
from platvib.apps.estimation.warmup import _MATCH_MAX, WarmupFit, _try_window
from platvib.errors import ArgumentError, DataError, EstimationError


# ---------------------------------------------------------------------------- settings
@dataclass(frozen=True)
class ObserverSettings:
    """Tuning of the stiffness observer (the defaults need no hand tuning).

    Attributes:
        position_noise: Standard deviation of the position measurement [m]; None: found
            from the data (covariance matching of the innovations over the warm-up).
        force_noise: Standard deviation of the force measurement [N] (process noise).
        drift: Random-walk intensity of the parameter states [1/sqrt(s)], relative to their
            warm-up values (0, the default: constant parameters between detected changes).
        change_threshold: Alarm level of the change detector (:class:`ChangeDetector`, a
            CUSUM test on the innovations: about ``exp(change_threshold)`` samples between
            false alarms on a consistent filter); on an alarm the parameters' variances are
            raised to ``change_uncertainty`` (relative) and the filter re-learns them.
            ``inf``: no detector.
        change_ratio: Growth of the innovation variance the detector is tuned to.
        change_uncertainty: Relative standard deviation the parameters are re-opened to on
            a detected change (per alarm; alarms come at most every 20 samples, so a large
            change re-opens them a few times).
        warmup: First warm-up window [samples]; doubled until the least-squares fit is
            trustworthy, up to ``warmup_max``.
        warmup_max: Largest warm-up window [samples].
        initial_uncertainty: Relative standard deviation of the warm-up parameters in the
            EKF prior.
        max_relative_std: A final relative standard deviation of ``k`` or ``m`` above this
            means insufficient excitation.
        nis_window: Window of the NIS monitor [samples].
        nis_limit: A mean NIS over the last window above this means divergence (1 when
            consistent; an abrupt change of the parameters raises it for a moment, which is
            not reported once the filter has recovered).
        backend: ``"lean"`` (default) or ``"filterpy"``.
        hold: Intersample model of the force (:func:`force_pieces`): ``"band-limited"``
            (default: a smooth force between samples, reconstructed from the samples on
            either side, so the streaming estimate lags ``HALF_WIDTH - 1`` = 15 samples),
            ``"zoh"`` (held by a DAC: exact), ``"foh"`` (linear between samples).
    """

    position_noise: float | None = None
    force_noise: float = 0.0
    drift: float = 0.0
    change_threshold: float = 12.0
    change_ratio: float = 4.0
    change_uncertainty: float = 0.1
    warmup: int = 256
    warmup_max: int = 16384
    initial_uncertainty: float = 0.3
    max_relative_std: float = 0.05
    nis_window: int = 500
    nis_limit: float = 10.0
    backend: str = "lean"
    hold: str = "band-limited"

    def __post_init__(self):
        def bad(name, text):
            raise ArgumentError(f"{text}, got {getattr(self, name)!r}", field=name)

        if self.position_noise is not None and not (
            math.isfinite(self.position_noise) and self.position_noise > 0
        ):
            bad("position_noise", "must be a positive number of metres or None")
        for name in ("force_noise", "drift"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                bad(name, "must be finite and >= 0")
        if not self.change_threshold > 0:
            bad("change_threshold", "must be > 0 (inf: no change detector)")
        if not (math.isfinite(self.change_ratio) and self.change_ratio > 1):
            bad("change_ratio", "must be finite and > 1")
        for name in ("initial_uncertainty", "change_uncertainty", "max_relative_std", "nis_limit"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                bad(name, "must be finite and > 0")
        if self.warmup < MIN_SAMPLES:
            bad("warmup", f"must be at least {MIN_SAMPLES} samples")
        if self.warmup_max < self.warmup:
            bad("warmup_max", "must be >= warmup")
        if self.nis_window < 10:
            bad("nis_window", "must be at least 10 samples")
        if self.backend not in ("lean", "filterpy"):
            bad("backend", "must be 'lean' or 'filterpy'")
        if self.hold not in EKF_HOLDS:
            bad("hold", f"must be one of {', '.join(EKF_HOLDS)}")


# ---------------------------------------------------------------------------- the observer
@dataclass(frozen=True)
class _Scales:
    omega: float  # [rad/s]
    y: float  # [m]
    force: float  # [N]

    def theta(self) -> np.ndarray:
        """Diagonal scale from dimensionless to physical parameter states."""
        return np.array([self.omega**2, self.omega, self.y * self.omega**2 / self.force])


class StiffnessObserver:
    """Streaming impedance observer: feed ``step(f, y, dt)`` from a control loop.

    Until the warm-up has a trustworthy fit, :meth:`step` buffers the samples and returns
    None (:attr:`status` says why); then the EKF starts at the first buffered sample,
    replays the buffer and from there on returns an :class:`Estimate` at every step. With
    the default band-limited hold the force between two samples is reconstructed from the
    samples on either side (:func:`platvib.apps.estimation.filter.force_pieces`), so the
    estimate returned by a step is that of the sample 15 samples before (``Estimate.time``
    says which; :attr:`lookahead`), and the last 15 samples of a record are not used.
    A detected problem does not raise here: it is in ``Estimate.problem`` (call
    :meth:`check` to raise it as :class:`EstimationError`).

    Args:
        settings: :class:`ObserverSettings` (default tuning).
        **overrides: Fields of :class:`ObserverSettings` to change.
    """

    def __init__(self, settings: ObserverSettings | None = None, **overrides):
        settings = settings or ObserverSettings()
        self.settings = replace(settings, **overrides) if overrides else settings
        self._buf_t: list[float] = []
        self._buf_f: list[float] = []
        self._buf_y: list[float] = []
        self._next_try = self.settings.warmup
        self._ekf = None
        self._scales: _Scales | None = None
        self._t = 0.0
        self._f_prev = 0.0
        self._n = 0
        self._nis = deque(maxlen=self.settings.nis_window)
        self._nis_sum = 0.0
        self.status = "warming up"
        self.warmup_samples = 0
        self.position_noise = float("nan")
        self._problem: str | None = None
        self._dt = 0.0  # a typical sample interval [s]
        self.gaps = 0
        self.detector: ChangeDetector | None = None  # the CUSUM change test, once running
        self.warnings: list[str] = []  # what the estimates must carry (warm-up check, ...)
        self.warmup_fit: WarmupFit | None = None
        self._h = math.inf  # the warm-up's median sample interval [s]
        self._pend: deque = deque()  # (t, f, y) awaiting their look-ahead (band-limited)
        self._win_t: deque = deque(maxlen=2 * HALF_WIDTH)  # the latest samples' times [s]
        self._win_f: deque = deque(maxlen=2 * HALF_WIDTH)  # and forces [N]
        self._win_dt: deque = deque(maxlen=2 * HALF_WIDTH - 1)  # and steps [s]
        self._weights = reconstruction_weights()
        self._t_in = 0.0  # time of the latest sample fed [s]

    # -------------------------------------------------------------- public
    @property
    def ready(self) -> bool:
        """True once the EKF runs."""
        return self._ekf is not None

    def step(self, f: float, y: float, dt: float | None = None) -> Estimate | None:
        """Feed one sample.

        Args:
            f: Force [N].
            y: Position [m].
            dt: Time since the last sample [s]; ignored (may be None) for the very first
                sample, positive after.

        Returns:
            The estimate after this sample, or None while warming up.
        """
        f = float(f)
        y = float(y)
        if not (math.isfinite(f) and math.isfinite(y)):
            raise DataError(f"non-finite sample f={f!r}, y={y!r} at sample {self._n + 1}")
        if self._n == 0 and not self._buf_t:
            t = 0.0
        else:
            if dt is None or not (math.isfinite(dt) and dt > 0):
                raise ArgumentError(f"dt must be a positive number of seconds, got {dt!r}")
            t = (self._buf_t[-1] if self._ekf is None else self._t_in) + float(dt)
        if self._ekf is None:
            self._buf_t.append(t)
            self._buf_f.append(f)
            self._buf_y.append(y)
            if len(self._buf_t) < self._next_try:
                return None
            self._try_start()
            if self._ekf is None:
                return None
            return self.estimate()
        self._advance(t, f, y)
        return self.estimate()

    def estimate(self) -> Estimate:
        """The current estimate (raises EstimationError while still warming up)."""
        if self._ekf is None:
            raise EstimationError(self.status)
        theta, cov = self._theta()
        values, std = _derived_scalar(theta, cov)
        problem = self._problem or self._state_problem(values, std, final=False)
        mean_nis = self._nis_sum / max(len(self._nis), 1)
        if (
            problem is None
            and len(self._nis) == self._nis.maxlen
            and (mean_nis > self.settings.nis_limit)
        ):
            problem = (
                f"divergence: mean NIS {mean_nis:.3g} over the last {len(self._nis)} samples "
                "(about 1 when consistent)"
            )
        return Estimate(
            time=self._t,
            **{k: float(v) for k, v in values.items()},
            std={k: float(v) for k, v in std.items()},
            samples=self._n,
            nis=mean_nis,
            problem=problem,
            warnings=tuple(self.warnings),
        )

    def check(self) -> Estimate:
        """The current estimate, raising :class:`EstimationError` if it cannot be trusted."""
        est = self.estimate()
        problem = est.problem or self._state_problem(
            {k: getattr(est, k) for k in QUANTITIES}, est.std, final=True
        )
        if problem:
            raise EstimationError(problem)
        return est

    # -------------------------------------------------------------- internals
    def _try_start(self) -> None:
        s = self.settings
        t = np.array(self._buf_t)
        f = np.array(self._buf_f)
        y = np.array(self._buf_y)
        n = t.size
        self._next_try = min(2 * n, s.warmup_max)
        fit, why = _try_window(t, f, y)
        if fit is None:
            self.status = why
            if n >= s.warmup_max:  # forget the oldest half and try again when full
                keep = n - n // 2
                self._buf_t = self._buf_t[-keep:]
                self._buf_f = self._buf_f[-keep:]
                self._buf_y = self._buf_y[-keep:]
                self._next_try = s.warmup_max
            return
        self._start(fit, t, f, y)

    def _make_ekf(self, fit: WarmupFit, t, f, y, r: float):
        """The EKF at the start sample ``t[self.start]`` of the window (its velocity the
        warm-up fit's at ``t[0]``, else a central difference: its prior is wide anyway)."""
        s = self.settings
        sc = self._scales
        b_tilde = -fit.damping / fit.mass / sc.omega
        j = self.start
        v0 = fit.velocity0 if j == 0 else (y[j + 1] - y[j - 1]) / (t[j + 1] - t[j - 1])
        x0 = np.array([y[j] / sc.y, v0 / (sc.y * sc.omega), -1.0, b_tilde, 1.0])
        u = s.initial_uncertainty
        P0 = np.diag([r, 1.0, u**2, max(u * abs(b_tilde), 0.1) ** 2, u**2])
        q_force = (s.force_noise / sc.force) ** 2
        cls = LeanEKF if s.backend == "lean" else ImpedanceEKF
        return cls(x0, P0, r, q_drift=s.drift**2, q_force=q_force)

    @classmethod
    def from_warmup(
        cls, fit: WarmupFit, t, f, y, settings: ObserverSettings | None = None, **overrides
    ) -> StiffnessObserver:
        """An observer whose EKF starts at ``t[start]`` from a warm-up fit of the window
        ``t, f, y`` (:attr:`start`: 0, or with the band-limited hold :attr:`lookahead`, the
        first sample with a whole reconstruction window before it).

        The scales come from the fit and the window, the position noise (unless given) from
        covariance matching over the window; nothing is replayed: feed the samples from
        ``t[start + 1]`` on with :meth:`advance` (or :meth:`step`).

        Args:
            fit: The warm-up fit (:func:`platvib.apps.estimation.warmup_fit`).
            t: The warm-up window's time [s].
            f: Its force [N].
            y: Its position [m].
            settings: Observer tuning.
            **overrides: Fields of :class:`ObserverSettings`.
        """
        obs = cls(settings, **overrides)
        t = np.asarray(t, dtype=float)
        f = np.asarray(f, dtype=float)
        y = np.asarray(y, dtype=float)
        omega = math.sqrt(fit.stiffness / fit.mass)
        ys = float(np.sqrt(np.mean(y**2)))
        obs._scales = _Scales(omega=omega, y=ys, force=fit.stiffness * ys)
        sc = obs._scales
        obs._d = sc.theta().tolist()
        obs._h = float(np.median(np.diff(t)))
        if obs.settings.position_noise is not None:
            r = (obs.settings.position_noise / sc.y) ** 2
        else:
            r = obs._match_noise(fit, t, f, y)
        obs.position_noise = math.sqrt(r) * sc.y
        obs.warmup_samples = int(t.size)
        obs.warmup_fit = fit
        obs._ekf = obs._make_ekf(fit, t, f, y, r)
        s = obs.settings
        obs.detector = ChangeDetector(s.change_threshold, s.change_ratio)
        j = obs.start
        obs._t = obs._t_in = float(t[j])
        obs._f_prev = float(f[j])
        obs._win_t.extend(t[: j + 1].tolist())
        obs._win_f.extend(f[: j + 1].tolist())
        obs._win_dt.extend(np.diff(t[: j + 1]).tolist())
        obs._n = j + 1
        obs.status = "running"
        return obs

    @property
    def start(self) -> int:
        """Index in the warm-up window of the sample the EKF starts at."""
        return self.lookahead

    @property
    def lookahead(self) -> int:
        """Samples a step waits for before its update (band-limited hold: 15; else 0)."""
        return HALF_WIDTH - 1 if self.settings.hold == "band-limited" else 0

    @property
    def filter(self):
        """The running EKF (:class:`LeanEKF` or filterpy's), in the observer's scaled units."""
        return self._ekf

    @property
    def scales(self) -> _Scales:
        """Units of the filter: ``omega`` [rad/s], ``y`` [m], ``force`` [N]."""
        return self._scales

    def advance(self, t: float, f: float, y: float) -> tuple[float, float]:
        """Feed one sample to a running observer.

        Args:
            t: Absolute time of the sample [s].
            f: Force [N].
            y: Position [m].

        Returns:
            ``(innovation, S)`` of the update (scaled units), or None when no sample is
            ready (band-limited hold: the update is that of the sample :attr:`lookahead`
            samples before).
        """
        return self._advance(float(t), float(f), float(y))

    def _start(self, fit: WarmupFit, t, f, y) -> None:
        started = StiffnessObserver.from_warmup(fit, t, f, y, self.settings)
        self.__dict__.update(started.__dict__)
        for i in range(self.start + 1, t.size):
            self._advance(float(t[i]), float(f[i]), float(y[i]))
        self._buf_t, self._buf_f, self._buf_y = [], [], []
        est = self.estimate()
        self.check_warmup({k: getattr(est, k) for k in QUANTITIES}, est.std)

    def check_warmup(self, values: dict, std: dict) -> float:
        """Compare the filter at the end of the warm-up window with the warm-up fit of the
        same samples: ``z = (filter - fit) / sqrt(std_filter^2 + se_fit^2)`` for ``k`` and
        ``m`` (the fit's :attr:`WarmupFit.robust_se`; as the two share their data the
        difference's true spread is smaller, so ``z`` errs on the side of agreement). Over
        3 sigma adds a warning to every later estimate. Returns the larger ``|z|``.

        Args:
            values: The filter's estimates by name at the end of the window.
            std: Their standard deviations.
        """
        fit = self.warmup_fit
        worst, text = 0.0, ""
        for name, w, rse in (
            ("stiffness", fit.stiffness, fit.robust_se[0]),
            ("mass", fit.mass, fit.robust_se[1]),
        ):
            s = math.hypot(std[name], w * rse)
            z = abs(values[name] - w) / s if s > 0 else 0.0
            if z > worst:
                worst, text = z, f"{name} {values[name]:.6g} vs {w:.6g}"
        if worst > 3.0:
            self.warnings.append(
                f"the EKF and the least-squares warm-up fit of the same first {fit.samples} "
                f"samples disagree by {worst:.3g} sigma ({text}): one of the two models does "
                f"not fit the record (the EKF's {self.settings.hold} hold, or the fit's "
                "integrals of the samples)"
            )
        self.warmup_agreement = worst
        return worst

    def _match_noise(self, fit, t, f, y) -> float:
        """Position noise variance (dimensionless) by covariance matching of innovations.

        Innovations ``nu`` of the second half of (at most) the first ``_MATCH_MAX`` warm-up
        samples: ``r = mean(nu^2) - mean(H P- H^T)``, iterated until it settles.
        """
        n = min(t.size, _MATCH_MAX)
        sc = self._scales
        tau = (t - t[0]) * sc.omega
        j0 = self.start
        fa, fb, e2, e3 = force_pieces(t, f / sc.force, self.settings.hold)
        yt = y / sc.y
        r = 1e-4
        stop = min(n, t.size - self.lookahead)
        half = (stop - j0) // 2
        for _ in range(3):
            ekf = self._make_ekf(fit, t, f, y, r)
            ekf.q_drift = 0.0  # the drift would inflate the prior and bias r low
            nu2 = np.empty(stop - 1 - j0)
            prior = np.empty(stop - 1 - j0)
            for i in range(j0 + 1, stop):
                nu, S = ekf.step(
                    fa[i], fb[i], tau[i] - tau[i - 1], t[i] - t[i - 1], yt[i], e2[i], e3[i]
                )
                nu2[i - 1 - j0] = nu * nu
                prior[i - 1 - j0] = S - r
            est = float(np.mean(nu2[half:]) - np.mean(prior[half:]))
            est = max(est, 0.05 * float(np.mean(nu2[half:])), 1e-16)
            done = abs(math.log(est / r)) < 0.1
            r = est
            if done:
                break
        return r

    def _advance(self, t: float, f: float, y: float) -> tuple[float, float] | None:
        self._t_in = t
        if self.settings.hold != "band-limited":
            f0 = self._f_prev
            piece = (f0, f0, 0.0, 0.0) if self.settings.hold == "zoh" else (f0, f, 0.0, 0.0)
            return self._process(t, f, y, piece)
        self._win_dt.append(t - self._win_t[-1])
        self._win_t.append(t)
        self._win_f.append(f)
        self._pend.append((t, f, y))
        if len(self._pend) < HALF_WIDTH:
            return None
        return self._process(*self._pend.popleft(), self._piece())

    def _piece(self):
        """The force over the interval ending at the oldest pending sample (as
        :func:`force_pieces`, streaming: the same formulas on the same samples)."""
        wt, wf = self._win_t, self._win_f
        p = len(wt) - len(self._pend) - 1  # the pending sample's place in the window
        if p == HALF_WIDTH and len(wt) == 2 * HALF_WIDTH:
            dt = self._win_dt  # the window's steps, as np.diff of its times
            if max(dt) - min(dt) <= _UNIFORM * dt[0]:
                c0, c1, c2, c3 = (self._weights @ np.array(wf)).tolist()
                return c0, c0 + c1 + c2 + c3, c2, c3
        t0, t1, f0, f1 = wt[p - 1], wt[p], wf[p - 1], wf[p]
        h = t1 - t0
        rp = (t0 - wt[p - 2]) / h if p >= 2 else 1.0
        rn = (wt[p + 1] - t1) / h if p + 1 < len(wt) else 1.0
        has_p = p >= 2 and 1.0 / _GAP < rp < _GAP
        has_n = p + 1 < len(wt) and 1.0 / _GAP < rn < _GAP
        fm = wf[p - 2] if p >= 2 else 0.0
        fp = wf[p + 1] if p + 1 < len(wt) else 0.0
        e2, e3 = cubic_terms(fm, f0, f1, fp, rp, rn, has_p, has_n)
        return f0, f1, float(e2), float(e3)

    def _process(self, t: float, f: float, y: float, piece) -> tuple[float, float]:
        """The EKF step of the interval ending at sample ``(t, f, y)``, the force over it
        ``piece = (fa, fb, e2, e3)``."""
        sc = self._scales
        dt = t - self._t
        self._dt = dt
        if dt > _GAP * self._h:  # a gap: the force over it is unknown, so is the motion
            self._ekf.P = reset_motion(self._ekf.P)
            self.gaps += 1
        u = 1.0 / sc.force
        fa, fb, e2, e3 = piece
        nu, S = self._ekf.step(
            float(fa) * u, float(fb) * u, dt * sc.omega, dt, y / sc.y, float(e2) * u, float(e3) * u
        )
        self._t = t
        self._f_prev = f
        self._n += 1
        nis = nu * nu / S
        if self.detector.update(nis):
            self._ekf.P = reopen_parameters(
                self._ekf.P, self._ekf.x, self.settings.change_uncertainty
            )
        if len(self._nis) == self._nis.maxlen:
            self._nis_sum -= self._nis[0]
        self._nis.append(nis)
        self._nis_sum += nis
        self._last_nis = nis
        if self._problem is None and not math.isfinite(nis):
            self._problem = f"divergence: non-finite state at t = {t:.6g} s"
        return nu, S

    def _theta(self):
        """Parameter states and covariance in SI units, as plain floats."""
        x = np.asarray(self._ekf.x).reshape(5).tolist()
        P = np.asarray(self._ekf.P)[2:, 2:].tolist()
        d = self._d
        theta = [x[2 + i] * d[i] for i in range(3)]
        cov = [[P[i][j] * d[i] * d[j] for j in range(3)] for i in range(3)]
        return theta, cov

    def final_problem(self, values: dict, std: dict, dt: float) -> str | None:
        """Why a final estimate (values and std by name) cannot be trusted, or None.

        Args:
            values: Estimates by the names of :data:`QUANTITIES`.
            std: Their standard deviations.
            dt: A typical sample interval [s] (for the aliasing check).
        """
        self._dt = float(dt)
        return self._state_problem(values, std, final=True)

    def _state_problem(self, values, std, *, final: bool) -> str | None:
        k, m, b = values["stiffness"], values["mass"], values["damping"]
        if not (math.isfinite(k) and math.isfinite(m) and math.isfinite(b)):
            return "divergence: non-finite estimates"
        if k <= 0 or m <= 0:
            return f"divergence: non-physical estimate k = {k:.4g} N/m, m = {m:.4g} kg"
        fn = values["natural_frequency_hz"]
        if self._dt > 0 and fn > 0.25 / self._dt:
            return (
                f"natural frequency {fn:.4g} Hz is above a quarter of the sample rate "
                f"{1 / self._dt:.4g} Hz: aliasing makes the estimate unreliable; sample faster"
            )
        if b < -3 * std["damping"]:
            return f"divergence: negative damping b = {b:.4g} +- {std['damping']:.2g} N s/m"
        if final:
            rk, rm = std["stiffness"] / k, std["mass"] / m
            if max(rk, rm) > self.settings.max_relative_std:
                alarms = len(self.detector.alarms) if self.detector is not None else 0
                why = "insufficient excitation"
                if alarms >= 3:  # re-opened again and again: not the excitation's fault
                    why = (
                        f"the parameters do not settle: {alarms} changes detected (a system "
                        "that varies, or a model that does not fit the record: another "
                        "hold, not 1-DOF)"
                    )
                return (
                    f"{why}: relative std of k {100 * rk:.3g} %, of m "
                    f"{100 * rm:.3g} % (limit {100 * self.settings.max_relative_std:g} %)"
                )
        return None


__all__ = ["ObserverSettings", "StiffnessObserver"]
