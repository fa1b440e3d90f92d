"""Frequency responses from the prescribed input displacement to any output.

``H(omega) = E (K - omega^2 M + i omega C)^-1 (b_k + i omega b_c - omega^2 b_m) + e``,
solved for all frequencies at once (a batched linear solve, no Python loop per
frequency). Responses are displacement over input displacement (rad/m or m/m).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from platvib.analysis.linear import LinearModel
from platvib.analysis.statespace import static_instability
from platvib.errors import ArgumentError

__all__ = [
    "check_stable",
    "frequency_grid",
    "FrequencyResponse",
    "frf",
    "frf_input",
    "frf_wheels",
    "input_response_matrix",
    "MAX_FREQUENCY_HZ",
    "refine_peak",
    "response_matrix",
    "TWO_PI",
]

TWO_PI = 2.0 * math.pi


#: Highest frequency a grid may reach [Hz].
MAX_FREQUENCY_HZ = 1.0e6


def check_stable(lin: LinearModel) -> None:
    """Refuse a statically unstable linear model: it has no steady-state response.

    Raises:
        UnstableError: K is not positive definite on the free DOFs.
    """
    if lin._cache.get("stable"):
        return
    try:
        np.linalg.cholesky(lin.K)
    except np.linalg.LinAlgError:
        lowest = float(np.linalg.eigvalsh(lin.K)[0])
        raise static_instability(lowest, gravity=lin.gravity, file=lin.spec.source) from None
    lin._cache["stable"] = True


def frequency_grid(
    fmin_hz: float = 1.0, fmax_hz: float = 100.0, points: int = 100, log: bool = False
) -> np.ndarray:
    """A frequency grid [Hz], linear (the paper's 1-100 Hz, 100 points) or logarithmic.

    Raises:
        ArgumentError: non-positive or inverted bounds, fewer than 2 points.
    """
    if (
        not (math.isfinite(fmin_hz) and math.isfinite(fmax_hz))
        or fmin_hz <= 0
        or fmax_hz <= fmin_hz
    ):
        raise ArgumentError(
            f"need 0 < fmin < fmax, got fmin={fmin_hz:g}, fmax={fmax_hz:g}", field="--fmin/--fmax"
        )
    if fmax_hz > MAX_FREQUENCY_HZ:
        raise ArgumentError(
            f"fmax={fmax_hz:g} Hz is beyond {MAX_FREQUENCY_HZ:g} Hz: a rigid-body model means "
            "nothing there",
            field="--fmax",
        )
    if points < 2 or points > 10_000_000:
        raise ArgumentError(f"need 2 to 10^7 points, got {points}", field="--points")
    if log:
        return np.geomspace(fmin_hz, fmax_hz, points)
    return np.linspace(fmin_hz, fmax_hz, points)


@dataclass(frozen=True, eq=False)
class FrequencyResponse:
    """A frequency response from the input to one or more outputs.

    Attributes:
        frequency_hz: Frequencies [Hz].
        response: Complex responses, shape ``(outputs, frequencies)``.
        outputs: Output names.
        input_name: Input name.
        units: Units per output (``rad/m`` or ``m/m``).
    """

    frequency_hz: np.ndarray
    response: np.ndarray
    outputs: tuple[str, ...]
    input_name: str
    units: tuple[str, ...]

    @property
    def omega(self) -> np.ndarray:
        """Angular frequencies [rad/s]."""
        return TWO_PI * self.frequency_hz

    def magnitude(self, output: str | int = 0) -> np.ndarray:
        """|H| of one output."""
        return np.abs(self.response[self._index(output)])

    def magnitude_db(self, output: str | int = 0) -> np.ndarray:
        """20 log10 |H| of one output [dB]."""
        with np.errstate(divide="ignore"):
            return 20.0 * np.log10(self.magnitude(output))

    def phase_deg(self, output: str | int = 0) -> np.ndarray:
        """Unwrapped phase of one output [deg]."""
        return np.degrees(np.unwrap(np.angle(self.response[self._index(output)])))

    def peak(self, output: str | int = 0) -> tuple[float, float]:
        """Largest |H| on the grid and its frequency [Hz]."""
        mag = self.magnitude(output)
        i = int(np.argmax(mag))
        return float(mag[i]), float(self.frequency_hz[i])

    def _index(self, output: str | int) -> int:
        if isinstance(output, int):
            return output
        try:
            return self.outputs.index(output)
        except ValueError:
            from platvib.errors import OutputError

            raise OutputError(
                f"no output {output!r} in this response (outputs: {', '.join(self.outputs)})",
                field="output",
            ) from None

    def to_dict(self, output: str | int = 0) -> dict:
        """JSON-ready dict with the stable keys of ``platvib frf --json``."""
        i = self._index(output)
        h = self.response[i]
        return {
            "input": self.input_name,
            "output": self.outputs[i],
            "units": self.units[i],
            "frequency_hz": self.frequency_hz.tolist(),
            "magnitude": np.abs(h).tolist(),
            "phase_deg": self.phase_deg(i).tolist(),
            "real": h.real.tolist(),
            "imag": h.imag.tolist(),
        }

    def write_csv(self, path, output: str | int = 0) -> None:
        """Write one output as CSV: frequency_hz, magnitude, magnitude_db, phase_deg, real, imag."""
        i = self._index(output)
        h = self.response[i]
        table = np.column_stack(
            [self.frequency_hz, np.abs(h), self.magnitude_db(i), self.phase_deg(i), h.real, h.imag]
        )
        header = "frequency_hz,magnitude,magnitude_db,phase_deg,real,imag"
        np.savetxt(path, table, delimiter=",", header=header, comments="", fmt="%.12g")


def response_matrix(lin: LinearModel, omega: np.ndarray) -> np.ndarray:
    """Free-DOF displacement per unit input at each angular frequency, shape ``(n, len(omega))``.

    Args:
        lin: The linear model.
        omega: Angular frequencies [rad/s].
    """
    check_stable(lin)
    w = np.asarray(omega, dtype=float)
    n = lin.n
    w2 = (w * w)[:, None]
    # real and imaginary parts written in place: no complex temporaries of size F x n x n
    dyn = np.empty((w.size, n, n), dtype=complex)
    np.subtract(lin.K, w2[:, :, None] * lin.M, out=dyn.real)
    np.multiply(w[:, None, None], lin.C, out=dyn.imag)
    rhs = np.empty((w.size, n, 1), dtype=complex)
    np.subtract(lin.b_k, w2 * lin.b_m, out=rhs.real[..., 0])
    np.multiply(w[:, None], lin.b_c, out=rhs.imag[..., 0])
    x = np.linalg.solve(dyn, rhs)[..., 0]
    return x.T


def frf(
    lin: LinearModel, outputs: str | Sequence[str] = "ee_z", frequency_hz: np.ndarray | None = None
) -> FrequencyResponse:
    """Frequency response from the input displacement to outputs.

    Args:
        lin: The linear model.
        outputs: One name or several: DOF names, ``z_g``, ``ee_x``, ``ee_y``, ``ee_z``.
        frequency_hz: Frequencies [Hz] (default: the paper's 1-100 Hz, 100 points).

    Returns:
        The complex responses [rad/m or m/m].
    """
    names = (outputs,) if isinstance(outputs, str) else tuple(outputs)
    freq = frequency_grid() if frequency_hz is None else np.asarray(frequency_hz, dtype=float)
    rows, direct = lin.output_map(names)
    x = response_matrix(lin, TWO_PI * freq)
    # einsum, not matmul: a (p x n) @ (n x F) product goes to a multi-threaded BLAS gemm,
    # which on a busy machine waits for its threads (15 ms instead of 0.02 ms, measured)
    h = np.einsum("pn,nf->pf", rows, x) + direct[:, None]
    return FrequencyResponse(
        frequency_hz=freq,
        response=h,
        outputs=names,
        input_name=lin.input_name,
        units=tuple(lin.output_units(n) for n in names),
    )


def refine_peak(
    lin: LinearModel, output: str, frequency_hz: np.ndarray, *, xtol_hz: float = 1e-9
) -> tuple[float, float]:
    """The largest |H| of an output, refined between grid points.

    The grid's largest value brackets a local maximum between its two neighbours; a bounded
    scalar search (Brent) then finds it to ``xtol_hz`` times its frequency. A coarse grid
    (the paper's 1 Hz spacing) can miss a lightly damped peak by several per cent.

    Args:
        lin: The linear model.
        output: Output name.
        frequency_hz: The grid [Hz], ascending.
        xtol_hz: Relative tolerance on the peak frequency.

    Returns:
        ``(magnitude, frequency_hz)`` of the refined peak (never below the grid's).
    """
    from scipy.optimize import minimize_scalar

    freq = np.asarray(frequency_hz, dtype=float)
    grid = np.abs(frf(lin, output, freq).response[0])
    i = int(np.argmax(grid))
    lo, hi = freq[max(i - 1, 0)], freq[min(i + 1, freq.size - 1)]
    if hi <= lo:
        return float(grid[i]), float(freq[i])

    def neg(f: float) -> float:
        return -float(np.abs(frf(lin, output, np.array([f])).response[0, 0]))

    res = minimize_scalar(
        neg, bounds=(lo, hi), method="bounded", options={"xatol": xtol_hz * freq[i]}
    )
    if -res.fun > grid[i]:
        return float(-res.fun), float(res.x)
    return float(grid[i]), float(freq[i])


# --------------------------------------------------------------------------- inputs per wheel


def input_response_matrix(lin: LinearModel, omega: np.ndarray) -> np.ndarray:
    """Free-DOF displacement per unit height of each wheel, shape ``(n, N, len(omega))``.

    Args:
        lin: The linear model (its :meth:`~platvib.analysis.linear.LinearModel.input_matrices`).
        omega: Angular frequencies [rad/s].
    """
    check_stable(lin)
    w = np.asarray(omega, dtype=float)
    big_m, big_c, big_k, _ = lin.input_matrices()
    jw = 1j * w[:, None, None]
    dyn = lin.K[None] + jw * lin.C[None] + (jw * jw) * lin.M[None]
    rhs = big_k[None] + jw * big_c[None] - (w * w)[:, None, None] * big_m[None]
    return np.moveaxis(np.linalg.solve(dyn, rhs), 0, -1)


def frf_wheels(
    lin: LinearModel, outputs: str | Sequence[str], frequency_hz: np.ndarray
) -> np.ndarray:
    """Responses to each wheel alone, complex, shape ``(outputs, N, frequencies)``.

    The in-phase response (the default input of :func:`frf`) is their sum over wheels.
    """
    names = (outputs,) if isinstance(outputs, str) else tuple(outputs)
    freq = np.asarray(frequency_hz, dtype=float)
    rows, direct = lin.output_map_inputs(names)
    x = input_response_matrix(lin, TWO_PI * freq)
    return np.einsum("pn,nkf->pkf", rows, x) + direct[:, :, None]


def frf_input(
    lin: LinearModel,
    outputs: str | Sequence[str] = "ee_z",
    frequency_hz: np.ndarray | None = None,
    input: str | Sequence[complex] = "in-phase",
    *,
    speed: float | None = None,
) -> FrequencyResponse:
    """Frequency response to a chosen ground input.

    Args:
        lin: The linear model.
        outputs: Output names (as :func:`frf`).
        frequency_hz: Frequencies [Hz] (default: 1-100 Hz, 100 points).
        input: ``"in-phase"`` (all wheels together: exactly :func:`frf`), ``"wheel:K"``
            (wheel K alone, 1-based), ``"travelling"`` (each wheel sees the profile after
            its delay behind the front axle, one profile for both tracks) or complex weights.
        speed: Travel speed [m/s] for ``"travelling"``.

    Returns:
        The response per unit ground displacement (of the wheel, or of the profile).
    """
    from platvib.model.platform import IN_PHASE, input_weights

    if isinstance(input, str) and input == IN_PHASE:
        return frf(lin, outputs, frequency_hz)
    names = (outputs,) if isinstance(outputs, str) else tuple(outputs)
    freq = frequency_grid() if frequency_hz is None else np.asarray(frequency_hz, dtype=float)
    weights = input_weights(lin.spec, input, TWO_PI * freq, speed=speed)
    h_w = frf_wheels(lin, names, freq)
    if weights.ndim == 1:
        h = np.einsum("pkf,k->pf", h_w, weights)
    else:
        h = np.einsum("pkf,kf->pf", h_w, weights)
    label = input if isinstance(input, str) else "weighted"
    return FrequencyResponse(
        frequency_hz=freq,
        response=h,
        outputs=names,
        input_name=label,
        units=tuple(lin.output_units(n) for n in names),
    )
