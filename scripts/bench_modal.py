"""Benchmark of ``platvib modal``: accuracy (Monte Carlo), uncertainty coverage, speed, peers.

Records come from tests/modal_truth.py (a 5-DOF M, C, K chain with modes at 9, 22, 22.44
(2 % apart), 37 and 55 Hz, damping 1-3 %, simulated exactly at 16x the sampling rate,
26 dB measurement noise). For each seed: pLSCF (input-output, one force) and SSI-cov
(output only, forces at every DOF, unmeasured; UPC refined by Whittle maximum likelihood,
the default, and UPC and CVA without it, ``refine=False``), SSI-data on the same, and the
hammer (12 impacts 6 s apart at 500 Hz). The peers, when installed (the ``bench`` extra): sdypy-EMA
(LSCF on the same H1 FRFs, poles picked by ``select_closest_poles`` at the TRUE
frequencies: more help than platvib gets) and pyOMA-2 (SSI-cov, ``mpe`` at the true
frequencies). Speed: 120 s of 6 channels at 1 kHz through each method.

``--floor`` adds the Cramer-Rao bound of the output-only records (:func:`whittle_floor`)
and each estimator's scatter over the records as a multiple of it.

Usage: ``python scripts/bench_modal.py [--runs N] [--seed0 K] [--floor]`` (default 10
records from seed 0).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import modal_truth as mt  # noqa: E402

from platvib.apps.modal import analyse, estimate_frf  # noqa: E402
from platvib.apps.modal.stabilise import mac  # noqa: E402

TRUTH = mt.make_truth()
FS = 200.0
BAND = (5.0, 70.0)


def score(f, z, shapes, fstd=None, zstd=None):
    """Errors against the truth: per true mode the nearest estimate (nan if none)."""
    f = np.asarray(f, float)
    out = []
    for k, (f0, z0) in enumerate(zip(TRUTH.frequency_hz, TRUTH.damping_ratio)):
        if f.size == 0:
            out.append([np.nan] * 9)
            continue
        j = int(np.argmin(np.abs(f - f0)))
        if abs(f[j] / f0 - 1) > 0.01:
            out.append([np.nan] * 9)
            continue
        ef = abs(f[j] / f0 - 1)
        ez = abs(z[j] / z0 - 1)
        m = mac(shapes[j], TRUTH.shapes[:, k]) if shapes is not None else np.nan
        cf = abs(f[j] - f0) / fstd[j] if fstd is not None else np.nan
        cz = abs(z[j] - z0) / zstd[j] if zstd is not None else np.nan
        sf = fstd[j] / f[j] if fstd is not None else np.nan
        sz = zstd[j] / z[j] if zstd is not None else np.nan
        out.append([ef, ez, m, cf, cz, sf, sz, f[j] / f0 - 1, z[j] / z0 - 1])
    spurious = max(0, f.size - sum(1 for r in out if np.isfinite(r[0])))
    return np.array(out), spurious


def whittle_floor(duration=600.0, fs=FS, snr_db=26.0, df=0.02):
    """Cramer-Rao bound of the output-only records' frequencies and damping ratios.

    The Whittle (asymptotic Gaussian) Fisher information of the sampled output spectrum
    ``S(nu) = sum_m fs P((nu + m) fs)`` (aliases m = -2..2) with ``P = Psi D Q D^H Psi^T F
    + diag(noise)``: the truth's modes in ``D`` (acceleration over force), the force's
    Butterworth in ``F``, ``I_ij = N int_0^1/2 tr(S^-1 dS_i S^-1 dS_j) dnu``. The nuisance
    parameters (the real shapes ``Psi``, the modal force covariance ``Q``, the noise levels)
    are estimated too (Schur complement): no estimator that knows less can do better on
    average, so this is the truth's own statistical floor at this record length.

    Returns:
        Relative standard deviations of the natural frequencies and damping ratios (n_modes,).
    """
    from scipy import signal

    fs_fine = fs * 16
    sos = signal.butter(8, 85.0, fs=fs_fine, output="sos")
    nu = np.arange(df, fs / 2, df) / fs
    phi = TRUTH.shapes
    nm = no = phi.shape[1]
    folds = []
    for m in range(-2, 3):
        f = (nu + m) * fs
        _, h = signal.sosfreqz(sos, worN=np.abs(f), fs=fs_fine)
        folds.append((2 * np.pi * f, fs * np.abs(h) ** 2 / fs_fine))
    iu = np.triu_indices(nm)

    def spectrum(th):
        w, z = np.exp(th[:nm]), np.exp(th[nm : 2 * nm])
        psi = th[2 * nm : 2 * nm + no * nm].reshape(no, nm)
        Q = np.zeros((nm, nm))
        Q[iu] = th[2 * nm + no * nm : -no]
        Q = Q + np.triu(Q, 1).T
        S = np.zeros((nu.size, no, no), complex)
        for W, pf in folds:
            D = -(W[:, None] ** 2) / (w**2 - W[:, None] ** 2 + 2j * z * w * W[:, None])
            Hm = psi[None] * D[:, None, :]
            S += pf[:, None, None] * np.einsum("fom,mn,fpn->fop", Hm, Q, Hm.conj())
        return S + np.eye(no) * np.exp(th[-no:])[:, None]

    w0 = 2 * np.pi * TRUTH.frequency_hz
    th = np.r_[np.log(w0), np.log(TRUTH.damping_ratio), phi.ravel(), (phi.T @ phi)[iu]]
    th = np.r_[th, np.full(no, -np.inf)]
    signal_var = 2 * np.einsum("fii->i", spectrum(th)).real * df / fs
    th[-no:] = np.log(signal_var * 10 ** (-snr_db / 10))
    Si = np.linalg.inv(spectrum(th))
    W = []
    for i in range(th.size):
        h = 1e-6 * max(1.0, abs(th[i]))
        tp, tm = th.copy(), th.copy()
        tp[i] += h
        tm[i] -= h
        W.append(Si @ (spectrum(tp) - spectrum(tm)) / (2 * h))
    W = np.array(W)
    info = np.einsum("ifab,jfba->ij", W, W).real * round(duration * fs) * df / fs
    a = slice(0, 2 * nm)
    Iab = info[a, 2 * nm :]
    J = info[a, a] - Iab @ np.linalg.pinv(info[2 * nm :, 2 * nm :], rcond=1e-12) @ Iab.T
    sd = np.sqrt(np.diag(np.linalg.inv(J)))
    return sd[:nm], sd[nm:]


def run_platvib(x, y, method, fs=FS, **options):
    r = analyse(x, y, fs, BAND, method, **options)
    m = r.modes
    return score(
        [q.frequency_hz for q in m],
        [q.damping_ratio for q in m],
        [q.shape for q in m],
        [q.frequency_std_hz for q in m],
        [q.damping_ratio_std for q in m],
    )


def run_sdypy(x, y):
    import sdypy.EMA as ema

    frf = estimate_frf(x, y, FS, nperseg=int(30 * FS))
    sel = (frf.frequency_hz >= BAND[0]) & (frf.frequency_hz <= BAND[1])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mod = ema.Model(
            frf=frf.H[sel, :, 0].T,
            freq=frf.frequency_hz[sel],
            lower=BAND[0],
            upper=BAND[1],
            pol_order_high=60,
            frf_type="accelerance",
        )
        mod.get_poles(show_progress=False)
        mod.select_closest_poles(list(TRUTH.frequency_hz), f_window=2)
        _, A = mod.get_constants(whose_poles="own", FRF_ind="all")
    return score(mod.nat_freq, mod.nat_xi, [A[:, k] for k in range(A.shape[1])])


def run_pyoma(y):
    from pyoma2.algorithms import SSI
    from pyoma2.setup import SingleSetup

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ss = SingleSetup(y.T.copy(), fs=FS)
        alg = SSI(name="SSIcov", method="cov", br=40, ordmax=60)
        ss.add_algorithms(alg)
        ss.run_by_name("SSIcov")
        ss.mpe("SSIcov", sel_freq=list(TRUTH.frequency_hz), order_in="find_min")
        res = alg.result
    return score(res.Fn, res.Xi, [res.Phi[:, k] for k in range(res.Phi.shape[1])])


@np.errstate(all="ignore")
def summary(name, rows, spurious, io, floor=None):
    warnings.simplefilter("ignore", RuntimeWarning)  # all-nan columns of a peer
    s = np.array(rows)  # (runs, modes, 5)
    found = np.isfinite(s[..., 0])
    tf, tz, tm = (0.001, 0.05, 0.99) if io else (0.002, 0.10, 0.98)
    print(
        f"{name:<22} found {found.mean() * 100:5.1f} %  spurious {sum(spurious):3d}  "
        f"max f err {np.nanmax(s[..., 0]) * 100:6.3f} % (<{tf * 100:g})  "
        f"max zeta err {np.nanmax(s[..., 1]) * 100:6.2f} % (<{tz * 100:g})  "
        f"min MAC {np.nanmin(s[..., 2]):.4f} (>={tm})"
    )
    if np.isfinite(s[..., 3]).any():
        print(
            f"{'':<22} truth within 3 sigma: frequency {np.nanmean(s[..., 3] < 3) * 100:5.1f} %,"
            f" damping {np.nanmean(s[..., 4] < 3) * 100:5.1f} %; largest sigma "
            f"{np.nanmax(s[..., 5]) * 100:.3f} % of f (<0.5), {np.nanmax(s[..., 6]) * 100:.1f} %"
            " of zeta (<30)"
        )
    for k, f0 in enumerate(TRUTH.frequency_hz):
        mf, xf = np.nanmean(s[:, k, 0]) * 100, np.nanmax(s[:, k, 0]) * 100
        mz, xz = np.nanmean(s[:, k, 1]) * 100, np.nanmax(s[:, k, 1]) * 100
        print(
            f"{'':<24}{f0:6.2f} Hz: f err {mf:6.3f} % mean {xf:6.3f} % max, zeta err {mz:5.2f}"
            f" % mean {xz:5.2f} % max, found {found[:, k].mean() * 100:.0f} %"
            + (
                f"; scatter/CRB f {np.nanstd(s[:, k, 7]) / floor[0][k]:.2f},"
                f" zeta {np.nanstd(s[:, k, 8]) / floor[1][k]:.2f}"
                if floor is not None
                else ""
            )
        )


def speed():
    t, f, y = mt.speed_record(TRUTH)
    for method, x, opt in (
        ("plscf", f, {}),
        ("ssi-cov", None, {"refine": False}),
        ("ssi-cov", None, {}),
        ("ssi-data", None, {}),
    ):
        t0, c0 = time.perf_counter(), time.process_time()
        analyse(x, y, 1000.0, BAND, method, **opt)
        print(
            f"speed: 120 s x 6 channels at 1 kHz, platvib {method}{' (no ML)' if opt else ''}: "
            f"{time.perf_counter() - t0:.2f} s wall, {time.process_time() - c0:.2f} s CPU "
            f"(target < 3 s; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)"
        )
    try:
        from pyoma2.algorithms import SSI
        from pyoma2.setup import SingleSetup

        t0, c0 = time.perf_counter(), time.process_time()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ss = SingleSetup(y.T.copy(), fs=1000.0)
            ss.decimate_data(q=5)
            alg = SSI(name="SSIcov", method="cov", br=40, ordmax=60)
            ss.add_algorithms(alg)
            ss.run_by_name("SSIcov")
        print(
            f"speed: pyOMA-2 SSI-cov on the same (decimated 5x): {time.perf_counter() - t0:.2f} s"
            f" wall, {time.process_time() - c0:.2f} s CPU"
        )
    except ImportError:
        print("speed: pyOMA-2 not installed")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--no-peers", action="store_true")
    ap.add_argument("--seed0", type=int, default=0, help="offset of the records' seeds")
    ap.add_argument("--floor", action="store_true", help="Cramer-Rao bound, output only")
    args = ap.parse_args()
    speed()
    res: dict[str, tuple[list, list]] = {}

    def add(name, out):
        rows, sp = res.setdefault(name, ([], []))
        rows.append(out[0])
        sp.append(out[1])

    peers = not args.no_peers
    for seed in range(args.seed0, args.seed0 + args.runs):
        _, f, y = mt.simulate(TRUTH, duration=300, seed=1000 + seed)
        add("platvib plscf", run_platvib(f, y, "plscf"))
        if peers:
            try:
                add("sdypy-EMA (given f)", run_sdypy(f, y))
            except ImportError:
                peers = False
                print("sdypy-EMA not installed")
        _, fh, yh = mt.simulate_hammer(TRUTH, seed=3000 + seed)
        add("platvib hammer", run_platvib(fh, yh, "hammer", fs=500.0))
        _, _, y = mt.simulate(TRUTH, duration=600, seed=2000 + seed, inputs=(0, 1, 2, 3, 4))
        add("platvib ssi-cov (+ ML, default)", run_platvib(None, y, "ssi-cov"))
        add("platvib ssi-cov, no ML", run_platvib(None, y, "ssi-cov", refine=False))
        add(
            "platvib ssi-cov CVA, no ML",
            run_platvib(None, y, "ssi-cov", weighting="cva", refine=False),
        )
        add("platvib ssi-data", run_platvib(None, y, "ssi-data"))
        if peers:
            try:
                add("pyOMA-2 SSIcov (given f)", run_pyoma(y))
            except ImportError:
                print("pyOMA-2 not installed")
    print(
        f"accuracy over {args.runs} records each (input-output 300 s, output-only 600 s, 200 Hz):"
    )
    floor = None
    if args.floor:
        floor = whittle_floor(600.0)
        need = 600.0 * (3 * floor[0] / 0.002) ** 2
        print(
            "Cramer-Rao bound (Whittle) of the 600 s output-only records: frequency sd "
            + ", ".join(
                f"{f0:g} Hz {sd * 100:.3f} %" for f0, sd in zip(TRUTH.frequency_hz, floor[0])
            )
            + "; damping sd "
            + ", ".join(f"{sd * 100:.2f} %" for sd in floor[1])
            + f"; 0.2 % at 3 bound-sigma needs {need.max():.0f} s"
            + f" (the {TRUTH.frequency_hz[need.argmax()]:g} Hz mode)"
        )
    for name, (rows, sp) in res.items():
        io = "plscf" in name or "sdypy" in name or "hammer" in name
        summary(name, rows, sp, io=io, floor=None if io else floor)
    return 0


if __name__ == "__main__":
    sys.exit(main())
