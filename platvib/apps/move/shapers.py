"""Input shapers designed on the modes at the pose: ZV, ZVD, EI, two-hump EI, optimised.

A shaper is a train of impulses ``sum_i A_i delta(t - t_i)`` (``A_i >= 0``, ``sum A_i = 1``:
the shaped move keeps its distance, its rest-to-rest ends and its limits). Its residual
vibration on a mode ``(omega, zeta)``, relative to one impulse, is

    ``V = exp(-zeta omega t_N) |sum_i A_i exp(zeta omega t_i) exp(i omega_d t_i)|``.

ZV, ZVD, EI (``V <= 5 %`` at the design frequency's two humps) and two-hump EI are the
classical closed forms (Singer and Seering 1990; Singhose et al. 1994, 1997) for one mode;
several modes take the convolution of one shaper per mode. The optimised shaper (``opt``)
is a linear programme over impulse amplitudes on a fixed time grid that bounds the residual
of every mode that reaches the tool over its band ``omega (1 +- R)``, each mode's bound
scaled by how much it reaches the tool; the shortest grid that meets the bound is kept. The
programme is solved by a dense simplex on its dual (:class:`_DualSimplex`, certified by its
two bounds; HiGHS through ``scipy.optimize.linprog`` if it cannot certify), which also
decides most grids of the search against the bound before their optimum.

Why a simplex of our own beside scipy's (one home per algorithm, issue 23): one ``linprog``
call costs about 2.7 ms before HiGHS starts, and a search solves 2-8 programmes of a few
hundred rows, warm-started from the last; the dense simplex, warmed and stopped as soon as
its bounds decide a grid, made the optimised design plus its residual 1.9x faster (22.4 ->
11.5 ms at one paper pose, ``scripts/bench_move.py``) with the same shapers (amplitudes
within 9e-8 of HiGHS's on 108 poses; ``tests/test_shaper_lp.py`` checks it against HiGHS).
HiGHS keeps every programme it cannot certify and every one over :data:`_DENSE_MAX` entries.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "DESIGNERS",
    "Mode",
    "OptimisedSearch",
    "Shaper",
    "design",
    "optimised_family",
    "residual_vibration",
]


@dataclass(frozen=True)
class Mode:
    """A mode to shape.

    Attributes:
        frequency_hz: Undamped natural frequency [Hz].
        zeta: Damping ratio (below 1).
        weight: How much it reaches the tool, relative to the mode that reaches it most (0-1].
    """

    frequency_hz: float
    zeta: float
    weight: float = 1.0


@dataclass(frozen=True)
class Shaper:
    """Impulses at times ``times_s`` with ``amplitudes`` (summing to 1).

    Attributes:
        name: The designer's name.
        times_s: Impulse times from 0 [s].
        amplitudes: Impulse amplitudes.
        modes_hz: The natural frequencies it was designed on [Hz].
    """

    name: str
    times_s: np.ndarray
    amplitudes: np.ndarray
    modes_hz: tuple[float, ...]

    @property
    def duration(self) -> float:
        """Time of the last impulse: what the shaper adds to the move [s]."""
        return float(self.times_s[-1])

    def convolve(self, other: Shaper) -> Shaper:
        """The shaper of both in series (impulses at every sum of times, amplitudes multiplied).

        Args:
            other: Another shaper.
        """
        t = (self.times_s[:, None] + other.times_s[None, :]).ravel()
        a = (self.amplitudes[:, None] * other.amplitudes[None, :]).ravel()
        return _merged(self.name, t, a, self.modes_hz + other.modes_hz)

    def residual(self, omega: np.ndarray, zeta: np.ndarray | float) -> np.ndarray:
        """Residual vibration ratio on modes ``(omega, zeta)`` (see the module docstring).

        Args:
            omega: Natural angular frequencies [rad/s].
            zeta: Damping ratios.
        """
        return residual_vibration(self.times_s, self.amplitudes, omega, zeta)


def _merged(name: str, t: np.ndarray, a: np.ndarray, modes: tuple[float, ...]) -> Shaper:
    """Impulses at equal times (consecutive ones within 1e-12 s) summed, zero ones dropped, in
    time order."""
    order = np.argsort(t, kind="stable")
    t, a = t[order], a[order]
    start = np.concatenate([[0], np.nonzero(np.diff(t) > 1e-12)[0] + 1])
    t, a = t[start] - t[0], np.add.reduceat(a, start)
    nz = a > 1e-12
    t, a = t[nz], a[nz]
    return Shaper(name=name, times_s=t - t[0], amplitudes=a / a.sum(), modes_hz=modes)


def residual_vibration(times_s: np.ndarray, amplitudes: np.ndarray, omega, zeta) -> np.ndarray:
    """``V(omega, zeta)`` of an impulse train (1 for a single impulse).

    Args:
        times_s: Impulse times [s].
        amplitudes: Impulse amplitudes.
        omega: Natural angular frequencies [rad/s] (any shape).
        zeta: Damping ratios (broadcast with omega).
    """
    omega = np.asarray(omega, dtype=float)
    zeta = np.broadcast_to(np.asarray(zeta, dtype=float), omega.shape)
    wd = omega * np.sqrt(np.clip(1 - zeta * zeta, 0.0, None))
    t = np.asarray(times_s)
    decay = np.exp(-(zeta * omega)[..., None] * (t[-1] - t))
    phase = np.exp(1j * wd[..., None] * t)
    return np.abs(np.sum(np.asarray(amplitudes) * decay * phase, axis=-1))


def _k(zeta: float) -> float:
    return math.exp(-zeta * math.pi / math.sqrt(1 - zeta * zeta))


def _half_period(mode: Mode) -> float:
    return 0.5 / (mode.frequency_hz * math.sqrt(1 - mode.zeta**2))


def zv(mode: Mode, **_) -> Shaper:
    """Zero vibration: two impulses half a damped period apart."""
    k = _k(mode.zeta)
    return Shaper(
        "zv", np.array([0.0, _half_period(mode)]), np.array([1, k]) / (1 + k), (mode.frequency_hz,)
    )


def zvd(mode: Mode, **_) -> Shaper:
    """Zero vibration and derivative: three impulses over one damped period."""
    k = _k(mode.zeta)
    h = _half_period(mode)
    amps = np.array([1, 2 * k, k * k]) / (1 + k) ** 2
    return Shaper("zvd", np.array([0.0, h, 2 * h]), amps, (mode.frequency_hz,))


def ei(mode: Mode, vtol: float = 0.05, **_) -> Shaper:
    """Extra insensitive (``V <= vtol`` at the design frequency, zero at two nearby ones),
    with the damped corrections of Singhose et al. (1997)."""
    z, v = mode.zeta, vtol
    a1 = (
        0.24968
        + 0.24961 * v
        + 0.80008 * z
        + 1.23328 * v * z
        + 0.49599 * z * z
        + 3.17316 * v * z * z
    )
    a3 = (
        0.25149
        + 0.21474 * v
        - 0.83249 * z
        + 1.41498 * v * z
        + 0.85181 * z * z
        - 4.90094 * v * z * z
    )
    t2 = 0.49990 + 0.46159 * v * z + 4.26169 * v * z * z + 1.75601 * v * z**3 + 8.57843 * v * v * z
    t2 += -108.644 * v * v * z * z + 336.989 * v * v * z**3
    period = 1 / mode.frequency_hz
    times = np.array([0.0, t2 * period, period])
    return Shaper("ei", times, np.array([a1, 1 - a1 - a3, a3]), (mode.frequency_hz,))


def ei2(mode: Mode, vtol: float = 0.05, **_) -> Shaper:
    """Two-hump extra insensitive: four impulses over 1.5 damped periods (undamped closed
    form, damping through the ``K`` factor of the damped ZV family)."""
    x = (vtol * vtol * (math.sqrt(1 - vtol * vtol) + 1)) ** (1 / 3)
    a1 = (3 * x * x + 2 * x + 3 * vtol * vtol) / (16 * x)
    k = _k(mode.zeta)
    amps = np.array([a1, (0.5 - a1) * k, (0.5 - a1) * k * k, a1 * k**3])
    h = _half_period(mode)
    return Shaper("ei2", h * np.arange(4.0), amps / amps.sum(), (mode.frequency_hz,))


def _per_mode(single: Callable[..., Shaper]) -> Callable[..., Shaper]:
    """A multi-mode designer: the convolution of ``single`` on each mode."""

    def designer(modes: Sequence[Mode], **kw) -> Shaper:
        out = None
        for mode in modes:
            s = single(mode, **kw)
            out = s if out is None else out.convolve(s)
        return Shaper(
            single.__name__, out.times_s, out.amplitudes, tuple(m.frequency_hz for m in modes)
        )

    designer.__name__ = single.__name__
    designer.__doc__ = single.__doc__
    return designer


def optimised(
    modes: Sequence[Mode],
    *,
    robustness: float = 0.2,
    vtol: float = 0.05,
    points: int = 9,
    directions: int = 8,
    **_,
) -> Shaper:
    """The shortest impulse train on a fixed grid whose weighted residual stays under
    ``vtol`` over every mode's band ``omega (1 +- robustness)``.

    Each mode ``j`` gets a bound ``eps_j`` on its residual over the whole band (so the
    modes may be off independently); the programme minimises ``sum_j weight_j eps_j``,
    the tool's residual relative to the strongest mode's unshaped one, and the shortest
    grid whose minimum is under ``0.8 vtol`` is kept (|V| bounded through ``directions``
    projections: a polygon inside the circle).

    Args:
        modes: The modes to shape.
        robustness: Relative frequency band R.
        vtol: Bound on the weighted residual.
        points: Frequencies per mode over its band.
        directions: Projections bounding the complex sum.
    """
    (found,) = optimised_family(
        modes, (vtol,), robustness=robustness, points=points, directions=directions
    )
    return found


def optimised_family(
    modes: Sequence[Mode],
    vtols: Sequence[float],
    *,
    robustness: float = 0.2,
    points: int = 9,
    directions: int = 8,
    shorter_than: float | None = None,
) -> list[Shaper | None]:
    """:func:`optimised` at several bounds ``vtols``, sharing the linear programmes.

    The programme on a grid of ``n`` steps does not depend on the bound (only the target
    its minimum is compared with does), so each grid length is solved once for all bounds
    (:class:`OptimisedSearch`). With ``shorter_than`` the search stops at the grid of that
    duration (a caller that already holds a shaper of that length needs none longer): a
    bound whose target that grid does not meet gives None.

    Args:
        modes: The modes to shape.
        vtols: Bounds on the weighted residual.
        robustness: Relative frequency band R.
        points: Frequencies per mode over its band.
        directions: Projections bounding the complex sum.
        shorter_than: Longest grid duration searched [s], or None (up to 20 periods).
    """
    search = OptimisedSearch(modes, robustness=robustness, points=points, directions=directions)
    return [search.shortest(vtol, shorter_than=shorter_than) for vtol in vtols]


class OptimisedSearch:
    """The optimised shaper's linear programmes on one set of modes, each grid length solved
    once (the programme on ``n`` steps does not depend on the bound), and the search for the
    shortest grid that meets a bound.

    The programme's minimum does not rise with ``n`` (the grid of ``n`` steps is that of
    ``n + 1`` with its last impulse 0, and the residual only decays after it), so the
    shortest grid under a target is where that non-increasing sequence crosses it: found by
    interpolating its logarithm between the grids solved so far (the minimum falls about
    geometrically with ``n``; at most to the middle of the bracket, as the programmes are
    warmed from below and a short step is cheap), bisection when that does not close in,
    growing by half from half the longest period until one grid meets it. A grid the search
    only compares with the target is solved only until the simplex's bounds decide it (its
    lower bound over the target, or its upper one under); the grid kept is solved to its
    optimum.

    Args:
        modes: The modes to shape.
        robustness: Relative frequency band R.
        points: Frequencies per mode over its band.
        directions: Projections bounding the complex sum.
    """

    def __init__(
        self,
        modes: Sequence[Mode],
        *,
        robustness: float = 0.2,
        points: int = 9,
        directions: int = 8,
    ):
        self.modes = list(modes)
        self.robustness = robustness
        self.points = points
        self.directions = directions
        self.f_lo = min(m.frequency_hz for m in self.modes) * (1 - robustness)
        self.dt = _grid_step(self.modes, robustness)
        self.theta = 2 * np.pi * np.arange(directions) / directions
        self.weights = np.array([m.weight for m in self.modes])
        # under half the longest period no shaper is robust
        self.start = max(int(0.5 / self.f_lo / self.dt) - 1, 1)
        self.limit = 20 / self.f_lo / self.dt
        self.cache: dict[int, tuple[float, np.ndarray]] = {}
        self._open: dict[int, _DualSimplex] = {}
        self._bases: dict[int, _DualSimplex] = {}  # the programmes solved (to warm others)
        self._shapers: dict[int, Shaper] = {}

    def _rows(self, n: int) -> np.ndarray:
        return _lp_rows(
            self.modes, self.dt * np.arange(n + 1), self.robustness, self.points, self.theta
        )

    def _programme(self, n: int) -> _DualSimplex | None:
        """The dense simplex of the programme on ``n`` steps, or None if its tableau would
        be over :data:`_DENSE_MAX` entries (HiGHS solves it then)."""
        m = n + 1 + len(self.modes)
        if (m + 1) * (m + 2 + self.points * self.directions * len(self.modes)) > _DENSE_MAX:
            return None
        if n not in self._open:
            rows = self._rows(n)
            lp = _DualSimplex(rows, self.weights)
            solved = {**self._bases, **self._open}
            below = [k for k in solved if k < n]
            if below:
                lp.warm(solved[max(below)])
            self._open[n] = lp
        return self._open[n]

    def solve(self, n: int) -> tuple[float, np.ndarray]:
        """The programme on ``n`` steps: its minimum and the amplitudes.

        Args:
            n: The number of grid steps (the shaper's length over the grid step).
        """
        if n in self.cache:
            return self.cache[n]
        lp = self._programme(n)
        if lp is None:  # too large for the dense simplex
            rows = self._rows(n)
            self.cache[n] = _bound(rows, self.weights, _highs(rows, self.weights))
        elif lp.run():
            self.cache[n] = (lp.upper, lp.amplitudes)
        else:  # the dense simplex gave up: HiGHS
            self.cache[n] = _bound(lp.rows, lp.weights, _highs(lp.rows, lp.weights))
        if lp is not None:
            self._bases[n] = self._open.pop(n)
        return self.cache[n]

    def _over(self, n: int, target: float) -> bool:
        """Whether the minimum on ``n`` steps is over ``target``, solving only as far as
        that is decided."""
        if n not in self.cache:
            lp = self._programme(n)
            if lp is not None and lp.run(target) and not lp.optimal:
                return lp.lower > target
            self.solve(n)
        return self.cache[n][0] > target

    def shaper(self, n: int) -> Shaper:
        """The shaper of the programme on ``n`` steps (one object per ``n``).

        Args:
            n: The number of grid steps.
        """
        if n not in self._shapers:
            self._shapers[n] = _merged(
                "opt",
                self.dt * np.arange(n + 1),
                self.solve(n)[1],
                tuple(m.frequency_hz for m in self.modes),
            )
        return self._shapers[n]

    def shortest(self, vtol: float, shorter_than: float | None = None) -> Shaper | None:
        """The shortest grid's shaper whose weighted residual bound is under ``vtol`` (its
        programme's minimum under ``0.8 vtol cos(pi / directions)``: |V| is bounded through
        a polygon inside the circle), or None if the grid of ``shorter_than`` [s] does not
        meet it.

        Args:
            vtol: The residual limit [-] (a fraction of the unshaped residual).
            shorter_than: Only grids shorter than this duration [s]; None: no cap.

        Raises:
            RuntimeError: no grid within 20 periods of the lowest frequency meets it.
        """
        target = 0.8 * vtol * math.cos(math.pi / self.directions)
        cap = None if shorter_than is None else int(math.floor(shorter_than / self.dt))
        n = self._crossing(target, cap)
        return None if n is None else self.shaper(n)

    def _crossing(self, target: float, cap: int | None) -> int | None:
        """The smallest grid from ``start`` (at most ``cap``) whose minimum is under target."""
        start = self.start
        if cap is not None and cap < start:
            return None
        bisect = False
        while True:
            lo, hi, over, known = self._bracket(target)
            if cap is not None and lo >= cap:
                return None
            if hi is not None and hi == lo + 1:
                return hi
            if lo < start:  # nothing decided over it yet: the shortest grid first
                guess = start
            elif hi is None:
                if len(over) >= 2:  # extrapolate the geometric fall, at most by half
                    guess = min(
                        self._towards(known, over[-2], lo, target) + 1, lo + max(1, lo // 2)
                    )
                else:
                    guess = lo + max(1, lo // 2)
                guess = max(guess, lo + 1)
                if guess > self.limit:
                    raise RuntimeError("internal: no optimised shaper within 20 periods")
            else:
                guess = (
                    (lo + hi) // 2
                    if bisect
                    else min(self._towards(known, lo, hi, target), (lo + hi + 1) // 2)
                )
                guess = min(max(guess, lo + 1), hi - 1)
            if cap is not None:
                guess = min(guess, cap)
            self._over(guess, target)
            if hi is not None:  # an interpolation that did not halve the bracket: bisect next
                lo2, hi2, _, _ = self._bracket(target)
                bisect = not bisect and (hi2 - lo2) > (hi - lo) / 2

    def _known(self, target: float) -> dict[int, float]:
        """The grids decided against ``target``: the minimum, or for a programme solved only
        as far as that, the bound that decided it (over: the lower one; under: the upper)."""
        known = {n: v for n, (v, _) in self.cache.items()}
        for n, lp in self._open.items():
            if lp.lower > target:
                known[n] = lp.lower
            elif lp.upper <= target:
                known[n] = lp.upper
        return known

    def _bracket(self, target: float) -> tuple[int, int | None, list[int], dict[int, float]]:
        """The longest decided grid over the target (``start - 1`` if none), the shortest
        decided one past it under the target (None if none), the decided grids over it, and
        the decided values (:meth:`_known`)."""
        known = self._known(target)
        over = sorted(n for n, v in known.items() if v > target)
        lo = over[-1] if over else self.start - 1
        under = [n for n, v in known.items() if v <= target and n > lo]
        return lo, (min(under) if under else None), over, known

    @staticmethod
    def _towards(known: dict[int, float], n1: int, n2: int, target: float) -> int:
        """Where the line through ``(n, log minimum)`` of grids n1, n2 reaches the target."""
        v1 = math.log(max(known[n1], 1e-300))
        v2 = math.log(max(known[n2], 1e-300))
        if v2 >= v1:
            return 2 * n2
        x = n1 + (math.log(max(target, 1e-300)) - v1) * (n2 - n1) / (v2 - v1)
        return int(math.ceil(x))


#: Modes weaker than this (relative to the strongest) do not set the impulse grid's step.
GRID_WEIGHT = 0.05


def _grid_step(modes: Sequence[Mode], robustness: float) -> float:
    """The impulse grid's step: 1/12 of the shortest period in the band of the modes that
    carry at least :data:`GRID_WEIGHT` of the strongest one's residual [s].

    A weak fast mode (a stiff joint that barely reaches the tool) would otherwise set a grid
    many times finer, and the programme's size and time with it; its residual is still
    bounded at every frequency of its band, on the coarser grid.
    """
    strong = [m.frequency_hz for m in modes if m.weight >= GRID_WEIGHT]
    f_hi = max(strong or [m.frequency_hz for m in modes]) * (1 + robustness)
    return 1 / (f_hi * 12)


def _lp_rows(
    modes: Sequence[Mode], t: np.ndarray, robustness: float, points: int, theta: np.ndarray
) -> np.ndarray:
    """The programme's rows: projection of each mode's residual on each direction, at each
    frequency of its band (rows x impulses; each mode's ``points x len(theta)`` rows one
    block, in mode order)."""
    band = np.linspace(1 - robustness, 1 + robustness, points)
    omega = 2 * math.pi * np.array([m.frequency_hz for m in modes])[:, None] * band  # J x P
    zeta = np.array([m.zeta for m in modes])[:, None]
    decay = np.exp(-(zeta * omega)[:, :, None] * (t[-1] - t))  # J x P x N
    phase = (omega * np.sqrt(1 - zeta**2))[:, :, None] * t
    re, im = decay * np.cos(phase), decay * np.sin(phase)
    # cos(phase - theta) = cos(phase) cos(theta) + sin(phase) sin(theta): J x D x P x N
    rows = re[:, None] * np.cos(theta)[:, None, None] + im[:, None] * np.sin(theta)[:, None, None]
    return rows.reshape(-1, t.size)


def _highs(rows: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """The programme's amplitudes by HiGHS (``scipy.optimize.linprog``)."""
    from scipy.optimize import linprog

    n_rows, n = rows.shape
    owner = np.repeat(np.arange(weights.size), n_rows // weights.size)
    a_ub = np.zeros((n_rows, n + weights.size))
    a_ub[:, :n] = rows
    a_ub[np.arange(n_rows), n + owner] = -1.0
    res = linprog(
        np.concatenate([np.zeros(n), weights]),
        A_ub=a_ub,
        b_ub=np.zeros(n_rows),
        A_eq=np.concatenate([np.ones(n), np.zeros(weights.size)])[None, :],
        b_eq=[1.0],
        bounds=(0, None),
        method="highs",
        # a dense programme of a few hundred rows: HiGHS's presolve finds nothing to
        # remove and costs a quarter of the solve (same minimum and amplitudes, to 2e-12)
        options={"presolve": False},
    )
    if res.status != 0:
        raise RuntimeError(f"internal: linprog failed ({res.message})")
    return res.x[:n]


def _bound(rows: np.ndarray, weights: np.ndarray, a: np.ndarray):
    """The weighted residual bound ``sum_j w_j max(0, max_{r of j} rows_r a)`` of amplitudes
    ``a`` (clipped at 0, normalised; the rows of each mode one block, in mode order): the
    programme's value there, an upper bound of its minimum; and those amplitudes (None if all
    are 0)."""
    a = np.maximum(a, 0.0)
    total = a.sum()
    if not total > 0:
        return math.inf, None
    a = a / total
    eps = (rows @ a).reshape(weights.size, -1).max(axis=1)
    return float(weights @ np.maximum(eps, 0.0)), a


#: Pivots after which the dense simplex gives the programme to HiGHS.
_MAX_PIVOTS = 3000
#: Largest tableau (entries) the dense simplex takes: beyond about 3e5 (a grid of some 300
#: steps) a pivot costs over 0.3 ms and HiGHS is the faster (2 modes, 700 steps: 227 ms
#: against 89 ms; 4 modes, 700 steps: 2,800 pivots, 4.1 s against 0.4 s).
_DENSE_MAX = 200_000
#: Relative gap between the bounds at which the dense simplex's answer is taken as optimal.
_GAP = 1e-9


class _DualSimplex:
    """The programme ``min w.eps: rows a <= eps_owner, sum a = 1, a, eps >= 0`` (the rows of
    each mode one block, in mode order) solved by the primal simplex on its dual (dense
    tableau of ``impulses + modes`` rows, steepest-edge pricing, the dual's zero right-hand
    side perturbed by 1e-9 against degenerate pivots), which can stop as soon as a target is
    decided: the dual's value with the true right-hand side (the basic dual variables clipped
    and scaled feasible) bounds the minimum from below, the amplitudes of the current prices
    (clipped, normalised) from above.

    The search's programmes start from the basis of the longest grid below them solved so
    far (:meth:`warm`). A HiGHS solve of a few-hundred-row dense programme costs 5-20 ms,
    most of it the setup and the call (a programme of its ten active rows alone still takes
    2.8 ms); here a pivot is one rank-1 update of a tableau of at most a few hundred columns.
    """

    def __init__(self, rows: np.ndarray, weights: np.ndarray):
        from scipy.linalg.blas import dger

        self._dger = dger
        self.rows, self.weights = rows, weights
        n_rows, n = rows.shape
        m = n + weights.size
        self.n, self.m, self.n_rows = n, m, n_rows
        tab = np.zeros((m + 1, 1 + n_rows + m + 1), order="F")
        tab[1 : n + 1, 0] = 1.0  # s - rows^T y + sigma = 0: s <= (rows^T y)_i
        tab[1 : n + 1, 1 : 1 + n_rows] = -rows.T
        owner = np.repeat(np.arange(weights.size), n_rows // weights.size)
        tab[1 + n + owner, 1 + np.arange(n_rows)] = 1.0  # sum of a mode's y + tau = w
        tab[1:, 1 + n_rows : 1 + n_rows + m] = np.eye(m)
        self.delta = 1e-9 * (1.0 + np.arange(n) / n)
        tab[1 : n + 1, -1] = self.delta
        tab[1 + n :, -1] = weights
        tab[0, 0] = -1.0  # maximise s
        self.tab = tab
        self.initial = tab[1:, :-1].copy()
        self.basis = np.arange(1 + n_rows, 1 + n_rows + m)
        self.pivots = 0
        self.optimal = self.warmed = False
        self.lower, self.upper, self.amplitudes = 0.0, math.inf, None
        self._wide = np.empty(0)  # the dual ratio test's buffer

    def warm(self, other: _DualSimplex) -> bool:
        """Start from the basis of ``other``, the programme on a shorter grid (its variables
        on this one; the impulses it lacks: their slacks basic), refactorised here.

        On this programme that basis mostly keeps its reduced costs non-negative (its
        amplitudes still meet every row) and is infeasible in about one variable per added
        impulse (that impulse's slack): a few dual simplex pivots restore it (:meth:`run`;
        37 % fewer pivots over the searches of 30 poses). False (nothing changed) if the basis
        is singular here.

        Args:
            other: The programme on a shorter grid, solved or partly solved.
        """
        n_rows, n = self.n_rows, self.n
        if other.n_rows != n_rows or other.n > n:
            return False
        sig = 1 + n_rows
        basis = other.basis.copy()
        tau = basis >= sig + other.n
        basis[tau] += n - other.n
        basis = np.concatenate([basis, sig + np.arange(other.n, n)])
        try:  # the inverse and one product: half the time of a solve with 300 right sides
            body = np.linalg.inv(self.initial[:, basis]) @ self.tab[1:]
        except np.linalg.LinAlgError:
            return False
        if not np.all(np.isfinite(body)):
            return False
        cost = np.where(basis == 0, -1.0, 0.0)
        tab = np.empty_like(self.tab)
        tab[1:] = body
        tab[0] = self.tab[0] - cost @ body
        self.tab, self.basis, self.warmed = tab, basis, True
        return True

    def _dual_pivots(self, limit: int) -> bool:
        """Dual simplex pivots until the basis is feasible (negative reduced costs shifted to
        0 in the ratio test; the primal pivots after it remove them): False if it does not
        get there within ``limit`` pivots."""
        tab, inf = self.tab, np.inf
        for _ in range(limit):
            x = tab[1:, -1]
            p = int(x.argmin())
            if x[p] >= -1e-12:
                return True
            row = tab[p + 1, :-1]
            d = np.maximum(tab[0, :-1], 0.0)
            buf = self._wide if self._wide.size == row.size else np.empty(row.size)
            buf.fill(inf)
            self._wide = buf
            ratio = np.divide(d, -row, out=buf, where=row < -1e-9)
            least = ratio.min()
            if least == inf:
                return False
            # of the ties (most reduced costs are 0), the largest pivot: a stable one
            q = int(np.where(ratio <= least + 1e-12, -row, 0.0).argmax())
            prow = tab[p + 1] / tab[p + 1, q]
            tab = self._dger(-1.0, tab[:, q].copy(), prow, a=tab, overwrite_a=True)
            tab[p + 1] = prow
            self.tab = tab
            self.basis[p] = q
            self.pivots += 1
        return False

    def _lower(self) -> float:
        """The dual's value at the current basis with the true right-hand side."""
        n, n_rows = self.n, self.n_rows
        body = self.tab[1:]
        x = body[:, -1] - body[:, 1 + n_rows : 1 + n_rows + n] @ self.delta
        y = np.zeros(1 + n_rows + self.m)
        y[self.basis] = x
        return self._dual_value(y[1 : 1 + n_rows])

    def _dual_value(self, y: np.ndarray) -> float:
        """The dual's value at ``y`` clipped at 0 and scaled to its caps: a lower bound."""
        y = np.maximum(y, 0.0)
        over = float(np.max(y.reshape(self.weights.size, -1).sum(axis=1) / self.weights))
        if not over > 0:  # y / over: feasible, one mode's cap reached
            return 0.0
        return max(float(np.min(self.rows.T @ y)) / over, 0.0)

    def _final(self) -> None:
        """Both bounds at the optimal basis from a fresh factorisation of it (the tableau's
        prices carry the rounding of every pivot: 1e-11 after a few hundred)."""
        from scipy.linalg import lu_factor, lu_solve

        n, n_rows, m = self.n, self.n_rows, self.m
        basis = np.sort(self.basis)  # one basis, one factorisation: the same amplitudes
        lu = lu_factor(self.initial[:, basis])
        cost = np.where(basis == 0, -1.0, 0.0)
        prices = -lu_solve(lu, cost, trans=1)
        value, a = _bound(self.rows, self.weights, prices[:n])
        if value < self.upper:
            self.upper, self.amplitudes = value, a
        y = np.zeros(1 + n_rows + m)
        y[basis] = lu_solve(lu, np.concatenate([np.zeros(n), self.weights]))
        self.lower = max(self.lower, self._dual_value(y[1 : 1 + n_rows]))

    def _upper(self) -> None:
        prices = self.tab[0, 1 + self.n_rows : 1 + self.n_rows + self.n]
        value, a = _bound(self.rows, self.weights, prices)
        if value < self.upper:
            self.upper, self.amplitudes = value, a

    def run(self, target: float | None = None) -> bool:
        """Pivot to the optimum, or (with ``target``) until a bound decides it: True when
        done, False when the simplex gave up (the caller solves it otherwise). A warm start
        (:meth:`warm`) first takes dual simplex pivots to a feasible basis, or if they do not
        get there, starts again from the slack basis."""
        if self.warmed:
            self.warmed = False
            if not self._dual_pivots(2 * self.m):  # back to the slack basis
                self.__init__(self.rows, self.weights)
        tab = self.tab
        inf = np.inf
        tall = np.empty(self.m)  # the ratio test's buffer
        while not self.optimal:
            if target is not None and (self.lower > target or self.upper <= target):
                return True
            if self.pivots >= _MAX_PIVOTS:
                return False
            body = tab[1:, :-1]
            d = tab[0, :-1]
            score = np.minimum(d, 0.0)
            score *= score
            score /= 1.0 + np.einsum("ij,ij->j", body, body)
            q = int(score.argmax())
            if d[q] >= -1e-12:
                self._final()
                if self.upper - self.lower > _GAP * max(self.upper, 1e-300):
                    return False
                self.optimal = True
                break
            col = tab[1:, q]
            tall.fill(inf)
            ratio = np.divide(tab[1:, -1], col, out=tall, where=col > 1e-12)
            p = int(ratio.argmin())
            if ratio[p] == inf:
                return False
            prow = tab[p + 1] / col[p]
            tab = self._dger(-1.0, tab[:, q].copy(), prow, a=tab, overwrite_a=True)
            tab[p + 1] = prow
            self.tab = tab
            self.basis[p] = q
            self.pivots += 1
            if target is not None:
                if tab[0, -1] > target:  # the perturbed dual value: check the true one
                    self.lower = max(self.lower, self._lower())
                elif self.pivots % 4 == 0:
                    self._upper()
        return True


#: Designers by name: ``designer(modes, robustness=..., vtol=...) -> Shaper``.
DESIGNERS: dict[str, Callable[..., Shaper]] = {
    "zv": _per_mode(zv),
    "zvd": _per_mode(zvd),
    "ei": _per_mode(ei),
    "ei2": _per_mode(ei2),
    "opt": optimised,
}


def design(name: str, modes: Sequence[Mode], **options) -> Shaper:
    """A shaper by designer name (:data:`DESIGNERS`) on ``modes``.

    Args:
        name: ``zv``, ``zvd``, ``ei``, ``ei2`` or ``opt``.
        modes: The modes to shape (at least one).
        options: ``robustness``, ``vtol``.
    """
    return DESIGNERS[name](list(modes), **options)
