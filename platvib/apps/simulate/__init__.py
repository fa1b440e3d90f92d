"""Time-domain truth: the nonlinear equations of motion and sinestream estimation.

The full model is integrated with Pinocchio's rigid-body dynamics::

    M(q) q'' + h(q, q') = tau0 - K_s (q - q0) - C q' + b_k x + b_c x'     (free DOFs)
    q_b = p x(t),  q_b' = p x'(t),  q_b'' = p x''(t)                      (prescribed DOFs)

where ``h = C(q, q') q' + g(q)`` comes from RNEA, ``K_s`` and ``C`` are the joint,
isolator (and tyre) springs and dampers of the linear model (the design's damping
rule at the analysed configuration), and ``tau0 = g(q0)`` is the constant servo (and
spring) preload that makes the analysed configuration ``q0`` the loaded equilibrium.
The prescribed DOF follows the input displacement, velocity and acceleration (``p = 1``;
on a rocking platform the body's heave, pitch and roll follow all wheels together,
``p = P 1``); under a tyre nothing is prescribed and the ground enters through the tyre
spring and damper. On a rocking platform with an isolator the mounts and tyres are
nonlinear vertical springs at their points, carrying their static loads (their forces
replace the mount and tyre blocks of ``K_s`` and their share of ``tau0``), so that the
linearisation has their preload stiffness too (:func:`platvib.model.platform.preload_stiffness`).

Integrator: an exponential integrator on the state ``z = (q_f - q0_f, q_f')``. The
linearisation ``z' = A z + B u`` at ``q0`` (the model of :mod:`platvib.analysis.linear`) is
integrated exactly by the matrix exponential, with the input ``u = (x, x', x'')``
interpolated by a cubic over each step (exact for a piecewise-cubic input); the small
nonlinear remainder ``R(z, t) = f(z, t) - A z - B u`` is carried by an exponential
Adams-Bashforth scheme (ETD-AB, order 1-4). The stiff wrist modes (up to ~1.2 kHz)
therefore impose no stability limit: the step is set by the input's period. With
``linear=True`` the remainder is dropped and the same recursion is the exact
discretisation of the linear model.

Sinestream estimation (like MATLAB's ``frestimate``): for each frequency a smooth
ramp over ``ramp_periods``, settling periods from the decay of the slowest mode
(``ln(1/settle_tolerance) / min(-Re lambda)``, not a constant), then
``estimation_periods`` whole periods over which the first harmonic (and the higher
ones) of input and outputs are taken by a DFT.

Modules: :mod:`.inputs` (sines, chirps, profiles), :mod:`.integrator` (phi functions, the
exponential Runge-Kutta scheme), :mod:`.dynamics` (the equations of motion,
:class:`Simulator`), :mod:`.sinestream`, :mod:`.moving` (the arm along a joint trajectory),
:mod:`.drive` (the platform driving, the arm moving or not: the exponential Runge-Kutta
scheme on the linearisation along the reference).
"""

from platvib.apps.simulate.dynamics import Simulation, Simulator
from platvib.apps.simulate.inputs import Chirp, Profile, Sine
from platvib.apps.simulate.integrator import (
    MAX_RUN_BYTES,
    MAX_SINESTREAM_STEPS,
    phi_functions,
)
from platvib.apps.simulate.sinestream import (
    SinestreamResult,
    settling_time,
    sinestream,
    sinestream_steps,
    solve_ivp_sinestream,
)

__all__ = [
    "MAX_RUN_BYTES",
    "MAX_SINESTREAM_STEPS",
    "Chirp",
    "Profile",
    "Simulation",
    "Simulator",
    "Sine",
    "SinestreamResult",
    "phi_functions",
    "settling_time",
    "sinestream",
    "sinestream_steps",
    "solve_ivp_sinestream",
]
