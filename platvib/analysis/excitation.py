"""Random ground excitation and the response statistics it gives.

A rough floor is a random vertical ground profile described by its one-sided
displacement power spectral density (PSD). Three kinds are offered:

- ISO 8608 road classes A-H: the spatial PSD ``G_d(n) = G_d(n0) (n/n0)^-2`` with
  ``n0 = 0.1`` cycles/m and the class's geometric-mean ``G_d(n0)`` (A 16e-6 m^3, each
  class 4x the previous: B 64e-6 ... H 262144e-6 m^3). Driven over at a speed ``v``
  [m/s] the ground under the wheel has the temporal PSD ``G(f) = G_d(f/v) / v``
  [m^2/Hz] (so ``G(f) = G_d(n0) n0^2 v / f^2``). ISO 8608 classifies 0.011-2.83
  cycles/m; the power law is used beyond that range (short wavelengths at the
  frequencies of the arm) as an extrapolation, without tyre enveloping.
- white: a constant ``G(f) = S0`` [m^2/Hz];
- a table from a CSV file (temporal ``frequency_hz,psd`` or spatial ``n,gd``).

The response of an output with frequency response ``H(f)`` (output per unit ground
displacement) has mean square ``int |H(f)|^2 G(f) df`` over a stated band
``[f_lo, f_hi]``; velocity and acceleration weight it by ``(2 pi f)^2`` and
``(2 pi f)^4``. The integral runs on a logarithmic grid (composite Simpson in
``ln f``), doubled until the mean squares change by less than ``rtol`` between two
grids: :class:`ResponseStatistics` records the band, the grid and that change.

Example:
    >>> from platvib.analysis.excitation import iso8608
    >>> psd = iso8608("C", speed=1.0)
    >>> float(psd(1.0))  # m^2/Hz at 1 Hz
    2.56e-06
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from platvib.analysis.spectra import floor_psd, register_spectrum
from platvib.constants import TWO_PI
from platvib.csvread import read_table
from platvib.errors import ArgumentError, DataError

#: Most rows of a PSD table (a table, not a record).
_PSD_MAX_ROWS = 100_000

__all__ = [
    "check_band",
    "DEFAULT_BAND_HZ",
    "ground_psd",
    "iso8608",
    "ISO8608PSD",
    "ISO_8608_CLASSES",
    "ISO_CLASSIFIED_N",
    "ISO_N0",
    "ISO_SPEED_RANGE",
    "psd_from_csv",
    "quadrature",
    "response_statistics",
    "ResponseStatistics",
    "TabulatedPSD",
    "white",
    "WhitePSD",
]

#: Spatial frequencies ISO 8608 classifies [cycles/m] (wavelengths 0.35-90 m).
ISO_CLASSIFIED_N = (0.011, 2.83)
#: Travel speeds accepted for a ground profile [m/s].
ISO_SPEED_RANGE = (1e-3, 100.0)
#: Reference spatial frequency of ISO 8608 [cycles/m].
ISO_N0 = 0.1
#: Geometric-mean G_d(n0) of the ISO 8608 classes [m^3] (each class 4x the previous).
ISO_8608_CLASSES: dict[str, float] = {letter: 16e-6 * 4.0**i for i, letter in enumerate("ABCDEFGH")}
#: Default integration band of the response statistics [Hz].
DEFAULT_BAND_HZ = (1.0, 100.0)


# --------------------------------------------------------------------------- PSDs


def _check_positive(value: float, field_name: str, what: str) -> float:
    x = float(value)
    if not math.isfinite(x) or x <= 0:
        raise ArgumentError(f"{what} must be a finite number > 0, got {value!r}", field=field_name)
    return x


@dataclass(frozen=True)
class ISO8608PSD:
    """The ISO 8608 ground of one class driven over at a speed.

    Attributes:
        road_class: Class letter A-H.
        speed: Travel speed [m/s].
        waviness: Exponent w of ``(n/n0)^-w`` (ISO 8608 uses 2).
    """

    road_class: str
    speed: float
    waviness: float = 2.0

    def __post_init__(self) -> None:
        letter = str(self.road_class).strip().upper()
        if letter not in ISO_8608_CLASSES:
            raise ArgumentError(
                f"unknown ISO 8608 class {self.road_class!r} "
                f"(valid: {', '.join(ISO_8608_CLASSES)})",
                field="road_class",
            )
        object.__setattr__(self, "road_class", letter)
        object.__setattr__(self, "speed", _check_positive(self.speed, "speed", "speed [m/s]"))
        if not ISO_SPEED_RANGE[0] <= self.speed <= ISO_SPEED_RANGE[1]:
            raise ArgumentError(
                f"speed {self.speed:g} m/s is outside {ISO_SPEED_RANGE[0]:g}-"
                f"{ISO_SPEED_RANGE[1]:g} m/s, where a ground profile PSD means something",
                field="speed",
            )
        w = float(self.waviness)
        if not math.isfinite(w) or w <= 0:
            raise ArgumentError(f"waviness must be > 0, got {self.waviness!r}", field="waviness")

    @property
    def gd_n0(self) -> float:
        """G_d(n0) of the class [m^3]."""
        return ISO_8608_CLASSES[self.road_class]

    @property
    def label(self) -> str:
        """A short description for tables and legends."""
        return f"ISO 8608 class {self.road_class} at {self.speed:g} m/s"

    def spatial(self, n: np.ndarray) -> np.ndarray:
        """Spatial PSD ``G_d(n)`` [m^3] at spatial frequencies n [cycles/m].

        Args:
            n: Spatial frequencies [cycles/m], > 0.
        """
        return self.gd_n0 * (np.asarray(n, dtype=float) / ISO_N0) ** (-self.waviness)

    def __call__(self, frequency_hz: np.ndarray) -> np.ndarray:
        """Temporal PSD ``G(f) = G_d(f/v)/v`` [m^2/Hz] at frequencies [Hz]."""
        f = np.asarray(frequency_hz, dtype=float)
        return self.spatial(f / self.speed) / self.speed

    def check_band(self, band_hz: tuple[float, float]) -> None:
        """Every band 0 < f_lo < f_hi is accepted (the power law has no end).

        ISO 8608 classifies roads over 0.011-2.83 cycles/m (wavelengths 0.35-90 m); at
        1 m/s a 1-100 Hz band is 1-100 cycles/m, far beyond it: the power law is then an
        extrapolation to short wavelengths, and a tyre's enveloping of them is not modelled.
        :meth:`classified_fraction` says how much of a band lies in the classified range.

        Args:
            band_hz: ``(f_lo, f_hi)`` [Hz].
        """

    def classified_fraction(self, band_hz: tuple[float, float]) -> float:
        """Share (in log frequency) of a band whose spatial frequency ISO 8608 classifies.

        Args:
            band_hz: ``(f_lo, f_hi)`` [Hz].
        """
        lo, hi = (math.log(f / self.speed) for f in band_hz)
        a, b = (math.log(n) for n in ISO_CLASSIFIED_N)
        return max(0.0, min(hi, b) - max(lo, a)) / (hi - lo)


@dataclass(frozen=True)
class WhitePSD:
    """A white ground: ``G(f) = level`` [m^2/Hz] at every frequency.

    Attributes:
        level: One-sided PSD [m^2/Hz].
    """

    level: float = 1e-6

    def __post_init__(self) -> None:
        object.__setattr__(self, "level", _check_positive(self.level, "level", "white PSD level"))

    @property
    def label(self) -> str:
        """A short description for tables and legends."""
        return f"white {self.level:g} m^2/Hz"

    def __call__(self, frequency_hz: np.ndarray) -> np.ndarray:
        """Temporal PSD [m^2/Hz] at frequencies [Hz]."""
        return np.full(np.shape(frequency_hz), self.level, dtype=float)

    def check_band(self, band_hz: tuple[float, float]) -> None:
        """Every band is valid.

        Args:
            band_hz: ``(f_lo, f_hi)`` [Hz].
        """


@dataclass(frozen=True, eq=False)
class TabulatedPSD:
    """A temporal ground PSD given by a table, interpolated log-log between its points.

    Attributes:
        frequency_hz: Strictly increasing positive frequencies [Hz].
        psd: PSD values [m^2/Hz] (>= 0; where a value is 0 the interpolation is linear).
        source: Where the table came from (for messages).
    """

    frequency_hz: np.ndarray
    psd: np.ndarray
    source: str = "table"
    _loglog: bool = field(default=True, init=False, repr=False)

    def __post_init__(self) -> None:
        f = np.asarray(self.frequency_hz, dtype=float).ravel()
        s = np.asarray(self.psd, dtype=float).ravel()
        if f.size < 2 or f.size != s.size:
            raise DataError("needs at least 2 rows of frequency and PSD", file=self.source)
        if not (np.all(np.isfinite(f)) and np.all(np.isfinite(s))):
            raise DataError("frequencies and PSD values must be finite", file=self.source)
        if f[0] <= 0 or np.any(np.diff(f) <= 0):
            raise DataError("frequencies must be > 0 and strictly increasing", file=self.source)
        if np.any(s < 0):
            raise DataError("PSD values must be >= 0", file=self.source)
        object.__setattr__(self, "frequency_hz", f)
        object.__setattr__(self, "psd", s)
        object.__setattr__(self, "_loglog", bool(np.all(s > 0)))

    @property
    def label(self) -> str:
        """A short description for tables and legends."""
        return f"PSD table {self.source} ({self.frequency_hz[0]:g}-{self.frequency_hz[-1]:g} Hz)"

    def __call__(self, frequency_hz: np.ndarray) -> np.ndarray:
        """Temporal PSD [m^2/Hz], interpolated; outside the table it raises (see check_band)."""
        f = np.asarray(frequency_hz, dtype=float)
        lo, hi = self.frequency_hz[0], self.frequency_hz[-1]
        if np.any(f < lo * (1 - 1e-12)) or np.any(f > hi * (1 + 1e-12)):
            raise DataError(
                f"the table covers {lo:g}-{hi:g} Hz only; asked for "
                f"{float(np.min(f)):g}-{float(np.max(f)):g} Hz",
                file=self.source,
            )
        fc = np.clip(f, lo, hi)
        if self._loglog:
            return np.exp(np.interp(np.log(fc), np.log(self.frequency_hz), np.log(self.psd)))
        return np.interp(fc, self.frequency_hz, self.psd)

    def check_band(self, band_hz: tuple[float, float]) -> None:
        """Raise DataError unless the band lies inside the table.

        Args:
            band_hz: ``(f_lo, f_hi)`` [Hz].
        """
        self(np.asarray(band_hz, dtype=float))


GroundPSD = ISO8608PSD | WhitePSD | TabulatedPSD


def iso8608(road_class: str, speed: float = 1.0) -> ISO8608PSD:
    """The ISO 8608 ground of a class (A-H) at a travel speed [m/s].

    Args:
        road_class: ISO 8608 class, ``A`` (smoothest) to ``H``.
        speed: Travel speed [m/s].

    Raises:
        ArgumentError: unknown class, or a speed that is not > 0.
    """
    return ISO8608PSD(road_class, speed)


def white(level: float = 1e-6) -> WhitePSD:
    """A white ground PSD [m^2/Hz].

    Args:
        level: PSD level [m^2/Hz], > 0.
    """
    return WhitePSD(level)


def psd_from_csv(path: str | Path, speed: float | None = None) -> TabulatedPSD:
    """Read a ground PSD from a CSV file with a header.

    Columns: ``frequency_hz`` and ``psd`` (temporal PSD [m^2/Hz]), or ``n`` and ``gd``
    (spatial frequency [cycles/m] and spatial PSD [m^3], converted at ``speed`` with
    ``f = n v`` and ``G(f) = G_d(n) / v``).

    Args:
        path: The CSV file.
        speed: Travel speed [m/s] (needed for a spatial table).

    Raises:
        DataError: unreadable file, missing columns, bad numbers.
        ArgumentError: a spatial table without a positive speed.
    """
    shown = str(path)

    def select(names):
        header = [c.lower() for c in names]
        if "frequency_hz" in header and "psd" in header:
            return header.index("frequency_hz"), header.index("psd")
        if "n" in header and "gd" in header:
            return header.index("n"), header.index("gd")
        raise DataError(
            f"needs columns frequency_hz,psd (temporal, m^2/Hz) or n,gd (spatial, m^3); "
            f"header is {','.join(header)}",
            file=shown,
        )

    table = read_table(path, select, max_rows=_PSD_MAX_ROWS)
    spatial = table.header[table.columns[0]].lower() == "n"
    x, y = table.data[:, 0], table.data[:, 1]
    if spatial:
        if speed is None:
            raise ArgumentError(
                f"{shown}: a spatial PSD table (n, gd) needs a travel speed", field="speed"
            )
        v = _check_positive(speed, "speed", "speed [m/s]")
        x, y = x * v, y / v
    return TabulatedPSD(x, y, source=shown)


def ground_psd(
    iso_class: str | None = "C",
    speed: float = 1.0,
    *,
    csv_path: str | Path | None = None,
    white_level: float | None = None,
) -> GroundPSD:
    """The ground PSD a command line asks for: a CSV table, white, or an ISO 8608 class.

    Args:
        iso_class: ISO 8608 class A-H, or None when another source is given.
        speed: Travel speed [m/s] (ISO classes and spatial CSV tables).
        csv_path: A CSV table of the PSD (temporal, or spatial with ``speed``), or None.
        white_level: A white PSD level [m^2/Hz], or None.
    """
    if csv_path is not None:
        return floor_psd("csv", csv_path, speed)
    if white_level is not None:
        return floor_psd("white", white_level, speed)
    return floor_psd("iso8608", iso_class if iso_class is not None else "C", speed)


# The built-in floor spectra (the table and its protocol: platvib.analysis.spectra).


@register_spectrum("iso8608", metavar="CLASS", summary="ISO 8608 class A-H driven over at speed")
def _iso8608_floor(value, speed: float | None) -> ISO8608PSD:
    return iso8608(str(value), 1.0 if speed is None else speed)


@register_spectrum("white", metavar="LEVEL", summary="white: a constant PSD [m^2/Hz]")
def _white_floor(value, speed: float | None) -> WhitePSD:
    try:
        level = float(value)
    except (TypeError, ValueError):
        raise ArgumentError(
            f"a white level is a number [m^2/Hz], got {value!r}", field="floor"
        ) from None
    return white(level)


@register_spectrum("csv", metavar="FILE", summary="a CSV table: frequency_hz,psd or n,gd (spatial)")
def _csv_floor(value, speed: float | None) -> TabulatedPSD:
    return psd_from_csv(value, speed)


# --------------------------------------------------------------------------- integration


def check_band(band_hz: Sequence[float]) -> tuple[float, float]:
    """Validate an integration band ``(f_lo, f_hi)`` with ``0 < f_lo < f_hi`` [Hz].

    Args:
        band_hz: ``(f_lo, f_hi)`` [Hz].
    """
    try:
        lo, hi = (float(v) for v in band_hz)
    except (TypeError, ValueError):
        raise ArgumentError(f"a band is two frequencies, got {band_hz!r}", field="band") from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo <= 0 or hi <= lo:
        raise ArgumentError(
            f"need 0 < low < high [Hz], got band_hz=({lo:g}, {hi:g})", field="band_hz"
        )
    return lo, hi


def quadrature(band_hz: Sequence[float], points: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights of composite Simpson in ``ln f`` over a band.

    ``sum(w * g(f))`` approximates ``int g(f) df`` over ``band_hz``.

    Args:
        band_hz: ``(f_lo, f_hi)`` [Hz].
        points: Odd number of nodes (>= 3).

    Returns:
        ``(frequency_hz, weights)`` with weights in [Hz].
    """
    lo, hi = check_band(band_hz)
    if points < 3 or points % 2 == 0:
        raise ArgumentError(
            f"Simpson needs an odd number >= 3 of points, got {points}", field="points"
        )
    u = np.linspace(math.log(lo), math.log(hi), points)
    h = (u[-1] - u[0]) / (points - 1)
    w = np.full(points, 2.0)
    w[1::2] = 4.0
    w[0] = w[-1] = 1.0
    freq = np.exp(u)
    freq[0], freq[-1] = lo, hi
    return freq, w * (h / 3.0) * freq


