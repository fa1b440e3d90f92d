"""The rocking platform: isolator mounts, wheels, and ground input wheel by wheel.

With ``[platform] motion = "heave-pitch-roll"`` each platform body (the sprung platform
and, with an isolator, the unsprung body) has heave ``z``, pitch (about y) and roll
(about x) at its CoM. Small angles: a point ``(x, y, z)`` of the body moves vertically
by ``T q = z - x pitch + y roll`` with ``T = [1, -x, y]``.

- **Mounts** (``[[isolator.mounts]]``): vertical spring-dampers between the bodies,
  acting on the relative DOFs ``(z_s, pitch_s, roll_s)``:
  ``K = sum_i T_i^T k_i T_i``, ``C = sum_i T_i^T c_i T_i``. The damping rule of the
  core, ``c = 2 zeta sqrt(k M_ii)``, becomes per mount
  ``c_i = 2 zeta_i k_i sqrt(M[z_s, z_s] / sum_j k_j)`` (the mount carries the share
  ``k_i / sum k`` of the sprung mass), so that the total heave damping is
  ``2 zeta sqrt(sum k M[z_s, z_s])`` as in the one-mount model.
- **Wheels** (``[[platform.wheels]]``): the ground displacement ``w_i`` under wheel ``i``
  is the input. Rigid wheels prescribe the sprung platform's ``(z_s, pitch_s, roll_s)``,
  an isolator without tyres the unsprung body's ``(z_u, pitch_u, roll_u)``, by the
  kinematic rule ``q_b = P w`` with ``P = W^+`` the pseudo-inverse of the wheel rows
  ``W = [T_1; ...; T_N]``: the least-squares plane through the wheel heights (exact for
  three wheels; for four, the body takes the mean plane of a warped ground). All wheels
  in phase (``w_i = 1``) give ``P w = (1, 0, 0)``: pure heave, the paper's input. With
  ``motion = "heave"`` the rule is ``z = mean(w)``. Under tyres the bodies are free and
  each wheel's tyre (the isolator's ``tyre_stiffness``/``tyre_damping`` split equally)
  loads the unsprung body through ``T_i^T k_t (w_i - T_i q_u)``.
- **Preload** (with gravity): the mounts carry the sprung weight, ``F_i = k_i T_i K^-1 g_p``
  (``g_p`` the generalised gravity of ``z_s, pitch_s, roll_s``), and the tyres the whole
  robot. A vertical force at the height ``z`` above the body's CoM adds the geometric
  stiffness ``F z`` to the body's absolute pitch and roll (:func:`preload_stiffness`): on
  ``K`` but not on ``K_spring`` (it scales with the weight, not with the springs).
- **Travelling profile**: the platform drives along +x at speed ``v``; a wheel sees its
  track's profile after the delay ``tau_i = (x_front - x_i) / v`` behind the front axle.
  Wheels with ``y > 0`` run on the left track, the others on the right. Left and right
  profiles have the same PSD ``S`` and cross-PSD ``gamma S`` (``gamma``: the track
  coherence as a real correlation coefficient per frequency, 0 uncorrelated, 1 identical).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from platvib.constants import TWO_PI
from platvib.errors import ArgumentError
from platvib.model.spec import Isolator, ModelSpec

__all__ = [
    "IN_PHASE",
    "input_weights",
    "mount_loads",
    "mount_matrices",
    "mount_table",
    "plane_rows",
    "preload_stiffness",
    "rocking",
    "track_index",
    "TRAVELLING",
    "travelling_weights",
    "TWO_PI",
    "tyre_loads",
    "tyre_matrices",
    "tyre_points",
    "wheel_delays",
    "wheel_kinematics",
    "wheel_names",
    "wheel_points",
]

#: Input names: all wheels in phase (the default, the paper's input) and the travelling profile.
IN_PHASE = "in-phase"
TRAVELLING = "travelling"


def plane_rows(points: Sequence[Sequence[float]]) -> np.ndarray:
    """Small-angle rows ``T_i = [1, -x_i, y_i]`` on ``(z, pitch, roll)``, shape ``(N, 3)``.

    Args:
        points: Points ``(x, y, ...)`` on a body [m].
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    return np.column_stack([np.ones(len(pts)), -pts[:, 0], pts[:, 1]])


