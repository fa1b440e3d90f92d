"""Ground inputs in time: a bump or a measured road profile under each wheel.

Each wheel ``k`` sees the ground height ``w_k(t) = h(v (t - d_k))`` with ``d_k`` its delay
behind the front axle at speed ``v`` (:func:`platvib.model.platform.wheel_delays`; on a heave
platform the body follows the mean wheel height). The linear model's per-wheel input
matrices give, per wheel, the proper realisation ``x' = A x + B_k w_k``, ``y = C x + D_k w_k``
(``x = (q - D0 w, ...)``: the base acceleration needs no derivative of ``w``, as in
:meth:`LinearModel.state_space`), solved exactly for piecewise-linear ``w_k`` by the modal
first-order hold of :mod:`platvib.apps.move.response`. Outputs are absolute displacements in
the ground frame (``ee_z``: the tool's height change), as the frequency responses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from platvib.analysis.linear import LinearModel
from platvib.apps.move.profiles import MAX_DURATION_S, MIN_TOLERANCE_M, Profile
from platvib.apps.move.response import Decay, ModalSystem
from platvib.errors import ArgumentError

__all__ = ["GroundResponse", "bump_profile", "ground_response", "road_from_csv"]


def bump_profile(height: float, length: float, points: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """A half-sine bump ``h(s) = H sin(pi s / L)`` over ``0 <= s <= L`` as distance, height.

    Args:
        height: H [m] (negative: a pothole).
        length: L [m], positive.
        points: Samples over the bump (linear between them: the chord error of the sine is
            ``H (pi / points)^2 / 8``).
    """
    if not (math.isfinite(height) and height != 0):
        raise ArgumentError(f"the bump height must be non-zero, got {height:g}", field="bump")
    if not (math.isfinite(length) and length > 0):
        raise ArgumentError(f"the bump length must be positive, got {length:g}", field="bump")
    s = np.linspace(0.0, length, points + 1)
    return s, height * np.sin(np.pi * s / length)


#: The longest road [m] and the highest point of one [m] :func:`road_from_csv` takes.
MAX_ROAD_M = 1e5
MAX_ROAD_HEIGHT_M = 100.0


def road_from_csv(path: str) -> tuple[np.ndarray, np.ndarray]:
    """A road profile: CSV of ``distance_m, height_m`` (header optional), distance rising.

    Args:
        path: The CSV file.
    """
    try:
        data = np.genfromtxt(path, delimiter=",", comments="#")
    except (OSError, ValueError) as exc:
        detail = " ".join(str(exc).split())  # numpy's message spans lines
        raise ArgumentError(f"{path}: cannot read the road ({detail})", field="road") from None
    if data.ndim == 2 and np.all(np.isnan(data[0])):
        data = data[1:]
    if data.ndim != 2 or data.shape[1] < 2 or data.shape[0] < 2 or np.isnan(data).any():
        raise ArgumentError(f"{path}: needs two numeric columns distance_m, height_m", field="road")
    s, h = data[:, 0], data[:, 1]
    if not np.all(np.isfinite(data[:, :2])):
        raise ArgumentError(f"{path}: a distance or height is not finite", field="road")
    if s[-1] - s[0] > MAX_ROAD_M or np.max(np.abs(h)) > MAX_ROAD_HEIGHT_M:
        raise ArgumentError(
            f"{path}: a road {s[-1] - s[0]:.3g} m long with heights to {np.max(np.abs(h)):.3g} m"
            f" (at most {MAX_ROAD_M:.0e} m and {MAX_ROAD_HEIGHT_M:g} m: lengths in mm?)",
            field="road",
        )
    if np.any(np.diff(s) <= 0):
        raise ArgumentError(f"{path}: distances must increase", field="road")
    peak = max(float(np.max(np.abs(h))), 1e-300)
    if abs(h[0]) > 1e-9 * peak or abs(h[-1]) > 1e-9 * peak:
        raise ArgumentError(
            f"{path}: the road must start and end at height 0 (level ground), got "
            f"{h[0]:g} and {h[-1]:g} m",
            field="road",
        )
    return s - s[0], h


@dataclass(frozen=True)
class GroundResponse:
    """Outputs under a ground profile driven at a speed.

    Attributes:
        outputs: Output names.
        time_s: Sample times [s].
        values: Outputs at the samples (p x len(time_s)) [m or rad].
        input_end_s: When the last wheel leaves the profile [s].
        peak: True peak |y| of each output over the whole record [m or rad].
        rms: RMS of each output over ``time_s`` [m or rad].
        residual: Peak |y| after the input ends [m or rad].
        settle_time_s: Time after the input ends until the norm stays within the tolerance [s].
    """

    outputs: tuple[str, ...]
    time_s: np.ndarray
    values: np.ndarray
    input_end_s: float
    peak: np.ndarray
    rms: np.ndarray
    residual: np.ndarray
    settle_time_s: float

    def summary(self) -> dict:
        """JSON-ready dict."""
        names = list(self.outputs)
        return {
            "outputs": names,
            "input_end_s": self.input_end_s,
            "peak": dict(zip(names, self.peak.tolist())),
            "rms": dict(zip(names, self.rms.tolist())),
            "residual": dict(zip(names, self.residual.tolist())),
            "settle_time_s": self.settle_time_s,
            "time_s": self.time_s.tolist(),
            "values": {n: self.values[i].tolist() for i, n in enumerate(names)},
        }


def _wheel_systems(lin: LinearModel, outputs) -> tuple[list[ModalSystem], np.ndarray]:
    """Per wheel: the modal system of ``x' = A x + B_k w_k, y = Re(G z)`` and ``D`` (p x N)."""
    from platvib.analysis.statespace import first_order

    b_m, b_c, b_k, _ = lin.input_matrices()
    rows, direct = lin.output_map_inputs(outputs)
    minv = np.linalg.inv(lin.M)
    a = first_order(lin.M, lin.C, lin.K)
    lam, vec = np.linalg.eig(a)
    g = np.concatenate([rows, np.zeros_like(rows)], axis=1) @ vec
    systems, d = [], np.zeros((len(outputs), b_m.shape[1]))
    for k in range(b_m.shape[1]):
        d0 = minv @ b_m[:, k]
        b1 = b_c[:, k] - lin.C @ d0
        b0 = b_k[:, k] - lin.K @ d0
        mb1 = minv @ b1
        bvec = np.concatenate([mb1, minv @ (b0 - lin.C @ mb1)])
        systems.append(ModalSystem(lam, np.linalg.solve(vec, bvec.astype(complex)), g))
        d[:, k] = rows @ d0 + direct[:, k]
    return systems, d


