"""Controller designs: ideal skyhook, clipped (semi-active) skyhook and LQG on the floor.

- ``skyhook``: ``u_j = -(c_sky / m) v_j`` with ``v_j`` the platform's absolute vertical
  velocity at mount j: an ideal, noise-free velocity signal, or (``sensor="accelerometer"``)
  the platform accelerometer with its noise through a leaky integrator (through the
  actuator's lag either way).
- ``semi-active``: a variable damper ``c(t)`` in ``[c_min, c_max]`` across each mount that
  can only dissipate: ``u_j = -c_j v_rel,j`` with ``c_j = clip(c_sky v_j / v_rel,j)`` when
  ``v_j v_rel,j > 0`` and ``c_min`` otherwise (the clipped skyhook). It is not linear:
  :class:`ClippedSkyhook` is evaluated in the time domain.
- ``lqr``: LQG, the H2-optimal controller on the shaped plant
  (:meth:`ActivePlant.shaped`): ``lqr`` on the cost
  ``E[(tool / z_ref)^2 + R (u / f_ref)^2 + S sum_j (stroke_j / s_ref)^2]`` (tool displacement
  or acceleration) and a Kalman filter (``lqe``) on the sensors with their noise, the
  ground velocity as process noise. The references are the passive loop's RMS tool
  figure, isolator force and stroke at the design configuration, so that the weights are
  dimensionless (``R = 1``: one passive tool RMS is worth one passive isolator force RMS).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from platvib.apps.control.loop import Controller, close_loop, h2_rms, passive_controller
from platvib.apps.control.plant import ActivePlant, ShapedPlant
from platvib.errors import ArgumentError, IllConditionedError

__all__ = [
    "DEFAULT_LEAK_HZ",
    "SKYHOOK_SENSORS",
    "ClippedSkyhook",
    "Weights",
    "cost_rows",
    "lqg",
    "lqr_gain",
    "passive_references",
    "skyhook",
]


#: Velocity signals of the skyhook: ideal, or the platform accelerometer integrated.
SKYHOOK_SENSORS = ("ideal", "accelerometer")
#: Corner of the leaky integrator of the measured skyhook [Hz].
DEFAULT_LEAK_HZ = 0.1


def skyhook(
    plant: ActivePlant, c_sky: float, sensor: str = "ideal", leak_hz: float = DEFAULT_LEAK_HZ
) -> Controller:
    """Skyhook ``u = -c_sky v_platform`` (total over the mounts, shared equally).

    ``sensor="ideal"``: the absolute velocity itself, noise-free. ``"accelerometer"``: the
    platform accelerometer at each mount (with its noise) through the leaky integrator
    ``v = a / (s + 2 pi leak_hz)``, a velocity high-passed at ``leak_hz`` (an integrator's
    drift on the sensor's bias and noise stays bounded).

    Args:
        plant: The plant.
        c_sky: Skyhook damping [N s/m], >= 0.
        sensor: One of :data:`SKYHOOK_SENSORS`.
        leak_hz: Corner of the leaky integrator [Hz] (measured sensor).
    """
    if not (np.isfinite(c_sky) and c_sky >= 0):
        raise ArgumentError(f"must be >= 0 [N s/m], got {c_sky!r}", field="skyhook_damping")
    if sensor not in SKYHOOK_SENSORS:
        raise ArgumentError(
            f"unknown sensor {sensor!r} (valid: {', '.join(SKYHOOK_SENSORS)})", field="sensor"
        )
    m = plant.m
    gain = -(c_sky / m) * np.eye(m)
    info = {"skyhook_damping": float(c_sky), "skyhook_sensor": sensor}
    if sensor == "ideal":
        names = tuple(f"platform_vel:{j}" for j in range(m))
        empty = (np.zeros((0, 0)), np.zeros((0, m)), np.zeros((m, 0)))
        return Controller("skyhook", names, np.zeros(m), *empty, gain, info=info)
    if not (np.isfinite(leak_hz) and leak_hz > 0):
        raise ArgumentError(f"must be > 0 [Hz], got {leak_hz!r}", field="leak_hz")
    info["leak_hz"] = float(leak_hz)
    names = tuple(f"platform_acc:{j}" for j in range(m))
    noise = np.full(m, plant.actuator.accelerometer_noise)
    a = -2.0 * np.pi * leak_hz * np.eye(m)
    return Controller("skyhook", names, noise, a, np.eye(m), gain, np.zeros((m, m)), info=info)


@dataclass(frozen=True)
class ClippedSkyhook:
    """The semi-active clipped skyhook law (a variable damper across each mount).

    Attributes:
        c_sky: Skyhook damping it imitates [N s/m] (total).
        c_min: Least damping of the variable damper [N s/m] (total).
        c_max: Largest damping [N s/m] (total).
    """

    c_sky: float
    c_min: float = 0.0
    c_max: float = float("inf")

    def __post_init__(self) -> None:
        if not (self.c_sky >= 0 and 0 <= self.c_min <= self.c_max):
            raise ArgumentError(
                f"need c_sky >= 0 and 0 <= c_min <= c_max, got {self.c_sky}, {self.c_min}, "
                f"{self.c_max}",
                field="skyhook_damping",
            )

    def force(self, v_abs: np.ndarray, v_rel: np.ndarray, mounts: int) -> np.ndarray:
        """Damper force per mount [N] from absolute and relative velocities [m/s].

        Dissipative by construction: the force always opposes the relative velocity.

        Args:
            v_abs: Absolute vertical velocity of the platform at each mount [m/s].
            v_rel: Deflection rate of each mount [m/s].
            mounts: Number of mounts (the damping is shared equally).
        """
        with np.errstate(divide="ignore", invalid="ignore"):
            wanted = np.where(v_rel != 0, self.c_sky * v_abs / v_rel, 0.0)
        c = np.where(v_abs * v_rel > 0, np.clip(wanted, self.c_min, self.c_max), self.c_min)
        return -(c / mounts) * v_rel


@dataclass(frozen=True)
class Weights:
    """Weights of the LQG cost (dimensionless, see the module docstring).

    Attributes:
        force: ``R`` on the command.
        stroke: ``S`` on the isolator deflection.
        objective: ``displacement`` or ``acceleration`` of the tool.
    """

    force: float = 1.0
    stroke: float = 0.0
    objective: str = "displacement"

    def __post_init__(self) -> None:
        if not (np.isfinite(self.force) and self.force > 0):
            raise ArgumentError(f"must be > 0, got {self.force!r}", field="weights.force")
        if not (np.isfinite(self.stroke) and self.stroke >= 0):
            raise ArgumentError(f"must be >= 0, got {self.stroke!r}", field="stroke")
        if self.objective not in ("displacement", "acceleration"):
            raise ArgumentError(
                f"must be displacement or acceleration, got {self.objective!r}",
                field="weights.objective",
            )


def passive_references(shaped: ShapedPlant) -> dict:
    """RMS of the passive loop: tool displacement and acceleration, isolator force, stroke.

    The isolator force is ``k_j d_j + c_j d_j'`` summed over the mounts' heave share.

    Args:
        shaped: The plant on the floor (:meth:`ActivePlant.shaped`).
    """
    core = shaped.core
    loop = close_loop(shaped.A, shaped.B_u, shaped.B_w, _rows(shaped), passive_controller(core.m))
    names = ["tool", "tool_acc", "stroke:0", "rel_vel:0"]
    tool, acc, stroke, rel = h2_rms(loop, names, shaped.velocity_psd)
    iso = core.lin.spec.isolator
    i_s = core.lin.free_names.index("z_s")
    c_iso = float(core.lin.C[i_s, i_s])
    force = float(
        np.hypot(iso.stiffness * stroke, c_iso * rel)
    )  # in quadrature: d, d' uncorrelated
    return {"tool": float(tool), "tool_acc": float(acc), "stroke": float(stroke), "force": force}


def _rows(shaped: ShapedPlant):
    """``names -> (C, D, E)`` of the shaped plant (no direct ground term: E = 0)."""

    def rows(names):
        c, d = shaped.signals(list(names))
        return c, d, np.zeros((len(names), 1))

    return rows


def lqr_gain(a, b, q, r, n=None) -> np.ndarray:
    """The LQR gain ``K`` of ``u = -K x`` minimising ``int x'Qx + u'Ru + 2x'Nu dt``.

    Args:
        a: State matrix.
        b: Input matrix.
        q: State weight (symmetric, >= 0).
        r: Input weight (symmetric, > 0).
        n: Cross weight (default 0).

    Raises:
        ArgumentError: the closed loop ``a - b K`` is not stable (no stabilising solution).
    """
    import control

    n = np.zeros((a.shape[0], b.shape[1])) if n is None else n
    try:
        k, _, _ = control.lqr(a, b, q, r, n)
    except (np.linalg.LinAlgError, ValueError) as exc:  # a mode far softer than the rest
        raise IllConditionedError(
            f"no LQR solution for this plant ({exc}): its stiffnesses are too far apart for"
            " the Riccati equation (a joint or isolator far softer than the rest?)",
            field="stiffness",
        ) from None
    k = np.asarray(k)
    if not np.all(np.linalg.eigvals(a - b @ k).real < 0):
        raise ArgumentError("the LQR solution does not stabilise the plant", field="weights")
    return k


def cost_rows(shaped: ShapedPlant, weights: Weights, ref: dict):
    """``(cz, dz, r_u)`` of the LQG cost: ``z = cz Z + dz u`` (weighted tool and stroke) and
    the command weight ``r_u = dz' dz + R / f_ref^2``, so the cost is ``|z|^2 + R |u / f_ref|^2``.

    Args:
        shaped: The plant on the floor.
        weights: Cost weights.
        ref: Scales (:func:`passive_references`).
    """
    m = shaped.core.m
    tool = "tool" if weights.objective == "displacement" else "tool_acc"
    c_t, d_t = shaped.signals([tool])
    cz, dz = [c_t / ref[tool]], [d_t / ref[tool]]
    if weights.stroke > 0:
        c_s, d_s = shaped.signals([f"stroke:{j}" for j in range(m)])
        cz.append(c_s * np.sqrt(weights.stroke) / ref["stroke"])
        dz.append(d_s * np.sqrt(weights.stroke) / ref["stroke"])
    cz, dz = np.vstack(cz), np.vstack(dz)
    return cz, dz, dz.T @ dz + (weights.force / ref["force"] ** 2) * np.eye(m)


def lqg(shaped: ShapedPlant, weights: Weights = Weights(), references: dict | None = None):
    """The LQG controller: LQR on the weighted H2 cost, Kalman filter on the sensors.

    Args:
        shaped: The plant on the floor (:meth:`ActivePlant.shaped`).
        weights: Cost weights.
        references: Scales of the cost (default :func:`passive_references` of ``shaped``).

    Returns:
        The controller (reads :meth:`ActivePlant.sensor_names`).
    """
    import control

    core = shaped.core
    ref = references or passive_references(shaped)
    m = core.m
    cz, dz, r_u = cost_rows(shaped, weights, ref)
    k_lqr = lqr_gain(shaped.A, shaped.B_u, cz.T @ cz, r_u, cz.T @ dz)
    sensors = core.sensor_names()
    noise = core.sensor_noise()
    cy, dy = shaped.signals(sensors)
    qn = np.array([[shaped.velocity_psd / 2.0]])
    # the filter on the whitened sensors (each row over its noise density): the same gain,
    # but densities far apart (1e6 and 1e-15 both pass the model check) leave no
    # numerically singular noise covariance
    scale = np.where(noise > 0, noise, 1.0)
    try:
        l_kf, _, _ = control.lqe(
            shaped.A, shaped.B_w, cy / scale[:, None], qn, np.diag(np.where(noise > 0, 0.5, 0.0))
        )
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise IllConditionedError(
            f"no Kalman filter for this plant and these sensors ({exc})", field="sensors"
        ) from None
    k_lqr, l_kf = np.asarray(k_lqr), np.asarray(l_kf) / scale[None, :]
    a_c = shaped.A - shaped.B_u @ k_lqr - l_kf @ cy + l_kf @ dy @ k_lqr
    return Controller(
        "lqr",
        sensors,
        noise,
        a_c,
        l_kf,
        -k_lqr,
        np.zeros((m, len(sensors))),
        info={"weight": weights.force, "stroke_weight": weights.stroke, "references": ref},
    )