def wheel_points(spec: ModelSpec) -> np.ndarray:
    """Wheel contact points [m], shape ``(N, 3)``; one wheel at the CoM if none are given.

    Args:
        spec: The model.
    """
    wheels = spec.platform.wheels
    if not wheels:
        return np.zeros((1, 3))
    return np.array([w.xyz for w in wheels], dtype=float)


def wheel_names(spec: ModelSpec) -> tuple[str, ...]:
    """Names of the per-wheel inputs, ``wheel:1`` ... ``wheel:N`` (1-based, file order).

    Args:
        spec: The model.
    """
    return tuple(f"wheel:{i + 1}" for i in range(len(wheel_points(spec))))


def wheel_kinematics(spec: ModelSpec) -> np.ndarray:
    """Prescribed-body motion per unit wheel height, ``P`` with ``q_b = P w``.

    Args:
        spec: The model.

    Returns:
        ``(3, N)`` for heave-pitch-roll (``P = W^+``, least-squares plane), ``(1, N)``
        with entries ``1/N`` for heave.
    """
    pts = wheel_points(spec)
    if not spec.platform.rocking:
        return np.full((1, len(pts)), 1.0 / len(pts))
    return np.linalg.pinv(plane_rows(pts))


def mount_matrices(iso: Isolator, sprung_mass: float) -> tuple[np.ndarray, np.ndarray]:
    """Isolator stiffness and damping on ``(z_s, pitch_s, roll_s)``: ``sum T_i^T k_i T_i``.

    Args:
        iso: The isolator with its mounts (none: one mount at the CoM, the shorthand).
        sprung_mass: The isolator's reference mass
            (:func:`platvib.model.damping.reference_mass` of ``z_s``) [kg].

    Returns:
        ``(K, C)``, 3x3 each [N/m, N/rad, N m/rad; N s/m ...].
    """
    from platvib.model.damping import joint_damping, mount_reference_mass

    if iso.mounts:
        mounts = [(m.xyz, m.stiffness, m.damping, m.damping_ratio) for m in iso.mounts]
    else:
        mounts = [((0.0, 0.0, 0.0), iso.stiffness, iso.damping, iso.damping_ratio)]
    k_total = math.fsum(m[1] for m in mounts)
    k = np.zeros((3, 3))
    c = np.zeros((3, 3))
    for xyz, k_i, c_i, zeta_i in mounts:
        t = plane_rows([xyz])[0]
        share = mount_reference_mass(sprung_mass, k_i, k_total)
        k += k_i * np.outer(t, t)
        c += joint_damping(k_i, c_i, zeta_i, share) * np.outer(t, t)
    return k, c


def mount_table(iso: Isolator) -> tuple[np.ndarray, np.ndarray]:
    """Mount points [m] ``(N, 3)`` and stiffnesses [N/m] ``(N,)`` (shorthand: one at the CoM).

    Args:
        iso: The isolator (with mounts).
    """
    if iso.mounts:
        return (
            np.array([m.xyz for m in iso.mounts], dtype=float),
            np.array([m.stiffness for m in iso.mounts], dtype=float),
        )
    return np.zeros((1, 3)), np.array([float(iso.stiffness)])


def mount_loads(iso: Isolator, sprung_gravity: np.ndarray) -> np.ndarray:
    """Static mount forces that hold the sprung body: ``F_i = k_i T_i K_m^-1 g_p`` [N].

    Args:
        iso: The isolator with its mounts.
        sprung_gravity: Generalised gravity ``g_p`` on ``(z_s, pitch_s, roll_s)`` at the
            configuration [N, N m] (everything the sprung body carries).

    Returns:
        One force per mount, > 0 in compression (upward on the sprung body). Independent
        of an overall scale of the stiffnesses, and of ``k`` when all mounts are equal.
    """
    pts, k = mount_table(iso)
    rows = plane_rows(pts)
    k_m = rows.T @ (k[:, None] * rows)
    return k * (rows @ np.linalg.solve(k_m, np.asarray(sprung_gravity, dtype=float)))


def tyre_points(spec: ModelSpec) -> np.ndarray:
    """Wheel contact points in the unsprung body's CoM frame [m], ``(N, 3)``.

    The wheels' ``xyz`` are given in the platform (sprung) CoM frame, which sits
    ``platform.height`` above the unsprung CoM in the analysed configuration.

    Args:
        spec: The model (with tyres).
    """
    pts = wheel_points(spec).copy()
    pts[:, 2] += spec.platform.height
    return pts


