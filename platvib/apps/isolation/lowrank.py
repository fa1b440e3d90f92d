"""Low-rank evaluation of an isolator candidate: no new linearisation, no new solve.

The isolator enters the linear model only through a small block of ``K`` and ``C`` (the
``z_s`` diagonal entry; on a rocking platform the ``(z_s, pitch_s, roll_s)`` block):
``K = K0 + (k - k0) K_b``, ``C = C0 + (c - c0) C_b`` on the free DOFs ``index``. Each
configuration is solved once at the reference isolator ``(k0, c0)``, for the ground input and
for unit forces on ``index``; any candidate then follows from the Sherman-Morrison (rank 1) or
Woodbury (rank r) formula

``y = y0 - G (I + Delta B)^-1 Delta A``, ``Delta = (k - k0) K_b + i omega (c - c0) C_b``,

with ``G = E D0^-1 U``, ``A = U^T x0``, ``B = U^T D0^-1 U``: a few complex operations per
configuration and frequency. :class:`TrackEvaluator` does the same for the tool's three axes
driven by the two track columns of a travelling profile (rocking platforms).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from platvib.apps.isolation.truepeak import PeakSet, refine_peaks

__all__ = [
    "LowRankEvaluator",
    "TrackEvaluator",
    "isolator_directions",
    "small_solve",
    "solve_reference",
]


def solve_reference(lin, omega: np.ndarray, index: list[int], row: np.ndarray, direct: float):
    """Reference solves of one configuration on a grid.

    At each omega: the output ``y0 = E x0 + e``, ``G = E D0^-1 U``, ``A = U^T x0`` and
    ``B = U^T D0^-1 U``, with ``x0 = D0^-1 r`` the response to the ground and ``U`` the unit
    columns of ``index``.

    Args:
        lin: The linear model at the reference isolator.
        omega: Angular frequencies [rad/s].
        index: Free DOFs the isolator acts on.
        row: Output row ``E`` (length n).
        direct: Direct term ``e`` of the output.
    """
    n, r = lin.n, len(index)
    jw = 1j * omega[:, None, None]
    dyn = lin.K[None] + jw * lin.C[None] + (jw * jw) * lin.M[None]
    rhs = np.zeros((omega.size, n, 1 + r), dtype=complex)
    rhs[:, :, 0] = (
        lin.b_k[None]
        + 1j * omega[:, None] * lin.b_c[None]
        - (omega * omega)[:, None] * lin.b_m[None]
    )
    for j, i in enumerate(index):
        rhs[:, i, 1 + j] = 1.0
    sol = np.linalg.solve(dyn, rhs)
    x0, u = sol[:, :, 0], sol[:, :, 1:]
    y0 = x0 @ row + direct
    g = np.einsum("n,fnr->fr", row, u)
    return y0, g, x0[:, index], u[:, index, :]


def small_solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve stacks of small systems ``a x = b`` stored component-first.

    ``a`` is ``(r, r, ...)``, ``b`` is ``(r, ...)``. 1x1 to 3x3 by Cramer's rule in
    elementwise operations (numpy's batched LAPACK call costs more per tiny matrix), larger
    by LAPACK.

    Args:
        a: Matrices, component-first.
        b: Right-hand sides, component-first.
    """
    r = a.shape[0]
    if r == 1:
        return b / a[0]
    if r == 2:
        det = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
        return np.stack([b[0] * a[1, 1] - a[0, 1] * b[1], a[0, 0] * b[1] - b[0] * a[1, 0]]) / det
    if r == 3:
        c00 = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
        c01 = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
        c02 = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
        c10 = a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2]
        c11 = a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]
        c12 = a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]
        c20 = a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]
        c21 = a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2]
        c22 = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
        det = a[0, 0] * c00 + a[0, 1] * c01 + a[0, 2] * c02
        return (
            np.stack(
                [
                    c00 * b[0] + c10 * b[1] + c20 * b[2],
                    c01 * b[0] + c11 * b[1] + c21 * b[2],
                    c02 * b[0] + c12 * b[1] + c22 * b[2],
                ]
            )
            / det
        )
    am = np.moveaxis(a, (0, 1), (-2, -1))
    bm = np.moveaxis(b, 0, -1)[..., None]
    return np.moveaxis(np.linalg.solve(am, bm)[..., 0], -1, 0)