@dataclass(frozen=True, eq=False)
class ResponseStatistics:
    """RMS responses of outputs to a random ground.

    Attributes:
        outputs: Output names.
        units: Displacement units of each output (``m`` or ``rad``).
        rms_displacement: RMS displacement per output [m or rad].
        rms_velocity: RMS velocity per output [m/s or rad/s].
        rms_acceleration: RMS acceleration per output [m/s^2 or rad/s^2].
        band_hz: Integration band ``(f_lo, f_hi)`` [Hz].
        points: Nodes of the final (finest) grid, log-spaced.
        relative_change: Largest relative change of a mean square between the last two grids.
        rtol: Requested relative tolerance on the mean squares.
        converged: True when ``relative_change <= rtol``.
        psd_label: Description of the ground PSD.
    """

    outputs: tuple[str, ...]
    units: tuple[str, ...]
    rms_displacement: np.ndarray
    rms_velocity: np.ndarray
    rms_acceleration: np.ndarray
    band_hz: tuple[float, float]
    points: int
    relative_change: float
    rtol: float
    converged: bool
    psd_label: str

    def _index(self, output: str | int) -> int:
        if isinstance(output, int):
            return output
        if output not in self.outputs:
            from platvib.errors import OutputError

            raise OutputError(
                f"no output {output!r} (outputs: {', '.join(self.outputs)})", field="output"
            )
        return self.outputs.index(output)

    def rms(self, output: str | int = 0, quantity: str = "displacement") -> float:
        """RMS of one output: ``quantity`` is displacement, velocity or acceleration.

        Args:
            output: Output name or index.
            quantity: ``displacement``, ``velocity`` or ``acceleration``.
        """
        table = {
            "displacement": self.rms_displacement,
            "velocity": self.rms_velocity,
            "acceleration": self.rms_acceleration,
        }
        if quantity not in table:
            raise ArgumentError(
                f"unknown quantity {quantity!r} (valid: {', '.join(table)})", field="quantity"
            )
        return float(table[quantity][self._index(output)])

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return {
            "psd": self.psd_label,
            "band_hz": list(self.band_hz),
            "grid": "log",
            "points": self.points,
            "relative_change": self.relative_change,
            "converged": self.converged,
            "outputs": {
                name: {
                    "units": unit,
                    "rms_displacement": float(self.rms_displacement[i]),
                    "rms_velocity": float(self.rms_velocity[i]),
                    "rms_acceleration": float(self.rms_acceleration[i]),
                }
                for i, (name, unit) in enumerate(zip(self.outputs, self.units))
            },
        }