def tyre_loads(spec: ModelSpec, unsprung_gravity: np.ndarray) -> np.ndarray:
    """Static tyre forces ``F_w = k_t T_w K_t^-1 g_u`` [N] (compression > 0).

    Args:
        spec: A model with tyres.
        unsprung_gravity: Generalised gravity ``g_u`` on ``(z_u, pitch_u, roll_u)`` [N, N m]
            (the whole robot's weight and moments).
    """
    rows = plane_rows(wheel_points(spec))
    k_t = np.full(len(rows), spec.isolator.tyre_stiffness / len(rows))
    k_m = rows.T @ (k_t[:, None] * rows)
    return k_t * (rows @ np.linalg.solve(k_m, np.asarray(unsprung_gravity, dtype=float)))


def preload_stiffness(spec: ModelSpec, dof_names: Sequence[str], gravity: np.ndarray) -> np.ndarray:
    """Geometric stiffness of the mounts' and tyres' static preload, over all DOFs.

    A mount carrying the compression ``F_i`` at the height ``z_i`` (platform CoM frame)
    has the potential ``k_i (d_i - L_i)^2 / 2`` with ``d_i`` the vertical distance of its
    two attachment points; the second derivative of ``d_i`` at the configuration gives
    ``F_i z_i`` on ``(pitch_s, pitch_s)``, ``(roll_s, roll_s)``, ``(pitch_s, pitch_u)`` and
    ``(roll_s, roll_u)`` (the sprung body's absolute pitch and roll, in relative
    coordinates; nothing on ``(pitch_u, pitch_u)``, no pitch-roll or ``x_i``, ``y_i``
    terms for the URDF's pitch-then-roll order at zero angles). A tyre carrying ``F_w`` at
    the height ``z_w`` above the unsprung CoM gives ``F_w z_w`` on ``(pitch_u, pitch_u)``
    and ``(roll_u, roll_u)``. Zero without gravity, for ``motion = "heave"`` and without
    an isolator (rigid wheels prescribe the body they touch).

    Args:
        spec: The model.
        dof_names: All DOF names (chain order).
        gravity: Generalised gravity ``g(q)`` over all DOFs [N, N m].

    Returns:
        Symmetric ``(n, n)`` matrix [N/m, N, N m/rad].
    """
    n = len(dof_names)
    k = np.zeros((n, n))
    iso = spec.isolator
    if spec.gravity <= 0 or iso is None or not spec.platform.rocking:
        return k
    idx = {name: dof_names.index(name) for name in ("z_s", "pitch_s", "roll_s")}
    idx.update({name: dof_names.index(name) for name in ("z_u", "pitch_u", "roll_u")})
    g = np.asarray(gravity, dtype=float)
    loads = mount_loads(iso, g[[idx["z_s"], idx["pitch_s"], idx["roll_s"]]])
    fz = math.fsum(loads * mount_table(iso)[0][:, 2])
    for a, b in (("pitch_s", "pitch_s"), ("roll_s", "roll_s")):
        k[idx[a], idx[b]] += fz
    for a, b in (("pitch_s", "pitch_u"), ("roll_s", "roll_u")):
        k[idx[a], idx[b]] += fz
        k[idx[b], idx[a]] += fz
    if iso.has_tyre:
        tyres = tyre_loads(spec, g[[idx["z_u"], idx["pitch_u"], idx["roll_u"]]])
        fz_t = math.fsum(tyres * tyre_points(spec)[:, 2])
        k[idx["pitch_u"], idx["pitch_u"]] += fz_t
        k[idx["roll_u"], idx["roll_u"]] += fz_t
    return k


