"""Whittle maximum-likelihood refinement of output-only modes (after SSI).

The record's periodogram matrix ``I_k = Y_k Y_k^H`` (the FFT of the whole record, no window)
is averaged over blocks of ``b_j`` adjacent lines (``S_hat_j``, about a complex Wishart of
``b_j`` degrees of freedom around the true spectrum; a block spans ``resolution`` times the
larger of the nearest mode's half-power half-width ``zeta f`` and the distance to it, so
that the peaks are resolved and the tails are not over-sampled), and the Whittle
log-likelihood

    ``l = -sum_j b_j [ln det S_j + tr(S_j^-1 S_hat_j)]``

is maximised over the parametric output spectrum ``S(w) = H(w) Q H(w)^H``. The columns of
``H``: each mode's ``psi s / (jw - lambda)`` (pole ``lambda = omega (-zeta + j sqrt(1 -
zeta^2))``, complex shape ``psi`` with its largest entry 1, ``s`` the starting ``zeta
omega``), the conjugate poles' ``psi^* s / (jw - lambda^*)`` and the modes outside the fit
(at their starting values, centred over the fitted lines), and ``I`` (the direct term of
accelerations, the sensor noise, whatever else is constant). ``Q`` is a constant Hermitian
matrix: the joint covariance of the modal forces and the residual (``S`` must be positive
definite at every line, ``Q`` itself need not be). With these columns and a white modal
force this is the exact spectrum of displacements, velocities or accelerations of a linear
system; no shape, force spectrum, noise level or output quantity is assumed. Each block
mean is corrected for the spectrum's curvature across its lines (from the starting modes),
which otherwise reads a peak's convex tails as a wider peak. By default all the modes are
fitted together over the band, or over the wider ``window_hz`` with the ``nuisance`` modes
outside the band fitted too (one ``Q``, like the white input of SSI's stochastic state
space); ``join`` fits groups of close modes in sub-bands instead (a force spectrum need then
be flat only across each sub-band).

The maximisation is Fisher scoring with a Levenberg damping, started from the SSI modes:
every ``dS`` is a rank-2 form (``x y^H + y x^H``), so the gradient and the information
``F_pq = sum_j b_j Re tr(S^-1 dS_p S^-1 dS_q)`` are formed from ``H^H S^-1 H`` and a few
whitened vectors, never from the ``dS``. The standard deviations of the inverse
information (every nuisance parameter estimated too) are returned as well.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from platvib.model.damping import pole

__all__ = ["Refined", "refine_modes"]


@dataclass(frozen=True)
class Refined:
    """One mode after the refinement (``ok`` False: the start is returned, std nan).

    Attributes:
        frequency_hz: ``|lambda| / 2 pi`` [Hz].
        damping_ratio: ``-Re lambda / |lambda|`` [-].
        frequency_std_hz: From the inverse Fisher information [Hz].
        damping_ratio_std: From the inverse Fisher information [-].
        shape: Complex shape, largest entry 1 (n_out,).
        ok: Whether the fit converged, within two damping ratios of the starting frequency
            and a factor of three of the starting damping ratio.
    """

    frequency_hz: float
    damping_ratio: float
    frequency_std_hz: float
    damping_ratio_std: float
    shape: np.ndarray
    ok: bool


def refine_modes(
    y: np.ndarray,
    fs: float,
    band_hz,
    frequency_hz,
    damping_ratio,
    shapes,
    *,
    join: float = np.inf,
    width: float = 20.0,
    reach: float = 0.5,
    resolution: float = 0.2,
    max_columns: int = 24,
    max_iter: int = 50,
    window_hz=None,
    nuisance=None,
    curvature: bool = True,
) -> list[Refined]:
    """Whittle ML estimates of the modes of the output-only record ``y``.

    Args:
        y: Outputs (n_out, n), zero mean.
        fs: Sample rate [Hz].
        band_hz: ``(lo, hi)`` [Hz]: no sub-band reaches outside it.
        frequency_hz: Starting natural frequencies [Hz] (n_modes,).
        damping_ratio: Starting damping ratios [-] (n_modes,).
        shapes: Starting complex shapes (n_modes, n_out).
        join: Modes closer than ``join`` times the sum of their half-widths are fitted
            together (the default: all in one fit over the band, one ``Q``).
        width: Half-width of a group's sub-band beyond its outer modes in half-power
            half-widths ``zeta f``...
        reach: ... but at most this fraction of the way to the next mode outside the group
            (whose columns, with its starting pole and shape, are in the model).
        resolution: An averaged line spans this fraction of the larger of the nearest
            mode's half-width and the distance to it.
        max_columns: A fit of more columns (two per mode, plus the channels) falls back to
            groups of modes closer than 4 sums of half-widths.
        max_iter: Fisher-scoring iterations per group (five forces: 5-15; one force, whose
            scoring converges linearly: 8-15, one 600 s record at 1 kHz 49).
        window_hz: ``(lo, hi)`` [Hz] of the lines fitted (default ``band_hz``): the first
            group's fit starts at ``lo``, the last one's ends at ``hi``.
        nuisance: ``(frequency_hz, damping_ratio, shapes)`` of modes in the window but
            outside the band: fitted with the others (their columns, poles and shapes
            free), not returned.
        curvature: Remove from each block mean the part the spectrum's curvature across
            the block's lines adds to it (``S'' var(w) / 2``, from the starting modes), so
            that the block is compared with the spectrum at its mean frequency.
    """
    y = np.atleast_2d(np.asarray(y, float))
    n = y.shape[1]
    f0, z0 = np.asarray(frequency_hz, float), np.asarray(damping_ratio, float)
    sh0 = np.atleast_2d(np.asarray(shapes, complex))
    n_rep = f0.size
    if nuisance is not None and len(nuisance[0]):
        f0, z0, sh0 = _with_nuisance(f0, z0, sh0, nuisance)
    lo_w, hi_w = band_hz if window_hz is None else window_hz
    df = fs / n
    Y = np.fft.rfft(y, axis=1) / np.sqrt(n * fs)
    freq = np.arange(Y.shape[1]) * df
    half = np.maximum(z0 * f0, 2 * df)
    groups = _groups(f0, half, min(join, 4.0) if 2 * f0.size + y.shape[0] > max_columns else join)
    out: list[Refined | None] = [None] * f0.size
    for k, g in enumerate(groups):
        clip = (max(lo_w, df), min(hi_w, fs / 2 - df))
        a, b = _sub_band(k, groups, f0, half, width, reach, window_hz is not None, clip)
        lines = np.flatnonzero((freq >= a) & (freq <= b))
        w, S_hat, cnt, var = _averaged(freq[lines], Y[:, lines], f0[g], half[g], resolution)
        if w.size < 8 * len(g):
            for m in g:
                out[m] = Refined(f0[m], z0[m], np.nan, np.nan, sh0[m], False)
            continue
        rest = [m for m in range(f0.size) if m not in g]
        others = (f0[rest], z0[rest], sh0[rest])
        res = _fit_group(
            w, S_hat, cnt, f0[g], z0[g], sh0[g], max_iter, others, var if curvature else None
        )
        for i, m in enumerate(g):
            out[m] = res[i]
    return out[:n_rep]  # type: ignore[return-value]


def _with_nuisance(f0, z0, sh0, nuisance):
    """The starting modes with the nuisance modes ``(frequency_hz, damping_ratio, shapes)``
    after them."""
    return (
        np.r_[f0, np.asarray(nuisance[0], float)],
        np.r_[z0, np.asarray(nuisance[1], float)],
        np.vstack([sh0, np.atleast_2d(np.asarray(nuisance[2], complex))]),
    )


def _sub_band(k: int, groups, f0, half, width: float, reach: float, windowed: bool, clip):
    """The lines ``(a, b)`` [Hz] group ``k`` is fitted over: ``width`` half-widths beyond its
    outer modes, at most ``reach`` of the way to the next group, within ``clip`` (the window
    and Nyquist); with a window (``windowed``) the first group starts at its low edge and
    the last one ends at its top."""
    first, last = groups[k][0], groups[k][-1]
    a = f0[first] - width * half[first] if not windowed or k > 0 else -np.inf
    b = f0[last] + width * half[last]
    if windowed and k == len(groups) - 1:
        b = np.inf
    if k > 0:
        a = max(a, f0[first] - reach * (f0[first] - f0[groups[k - 1][-1]]))
    if k < len(groups) - 1:
        b = min(b, f0[last] + reach * (f0[groups[k + 1][0]] - f0[last]))
    return max(a, clip[0]), min(b, clip[1])


def _groups(f0, half, join) -> list[list[int]]:
    """Indices of the modes fitted together, ascending in frequency."""
    groups: list[list[int]] = []
    for m in np.argsort(f0):
        if groups and f0[m] - f0[groups[-1][-1]] < join * (half[m] + half[groups[-1][-1]]):
            groups[-1].append(int(m))
        else:
            groups.append([int(m)])
    return groups


def _averaged(fl, Yg, f0, half, resolution):
    """Block means of the periodogram ``Y Y^H`` of the lines ``fl``: each block spans
    ``resolution`` times the larger of the nearest mode's half-width and the distance to it.

    Returns:
        The blocks' mean angular frequencies [rad/s], their spectral matrices
        (n_b, n_out, n_out), their line counts (the Wishart degrees of freedom) and the
        variances of their lines' angular frequencies [rad^2/s^2].
    """
    if fl.size < 2:
        z = np.zeros(0)
        return z, np.zeros((0,) + Yg.shape[:1] * 2, complex), z, z
    df = fl[1] - fl[0]
    dist = np.abs(fl[:, None] - f0[None, :])
    near = np.argmin(dist, axis=1)
    step = resolution * np.maximum(half[near], dist[np.arange(fl.size), near])
    # at least two lines per channel: the likelihood of a rank-deficient block is unbounded
    step = np.maximum(step, 2 * Yg.shape[0] * df)
    block = np.floor(np.cumsum(df / step)).astype(int)
    block -= block[0]
    nb = block[-1] + 1
    cnt = np.bincount(block, minlength=nb).astype(float)
    I = np.einsum("aj,cj->jac", Yg, Yg.conj())
    S_hat = np.zeros((nb,) + I.shape[1:], complex)
    np.add.at(S_hat, block, I)
    S_hat /= cnt[:, None, None]
    w = 2 * np.pi * np.bincount(block, weights=fl, minlength=nb) / cnt
    w2 = (2 * np.pi) ** 2 * np.bincount(block, weights=fl**2, minlength=nb) / cnt
    return w, S_hat, cnt, np.maximum(w2 - w**2, 0.0)


class _Model:
    """The parameter vector of one group and the spectrum with its derivatives.

    Columns of ``H``: the modes ``psi_m s_m / (jw - lambda_m)`` (``s_m`` the starting
    ``zeta omega``, so that a column peaks near 1), the ``fixed`` columns (the other modes),
    and the residual ``I``.
    """

    def __init__(self, w, no, g, refs, scale, fixed=None):
        self.w, self.no, self.g, self.refs = w, no, g, refs
        self.scale = np.asarray(scale)
        self.fixed = np.zeros((w.size, no, 0), complex) if fixed is None else fixed
        self.nc = g + self.fixed.shape[2]
        self.n = self.nc + no
        self.free = [np.flatnonzero(np.arange(no) != r) for r in refs]
        self.tri = np.tril_indices(self.n, -1)
        self.n_mode = g * (2 + 2 * (no - 1))
        self.P = self.n_mode + self.n + 2 * self.tri[0].size

    def unpack(self, th):
        g, no = self.g, self.no
        k = 0
        lnw, lnz, psi = np.empty(g), np.empty(g), np.zeros((g, no), complex)
        for m in range(g):
            lnw[m], lnz[m] = th[k], th[k + 1]
            k += 2
            psi[m, self.refs[m]] = 1.0
            nf = no - 1
            psi[m, self.free[m]] = th[k : k + nf] + 1j * th[k + nf : k + 2 * nf]
            k += 2 * nf
        Q = np.diag(th[k : k + self.n]).astype(complex)
        k += self.n
        nt = self.tri[0].size
        Q[self.tri] = th[k : k + nt] + 1j * th[k + nt : k + 2 * nt]
        Q = Q + np.tril(Q, -1).conj().T
        return lnw, lnz, psi, Q

    def pack(self, lnw, lnz, psi, Q):
        parts = []
        for m in range(self.g):
            v = psi[m, self.free[m]]
            parts += [[lnw[m], lnz[m]], v.real, v.imag]
        d = np.diag(Q).real
        lt = Q[self.tri]
        parts += [d, lt.real, lt.imag]
        return np.concatenate([np.ravel(p) for p in parts])

    def columns(self, lnw, lnz, psi):
        om, z = np.exp(lnw), np.exp(lnz)
        lam = pole(om, z)
        jw = 1j * self.w[:, None]
        r = self.scale / (jw - lam[None, :])  # (nb, g)
        H = np.zeros((self.w.size, self.no, self.n), complex)
        g, no, nc = self.g, self.no, self.nc
        H[:, :, :g] = r[:, None, :] * psi.T[None]
        H[:, :, g:nc] = self.fixed
        H[:, :, nc:] = np.eye(no)
        return H, lam, r, om, z

    def spectrum(self, th):
        lnw, lnz, psi, Q = self.unpack(th)
        H = self.columns(lnw, lnz, psi)[0]
        return H @ Q @ H.conj().transpose(0, 2, 1)

    def score_information(self, th, S_hat, b):
        """Log-likelihood, its gradient and the Fisher information, from the rank-2 form
        of every ``dS`` (``x y^H + y x^H``): no ``dS`` is formed.

        A mode parameter moves its column by ``u`` (``x = u``, ``y = beta = H Q e_m``), an
        entry of ``Q`` gives ``x = alpha h_i``, ``y = h_k``; ``tr(S^-1 dS_p S^-1 dS_q) = 2 Re
        [(y_p^H S^-1 x_q)(y_q^H S^-1 x_p) + (y_p^H S^-1 y_q)(x_q^H S^-1 x_p)]``, and with
        ``M = H^H S^-1 H`` the block of ``Q`` is a product of the ``M`` entries.
        """
        lnw, lnz, psi, Q = self.unpack(th)
        H, lam, r, om, z = self.columns(lnw, lnz, psi)
        nb, no, g, n = self.w.size, self.no, self.g, self.n
        S = H @ Q @ H.conj().transpose(0, 2, 1)
        C = np.linalg.cholesky(S)
        Ci = np.linalg.inv(C)
        Si = Ci.conj().transpose(0, 2, 1) @ Ci
        logdet = 2 * np.log(np.diagonal(C, axis1=1, axis2=2).real).sum(axis=1)
        ll = float(-(b * (logdet + np.einsum("jab,jba->j", Si, S_hat).real)).sum())
        G = (Si - Si @ S_hat @ Si) * b[:, None, None]
        # mode parameters: u (nb, no, Pm) and the column each moves
        us, cols = [], []
        for m in range(g):
            dlam = (lam[m], om[m] * z[m] * (-1 - 1j * z[m] / np.sqrt(1 - z[m] ** 2)))
            for d in dlam:
                us.append((r[:, m] ** 2 / self.scale[m] * d)[:, None] * psi[m][None])
                cols.append(m)
            for c in (1.0, 1j):
                for i in self.free[m]:
                    u = np.zeros((nb, no), complex)
                    u[:, i] = c * r[:, m]
                    us.append(u)
                    cols.append(m)
        U = np.stack(us, axis=2)  # (nb, no, Pm)
        beta = (H @ Q)[:, :, cols]  # (nb, no, Pm)
        Pm = U.shape[2]
        # entries of Q: (i, k, alpha)
        ii = np.r_[np.arange(n), self.tri[0], self.tri[0]]
        kk = np.r_[np.arange(n), self.tri[1], self.tri[1]]
        al = np.r_[np.full(n, 0.5), np.ones(self.tri[0].size), np.full(self.tri[0].size, 1j)]
        grad = np.empty(self.P)
        grad[:Pm] = -2 * (beta.conj() * (G @ U)).sum(axis=(0, 1)).real
        N = (H.conj().transpose(0, 2, 1) @ (G @ H)).sum(axis=0)
        grad[Pm:] = -2 * (al * N[kk, ii]).real
        K = Ci @ H  # whitened columns
        Ut, Bt = Ci @ U, Ci @ beta
        Bc = Bt.conj().transpose(0, 2, 1)
        X = Bc @ Ut  # beta_p^H S^-1 u_q
        Y = (Bc * b[:, None, None]) @ Bt
        Z = Ut.conj().transpose(0, 2, 1) @ Ut
        F = np.empty((self.P, self.P))
        F[:Pm, :Pm] = (
            2
            * (
                (X * b[:, None, None] * X.transpose(0, 2, 1)).sum(axis=0)
                + (Y * Z.transpose(0, 2, 1)).sum(axis=0)
            ).real
        )
        M = K.conj().transpose(0, 2, 1) @ K  # (nb, n, n)
        Mf = M.reshape(nb, n * n)
        T = (Mf.T * b) @ Mf  # T[(a, c), (d, e)] = sum b M_ac M_de
        T = T.reshape(n, n, n, n)
        F[Pm:, Pm:] = (
            2
            * (
                np.outer(al, al) * T[kk[:, None], ii[None, :], kk[None, :], ii[:, None]]
                + np.outer(al, al.conj()) * T[kk[:, None], kk[None, :], ii[None, :], ii[:, None]]
            ).real
        )
        Bh = Bt.conj().transpose(0, 2, 1) @ K  # (nb, Pm, n): beta_p^H S^-1 h_i
        Hu = K.conj().transpose(0, 2, 1) @ Ut  # (nb, n, Pm): h_k^H S^-1 u_p
        E = (Bh * b[:, None, None]).transpose(1, 2, 0) @ Hu.transpose(2, 0, 1)  # (Pm, n, n)
        F[:Pm, Pm:] = 2 * (al[None] * E[:, ii, kk] + al.conj()[None] * E[:, kk, ii]).real
        F[Pm:, :Pm] = F[:Pm, Pm:].T
        return ll, grad, F


def _init_q(model, th_modes_only, S_hat, b, gls=10):
    """Least-squares ``Q`` for the starting modes (each line's equations scaled by its
    trace), made positive definite."""
    lnw, lnz, psi, _ = th_modes_only
    H, *_ = model.columns(lnw, lnz, psi)
    nb, no, n = H.shape
    w2 = 1.0 / np.einsum("jaa->j", S_hat).real ** 2
    # the normal equations sum w2 P Q P = sum w2 H^H S_hat H, P = H^H H
    P = H.conj().transpose(0, 2, 1) @ H
    Pf = P.reshape(nb, n * n)
    A = ((Pf.T * w2) @ Pf).reshape(n, n, n, n).transpose(0, 3, 1, 2).reshape(n * n, n * n)
    rhs = ((H.conj().transpose(0, 2, 1) @ S_hat @ H) * w2[:, None, None]).sum(axis=0)
    q = np.linalg.lstsq(A, rhs.reshape(-1), rcond=1e-12)[0].reshape(n, n)
    q = (q + q.conj().T) / 2
    # S = H Q H^H need only be positive definite where it is evaluated: the residual's
    # block is raised until it is
    add = np.zeros((n, n))
    add[n - no :, n - no :] = np.eye(no) * 1e-3 * np.abs(np.diag(q)).max()
    for _ in range(60):
        if np.all(np.linalg.eigvalsh(H @ q @ H.conj().transpose(0, 2, 1)) > 0):
            break
        q = q + add
        add *= 2
    return _gls_q(H, q, S_hat, b, gls)


def _gls_q(H, q, S_hat, b, n_iter):
    """``n_iter`` scoring steps of ``Q`` alone for the fixed columns ``H`` (the Wishart
    likelihood of a covariance linear in ``Q``: each step is the generalised least squares
    ``sum_j b_j P_j Q P_j = sum_j b_j H_j^H S_j^-1 S_hat_j S_j^-1 H_j``, ``P_j = H_j^H
    S_j^-1 H_j``, ``S_j`` that of the previous ``Q``), each kept only if it raises the
    likelihood. The trace-weighted start is far from the optimum where the spectrum spans
    decades over the lines (a window reaching below the band): without these steps the full
    scoring spent 25 of its iterations on ``Q``."""
    nb, no, n = H.shape
    Hh = H.conj().transpose(0, 2, 1)
    S = H @ q @ Hh
    try:
        ll = _ll(S, S_hat, b)
    except np.linalg.LinAlgError:
        return q
    for _ in range(n_iter):
        Si = np.linalg.inv(S)
        P = Hh @ Si @ H
        Pf = P.reshape(nb, n * n)
        A = ((Pf.T * b) @ Pf).reshape(n, n, n, n).transpose(0, 3, 1, 2).reshape(n * n, n * n)
        rhs = ((Hh @ Si @ S_hat @ Si @ H) * b[:, None, None]).sum(axis=0).reshape(-1)
        # the conjugate and the far modes' columns are smooth over the lines, nearly
        # dependent with the residual's: a least-norm step, halved until S stays positive
        # definite and the likelihood rises
        dq = np.linalg.lstsq(A, rhs - A @ q.reshape(-1), rcond=1e-10)[0].reshape(n, n)
        dq = (dq + dq.conj().T) / 2
        for _ in range(6):
            try:
                ll_new = _ll(H @ (q + dq) @ Hh, S_hat, b)
            except np.linalg.LinAlgError:
                ll_new = -np.inf
            if ll_new > ll:
                break
            dq /= 2
        else:
            break
        gain, ll, q = ll_new - ll, ll_new, q + dq
        S = H @ q @ Hh
        if gain < 1e-3:
            break
    return q


def _fit_group(w, S_hat, b, f0, z0, sh0, max_iter, others=None, var=None):
    no, g = S_hat.shape[1], len(f0)
    refs = [int(np.argmax(np.abs(s))) for s in sh0]
    # the other modes, and the group's own conjugate poles, at their starting values
    fo, zo, so = np.r_[others[0], f0], np.r_[others[1], z0], np.vstack([others[2], sh0])
    conj = np.r_[np.zeros(len(others[0]), bool), np.ones(g, bool)]
    lam = pole(2 * np.pi * fo, zo)
    lam = np.where(conj, lam.conj(), lam)
    so = np.where(conj[:, None], np.conj(so), so)
    scale = 2 * np.pi * fo * zo
    r = scale / (1j * w[:, None] - lam[None, :])
    # the constant part is the residual's already: the columns are centred (the same
    # model, H times a constant invertible matrix) and scaled to unit rms
    centre = r.mean(axis=0)
    rms = np.sqrt(np.mean(np.abs(r - centre) ** 2, axis=0))

    def model_at(wv):
        rv = (scale / (1j * wv[:, None] - lam[None, :]) - centre) / rms
        fixed = rv[:, None, :] * np.asarray(so).T[None] if len(fo) else None
        return _Model(wv, no, g, refs, 2 * np.pi * f0 * z0, fixed)

    model = model_at(w)
    psi = np.array([s / s[r] for s, r in zip(sh0, refs)])
    lnw, lnz = np.log(2 * np.pi * f0), np.log(z0)
    L = _init_q(model, (lnw, lnz, psi, None), S_hat, b, gls=0 if var is not None else 10)
    th = model.pack(lnw, lnz, psi, L)
    if var is not None and np.any(var > 0):
        # E[block mean] = S(w) + S''(w) var / 2 = (S(w + d) + S(w - d)) / 2, d^2 = var
        d = np.sqrt(var)
        bend = (model_at(w + d).spectrum(th) + model_at(w - d).spectrum(th)) / 2
        S_hat = S_hat - (bend - model.spectrum(th))
        L = _init_q(model, (lnw, lnz, psi, None), S_hat, b)
        th = model.pack(lnw, lnz, psi, L)
    start = _Start(f0, z0, sh0)
    try:
        th, F, converged = _scoring(model, th, S_hat, b, max_iter)
    except np.linalg.LinAlgError:
        return start.kept()
    lnw, lnz, psi, _ = model.unpack(th)
    # the parameters' scales differ by many decades: invert the correlation form
    d = 1.0 / np.sqrt(np.maximum(np.diag(F), 1e-300))
    cov = d[:, None] * np.linalg.pinv(d[:, None] * F * d[None], rcond=1e-12, hermitian=True) * d
    f, z = np.exp(lnw) / (2 * np.pi), np.exp(lnz)
    out = []
    for m in range(g):
        k = m * (2 + 2 * (no - 1))
        sf = f[m] * np.sqrt(max(cov[k, k], 0.0))
        sz = z[m] * np.sqrt(max(cov[k + 1, k + 1], 0.0))
        near = converged and abs(f[m] / f0[m] - 1) < 2 * z0[m] and 0.3 < z[m] / z0[m] < 3
        if not (near and np.isfinite(sf) and np.isfinite(sz)):
            out.append(start.kept()[m])
            continue
        s = psi[m] / psi[m][np.argmax(np.abs(psi[m]))]
        out.append(Refined(float(f[m]), float(z[m]), float(sf), float(sz), s, True))
    return out


@dataclass
class _Start:
    f0: np.ndarray
    z0: np.ndarray
    sh0: np.ndarray

    def kept(self):
        return [
            Refined(float(f), float(z), np.nan, np.nan, s, False)
            for f, z, s in zip(self.f0, self.z0, self.sh0)
        ]


def _scoring(model, th, S_hat, b, max_iter):
    """Fisher scoring with a Levenberg damping; the optimum and its information.

    Converged: the predicted gain under 0.05, or the last gain under 1e-3, or the poles
    settled. With one force (a rank-one modal force covariance) the scoring converges
    linearly, the gains falling by a ratio ``rho`` of about 0.96 an iteration along
    directions of ``Q`` alone (speed record: 45 iterations to a predicted gain of 0.05,
    the 9 Hz frequency moving 1e-6 Hz an iteration); the poles are settled when their last
    step over ``1 - rho`` (the step and what is left of a geometric series after it, ``rho``
    the larger of the last two ratios of the gains) is under a tenth of their standard
    deviations.
    """
    mu = 1e-3
    ll, grad, F = model.score_information(th, S_hat, b)
    per = 2 + 2 * (model.no - 1)
    idx = np.ravel([[m * per, m * per + 1] for m in range(model.g)])
    unit = np.zeros((model.P, idx.size))
    unit[idx, np.arange(idx.size)] = 1.0
    last: list[float] = []
    for _ in range(max_iter):
        d = np.maximum(np.diag(F), 1e-9 * np.diag(F).max())
        while True:
            sol = np.linalg.solve(F + mu * np.diag(d), np.column_stack([grad, unit]))
            step = sol[:, 0]
            sd = np.sqrt(np.abs(np.diag(sol[idx, 1:])))
            # the step's predicted gain: under 0.05, the optimum is within about a third of
            # a standard deviation in the information's metric
            small = grad @ step < 0.05
            # at most 0.5 in a log frequency or damping ratio or a shape's entry
            step *= min(1.0, 0.5 / max(np.abs(step[: model.n_mode]).max(), 1e-300))
            try:
                ll_new = _ll(model.spectrum(th + step), S_hat, b)
            except np.linalg.LinAlgError:
                ll_new = -np.inf
            if ll_new >= ll:
                break
            mu *= 10
            if mu > 1e8:
                return th, F, False
        th = th + step
        mu = max(mu / 10, 1e-6)
        gain = ll_new - ll
        ratios = np.divide([gain, last[0]], np.maximum(last, 1e-300)) if len(last) > 1 else [1.0]
        rho = min(max(*ratios, 0.0), 0.999)
        # the step itself and what is left after it, both at the slower of the last ratios
        settled = np.max(np.abs(step[idx]) / sd) / (1 - rho) < 0.1
        last = [gain] + last[:1]
        ll, grad, F = model.score_information(th, S_hat, b)
        if gain < 1e-3 or small or settled:
            return th, F, True
    return th, F, False


def _ll(S, S_hat, b):
    """The log-likelihood; ``LinAlgError`` where ``S`` is not positive definite (a
    determinant's sign would miss an even number of negative eigenvalues)."""
    C = np.linalg.cholesky(S)
    logdet = 2 * np.log(np.diagonal(C, axis1=1, axis2=2).real).sum(axis=1)
    X = np.linalg.solve(C, S_hat)  # C^-1 S_hat; tr(S^-1 S_hat) = tr(C^-H C^-1 S_hat)
    tr = np.einsum("jab,jba->j", np.linalg.inv(C).conj().transpose(0, 2, 1), X).real
    return float(-(b * (logdet + tr)).sum())
