"""The LQG designed in discrete time, on the sampled plant with the actuator lag.

The continuous LQG (:func:`~platvib.apps.control.designs.lqg`) run at the sample rate by
Tustin's rule loses some of its performance (about 10 % of the tool RMS on the built-in
model at 1 kHz). Designed on the sampled plant instead: the shaped plant with its lag,
discretised exactly with a zero-order hold of the command (``Z+ = Phi Z + Gamma u + w``,
``w`` of covariance ``Q_d`` by Van Loan), read by the sensors at the samples
(``y = C Z + v``, ``v`` of variance ``sigma^2 fs / 2``):

- the regulator ``u = -K Z`` from python-control's ``dlqr`` on the cost of the continuous
  design taken at the samples, ``sum_k (z_k' z_k + u_k' R u_k) h`` (``z`` the weighted
  tool, stroke: :func:`~platvib.apps.control.designs.lqg`'s);
- the current estimator (the command of sample k uses the measurement of sample k):
  ``x_k|k = x_k|k-1 + M (y_k - C x_k|k-1)``, ``x_k+1|k = Phi x_k|k + Gamma u_k``, with
  ``M = P C' (C P C' + V)^-1`` and ``P`` the prior covariance of the filter's discrete
  Riccati equation (python-control's ``dlqe``).

By the separation principle this is the optimal controller of that sampled cost among all
that read the same samples; the Tustin implementation of the continuous design is one of
them, so its sampled cost cannot be lower (a test holds it). Only for actuators with a lag
(a force state: the sensors have no direct term in the command).
"""

from __future__ import annotations

import math

import numpy as np

from platvib.apps.control.designs import Weights, cost_rows, passive_references
from platvib.apps.control.loop import Controller, DiscreteController
from platvib.apps.control.plant import ShapedPlant
from platvib.apps.control.runner import sampled_plant
from platvib.errors import ArgumentError, IllConditionedError

__all__ = ["dlqg", "sampled_cost"]


def dlqg(
    shaped: ShapedPlant, weights: Weights | None = None, references: dict | None = None
) -> DiscreteController:
    """The discrete-time LQG at the actuator's sample rate (module docstring).

    Args:
        shaped: The plant on the floor (:meth:`ActivePlant.shaped`).
        weights: Cost weights (as :func:`~platvib.apps.control.designs.lqg`; default R = 1).
        references: Scales of the cost (default the passive loop's).

    Raises:
        ArgumentError: an ideal actuator (no lag), or no stabilising solution.
    """
    import control
    from scipy.linalg import solve_discrete_are

    core = shaped.core
    weights = weights or Weights()
    if core.actuator.ideal:
        raise ArgumentError("the discrete LQG needs an actuator with a lag", field="bandwidth")
    h = 1.0 / core.actuator.sample_rate
    ref = references or passive_references(shaped)
    cz, dz, r_u = cost_rows(shaped, weights, ref)
    phi, gam, qd = sampled_plant(shaped, h)
    k_lqr, _, _ = control.dlqr(phi, gam, cz.T @ cz * h, r_u * h, cz.T @ dz * h)
    k_lqr = np.asarray(k_lqr)
    sensors = core.sensor_names()
    noise = core.sensor_noise()
    cy, dy = shaped.signals(sensors)
    if np.any(dy):
        raise ArgumentError("a sensor reads the command directly", field="sensors")
    # on the whitened sensors (each row over its noise): the same filter, and no numerically
    # singular noise covariance when the densities are far apart
    scale = noise / math.sqrt(2.0 * h)
    cw = cy / scale[:, None]
    v = np.eye(len(noise))
    try:
        control.dlqe(phi, np.eye(phi.shape[0]), cw, qd, v)  # raises if no stabilising filter
        p = solve_discrete_are(phi.T, cw.T, qd, v)  # the prior covariance of that filter
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise IllConditionedError(
            f"no discrete Kalman filter for these sensors at {1 / h:g} Hz ({exc}): the noise "
            f"densities {', '.join(f'{x:.3g}' for x in sorted(set(noise)))} are too far apart "
            "for the Riccati equation",
            field="[isolator.actuator]",
        ) from None
    gain = p @ cw.T @ np.linalg.solve(cw @ p @ cw.T + v, np.eye(len(noise))) / scale[None, :]
    closed = phi - gam @ k_lqr
    if not np.all(np.abs(np.linalg.eigvals(closed)) < 1.0):
        raise ArgumentError("the discrete LQR does not stabilise the plant", field="weights")
    i_mc = np.eye(phi.shape[0]) - gain @ cy
    # x_k+1|k = Phi x_k|k + Gamma u_applied, x_k|k = (I - M C) x_k|k-1 + M y_k, u = -K x_k|k
    law = Controller(
        "dlqg",
        sensors,
        noise,
        phi @ i_mc,
        phi @ gain,
        -k_lqr @ i_mc,
        -k_lqr @ gain,
        info={"weight": weights.force, "stroke_weight": weights.stroke, "references": ref},
    )
    return DiscreteController(law, h, gam)


def sampled_cost(shaped: ShapedPlant, ctrl, weights: Weights | None = None, references=None):
    """The LQG cost ``E[z' z + u' R u]`` of a controller's sampled-data loop at the samples
    (None when that loop is unstable).

    Args:
        shaped: The plant on the floor.
        ctrl: A continuous (run by Tustin's rule) or discrete controller.
        weights: Cost weights (default R = 1).
        references: Scales of the cost (default the passive loop's).
    """
    from platvib.apps.control.timedomain import sampled_loop

    loop = sampled_loop(shaped, ctrl)
    if loop is None:
        return None
    ref = references or passive_references(shaped)
    cz, dz, r_u = cost_rows(shaped, weights or Weights(), ref)
    k = loop.cov.shape[0] - cz.shape[1]
    rows = np.hstack([cz, np.zeros((cz.shape[0], k))]) + dz @ loop.ku
    noise = dz @ loop.dd @ loop.v @ loop.dd.T @ dz.T if loop.v.size else np.zeros((1, 1))
    tool = float(np.trace(rows @ loop.cov @ rows.T) + np.trace(noise))
    return tool + float(np.trace((r_u - dz.T @ dz) @ loop.command_covariance()))