def tyre_matrices(spec: ModelSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Tyre springs of the wheels on ``(z_u, pitch_u, roll_u)`` and their ground inputs.

    Args:
        spec: The model (with tyres).

    Returns:
        ``(K, C, G_k, G_c)``: 3x3 stiffness and damping, and 3xN force per unit ground
        displacement and velocity of each wheel.
    """
    iso = spec.isolator
    rows = plane_rows(wheel_points(spec))
    n = len(rows)
    k_t = iso.tyre_stiffness / n
    c_t = iso.tyre_damping / n
    return k_t * rows.T @ rows, c_t * rows.T @ rows, k_t * rows.T, c_t * rows.T


# --------------------------------------------------------------------------- inputs


def input_weights(
    spec: ModelSpec, which: str | Sequence[complex], omega: np.ndarray | None = None, **kw
) -> np.ndarray:
    """Wheel weights of an input: ``w_i(omega)``, shape ``(N,)`` or ``(N, F)``.

    Args:
        spec: The model.
        which: ``"in-phase"``, ``"wheel:K"`` (1-based), ``"travelling"`` (needs ``speed``
            and ``omega``) or explicit complex weights, one per wheel.
        omega: Angular frequencies [rad/s] (travelling profile).
        **kw: ``speed`` [m/s] for the travelling profile.

    Raises:
        ArgumentError: an unknown input, a wheel that does not exist, a bad speed.
    """
    n = len(wheel_points(spec))
    names = wheel_names(spec)
    if not isinstance(which, str):
        w = np.asarray(which, dtype=complex)
        if w.shape[0] != n:
            raise ArgumentError(f"needs {n} wheel weights, got {w.shape[0]}", field="input")
        return w
    if which == IN_PHASE:
        return np.ones(n)
    if which == TRAVELLING:
        if omega is None:
            raise ArgumentError("the travelling profile needs frequencies", field="input")
        return travelling_weights(spec, omega, kw.get("speed"))
    if which in names:
        w = np.zeros(n)
        w[names.index(which)] = 1.0
        return w
    raise ArgumentError(
        f"unknown input {which!r} (valid: {IN_PHASE}, {TRAVELLING}, {', '.join(names)})",
        field="input",
    )


def wheel_delays(spec: ModelSpec, speed: float | None) -> np.ndarray:
    """Delay of each wheel behind the front axle, ``(x_front - x_i) / v`` [s].

    Args:
        spec: The model.
        speed: Travel speed [m/s], > 0.

    Raises:
        ArgumentError: speed missing, not finite or not > 0.
    """
    if speed is None or not math.isfinite(speed) or speed <= 0:
        raise ArgumentError(
            f"the travelling profile needs a speed > 0 [m/s], got {speed}", field="speed"
        )
    x = wheel_points(spec)[:, 0]
    return (x.max() - x) / float(speed)


def track_index(spec: ModelSpec) -> np.ndarray:
    """Track of each wheel: 0 left (``y > 0``), 1 right (``y <= 0``).

    Args:
        spec: The model.
    """
    return (wheel_points(spec)[:, 1] <= 0).astype(int)


def travelling_weights(spec: ModelSpec, omega: np.ndarray, speed: float | None) -> np.ndarray:
    """``exp(-i omega tau_i)``: each wheel's share of its track's profile, shape ``(N, F)``.

    Args:
        spec: The model.
        omega: Angular frequencies [rad/s].
        speed: Travel speed [m/s].
    """
    tau = wheel_delays(spec, speed)
    return np.exp(-1j * np.outer(tau, np.asarray(omega, dtype=float)))


def rocking(
    spec: ModelSpec,
    wheels: Sequence[Sequence[float]],
    mounts: Sequence[Sequence[float]] | None = None,
) -> ModelSpec:
    """The heave-pitch-roll variant of a model, on these wheels (and isolator mounts).

    Args:
        spec: A model (heave or rocking).
        wheels: Wheel contact points in the platform CoM frame [m].
        mounts: Isolator mount points [m]; default: one mount above each wheel. The
            isolator's stiffness and damping are shared equally by the mounts (the heave
            equivalent stays that of the model).

    Returns:
        The model with ``motion = "heave-pitch-roll"``.
    """
    import dataclasses

    from platvib.model.spec import Mount, Wheel, isolator_from_mounts

    platform = dataclasses.replace(
        spec.platform,
        motion="heave-pitch-roll",
        wheels=tuple(Wheel(xyz=tuple(float(v) for v in w)) for w in wheels),
    )
    iso = spec.isolator
    if iso is not None:
        points = wheels if mounts is None else mounts
        n = len(points)
        damping = None if iso.damping is None else iso.damping / n
        new = tuple(
            Mount(
                xyz=tuple(float(v) for v in p),
                stiffness=iso.stiffness / n,
                damping=damping,
                damping_ratio=iso.damping_ratio,
            )
            for p in points
        )
        iso = isolator_from_mounts(iso, new, file=spec.source)
    return dataclasses.replace(spec, platform=platform, isolator=iso)