def _simpson_sums(values: np.ndarray, h: float) -> np.ndarray:
    """Composite Simpson over the last axis (odd length) with step h."""
    w = np.full(values.shape[-1], 2.0)
    w[1::2] = 4.0
    w[0] = w[-1] = 1.0
    return (values @ w) * (h / 3.0)


def response_statistics(
    transfer,
    psd: GroundPSD | Callable[[np.ndarray], np.ndarray],
    band_hz: Sequence[float] = DEFAULT_BAND_HZ,
    *,
    outputs: str | Sequence[str] | None = ("ee_z",),
    rtol: float = 1e-9,
    initial_points: int = 257,
    max_points: int = 2**17 + 1,
) -> ResponseStatistics:
    """RMS displacement, velocity and acceleration of outputs to a random ground.

    The mean squares ``int_{f_lo}^{f_hi} (2 pi f)^(2p) |H(f)|^2 G(f) df`` (p = 0, 1, 2)
    are computed by composite Simpson in ``ln f`` on ``initial_points`` nodes, then on
    twice as many intervals (reusing the nodes), until every mean square changes by at
    most ``rtol`` (relative) or the grid reaches ``max_points``.

    Args:
        transfer: A :class:`platvib.analysis.linear.LinearModel` (with ``outputs``), or a callable
            ``frequency_hz -> H`` giving complex responses of shape ``(outputs, len(f))``
            or ``(len(f),)``, output per unit ground displacement.
        psd: The ground PSD (``psd(frequency_hz) -> [m^2/Hz]``).
        band_hz: Integration band ``(f_lo, f_hi)`` [Hz], ``0 < f_lo < f_hi``.
        outputs: Output names (for a LinearModel; labels for a callable); None: every free
            DOF (joints in rad) and the tool's ee_x, ee_y, ee_z.
        rtol: Relative tolerance on the mean squares between two successive grids.
        initial_points: Nodes of the first grid (odd; rounded up to ``2^m + 1``).
        max_points: Largest grid.

    Returns:
        The statistics, with the band, the final grid and its convergence.
    """
    lo, hi = check_band(band_hz)
    if hasattr(psd, "check_band"):
        psd.check_band((lo, hi))
    evaluate, names, units = _transfer(transfer, outputs)
    u_lo, u_hi = math.log(lo), math.log(hi)

    def integrand(u: np.ndarray) -> np.ndarray:
        freq = np.exp(u)
        base = np.abs(evaluate(freq)) ** 2 * np.asarray(psd(freq), dtype=float) * freq
        w2 = (TWO_PI * freq) ** 2
        return np.stack([base, base * w2, base * w2 * w2])  # (3, outputs, nodes)

    intervals = 2 ** max(1, math.ceil(math.log2(max(initial_points - 1, 2))))
    values = integrand(np.linspace(u_lo, u_hi, intervals + 1))
    if values.shape[1] != len(names):
        if len(names) == 1 and values.shape[1] > 1:
            names = tuple(f"out{i}" for i in range(values.shape[1]))
            units = ("m",) * len(names)
        else:
            raise ArgumentError(
                f"the transfer gives {values.shape[1]} outputs, named {len(names)}",
                field="outputs",
            )
    current, points, change = _doubled_simpson(integrand, values, (u_lo, u_hi), rtol, max_points)
    ms = np.maximum(current, 0.0)
    return ResponseStatistics(
        outputs=names,
        units=units,
        rms_displacement=np.sqrt(ms[0]),
        rms_velocity=np.sqrt(ms[1]),
        rms_acceleration=np.sqrt(ms[2]),
        band_hz=(lo, hi),
        points=points,
        relative_change=change,
        rtol=rtol,
        converged=change <= rtol,
        psd_label=getattr(psd, "label", "user PSD"),
    )


