"""Modal parameters of measured records: the methods, their registry and the common result.

``METHODS`` maps a method name to its function ``f(inputs, outputs, fs, band_hz, **options)
-> ModalResult`` (``inputs`` is None for output-only methods); :func:`analyse` picks
``plscf`` when there are inputs and ``ssi-cov`` when there are none (``auto``).

Each method fits every model order of a stabilisation diagram, clusters the stable poles
into modes (:mod:`platvib.apps.modal.stabilise`) and estimates each mode as the median,
over the highest ``n_top`` orders, of the pole nearest the cluster. The uncertainty is a
delete-one-group jackknife of that same estimate: the data are cut into ``n_groups``
contiguous groups (of Welch windows for pLSCF, of time blocks for SSI-cov), the estimate is
repeated with each group left out, and ``var = (G - 1) / G sum (theta_g - mean)^2``. A mode
the jackknife loses in a group gets the spread of its whole cluster instead (wider), and a
warning.

Output only, ``refine`` (on by default with SSI-cov, off with SSI-data) then refines SSI's
modes by Whittle maximum
likelihood (:mod:`platvib.apps.modal.whittle`: one fit of the output spectral matrix from a
tenth of the band's low edge to its top, the band's modes, SSI's stable modes outside the
band as fitted nuisance modes, conjugate poles, a constant residual and a constant modal
force covariance); the standard deviations stay the jackknife's of SSI, since the fit's own
Fisher sigma was too small (60 records of scripts/bench_modal.py: 1 of 300 frequencies and
3 of 300 damping ratios outside 3 of them). On those records (600 s, five forces) it
brought the rms frequency error from 1.03-2.01 to 0.96-1.15 times the Cramer-Rao bound (9
Hz: 1.24 -> 1.05) and the rms damping error from 1.27-2.11 to 1.00-1.31 times it; the worst
frequency error from 0.419 to 0.308 %, but not the worst damping error (11.7 -> 11.8 %),
and from SSI-data's starts one of 300 refined frequencies falls outside 3 of SSI-data's
jackknife sigmas: so it is on by default with SSI-cov (every rms figure, the worst frequency
error and the records over either target improve, the coverage from SSI-cov's starts is
kept; the worst damping error is the records' own) and off with SSI-data
(docs/guide/modal.md). The speed record (120
s, 6 channels at 1 kHz, one force) is refined in 1.5 s of CPU with SSI-cov.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from platvib.apps.modal import frf as frf_mod
from platvib.apps.modal.lsfd import lsfd, normalise_shape, residue_shape, synthesise
from platvib.apps.modal.plscf import frf_weights, normal_blocks, plscf_order
from platvib.apps.modal.ssi import (
    block_covariances,
    choose_lags,
    decimate,
    hankel_grams,
    ssi_cov_orders,
    ssi_data_orders,
)
from platvib.apps.modal.stabilise import Diagram, cluster_modes, mac, mpc, stabilisation
from platvib.apps.modal.whittle import refine_modes
from platvib.errors import ArgumentError, DataError
from platvib.model.damping import pole

__all__ = ["METHODS", "ModalMode", "ModalResult", "analyse"]


@dataclass(frozen=True)
class ModalMode:
    """One identified mode.

    Attributes:
        frequency_hz: Undamped natural frequency ``|lambda| / 2 pi`` [Hz].
        damped_frequency_hz: ``Im lambda / 2 pi`` [Hz].
        damping_ratio: ``-Re lambda / |lambda|`` [-].
        frequency_std_hz: Standard deviation of ``frequency_hz`` [Hz].
        damping_ratio_std: Standard deviation of ``damping_ratio`` [-].
        shape: Complex shape at the output channels, largest entry 1 (n_out,).
        mpc: Modal phase collinearity of the shape [-].
        refined: Whether the estimate is the Whittle maximum-likelihood refinement of the
            method's own (output only, ``refine``).
    """

    frequency_hz: float
    damped_frequency_hz: float
    damping_ratio: float
    frequency_std_hz: float
    damping_ratio_std: float
    shape: np.ndarray
    mpc: float
    refined: bool = False


@dataclass(frozen=True, eq=False)
class ModalResult:
    """What a method found (``frf``/``synthesised`` only for input-output methods)."""

    method: str
    band_hz: tuple[float, float]
    modes: list[ModalMode]
    diagram: Diagram
    warnings: list[str] = field(default_factory=list)
    frf: frf_mod.FRF | None = None
    synthesised: np.ndarray | None = None  # (n_f, n_out, n_in) on frf.frequency_hz

    @property
    def refined(self) -> int:
        """How many of the modes are Whittle maximum-likelihood estimates (the others the
        method's own)."""
        return sum(m.refined for m in self.modes)


def _nearest(per_order, lam0: complex, shape0: np.ndarray, tol: float = 0.01):
    """Median (f, zeta) over orders of the pole nearest ``lam0`` (within ``tol``, MAC > 0.8)."""
    f0 = abs(lam0) / (2 * np.pi)
    fs, zs = [], []
    for _, lam, sh in per_order:
        if lam.size == 0:
            continue
        f = np.abs(lam) / (2 * np.pi)
        cand = np.flatnonzero((np.abs(f - f0) < tol * f0) & (lam.imag > 0) & (lam.real < 0))
        if cand.size == 0:
            continue
        j = cand[np.argmin(np.abs(lam[cand] - lam0))]
        if mac(sh[j], shape0) > 0.8:
            fs.append(f[j])
            zs.append(-lam[j].real / abs(lam[j]))
    if len(fs) < 2:
        return None
    return float(np.median(fs)), float(np.median(zs))


def _spread(per_order, lam0: complex, shape0: np.ndarray, tol: float = 0.01) -> np.ndarray:
    """Standard deviation over orders of the pole nearest ``lam0`` (frequency, damping)."""
    f0 = abs(lam0) / (2 * np.pi)
    vals = []
    for _, lam, sh in per_order:
        f = np.abs(lam) / (2 * np.pi)
        cand = np.flatnonzero((np.abs(f - f0) < tol * f0) & (lam.imag > 0) & (lam.real < 0))
        if cand.size:
            j = cand[np.argmin(np.abs(lam[cand] - lam0))]
            if mac(sh[j], shape0) > 0.8:
                vals.append((f[j], -lam[j].real / abs(lam[j])))
    return np.std(np.array(vals), axis=0) if len(vals) > 1 else np.zeros(2)


def _finalise(method, band, diagram, modes, top_full, jack, shapes, warnings, **extra):
    """Estimates and jackknife standard deviations of the clustered modes.

    No jackknife bias term ``(G - 1)(mean_g - full)``: with 40 SSI block rows it was needed
    (a 37 Hz frequency 3.7 sigma off under CVA), but at the half-period rows of
    :func:`~platvib.apps.modal.ssi.choose_lags` it is noise that only widens the sigmas.
    Measured on 30 records of the bench's truth (150 estimates each): SSI-cov UPC without
    it misses 3 sigma on 0 frequencies and 0 damping ratios, largest sigma 0.39 % of the
    frequency and 24 % of the damping ratio; with it also 0 and 0, but 0.47 % and 44 %
    (CVA: 0/0 misses, 0.46 % / 19 % without, 0.63 % / 62 % with).
    """
    out = []
    for k, mode in enumerate(modes):
        est = _nearest(top_full, mode.pole, mode.shape)
        members = mode.members
        fm, zm = diagram.frequency_hz[members], diagram.damping_ratio[members]
        f, z = est if est else (float(np.median(fm)), float(np.median(zm)))
        vals = [_nearest(g, mode.pole, mode.shape) for g in jack]
        if est is not None and all(v is not None for v in vals) and len(vals) >= 3:
            v = np.array(vals)
            G = len(vals)
            jk = np.sqrt((G - 1) / G * np.sum((v - v.mean(0)) ** 2, axis=0))
            # the spread over orders (the model's own part), then a t-factor so that 3 sigma
            # covers 99.7 % although the jackknife has only G - 1 degrees of freedom
            spread = _spread(top_full, mode.pole, mode.shape)
            t = stats.t.ppf(0.99865, G - 1) / 3
            sf, sz = (np.sqrt(jk**2 + spread**2) * t).tolist()
        else:
            sf, sz = float(np.std(fm)) or 0.01 * f, float(np.std(zm)) or 0.3 * z
            warnings.append(
                f"mode at {f:.4g} Hz is not found in every data group: its std is the "
                "spread of its stabilisation cluster (wider)"
            )
        out.append(_mode(f, z, sf, sz, shapes[k]))
    return ModalResult(method, band, out, diagram, warnings, **extra)


def _mode(
    f: float, z: float, sf: float, sz: float, shape: np.ndarray, refined: bool = False
) -> ModalMode:
    """A mode from its natural frequency [Hz], damping ratio, their standard deviations and
    its shape (normalised here; the damped frequency and the MPC follow from them)."""
    shape = normalise_shape(shape)
    return ModalMode(f, f * np.sqrt(1 - z**2), z, sf, sz, shape, mpc(shape), refined)


def _plscf(
    inputs,
    outputs,
    fs,
    band,
    *,
    nperseg=None,
    window="hann",
    overlap=0.5,
    **options,
):
    """pLSCF on the H1 FRFs of Welch windows (see :func:`plscf_spectra`)."""
    x = np.atleast_2d(inputs)
    y = np.atleast_2d(outputs)
    nperseg = int(nperseg or min(x.shape[1] // 6, max(512, int(round(30 * fs)))))
    if x.shape[1] < 2 * nperseg:
        raise DataError(f"record of {x.shape[1]} samples is shorter than two windows")
    f, X = frf_mod.window_spectra(x, fs, nperseg, window, overlap)
    _, Y = frf_mod.window_spectra(y, fs, nperseg, window, overlap)
    return plscf_spectra(f, X, Y, band, **options)


def plscf_spectra(
    f,
    X,
    Y,
    band,
    *,
    max_poles=80,
    n_top=10,
    n_groups=8,
    estimator="H1",
    pole_shift=0.0,
    method="plscf",
):
    """pLSCF from per-window (or per-hit) spectra: FRFs, diagram, clusters, LSFD, jackknife.

    Args:
        f: Frequencies [Hz] (n_f,).
        X: Input spectra (n_win, n_in, n_f).
        Y: Output spectra (n_win, n_out, n_f).
        band: ``(lo, hi)`` [Hz].
        max_poles: Poles of the highest order (divided among the inputs).
        n_top: Highest orders the estimate is the median over.
        n_groups: Jackknife groups of windows.
        estimator: ``H1``, ``H2`` or ``Hv`` (one input).
        pole_shift: Added to the real part of every fitted pole [1/s] (an exponential
            window's ``1 / tau``).
        method: The name reported.
    """
    ni = X.shape[1]
    Gxx, Gyx, Gyy = frf_mod._spectra_from_windows(X, Y)
    if ni > 1 and np.median(np.linalg.cond(Gxx[1:])) > 1e8:
        raise DataError("the inputs are linearly dependent (one force drives them all)")
    H, coh = frf_mod.frf_from_spectra(Gxx, Gyx, Gyy, estimator)
    frf = frf_mod.FRF(f, H, coh, estimator, X.shape[0], Gxx, Gyx, Gyy)
    sel = (f >= band[0]) & (f <= band[1]) & (f > 0)  # no DC line (the 1/w^2 residual)
    w = 2 * np.pi * f[sel]
    dt = 1.0 / (2 * band[1])
    # every other order for one reference (a pair of poles per order step of two)
    orders = list(range(max(2, 4 // ni), max(4, max_poles // ni) + 1, 2 if ni == 1 else 1))

    def fit(Hs, cs, n_avg, which):
        blocks = normal_blocks(w, Hs, frf_weights(Hs, cs, n_avg), dt, orders[-1])
        out = []
        for p in which:
            lam, sh = plscf_order(blocks, p, ni, dt)
            out.append((p, lam + pole_shift, sh))
        return out

    per = fit(H[sel], coh[sel], X.shape[0], orders)
    diagram, modes = cluster_modes(stabilisation(per, band))
    top = per[-n_top:]
    G = min(n_groups, X.shape[0])
    edges = np.linspace(0, X.shape[0], G + 1).astype(int)
    jack = []
    for g in range(G):
        keep = np.r_[0 : edges[g], edges[g + 1] : X.shape[0]]
        Gg = frf_mod._spectra_from_windows(X[keep][..., sel], Y[keep][..., sel])
        Hg, cg = frf_mod.frf_from_spectra(*Gg, estimator)
        jack.append(fit(Hg, cg, keep.size, [p for p, _, _ in top]))
    warnings = _coherence_warnings(frf, sel)
    synth = None
    shapes = [m.shape for m in modes]
    if modes:
        est = [_nearest(top, m.pole, m.shape) for m in modes]
        poles = np.array(
            [
                m.pole if e is None else complex(pole(2 * np.pi * e[0], e[1]))
                for m, e in zip(modes, est)
            ]
        )
        measured = poles - pole_shift  # the poles of the (windowed) FRFs themselves
        weight = frf_weights(H[sel], coh[sel], X.shape[0])
        res, resid = lsfd(w, H[sel], weight, measured)
        shapes = [residue_shape(r) for r in res]
        synth = synthesise(2 * np.pi * np.maximum(f, 1e-6), measured, res, resid)
    return _finalise(
        method, band, diagram, modes, top, jack, shapes, warnings, frf=frf, synthesised=synth
    )


def _hammer(inputs, outputs, fs, band, *, full_scale=None, exponential=None, **options):
    """pLSCF on hammer hits (one force): per-hit H1, force/exponential windows."""
    from platvib.apps.modal.hammer import hammer_spectra

    x = np.atleast_2d(inputs)
    if x.shape[0] != 1:
        raise ArgumentError(f"a hammer record has one force, given {x.shape[0]}")
    hs = hammer_spectra(x[0], outputs, fs, full_scale=full_scale, exponential=exponential)
    r = plscf_spectra(
        hs.frequency_hz, hs.X, hs.Y, band, pole_shift=hs.pole_shift, method="hammer", **options
    )
    notes = [f"hit at {t:.3g} s rejected: {why}" for t, why in hs.rejected]
    if np.isfinite(hs.tau_s):
        notes.append(
            f"exponential window tau {hs.tau_s:.3g} s applied (the response had not decayed); "
            "its damping 1/tau is removed from the poles"
        )
    return ModalResult(
        r.method, r.band_hz, r.modes, r.diagram, notes + r.warnings, r.frf, r.synthesised
    )


def _coherence_warnings(frf, sel) -> list[str]:
    out = []
    coh = np.median(frf.coherence[sel], axis=0)
    for o, c in enumerate(coh):
        if c < 0.6:
            out.append(
                f"output {o + 1}: median coherence {c:.2f} in the band (poor: noise, "
                "nonlinearity or unmeasured inputs); the modes from it are less certain"
            )
    return out


def _output_only_record(outputs, fs, band, max_order, n_groups, block_rows):
    """The outputs of an output-only analysis, centred and decimated to the band, their
    sample rate, channel count and block rows (SSI-cov and SSI-data alike).

    Raises:
        DataError: the record is too short for ``n_groups`` jackknife blocks of those rows.
    """
    y = np.atleast_2d(np.asarray(outputs, float))
    y = y - y.mean(axis=1, keepdims=True)
    y, fsd = decimate(y, fs, band[1])
    no = y.shape[0]
    s = int(block_rows) if block_rows else choose_lags(no, max_order, fsd, band[0])
    if y.shape[1] < 20 * s * n_groups:
        raise DataError(
            f"record too short for output-only analysis ({y.shape[1]} samples "
            f"after decimation, {20 * s * n_groups} needed)"
        )
    return y, fsd, no, s


def _ssi_cov(
    inputs,
    outputs,
    fs,
    band,
    *,
    max_order=60,
    n_top=10,
    n_groups=8,
    block_rows=None,
    weighting="upc",
    refine=True,
):
    """SSI-cov over orders + clustering + jackknife over time blocks (output only), then
    (``refine``, on by default: see the module docstring) the Whittle maximum-likelihood
    modes of :func:`_refined`.

    ``weighting``: ``upc`` (default, the plain Toeplitz) or ``cva``. Measured on 30 records
    of the bench's truth (600 s, 20 block rows): CVA's worst damping error 13.2 % against
    UPC's 11.5 %, the least MAC 0.996 both, so UPC stays the default. ``block_rows``
    overrides :func:`choose_lags` (14 to 80 rows all leave the 9 Hz mode near 1.4 times its
    Cramer-Rao bound; its worst record, seed 2003, is +0.37 to +0.45 % off at every row
    count, through SSI-data and pyOMA-2 too).
    """
    if weighting not in ("upc", "cva"):
        raise ArgumentError(f"unknown SSI weighting {weighting!r} (upc or cva)")
    y, fsd, no, s = _output_only_record(outputs, fs, band, max_order, n_groups, block_rows)
    S, cnt = block_covariances(y, 2 * s, n_groups)
    R = S.sum(0) / cnt.sum(0)[:, None, None]
    orders = list(range(2, max_order + 1, 2))
    per = ssi_cov_orders(R, fsd, orders, s, weighting)

    def left_out(g, top_orders):  # the covariances without block g
        Rg = (S.sum(0) - S[g]) / (cnt.sum(0) - cnt[g])[:, None, None]
        return ssi_cov_orders(Rg, fsd, top_orders, s, weighting)

    return _subspace_result("ssi-cov", per, left_out, y, fsd, band, n_top, n_groups, refine)


def _ssi_data(
    inputs,
    outputs,
    fs,
    band,
    *,
    max_order=60,
    n_top=10,
    n_groups=8,
    block_rows=None,
    refine=False,
):
    """SSI-data (UPC) over orders + clustering + jackknife over time blocks (output only),
    then (``refine``, off by default) the Whittle maximum-likelihood modes of
    :func:`_refined`."""
    y, fsd, no, s = _output_only_record(outputs, fs, band, max_order, n_groups, block_rows)
    G, cols = hankel_grams(y, s, n_groups)
    orders = list(range(2, max_order + 1, 2))
    per = ssi_data_orders(G.sum(0) / cols.sum(), fsd, orders, s, no)

    def left_out(g, top_orders):  # the Gram matrices without block g
        return ssi_data_orders((G.sum(0) - G[g]) / (cols.sum() - cols[g]), fsd, top_orders, s, no)

    return _subspace_result("ssi-data", per, left_out, y, fsd, band, n_top, n_groups, refine)


def _subspace_result(name, per, left_out, y, fsd, band, n_top, n_groups, refine):
    """What both SSI methods do with their poles over the orders ``per``: the stabilisation
    diagram and its clustered modes, each estimated over the highest ``n_top`` orders, the
    jackknife over the ``n_groups`` time blocks (``left_out(g, orders)``: the poles at
    ``orders`` without block ``g``), and (``refine``) the Whittle refinement of
    :func:`_refined` on the decimated record ``y`` at ``fsd`` [Hz]."""
    diagram, modes = cluster_modes(stabilisation(per, band))
    top = per[-n_top:]
    top_orders = [p for p, _, _ in top]
    jack = [left_out(g, top_orders) for g in range(n_groups)]
    shapes = [m.shape for m in modes]
    result = _finalise(name, band, diagram, modes, top, jack, shapes, [])
    return _refined(result, y, fsd, _nuisance(per, band, fsd)) if refine else result


#: The Whittle fit's lines start at this fraction of the band's low edge (its modes' tails
#: below the band carry information: see :func:`_refined`).
WINDOW_BELOW = 0.1
#: Modes up to this factor above the band's top are in the Whittle model (not reported).
NUISANCE_ABOVE = 1.2


def _nuisance(per, band, fs):
    """The stable modes of SSI's diagram in the Whittle fit's window but outside the band
    (``(f [Hz], zeta, shapes)``): fitted with the band's modes, so that a mode below or
    just above the band is not missing from the model of the lines around it."""
    lo = WINDOW_BELOW * band[0]
    hi = min(NUISANCE_ABOVE * band[1], 0.45 * fs)
    _, modes = cluster_modes(stabilisation(per, (lo, hi)))
    out = [m for m in modes if not band[0] <= abs(m.pole) / (2 * np.pi) <= band[1]]
    f = np.array([abs(m.pole) / (2 * np.pi) for m in out])
    z = np.array([-m.pole.real / abs(m.pole) for m in out])
    no = per[0][2].shape[1]
    return f, z, np.array([m.shape for m in out], complex).reshape(len(out), no)


def _refined(result: ModalResult, y: np.ndarray, fs: float, nuisance=None) -> ModalResult:
    """The output-only modes refined by Whittle maximum likelihood
    (:func:`~platvib.apps.modal.whittle.refine_modes`, started from SSI's), their standard
    deviations still the jackknife's (see the module docstring).

    A mode whose fit does not converge, or lands more than 3 jackknife sigma from SSI's
    estimate in frequency or damping, keeps SSI's estimate, with a warning.
    """
    if not result.modes:
        return result
    modes = result.modes
    fits = refine_modes(
        y,
        fs,
        result.band_hz,
        [m.frequency_hz for m in modes],
        [m.damping_ratio for m in modes],
        [m.shape for m in modes],
        window_hz=(WINDOW_BELOW * result.band_hz[0], result.band_hz[1]),
        nuisance=nuisance,
    )
    out, notes = [], list(result.warnings)
    for m, r in zip(modes, fits):
        # a fit far outside the jackknife's 3 sigma is a failed one, not a better estimate
        far = abs(r.frequency_hz - m.frequency_hz) > 3 * m.frequency_std_hz or (
            abs(r.damping_ratio - m.damping_ratio) > 3 * m.damping_ratio_std
        )
        if not r.ok or far:
            notes.append(
                f"mode at {m.frequency_hz:.4g} Hz: the maximum-likelihood refinement did not "
                "converge near the subspace estimate, which is kept"
            )
            out.append(m)
            continue
        out.append(
            _mode(
                r.frequency_hz,
                r.damping_ratio,
                m.frequency_std_hz,
                m.damping_ratio_std,
                r.shape,
                refined=True,
            )
        )
    return ModalResult(result.method, result.band_hz, out, result.diagram, notes)


#: The modal-analysis methods by name (one registry; ``auto`` is resolved by :func:`analyse`).
METHODS: dict[str, Callable[..., ModalResult]] = {
    "plscf": _plscf,
    "hammer": _hammer,
    "ssi-cov": _ssi_cov,
    "ssi-data": _ssi_data,
}
#: Methods that need measured inputs.
INPUT_OUTPUT = frozenset({"plscf", "hammer"})


def analyse(inputs, outputs, fs: float, band_hz, method: str = "auto", **options) -> ModalResult:
    """Modal parameters of records by a registered method.

    Args:
        inputs: Forces (n_in, n) [N], or None (output only).
        outputs: Responses (n_out, n).
        fs: Sample rate [Hz].
        band_hz: ``(lo, hi)`` [Hz]: only modes in it are reported.
        method: A key of :data:`METHODS` or ``auto`` (``plscf`` with inputs, ``hammer`` when
            the one force is a train of impacts (crest factor over 12), else ``ssi-cov``).
        **options: Passed to the method.
    """
    if method == "auto":
        method = "plscf" if inputs is not None else "ssi-cov"
        if inputs is not None and np.atleast_2d(inputs).shape[0] == 1:
            x = np.ravel(inputs) - np.median(inputs)
            # impacts: a few pulses far above the rest (random forces have a crest near 4)
            if np.max(np.abs(x)) > 12 * np.sqrt(np.mean(x**2)):
                method = "hammer"
    if method not in METHODS:
        raise ArgumentError(f"unknown method {method!r} (one of auto, {', '.join(METHODS)})")
    if method in INPUT_OUTPUT and inputs is None:
        raise ArgumentError(f"method {method} needs measured inputs (inputs=)")
    lo, hi = float(band_hz[0]), float(band_hz[1])
    if not 0 <= lo < hi <= fs / 2:
        raise ArgumentError(f"band {lo:g}-{hi:g} Hz is not inside 0-{fs / 2:g} Hz (Nyquist)")
    result = METHODS[method](inputs, outputs, fs, (lo, hi), **options)
    modes = [m for m in result.modes if lo <= m.frequency_hz <= hi]
    if not modes:
        result.warnings.append(
            "no mode is stable over enough model orders in the band: the record is too noisy or "
            "too short, or its modes too damped (over about 10 %) or too close for this method"
        )
    return ModalResult(
        result.method,
        (lo, hi),
        modes,
        result.diagram,
        result.warnings,
        result.frf,
        result.synthesised,
    )
