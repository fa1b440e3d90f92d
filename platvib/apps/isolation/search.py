"""The search: the worst-case objective minimised over the feasible box of ``(ln k, zeta)``.

The sag limit is a lower bound on ``k``, so the feasible set is a box: a coarse grid, then
bounded Nelder-Mead from the best grid points and a Brent search along every edge of the box
(where the answer usually lies); the best point found wins. :func:`tradeoff` gives the best
objective at each stiffness, against the static sag it costs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from platvib.apps.isolation.inputs import DEFAULT_BOUNDS, SearchBounds
from platvib.apps.isolation.problem import IsolatorProblem
from platvib.apps.isolation.report import Tradeoff

__all__ = ["CONSTRAINTS", "SearchPoint", "active_constraints", "search", "tradeoff"]

#: Constraint names of ``IsolatorDesign.active_constraints``.
CONSTRAINTS = ("max_sag", "k_min", "k_max", "damping_ratio_min", "damping_ratio_max")


@dataclass(frozen=True)
class SearchPoint:
    """A point of the search: worst-case objective value at stiffness [N/m] and damping ratio.

    Attributes:
        value: Worst-case objective value.
        stiffness: Isolator stiffness [N/m].
        zeta: Damping ratio.
        evaluations: Objective evaluations the search made to find it.
    """

    value: float
    stiffness: float
    zeta: float
    evaluations: int = 0


class _Box:
    """The feasible box mapped to the unit square ``(s, t)``, ``ln k`` and ``zeta`` linear in
    them, with a cache of the objective (its size counts the evaluations)."""

    def __init__(self, problem: IsolatorProblem, bounds: SearchBounds, progress=None):
        self.problem = problem
        self.k_lo, self.k_hi = bounds.stiffness_range(problem.weight)
        self.z_lo = bounds.zeta_min
        self.span_k = math.log(self.k_hi) - math.log(self.k_lo)
        self.span_z = bounds.zeta_max - bounds.zeta_min
        self.cache: dict[tuple[float, float], float] = {}
        self.progress = progress

    def point(self, s: float, t: float) -> tuple[float, float]:
        s = min(max(s, 0.0), 1.0)
        t = min(max(t, 0.0), 1.0)
        k = self.k_lo if self.span_k == 0 else math.exp(math.log(self.k_lo) + s * self.span_k)
        return k, self.z_lo + t * self.span_z

    def __call__(self, s: float, t: float) -> float:
        key = self.point(s, t)
        if key not in self.cache:
            self.cache[key] = self.problem.objective(*key)
            if self.progress is not None:
                self.progress(len(self.cache))
        return self.cache[key]


def _nelder_mead(fun: _Box, table, ss, ts, starts: int) -> list[tuple[float, float]]:
    """Bounded Nelder-Mead from the ``starts`` best grid points."""
    from scipy.optimize import minimize

    nk, nz = table.shape
    if nk < 2 or nz < 2:
        return []
    out = []
    ds, dt = 1.0 / (nk - 1), 1.0 / (nz - 1)
    for flat in np.argsort(table, axis=None)[:starts]:
        i, j = np.unravel_index(flat, table.shape)
        x0 = np.array([ss[i], ts[j]])
        simplex = np.array([x0, x0 + [ds, 0.0], x0 + [0.0, dt]])
        simplex = np.where(simplex > 1.0, simplex - 2 * np.array([ds, dt]), simplex)
        res = minimize(
            lambda x: fun(x[0], x[1]),
            x0,
            method="Nelder-Mead",
            bounds=[(0.0, 1.0), (0.0, 1.0)],
            options={
                "initial_simplex": np.clip(simplex, 0, 1),
                "xatol": 1e-6,
                "fatol": 0.0,
                "maxiter": 300,
            },
        )
        out.append((float(res.x[0]), float(res.x[1])))
    return out


def _edges(fun: _Box, table, ss, ts) -> list[tuple[float, float]]:
    """Brent searches along the four edges of the box, near their best grid point."""
    from scipy.optimize import minimize_scalar

    out = []

    def edge(values: np.ndarray, coords: np.ndarray, make) -> None:
        if coords.size < 2:
            return
        j = int(np.argmin(values))
        step = coords[1] - coords[0]
        lo, hi = max(coords[j] - step, 0.0), min(coords[j] + step, 1.0)
        res = minimize_scalar(
            lambda x: fun(*make(x)), bounds=(lo, hi), method="bounded", options={"xatol": 1e-7}
        )
        out.append(make(float(res.x)))

    edge(table[0, :], ts, lambda t: (0.0, t))
    edge(table[-1, :], ts, lambda t: (1.0, t))
    edge(table[:, 0], ss, lambda s: (s, 0.0))
    edge(table[:, -1], ss, lambda s: (s, 1.0))
    return out


def search(
    problem: IsolatorProblem,
    bounds: SearchBounds = DEFAULT_BOUNDS,
    *,
    grid: tuple[int, int] = (17, 11),
    starts: int = 2,
    progress=None,
) -> tuple[SearchPoint, tuple[float, float]]:
    """Minimise the worst-case objective over the feasible box of ``(ln k, zeta)``.

    A coarse grid (``grid`` = stiffness x damping-ratio points, bounds included), bounded
    Nelder-Mead from the ``starts`` best grid points, and Brent searches along the four
    edges of the box near their best grid point; the best point found wins.

    Args:
        problem: The prepared problem.
        bounds: Stiffness, damping-ratio and sag constraints.
        grid: Coarse grid (stiffness points, damping-ratio points).
        starts: Nelder-Mead starts.
        progress: Called with the number of evaluations so far.

    Returns:
        The best point and the feasible stiffness interval [N/m].
    """
    fun = _Box(problem, bounds, progress)
    nk = 1 if fun.span_k == 0 else max(grid[0], 2)
    nz = 1 if fun.span_z == 0 else max(grid[1], 2)
    ss = np.linspace(0.0, 1.0, nk)
    ts = np.linspace(0.0, 1.0, nz)
    table = np.array([[fun(s, t) for t in ts] for s in ss])
    candidates = _nelder_mead(fun, table, ss, ts, starts) + _edges(fun, table, ss, ts)
    i, j = np.unravel_index(int(np.argmin(table)), table.shape)
    best = (float(ss[i]), float(ts[j]))
    for cand in candidates:
        if fun(*cand) < fun(*best):
            best = cand
    k, z = fun.point(*best)
    return SearchPoint(fun(*best), k, z, len(fun.cache)), (fun.k_lo, fun.k_hi)


def active_constraints(
    stiffness: float, zeta: float, bounds: SearchBounds, weight: float, rtol: float = 1e-6
) -> tuple[str, ...]:
    """Names of the constraints that hold with equality at ``(k, zeta)`` (to ``rtol``).

    Args:
        stiffness: Isolator stiffness [N/m].
        zeta: Damping ratio.
        bounds: The constraints.
        weight: Sprung weight ``m g`` [N].
        rtol: Relative tolerance of "equality".
    """
    active = []
    k_sag = weight / bounds.max_sag
    if k_sag >= bounds.k_min and stiffness <= k_sag * (1 + rtol):
        active.append("max_sag")
    if bounds.k_min >= k_sag and stiffness <= bounds.k_min * (1 + rtol):
        active.append("k_min")
    if stiffness >= bounds.k_max * (1 - rtol):
        active.append("k_max")
    if zeta <= bounds.zeta_min + rtol * bounds.zeta_min:
        active.append("damping_ratio_min")
    if zeta >= bounds.zeta_max * (1 - rtol):
        active.append("damping_ratio_max")
    return tuple(active)


def tradeoff(
    problem: IsolatorProblem,
    bounds: SearchBounds = DEFAULT_BOUNDS,
    points: int = 25,
    progress=None,
) -> Tradeoff:
    """Best objective (over the damping-ratio bounds) at stiffnesses across ``[k_min, k_max]``.

    The sag limit is not applied (it is what the curve shows): each point says how good
    an isolator of that stiffness can be, against its static sag.

    Args:
        problem: The prepared problem.
        bounds: The constraints (the damping-ratio bounds and the stiffness range).
        points: Stiffness points.
        progress: Called with ``(done, total)`` stiffness points.
    """
    from scipy.optimize import minimize_scalar

    ks = np.geomspace(bounds.k_min, bounds.k_max, max(points, 2))
    zs = (
        np.linspace(bounds.zeta_min, bounds.zeta_max, 11)
        if bounds.zeta_max > bounds.zeta_min
        else np.array([bounds.zeta_min])
    )
    best_z, best_v = [], []
    for k in ks:
        vals = np.array([problem.objective(k, z) for z in zs])
        j = int(np.argmin(vals))
        z, v = float(zs[j]), float(vals[j])
        if zs.size > 1:
            lo, hi = zs[max(j - 1, 0)], zs[min(j + 1, zs.size - 1)]
            res = minimize_scalar(
                lambda x, k=k: problem.objective(k, x),
                bounds=(lo, hi),
                method="bounded",
                options={"xatol": 1e-5},
            )
            if res.fun < v:
                z, v = float(res.x), float(res.fun)
        best_z.append(z)
        best_v.append(v)
        if progress is not None:
            progress(len(best_v), ks.size)
    sag = problem.weight / ks
    return Tradeoff(
        stiffness=ks,
        static_sag_m=sag,
        damping_ratio=np.array(best_z),
        value=np.array(best_v),
        feasible=sag <= bounds.max_sag * (1 + 1e-12),
    )