def _transfer(transfer, outputs) -> tuple[Callable, tuple[str, ...], tuple[str, ...]]:
    """``(evaluate, names, units)`` of a LinearModel or a callable transfer function."""
    if outputs is None:
        if not hasattr(transfer, "output_map"):
            raise ArgumentError("outputs=None needs a LinearModel", field="outputs")
        outputs = tuple(transfer.free_names) + ("ee_x", "ee_y", "ee_z")
    names = (outputs,) if isinstance(outputs, str) else tuple(outputs)
    if hasattr(transfer, "output_map"):
        from platvib.analysis.frf import frf

        lin = transfer

        def evaluate(freq: np.ndarray) -> np.ndarray:
            return frf(lin, names, freq).response

        units = tuple("rad" if lin.output_units(n) == "rad/m" else "m" for n in names)
        return evaluate, names, units
    if callable(transfer):

        def evaluate(freq: np.ndarray) -> np.ndarray:
            return np.atleast_2d(np.asarray(transfer(freq)))

        return evaluate, names, ("m",) * len(names)
    raise ArgumentError("transfer must be a LinearModel or a callable", field="transfer")


def _doubled_simpson(
    integrand: Callable, values: np.ndarray, span: tuple[float, float], rtol: float, max_points: int
) -> tuple[np.ndarray, int, float]:
    """Composite Simpson on a grid doubled (reusing its nodes) until it changes <= rtol.

    Returns:
        ``(sums, points, last relative change)``.
    """
    u_lo, u_hi = span
    intervals = values.shape[-1] - 1
    previous = _simpson_sums(values, (u_hi - u_lo) / intervals)
    change = math.inf
    while intervals * 2 + 1 <= max_points:
        mid = u_lo + (np.arange(intervals) + 0.5) * (u_hi - u_lo) / intervals
        merged = np.empty(values.shape[:-1] + (2 * intervals + 1,))
        merged[..., 0::2] = values
        merged[..., 1::2] = integrand(mid)
        values = merged
        intervals *= 2
        current = _simpson_sums(values, (u_hi - u_lo) / intervals)
        change = float(np.max(np.abs(current - previous) / np.maximum(np.abs(current), 1e-300)))
        previous = current
        if change <= rtol:
            break
    return previous, intervals + 1, change
