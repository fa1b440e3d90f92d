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

from platvib.analysis.statespace import first_order
from platvib.apps.isolation.truepeak import PeakSet, refine_peaks

__all__ = [
    "LowRankEvaluator",
    "ModalResponses",
    "TrackEvaluator",
    "isolator_directions",
]


def _solve_reference(lin, omega: np.ndarray, index: list[int], row: np.ndarray, direct: float):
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


def _small_solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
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


class ModalResponses:
    """The reference transfer functions of every configuration in pole-residue form.

    With the first-order form ``A = V diag(lambda) V^-1`` of the reference model, the
    receptance is ``(M s^2 + C s + K)^-1 = L diag(1 / (s - lambda)) R`` (``L`` the
    displacement rows of ``V``, ``R = (V^-1)[:, n:] M^-1``), so the four reference quantities of
    the low-rank update, ``y0``, ``G``, ``A`` and ``B``, cost a few products of length ``2 n`` at
    any ``s``: the true-peak search evaluates candidates between grid points without a solve.
    :meth:`check` compares them with the solved grid and marks a configuration whose
    eigenvectors are too ill-conditioned for that (``good`` False: direct solves serve it).

    Args:
        linear: Reference linear models.
        index: Free DOFs the isolator acts on.
        maps: ``(E, e)`` output map of each model.
    """

    def __init__(self, linear, index, maps):
        parts = [self._one(lin, index, m) for lin, m in zip(linear, maps)]
        self.rank = len(index)
        self.lam = np.array([p[0] for p in parts])  # (cfg, 2n)
        # every coefficient of one configuration in one (2n, Q) block: y0 (3: s^0, s^1, s^2),
        # A (3 r), G (r), B (r r); a candidate then costs one product per step
        self.coef = np.array([np.concatenate([
            p[1].T, p[2].reshape(-1, p[2].shape[-1]).T, p[3].T, p[4].reshape(-1, p[4].shape[-1]).T
        ], axis=1) for p in parts])  # fmt: skip
        self.direct = np.array([p[5] for p in parts])
        self.good = np.ones(len(parts), dtype=bool)

    @staticmethod
    def _one(lin, index, output_map):
        n = lin.n
        m_inv = np.linalg.inv(lin.M)
        lam, vec = np.linalg.eig(first_order(lin.M, lin.C, lin.K))
        left = vec[:n]  # (n, 2n)
        right = np.linalg.solve(vec, np.eye(2 * n))[:, n:] @ m_inv  # (2n, n)
        row, direct = output_map[0][0], output_map[1][0]
        out_l = row @ left  # (2n,)
        rho = np.array([right @ lin.b_k, right @ lin.b_c, right @ lin.b_m])  # (3, 2n)
        cy = out_l[None] * rho
        ca = left[index][None] * rho[:, None, :]  # (3, r, 2n)
        cg = out_l[None, :] * right[:, index].T  # (r, 2n)
        cb = left[index][:, None, :] * right[:, index].T[None, :, :]  # (r, r, 2n)
        return lam, cy, ca, cg, cb, direct

    def check(self, omega: np.ndarray, y0: np.ndarray, rtol: float = 1e-8) -> None:
        """Mark the configurations whose modal ``y0`` differs from the solved one.

        Args:
            omega: A grid [rad/s].
            y0: The solved reference outputs on it, ``(cfg, F)``.
            rtol: Largest relative difference accepted.
        """
        for i in range(self.lam.shape[0]):
            got = self.at_rows(np.full(omega.size, i))(1j * omega)[0]
            err = np.max(np.abs(got - y0[i]))
            self.good[i] = bool(err <= rtol * np.max(np.abs(y0[i])))

    def at_rows(self, rows: np.ndarray):
        """A function of ``s`` (one per entry of ``rows``) -> ``(y0, G, A, B)``, shapes
        ``(P,)``, ``(P, r)``, ``(P, r)``, ``(P, r, r)``.

        Args:
            rows: Configuration indices.
        """
        lam, coef, direct, r = self.lam[rows], self.coef[rows], self.direct[rows], self.rank

        def fn(s: np.ndarray):
            d = 1.0 / (s[:, None] - lam)  # (P, 2n)
            v = (d[:, None, :] @ coef)[:, 0, :]
            s2 = s * s
            y0 = v[:, 0] + s * v[:, 1] + s2 * v[:, 2] + direct
            a = v[:, 3 : 3 + r] + s[:, None] * v[:, 3 + r : 3 + 2 * r]
            a += s2[:, None] * v[:, 3 + 2 * r : 3 + 3 * r]
            g = v[:, 3 + 3 * r : 3 + 4 * r]
            b = v[:, 3 + 4 * r :].reshape(-1, r, r)
            return y0, g, a, b

        return fn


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
                _solve_reference(lin, omega, self.index, rows[0], direct[0])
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
        self._maps = maps
        self._modal = ModalResponses(self.linear, self.index, maps)
        if "peak" in self.omega:  # the grid the peaks are refined from
            self._modal.check(self.omega["peak"], self._y0["peak"])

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
        z = _small_solve(lhs, dk * kb_a + jwc * cb_a)
        return self._y0[grid] - np.sum(g * z, axis=0)

    def at_rows(self, rows: np.ndarray, stiffness: float, damping: float):
        """A function of one frequency per entry of ``rows`` [Hz]: the output of those
        configurations there for the isolator ``(k, c)``, from the reference poles (exact at
        any frequency; the configurations whose modal form fails its check by direct solves).

        Args:
            rows: Configuration indices.
            stiffness: Isolator stiffness [N/m].
            damping: Isolator damping [N s/m].
        """
        rows = np.asarray(rows, dtype=int)
        dk, dc = stiffness - self.k_ref, damping - self.c_ref
        modal = self._modal.at_rows(rows)
        bad = ~self._modal.good[rows]

        def fn(frequency_hz: np.ndarray) -> np.ndarray:
            s = 2j * np.pi * np.asarray(frequency_hz, dtype=float)
            y0, g, a, b = modal(s)
            delta = dk * self.K_b + s[:, None, None] * (dc * self.C_b)  # (P, r, r)
            if self.rank == 1:
                kappa = delta[:, 0, 0]
                y = y0 - g[:, 0] * (kappa * a[:, 0] / (1.0 + kappa * b[:, 0, 0]))
            else:
                lhs = np.eye(self.rank) + delta @ b
                z = np.linalg.solve(lhs, (delta @ a[..., None]))[..., 0]
                y = y0 - np.einsum("pr,pr->p", g, z)
            if bad.any():
                y[bad] = self._direct(rows[bad], frequency_hz[bad], stiffness, damping)
            return y

        return fn

    def _direct(self, rows, frequency_hz, stiffness: float, damping: float) -> np.ndarray:
        """The output by direct solves of the full model (the fallback of :meth:`at_rows`)."""
        out = np.empty(len(rows), dtype=complex)
        for j, (i, f) in enumerate(zip(rows, frequency_hz)):
            lin = self.linear_model(int(i), stiffness, damping)
            w = 2.0 * np.pi * float(f)
            dyn = lin.K + 1j * w * lin.C - w * w * lin.M
            x = np.linalg.solve(dyn, lin.b_k + 1j * w * lin.b_c - w * w * lin.b_m)
            rows_, direct = self._maps[int(i)]
            out[j] = rows_[0] @ x + direct[0]
        return out

    def peaks(self, stiffness: float, damping: float, grid: str = "peak") -> PeakSet:
        """True peak ``|output / ground|`` per configuration (grid maximum refined).

        Args:
            stiffness: Isolator stiffness [N/m].
            damping: Isolator damping [N s/m].
            grid: The grid spanning the band.
        """
        mag = np.abs(self.response(stiffness, damping, grid))
        freq = self.omega[grid] / (2.0 * np.pi)
        return refine_peaks(lambda rows: self.at_rows(rows, stiffness, damping), freq, mag)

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
        return dataclasses.replace(lin, K=k, C=c, K_spring=ks)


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
        z = _small_solve(lhs, rhs)  # (r, J, cfg, F)
        y = self._y0.copy()
        for i in range(self.rank):
            y -= self._g[:, i][:, None] * z[i][None]
        return y