def isolator_directions(spec, q, k0: float, c0: float):
    """Free DOFs the isolator acts on and its stiffness and damping per unit k and c.

    For the heave platform that is ``z_s`` with unit entries. For a rocking platform the
    mounts act on ``z_s, pitch_s, roll_s``; the blocks per unit total stiffness and damping
    are read off two extra linearisations (the search scales every mount together,
    keeping the ratios of the model's mounts; a total damping is shared in proportion to
    the mount stiffness).

    Args:
        spec: The model with the reference isolator.
        q: An arm configuration.
        k0: Reference total stiffness [N/m].
        c0: Reference total damping [N s/m].

    Returns:
        ``(index, K_b, C_b)``.
    """
    from platvib.analysis.linear import linearize

    lin0 = linearize(spec, q)
    if not getattr(spec.platform, "rocking", False):
        return [lin0.free_names.index("z_s")], np.ones((1, 1)), np.ones((1, 1))
    lin_k = linearize(spec.with_isolator(stiffness=2.0 * k0, damping=c0), q)
    lin_c = linearize(spec.with_isolator(stiffness=k0, damping=2.0 * c0), q)
    dk = (lin_k.K - lin0.K) / k0
    dc = (lin_c.C - lin0.C) / c0
    scale = max(np.abs(dk).max(), np.abs(dc).max())
    touched = (np.abs(dk) > 1e-12 * scale) | (np.abs(dc) > 1e-12 * scale)
    index = [i for i in range(lin0.n) if touched[i].any() or touched[:, i].any()]
    ix = np.ix_(index, index)
    return index, dk[ix], dc[ix]


def _component_first(x: np.ndarray, axes) -> np.ndarray:
    return np.moveaxis(x, axes, tuple(range(len(axes)))).copy()


class LowRankEvaluator:
    """One output of every configuration for any isolator ``(k, c)``, by low-rank updates.

    Args:
        linear: Linear models at the reference isolator, one per configuration.
        index: Free DOFs the isolator acts on.
        K_b: Stiffness block per unit total stiffness (r x r).
        C_b: Damping block per unit total damping (r x r).
        k_ref: Reference stiffness [N/m].
        c_ref: Reference damping [N s/m].
        output: The output name (``ee_z``).
        grids: Named angular-frequency grids [rad/s] to prepare.
    """

    def __init__(self, linear, index, K_b, C_b, k_ref, c_ref, output, grids):
        self.linear = list(linear)
        self.index = list(index)
        self.rank = len(self.index)
        self.K_b, self.C_b = np.asarray(K_b, dtype=float), np.asarray(C_b, dtype=float)
        self.k_ref, self.c_ref = float(k_ref), float(c_ref)
        self.output = output
        self.omega = dict(grids)
        maps = [lin.output_map([output]) for lin in self.linear]
        self._y0, self._g, self._a, self._b, self._wood = {}, {}, {}, {}, {}
        for g, omega in self.omega.items():
            parts = [
                solve_reference(lin, omega, self.index, rows[0], direct[0])
                for lin, (rows, direct) in zip(self.linear, maps)
            ]
            self._y0[g], self._g[g], self._a[g], self._b[g] = (
                np.array([p[j] for p in parts]) for j in range(4)
            )
            if self.rank > 1:  # Delta B = dk K_b B + i omega dc C_b B: both products,
                # component-first (r, r, cfg, f), so that a candidate costs elementwise work
                b, a = self._b[g], self._a[g]
                self._wood[g] = (
                    _component_first(self.K_b @ b, (2, 3)),
                    _component_first(self.C_b @ b, (2, 3)),
                    _component_first(a @ self.K_b.T, (2,)),
                    _component_first(a @ self.C_b.T, (2,)),
                    _component_first(self._g[g], (2,)),
                )
        # the direct systems of the peak refinement: K, C, M, input vectors, output rows
        n = self.linear[0].n
        self._kb_full = np.zeros((n, n))
        self._cb_full = np.zeros((n, n))
        ix = np.ix_(self.index, self.index)
        self._kb_full[ix], self._cb_full[ix] = self.K_b, self.C_b
        self._sys = {
            name: np.array([getattr(lin, name) for lin in self.linear])
            for name in ("K", "C", "M", "b_k", "b_c", "b_m")
        }
        self._rows = np.array([m[0][0] for m in maps])
        self._direct = np.array([m[1][0] for m in maps])

    def response(self, stiffness: float, damping: float, grid: str) -> np.ndarray:
        """Complex output over ground at every configuration and frequency of a grid.

        Args:
            stiffness: Isolator stiffness [N/m].
            damping: Isolator damping [N s/m].
            grid: A grid name given at construction.

        Returns:
            Shape ``(configurations, frequencies)``.
        """
        omega = self.omega[grid]
        dk, dc = stiffness - self.k_ref, damping - self.c_ref
        if self.rank == 1:  # Sherman-Morrison
            kappa = dk * self.K_b[0, 0] + 1j * omega * (dc * self.C_b[0, 0])
            a, b, g = self._a[grid][..., 0], self._b[grid][..., 0, 0], self._g[grid][..., 0]
            return self._y0[grid] - g * (kappa * a / (1.0 + kappa * b))
        kb_b, cb_b, kb_a, cb_a, g = self._wood[grid]
        jwc = 1j * omega * dc
        lhs = dk * kb_b + jwc * cb_b
        for i in range(self.rank):
            lhs[i, i] += 1.0
        z = small_solve(lhs, dk * kb_a + jwc * cb_a)
        return self._y0[grid] - np.sum(g * z, axis=0)

    def response_at(
        self, rows: np.ndarray, frequency_hz: np.ndarray, stiffness: float, damping: float
    ) -> np.ndarray:
        """The output of configurations ``rows`` at frequencies (pairwise) by direct solves.

        Args:
            rows: Configuration indices.
            frequency_hz: One frequency per index [Hz].
            stiffness: Isolator stiffness [N/m].
            damping: Isolator damping [N s/m].
        """
        s = self._sys
        omega = 2.0 * np.pi * np.asarray(frequency_hz, dtype=float)
        jw = 1j * omega[:, None]
        k = s["K"][rows] + (stiffness - self.k_ref) * self._kb_full
        c = s["C"][rows] + (damping - self.c_ref) * self._cb_full
        dyn = k + jw[:, :, None] * c + (jw * jw)[:, :, None] * s["M"][rows]
        rhs = s["b_k"][rows] + jw * s["b_c"][rows] + (jw * jw) * s["b_m"][rows]
        x = np.linalg.solve(dyn, rhs[..., None])[..., 0]
        return np.einsum("pn,pn->p", self._rows[rows], x) + self._direct[rows]

    def peaks(self, stiffness: float, damping: float, grid: str = "peak") -> PeakSet:
        """True peak ``|output / ground|`` per configuration (grid maximum refined).

        Args:
            stiffness: Isolator stiffness [N/m].
            damping: Isolator damping [N s/m].
            grid: The grid spanning the band.
        """
        mag = np.abs(self.response(stiffness, damping, grid))
        freq = self.omega[grid] / (2.0 * np.pi)
        return refine_peaks(
            lambda rows, f: self.response_at(rows, f, stiffness, damping), freq, mag
        )

    def linear_model(self, index: int, stiffness: float, damping: float):
        """The full linear model of configuration ``index`` with an isolator (no new
        linearisation: the isolator block of K and C replaced).

        Args:
            index: Configuration index.
            stiffness: Isolator stiffness [N/m].
            damping: Isolator damping [N s/m].
        """
        lin = self.linear[index]
        ix = np.ix_(self.index, self.index)
        k, c, ks = lin.K.copy(), lin.C.copy(), lin.K_spring.copy()
        k[ix] += (stiffness - self.k_ref) * self.K_b
        c[ix] += (damping - self.c_ref) * self.C_b
        ks[ix] += (stiffness - self.k_ref) * self.K_b
        return dataclasses.replace(lin, K=k, C=c, K_spring=ks, _cache={})