def ground_response(
    lin: LinearModel,
    distance_m: np.ndarray,
    height_m: np.ndarray,
    speed: float,
    *,
    outputs=("ee_x", "ee_y", "ee_z"),
    tolerance: float = 1e-4,
    step_s: float = 1e-3,
) -> GroundResponse:
    """The outputs while the platform drives over a ground profile at ``speed``.

    Args:
        lin: The linear model.
        distance_m: Profile distances [m], rising from 0.
        height_m: Ground heights there [m] (0 before and after).
        speed: Travel speed [m/s], positive.
        outputs: Output names (DOFs or ``ee_*``).
        tolerance: Settle tolerance [m].
        step_s: Output sample step [s].
    """
    from platvib.model.platform import wheel_delays

    if not (math.isfinite(speed) and speed > 0):
        raise ArgumentError(f"must be positive [m/s], got {speed:g}", field="speed")
    peak_h = max(float(np.max(np.abs(height_m))), 1e-300)
    if abs(height_m[0]) > 1e-9 * peak_h or abs(height_m[-1]) > 1e-9 * peak_h:
        raise ArgumentError("the ground profile must start and end at height 0", field="road")
    if not (math.isfinite(tolerance) and tolerance >= MIN_TOLERANCE_M):
        raise ArgumentError(
            f"must be at least {MIN_TOLERANCE_M:g} [m], got {tolerance:g}", field="tolerance"
        )
    delays = wheel_delays(lin.spec, speed)
    systems, d = _wheel_systems(lin, tuple(outputs))
    t_in = np.asarray(distance_m, dtype=float) / speed
    h = np.asarray(height_m, dtype=float)
    end = float(t_in[-1] + np.max(delays))
    if end > MAX_DURATION_S:
        raise ArgumentError(
            f"the ground input takes {end:.3g} s at {speed:g} m/s (at most {MAX_DURATION_S:g} s)",
            field="speed",
        )
    decay_coeff = 0
    profiles = []
    for k, sys_k in enumerate(systems):
        # the wheel's height from 0 to the common end (level before and after the profile)
        tk = np.concatenate([[0.0], t_in + delays[k], [end]])
        hk = np.concatenate([[0.0], h, [0.0]])
        prof = Profile(time_s=tk, acceleration=hk)  # any piecewise-linear input
        profiles.append(prof)
        decay_coeff = decay_coeff + sys_k.G * sys_k.end_state(prof)[None, :]
    decay = Decay(systems[0].eigenvalues, decay_coeff)
    tail = max(decay.settle_time(tolerance), 5 * step_s)
    t = np.arange(0.0, end + tail + step_s, step_s)
    values = sum(s.history(p, t) for s, p in zip(systems, profiles))
    values = values + sum(d[:, [k]] * p.at(t)[None, :] for k, p in enumerate(profiles))
    inside = t <= end
    peak_during = _refined_peak(systems, profiles, d, t[inside], np.abs(values[:, inside]), step_s)
    residual = decay.peaks()
    return GroundResponse(
        outputs=tuple(outputs),
        time_s=t,
        values=values,
        input_end_s=end,
        peak=np.maximum(peak_during, residual),
        rms=np.sqrt(np.trapezoid(values**2, t, axis=1) / (t[-1] - t[0])),
        residual=residual,
        settle_time_s=decay.settle_time(tolerance),
    )


def _refined_peak(systems, profiles, d, t, absval, step_s) -> np.ndarray:
    """The largest |y_r| while the input acts, refined around each sampled maximum."""
    best = absval.max(axis=1)
    for r in range(absval.shape[0]):
        centre, half = float(t[int(np.argmax(absval[r]))]), step_s
        for _ in range(3):
            s = np.clip(centre + half * np.linspace(-1, 1, 41), t[0], t[-1])
            s = np.unique(s)
            y = sum(sy.history(p, s)[r] for sy, p in zip(systems, profiles))
            y = y + sum(d[r, k] * p.at(s) for k, p in enumerate(profiles))
            k = int(np.argmax(np.abs(y)))
            best[r] = max(best[r], abs(float(y[k])))
            centre, half = float(s[k]), half / 20
    return best
