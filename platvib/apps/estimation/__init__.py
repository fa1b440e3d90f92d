"""Online stiffness estimation: the seed paper's impedance observer (section VII) as an EKF.

The elementary system ``f = m y'' + b y' + k y`` (force ``f`` [N] and position ``y`` [m]
measured; ``m`` [kg], ``b`` [N s/m], ``k`` [N/m] unknown) is observed with the paper's
state ``zeta = (y, y', -k/m, -b/m, 1/m)``::

    y'' = zeta_3 y + zeta_4 y' + zeta_5 f,      zeta_3' = zeta_4' = zeta_5' = 0 (+ random walk)

which is observable unless ``y = y' = 0`` (and, in practice, unless the force is rich enough
to separate ``k`` from ``m``: a constant force or a single pure sine is not).

How it is done:

- **Discretisation.** Over a sample interval the parameters are held and the force is a
  cubic in time given by the intersample model (``hold``: ``"band-limited"``, the default,
  the cubic with the moments of the force reconstructed from the 32 samples around the
  interval by a least-squares FIR designed to 0.4 of the sample rate, within 1e-6 up to
  0.05 f_s, 8e-6 to 0.35 f_s and 4e-5 at 0.4 f_s, so the streaming estimate lags 15
  samples; the samples themselves for ``"foh"``, the previous sample for ``"zoh"``), so
  the motion is a linear ODE. It is integrated *exactly* (to ~1e-10) by the matrix
  exponential of the motion together with its sensitivity (variational) equations and the
  force polynomial, a 12 x 12 system, by a Taylor series (order <= 8, truncation below
  1e-13) with scaling and squaring. The same
  product gives the EKF Jacobian ``F`` of the discrete map at every step (filterpy's own
  ``predict`` is linear; :class:`ImpedanceEKF` overrides ``predict_x``). Time steps may be
  non-uniform; a step over 3 times the previous or typical one is a gap, across which the
  motion states are forgotten (the force over it is unknown).
- **Scaling.** The filter runs in dimensionless units (time in ``1/omega_0``, position in
  the RMS of ``y``, force in ``k_0`` times that) from the warm-up values, so that the
  covariance stays well conditioned over ``k/m`` from 10 to 1e6 s^-2 and beyond.
- **Default initialisation.** A least-squares warm-up (the doubly integrated equation, no
  differentiation of noisy data, for fine sampling; the exact discrete model of a linearly
  interpolated force for coarse sampling; windows of 256, 512, ... samples until a fit is
  trustworthy) gives ``k, b, m`` and the initial velocity; the position noise, unless given,
  is found by covariance matching of the innovations over the warm-up window; then the
  EKF runs from the first sample (the warm-up samples are replayed, so no data are lost;
  with the band-limited hold from the 16th, the first with a whole reconstruction window).
- **Process noise that adapts.** No random walk by default (``drift`` 0: the truth is
  constant between changes, so the covariance is consistent: mean NEES 3.1 over 100 runs
  on truth records, inside its 95 % bounds); a CUSUM test on the innovations
  (:class:`~platvib.apps.estimation.filter.ChangeDetector`, about e^12 samples between
  false alarms) detects a change of the system and re-opens the parameters' variances, so
  a 20 % step in ``k`` is tracked within 2 % in under 0.1 s (k/m 1e2..1e6, truth records).
  An optional random walk ``drift`` and force-measurement noise remain.
- **Outputs.** ``k, b, m``, ``f_n = sqrt(k/m)/2pi`` and ``zeta = b/(2 sqrt(k m))``, each with
  its standard deviation from the parameter covariance by the delta method, at every step.
- **Honest failure.** :class:`EstimationError` (or, in the streaming API, the ``problem``
  field of the estimate) for: constant position, constant force (no excitation), a force
  with one spectral line (pure sine; checked on the whole record and on every warm-up
  window), a final relative uncertainty of ``k`` or ``m`` above ``max_relative_std``,
  non-physical or non-finite estimates, a natural frequency above a quarter of the sample
  rate (aliasing), a mean NIS over the last window far above 1, parameters that never
  settle (the change detector firing again and again). A warning (``Estimate.warnings``)
  when the EKF at the end of the warm-up window and the warm-up fit of the same samples
  disagree beyond 3 sigma of their combined uncertainty.
- **Limits.** The paper's model has no position offset: ``y`` must be measured from the
  unloaded equilibrium (a constant force is fine, a sensor offset is not). Tracking a
  change needs persistent excitation (a random force tracks a 20 % step within 2 % in
  under 0.1 s for k/m from 1e2 to 1e6 s^-2; a slow chirp only while it sweeps near the new
  resonance).

**Whole records** (:func:`estimate_record`, ``platvib estimate``): the frequency-domain fit
(:func:`frequency_fit`, band-limited, held or linear force between samples, chosen by the
residuals) beside the EKF, compared; the EKF takes the same intersample model
(``ObserverSettings.hold``: ``"band-limited"`` by default; ``"zoh"``, exact for a DAC;
``"foh"``). Records from continuous-time truth for checking both:
:mod:`platvib.apps.estimation.truth`.

**Arm joints** (:func:`joint_estimate`): a chirp torque at one joint of the *coupled*
linear model (all free DOFs free, integrated exactly, :func:`joint_response`); a 1-DOF
observer on a multi-DOF system converges to the best 1-DOF output-error fit of the joint's
response over the excited band (:func:`one_dof_fit`), which is what the estimate is
compared with, beside the dominant coupled mode and the locked-joint ``K_ii, M_ii``.

Two implementations of the same EKF equations are provided: :class:`ImpedanceEKF` on
filterpy's ``ExtendedKalmanFilter`` and a lean one (:class:`LeanEKF`, the default, about
1.4 times as fast because it skips filterpy's per-step copies and checks; see
``scripts/bench_estimation.py``); a test holds them equal to 1e-9.
"""

from platvib.apps.estimation.batch import estimate
from platvib.apps.estimation.data import check_data, load_csv
from platvib.apps.estimation.filter import ImpedanceEKF, LeanEKF
from platvib.apps.estimation.frequency import frequency_fit
from platvib.apps.estimation.joints import joint_estimate, joint_response, one_dof_fit
from platvib.apps.estimation.observer import ObserverSettings, StiffnessObserver
from platvib.apps.estimation.record import METHODS, estimate_record
from platvib.apps.estimation.results import EstimationResult, derived
from platvib.apps.estimation.synthetic import SyntheticData, chirp, simulate, simulate_response
from platvib.apps.estimation.warmup import warmup_fit

__all__ = [
    "METHODS",
    "estimate_record",
    "frequency_fit",
    "EstimationResult",
    "ImpedanceEKF",
    "LeanEKF",
    "ObserverSettings",
    "StiffnessObserver",
    "SyntheticData",
    "check_data",
    "chirp",
    "derived",
    "estimate",
    "joint_estimate",
    "joint_response",
    "load_csv",
    "one_dof_fit",
    "simulate",
    "simulate_response",
    "warmup_fit",
]