class TrackEvaluator:
    """The tool's ``(ee_x, ee_y, ee_z)`` on the track columns of a travelling profile.

    Column 0 is the sum of the left and right tracks' profiles, column 1 (if the coherence
    is below 1) their difference; each wheel sees its track delayed behind the front axle.

    Args:
        linear: Linear models at the reference isolator.
        evaluator: The :class:`LowRankEvaluator` of the same models (its block and reference).
        omega: Angular frequencies of the RMS grid [rad/s].
        coef: Wheel coefficients of the columns, shape ``(J, wheels, F)``.
        axes: The tool outputs.
    """

    def __init__(self, linear, evaluator: LowRankEvaluator, omega, coef, axes):
        self.omega = np.asarray(omega, dtype=float)
        self.coef = coef
        self.axes = tuple(axes)
        self.rank, self.index = evaluator.rank, evaluator.index
        self.k_ref, self.c_ref = evaluator.k_ref, evaluator.c_ref
        k_b, c_b = evaluator.K_b, evaluator.C_b
        parts = [self._solve(lin) for lin in linear]
        y0, g, a, b = (np.array([p[j] for p in parts]) for j in range(4))
        self._y0 = _component_first(y0, (2, 3))  # (3, J, cfg, F)
        self._g = _component_first(g, (2, 3))  # (3, r, cfg, F)
        self._kb_b = _component_first(k_b @ b, (2, 3))  # (r, r, cfg, F)
        self._cb_b = _component_first(c_b @ b, (2, 3))
        self._kb_a = _component_first(k_b @ a, (2, 3))  # (r, J, cfg, F)
        self._cb_a = _component_first(c_b @ a, (2, 3))
        # the mounts' damping follows their stiffness (symmetric, or scaled with the damping
        # shared in proportion to the stiffness): C_b = K_b up to the finite differences
        scale = np.abs(k_b).max()
        self.same = bool(np.allclose(c_b, k_b, rtol=1e-10, atol=1e-12 * scale))
        self.modal = self._modal(k_b, a, b, g) if self.same else None

    def _solve(self, lin):
        """Reference solves of one configuration for the track columns: ``y0`` (F, 3, J),
        ``G = E D0^-1 U`` (F, 3, r), ``A = U^T x0`` (F, r, J), ``B = U^T D0^-1 U`` (F, r, r)."""
        omega = self.omega
        big_m, big_c, big_k, _ = lin.input_matrices()
        rows, direct = lin.output_map_inputs(self.axes)
        jw = 1j * omega[:, None, None]
        wheel_rhs = big_k[None] + jw * big_c[None] - (omega * omega)[:, None, None] * big_m[None]
        coef = self.coef
        n_cols, r = coef.shape[0], self.rank
        rhs = np.zeros((omega.size, lin.n, n_cols + r), dtype=complex)
        rhs[:, :, :n_cols] = np.einsum("fni,jif->fnj", wheel_rhs, coef)
        for j, i in enumerate(self.index):
            rhs[:, i, n_cols + j] = 1.0
        dyn = lin.K[None] + jw * lin.C[None] + (jw * jw) * lin.M[None]
        sol = np.linalg.solve(dyn, rhs)
        x0, u = sol[:, :, :n_cols], sol[:, :, n_cols:]
        y0 = np.einsum("pn,fnj->fpj", rows, x0) + np.einsum("pi,jif->fpj", direct, coef)
        g = np.einsum("pn,fnr->fpr", rows, u)
        return y0, g, x0[:, self.index, :], u[:, self.index, :]

    @staticmethod
    def _modal(k_b, a, b, g):
        """``Delta = kappa K_b`` with one scalar ``kappa = dk + i omega dc`` per frequency.

        With ``K_b B = V diag(lambda) V^-1`` (once per node),
        ``(I + kappa K_b B)^-1 kappa K_b A = V diag(kappa / (1 + kappa lambda)) V^-1 K_b A``,
        so a candidate costs r scalar factors and r rank-one terms
        ``P_m = (G V)_m (V^-1 K_b A)_m`` per node. None where the eigenvectors are badly
        conditioned (the 3x3 solves serve there).
        """
        lam, vec = np.linalg.eig(k_b @ b)
        if not (np.all(np.isfinite(lam)) and np.max(np.linalg.cond(vec)) < 1e6):
            return None
        gv = g @ vec  # (cfg, F, 3, r)
        vka = np.linalg.solve(vec, k_b @ a)  # (cfg, F, r, J)
        terms = gv[..., :, :, None] * vka[..., None, :, :]  # (cfg, F, 3, r, J)
        return (
            np.moveaxis(lam, 2, 0).copy(),  # (r, cfg, F)
            np.moveaxis(terms, (3, 2, 4), (0, 1, 2)).copy(),  # (r, 3, J, cfg, F)
        )

    def responses(self, stiffness: float, damping: float) -> np.ndarray:
        """Tool responses to the track columns on the RMS grid, shape ``(3, J, cfg, F)``.

        Args:
            stiffness: Total isolator stiffness [N/m].
            damping: Total isolator damping [N s/m].
        """
        omega = self.omega
        dk, dc = stiffness - self.k_ref, damping - self.c_ref
        if self.modal is not None:
            lam, terms = self.modal
            kappa = dk + 1j * omega * dc
            factor = kappa / (1.0 + kappa * lam)  # (r, cfg, F)
            y = self._y0.copy()
            for m in range(self.rank):
                y -= factor[m] * terms[m]
            return y
        if self.same:  # C_b = K_b: Delta = (dk + i omega dc) K_b, one product each
            kappa = dk + 1j * omega * dc
            lhs = kappa * self._kb_b
            rhs = kappa * self._kb_a
        else:
            jwc = 1j * omega * dc
            lhs = dk * self._kb_b + jwc * self._cb_b
            rhs = dk * self._kb_a + jwc * self._cb_a
        for i in range(self.rank):
            lhs[i, i] += 1.0
        z = small_solve(lhs, rhs)  # (r, J, cfg, F)
        y = self._y0.copy()
        for i in range(self.rank):
            y -= self._g[:, i][:, None] * z[i][None]
        return y
