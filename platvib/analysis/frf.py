"""Frequency responses from the prescribed input displacement to any output.

``H(omega) = E (K - omega^2 M + i omega C)^-1 (b_k + i omega b_c - omega^2 b_m) + e``,
solved for all frequencies at once (a batched linear solve, no Python loop per
frequency). Responses are displacement over input displacement (rad/m or m/m).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from platvib.analysis.linear import LinearModel
from platvib.analysis.peaks import Peak, drawing_grid, mode_frequencies, sampled_peak, true_peak
from platvib.analysis.statespace import check_stable
from platvib.constants import TWO_PI
from platvib.errors import ArgumentError

__all__ = [
    "check_stable",
    "frequency_grid",
    "FrequencyResponse",
    "frf",
    "frf_input",
    "frf_wheels",
    "MAX_FREQUENCY_HZ",
    "refine_peak",
    "response_matrix",
    "TWO_PI",
]


#: Highest frequency a grid may reach [Hz].
MAX_FREQUENCY_HZ = 1.0e6


#: Largest frequency grid: a point takes about :data:`GRID_POINT_BYTES` in the response,
#: its magnitude, phase and the command's output (measured: ``frf --points 1e6 --json``
#: peaks at 0.6 GB), so the cap is about 0.5 GB; the system matrices are solved in blocks.
MAX_GRID_POINTS = 1_000_000
#: Memory a frequency point costs a command, measured [bytes].
GRID_POINT_BYTES = 500


def frequency_grid(
    fmin_hz: float = 1.0, fmax_hz: float = 100.0, points: int = 100, log: bool = False
) -> np.ndarray:
    """A frequency grid [Hz], linear (the paper's 1-100 Hz, 100 points) or logarithmic.

    Args:
        fmin_hz: Lowest frequency [Hz], > 0.
        fmax_hz: Highest frequency [Hz], above ``fmin_hz``.
        points: Number of frequencies, >= 2.
        log: Logarithmic spacing (default: linear).

    Raises:
        ArgumentError: non-positive or inverted bounds, fewer than 2 points.
    """
    if (
        not (math.isfinite(fmin_hz) and math.isfinite(fmax_hz))
        or fmin_hz <= 0
        or fmax_hz <= fmin_hz
    ):
        raise ArgumentError(
            f"need 0 < fmin_hz < fmax_hz, got fmin_hz={fmin_hz:g}, fmax_hz={fmax_hz:g}",
            field="fmin_hz/fmax_hz",
        )
    if fmax_hz > MAX_FREQUENCY_HZ:
        raise ArgumentError(
            f"fmax_hz={fmax_hz:g} Hz is beyond {MAX_FREQUENCY_HZ:g} Hz: a rigid-body model means "
            "nothing there",
            field="fmax_hz",
        )
    if points < 2 or points > MAX_GRID_POINTS:
        raise ArgumentError(
            f"need 2 to {MAX_GRID_POINTS:.0e} points (a point takes about "
            f"{GRID_POINT_BYTES} bytes in a command's arrays and output: "
            f"{MAX_GRID_POINTS * GRID_POINT_BYTES / 1e9:.1g} GB at the cap), got {points}",
            field="points",
        )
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
        exact: The model's response at any frequencies (``frequency_hz -> (outputs, F)``
            complex), or None: then :meth:`peak` can only give the grid's largest sample.
        poles: Damped eigenvalues of the model [1/s] (``Im >= 0``), or None.
        linear: The linear model when the input is the in-phase one (the peak is then found
            by Newton steps on the exact response, :func:`platvib.analysis.peaks.true_peak`).
    """

    frequency_hz: np.ndarray
    response: np.ndarray
    outputs: tuple[str, ...]
    input_name: str
    units: tuple[str, ...]
    exact: Callable[[np.ndarray], np.ndarray] | None = field(default=None, repr=False)
    poles: np.ndarray | None = field(default=None, repr=False)
    linear: LinearModel | None = field(default=None, repr=False)

    @property
    def omega(self) -> np.ndarray:
        """Angular frequencies [rad/s]."""
        return TWO_PI * self.frequency_hz

    @property
    def natural_frequencies_hz(self) -> np.ndarray:
        """Undamped natural frequencies ``|lambda| / 2 pi`` of the model's modes [Hz]."""
        if self.poles is None:
            return np.zeros(0)
        return np.abs(self.poles) / TWO_PI

    def magnitude(self, output: str | int = 0) -> np.ndarray:
        """|H| of one output.

        Args:
            output: Output name or index.
        """
        return np.abs(self.response[self._index(output)])

    def magnitude_db(self, output: str | int = 0) -> np.ndarray:
        """20 log10 |H| of one output [dB].

        Args:
            output: Output name or index.
        """
        with np.errstate(divide="ignore"):
            return 20.0 * np.log10(self.magnitude(output))

    def phase_deg(self, output: str | int = 0) -> np.ndarray:
        """Unwrapped phase of one output [deg].

        Args:
            output: Output name or index.
        """
        return np.degrees(np.unwrap(np.angle(self.response[self._index(output)])))

    def peak(self, output: str | int = 0) -> tuple[float, float]:
        """The true maximum of |H| over the grid's band and its frequency [Hz].

        Found from the model (see :meth:`peak_info`), not the grid's largest sample; use
        :meth:`peak_info` to know whether it is the band's edge rather than a resonance.

        Args:
            output: Output name or index.
        """
        p = self.peak_info(output)
        return p.magnitude, p.frequency_hz

    def peak_info(self, output: str | int = 0) -> Peak:
        """The true maximum of |H| over ``[frequency_hz[0], frequency_hz[-1]]``.

        In-phase input: Newton ascent on the exact response from every damped pole and the
        band edges; other inputs: every local maximum of the exact response on a grid
        densified around the modes, refined by a bounded scalar search. Without a model
        (:attr:`exact` None) the grid's largest sample, with ``refined = False``.

        Args:
            output: Output name or index.
        """
        i = self._index(output)
        lo, hi = float(self.frequency_hz.min()), float(self.frequency_hz.max())
        if self.linear is not None:
            return true_peak(self.linear, self.outputs[i], lo, hi)
        if self.exact is None:
            return sampled_peak(self.frequency_hz, self.magnitude(i), None)
        grid = drawing_grid(lo, hi, () if self.poles is None else self.poles, 400)
        grid = np.union1d(grid, self.frequency_hz)
        mag = np.abs(self.exact(grid)[i])
        return sampled_peak(grid, mag, lambda f: float(np.abs(self.exact(np.array([f]))[i, 0])))

    def drawing(self, points: int = 400) -> FrequencyResponse:
        """The same response on a grid for drawing: log-spaced, densified around every damped
        mode in the band, through every output's true peak (:meth:`peak_info`).

        The drawn curve's maximum is then the true peak, and no resonance falls between two
        samples. Without a model (:attr:`exact` None) the response itself.

        Args:
            points: Log-spaced points of the base grid.
        """
        if self.exact is None:
            return self
        lo, hi = float(self.frequency_hz.min()), float(self.frequency_hz.max())
        peaks = [self.peak_info(i).frequency_hz for i in range(len(self.outputs))]
        poles = () if self.poles is None else self.poles
        grid = drawing_grid(lo, hi, poles, points, extra_hz=peaks)
        return replace(self, frequency_hz=grid, response=self.exact(grid))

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
        """JSON-ready dict with the stable keys of ``platvib frf --json``.

        Args:
            output: Output name or index.
        """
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
        """Write one output as CSV, the unit in every column name.

        Columns: ``frequency_hz, magnitude_<u>, magnitude_db, phase_deg, real_<u>, imag_<u>``
        with ``<u>`` the response's unit (``m_per_m`` or ``rad_per_m``).

        Args:
            path: The CSV file to write.
            output: Output name or index.
        """
        i = self._index(output)
        h = self.response[i]
        table = np.column_stack(
            [self.frequency_hz, np.abs(h), self.magnitude_db(i), self.phase_deg(i), h.real, h.imag]
        )
        u = unit_token(self.units[i])
        header = f"frequency_hz,magnitude_{u},magnitude_db,phase_deg,real_{u},imag_{u}"
        from platvib.fileio import atomic_write

        with atomic_write(path, "w", newline="", field="csv") as fh:  # never a cut file
            np.savetxt(fh, table, delimiter=",", header=header, comments="", fmt="%.12g")


def unit_token(units: str) -> str:
    """A unit as it goes into a column name: ``m/m`` -> ``m_per_m``, ``rad/m`` -> ``rad_per_m``."""
    return units.replace("/", "_per_").replace(" ", "_")


def response_matrix(lin: LinearModel, omega: np.ndarray) -> np.ndarray:
    """Free-DOF displacement per unit input at each angular frequency, shape ``(n, len(omega))``.

    Args:
        lin: The linear model.
        omega: Angular frequencies [rad/s].
    """
    check_stable(lin)
    w_all = np.asarray(omega, dtype=float)
    if not np.all(np.isfinite(w_all)):
        raise ArgumentError("frequencies must be finite (got NaN or inf)", field="frequency_hz")
    n = lin.n
    out = np.empty((n, w_all.size), dtype=complex)
    # in blocks of frequencies: the F x n x n system matrices of a long grid would take
    # 16 n^2 bytes a point (1 kB for 8 DOFs; 12 GB at 10^7 points); a block is a few MB
    block = max(1, SOLVE_BLOCK_BYTES // (16 * n * n + 1))
    for start in range(0, w_all.size, block):
        w = w_all[start : start + block]
        w2 = (w * w)[:, None]
        # real and imaginary parts written in place: no complex temporaries of size F x n x n
        dyn = np.empty((w.size, n, n), dtype=complex)
        np.subtract(lin.K, w2[:, :, None] * lin.M, out=dyn.real)
        np.multiply(w[:, None, None], lin.C, out=dyn.imag)
        rhs = np.empty((w.size, n, 1), dtype=complex)
        np.subtract(lin.b_k, w2 * lin.b_m, out=rhs.real[..., 0])
        np.multiply(w[:, None], lin.b_c, out=rhs.imag[..., 0])
        out[:, start : start + w.size] = np.linalg.solve(dyn, rhs)[..., 0].T
    return out


#: Memory of the system matrices solved at once by :func:`response_matrix` [bytes].
SOLVE_BLOCK_BYTES = 8 << 20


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

    def exact(f_hz: np.ndarray) -> np.ndarray:
        x = response_matrix(lin, TWO_PI * np.asarray(f_hz, dtype=float))
        # einsum, not matmul: a (p x n) @ (n x F) product goes to a multi-threaded BLAS gemm,
        # which on a busy machine waits for its threads (15 ms instead of 0.02 ms, measured)
        return np.einsum("pn,nf->pf", rows, x) + direct[:, None]

    h = exact(freq)
    return FrequencyResponse(
        frequency_hz=freq,
        response=h,
        outputs=names,
        input_name=lin.input_name,
        units=tuple(lin.output_units(n) for n in names),
        exact=exact,
        poles=mode_frequencies(lin),
        linear=lin,
    )


def refine_peak(
    lin: LinearModel, output: str, frequency_hz: np.ndarray, *, xtol_hz: float = 1e-9
) -> tuple[float, float]:
    """The true maximum of |H| of an output over the grid's band (kept for callers).

    The same as ``frf(lin, output, frequency_hz).peak()``:
    :func:`platvib.analysis.peaks.true_peak` over ``[frequency_hz[0], frequency_hz[-1]]``.

    Args:
        lin: The linear model.
        output: Output name.
        frequency_hz: The grid [Hz], ascending (only its ends are used).
        xtol_hz: Unused (the Newton ascent converges to rounding); kept for compatibility.

    Returns:
        ``(magnitude, frequency_hz)`` of the peak.
    """
    freq = np.asarray(frequency_hz, dtype=float)
    p = true_peak(lin, output, float(freq[0]), float(freq[-1]))
    return p.magnitude, p.frequency_hz


# --------------------------------------------------------------------------- inputs per wheel


def _input_response_matrix(lin: LinearModel, omega: np.ndarray) -> np.ndarray:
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

    Args:
        lin: The linear model.
        outputs: Output names (see :meth:`LinearModel.output_map`).
        frequency_hz: Frequencies [Hz].
    """
    names = (outputs,) if isinstance(outputs, str) else tuple(outputs)
    freq = np.asarray(frequency_hz, dtype=float)
    rows, direct = lin.output_map_inputs(names)
    x = _input_response_matrix(lin, TWO_PI * freq)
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

    def exact(f_hz: np.ndarray) -> np.ndarray:
        return frf_input(lin, names, np.asarray(f_hz, dtype=float), input, speed=speed).response

    return FrequencyResponse(
        frequency_hz=freq,
        response=h,
        outputs=names,
        input_name=label,
        units=tuple(lin.output_units(n) for n in names),
        exact=exact,
        poles=mode_frequencies(lin),
    )
