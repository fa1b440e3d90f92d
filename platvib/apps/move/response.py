"""The tool's deviation under a platform acceleration profile, exactly.

``M q'' + C q' + K q = -b u(t)`` with ``u`` piecewise linear (:class:`Profile`) is solved in
the eigenbasis of the first-order matrix: each mode ``z' = lambda z + beta u`` is integrated
in closed form over every segment (the exact discretisation with a first-order hold, the
same numbers as the matrix exponential ``expm([[A, B, 0], [0, 0, 1], [0, 0, 0]] h)`` without
computing one per step length). After the profile ends the motion is a free decay
``y(tau) = Re sum_j c_j exp(lambda_j tau)``, whose true peak and settle time are found on
the exact function. The peak (:func:`decay_peaks`, many decays at once) by branch and bound:
samples at a step set by the decay's curvature bound, beyond the sampled span the envelope
``sum_j |c_j| exp(Re lambda_j tau)``, intervals in doubt split until the peak is certified to
1e-10 of ``sum_j |c_j|``; the settle time sampled finer than the fastest period.

Frequency scaling: every natural frequency times ``s`` at the same damping ratios
(``K -> s^2 K``, ``C -> s C``) is the same eigenbasis with ``lambda -> s lambda`` and
``beta -> beta / s`` (:meth:`ModalSystem.scaled`), so robustness checks cost no new
eigen-decomposition.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from platvib.analysis.statespace import first_order
from platvib.apps.move.profiles import Profile
from platvib.errors import ArgumentError, IllConditionedError

#: Settle-time grid: evaluated in chunks from its end (the first SETTLE_CHUNK_FIRST samples,
#: doubling up to SETTLE_CHUNK), at most MAX_SETTLE_SAMPLES in all (a minute of a tool at
#: 100 kHz sampling; time and memory bounded).
SETTLE_CHUNK_FIRST = 2048
SETTLE_CHUNK = 100_000
MAX_SETTLE_SAMPLES = 20_000_000
#: Subdivisions per refinement round of the settle time's last crossing.
SETTLE_SPLIT = 320
#: Most samples of the grids a residual's peak is searched on (all the decays searched at
#: once together): a mode decaying over hours beside a kHz one would need terabytes.
MAX_PEAK_SAMPLES = 20_000_000

__all__ = [
    "Decay",
    "ModalSystem",
    "decay_peaks",
    "end_states",
    "merge_pairs",
    "modal_system",
    "modal_systems",
    "pair_index",
]


@dataclass(frozen=True)
class ModalSystem:
    """A linear system in its eigenbasis: ``z' = lambda z + beta u``, ``y = Re(G z)``.

    Attributes:
        eigenvalues: First-order eigenvalues ``lambda`` (2n) [1/s].
        beta: Modal input per unit acceleration (2n).
        G: Output rows in the eigenbasis (p x 2n): ``y = Re(G z)``.
    """

    eigenvalues: np.ndarray
    beta: np.ndarray
    G: np.ndarray

    def scaled(self, factor: float) -> ModalSystem:
        """Every natural frequency times ``factor`` at the same damping ratios.

        Args:
            factor: Frequency scale, positive.
        """
        return replace(self, eigenvalues=self.eigenvalues * factor, beta=self.beta / factor)

    def end_state(self, profile: Profile) -> np.ndarray:
        """Modal state when the profile ends (from rest at 0).

        Args:
            profile: The acceleration profile.
        """
        return end_states(self.eigenvalues[None, :], self.beta[None, :], profile)[0]

    def history(self, profile: Profile, times_s: np.ndarray) -> np.ndarray:
        """Outputs at ``times_s`` (ascending, from 0; after the profile's end: free decay).

        Args:
            profile: The acceleration profile.
            times_s: Output times [s], ascending.

        Returns:
            ``(p, len(times_s))``.
        """
        times_s = np.asarray(times_s, dtype=float)
        knots = np.union1d(profile.time_s, times_s[times_s <= profile.duration])
        lam = self.eigenvalues
        h = np.diff(knots)
        p1, p2 = _phi(lam[:, None] * h[None, :])
        step = np.exp(lam[:, None] * h[None, :])
        # a step of acceleration inside knots is two breakpoints at one time: use the
        # profile's own segments for the forcing (right value at a segment start)
        u0 = _right_values(profile, knots[:-1])
        u1 = _left_values(profile, knots[1:])
        drive = self.beta[:, None] * h * (u0 * p1 + (u1 - u0) * p2)
        z = np.zeros((lam.size, knots.size), dtype=complex)
        for k in range(h.size):
            z[:, k + 1] = step[:, k] * z[:, k] + drive[:, k]
        out = np.empty((self.G.shape[0], times_s.size))
        inside = times_s <= profile.duration
        idx = np.searchsorted(knots, times_s[inside])
        out[:, inside] = (self.G @ z[:, idx]).real
        tau = times_s[~inside] - profile.duration
        if tau.size:
            ze = z[:, -1][:, None] * np.exp(lam[:, None] * tau[None, :])
            out[:, ~inside] = (self.G @ ze).real
        return out

    def shaped_decay(self, end_state: np.ndarray, times_s, amplitudes) -> Decay:
        """The free decay after a shaped profile, from the unshaped one's end state.

        The shaped input is ``sum_i A_i u(t - t_i)``; at its end ``t_N`` later each mode's
        state is the unshaped one times ``sum_i A_i exp(lambda (t_N - t_i))`` (linearity and
        time invariance: no profile is built).

        Args:
            end_state: :meth:`end_state` of the unshaped profile.
            times_s: Impulse times [s].
            amplitudes: Impulse amplitudes.
        """
        t = np.asarray(times_s, dtype=float)
        factor = np.exp(self.eigenvalues[:, None] * (t[-1] - t)[None, :]) @ np.asarray(amplitudes)
        return Decay(self.eigenvalues, self.G * (end_state * factor)[None, :])

    def decay(self, profile: Profile) -> Decay:
        """The free decay after the profile ends.

        Args:
            profile: The acceleration profile.
        """
        return Decay(self.eigenvalues, self.G * self.end_state(profile)[None, :])


def end_states(eigenvalues: np.ndarray, beta: np.ndarray, profile: Profile) -> np.ndarray:
    """Modal states when the profile ends (from rest at 0) of many systems at once.

    Args:
        eigenvalues: ``lambda`` (V x m) [1/s].
        beta: Modal inputs (V x m).
        profile: The acceleration profile.

    Returns:
        ``(V, m)``.
    """
    t, u = profile.time_s, profile.acceleration
    h = np.diff(t)
    keep = h > 0
    h, u0, u1, t1 = h[keep], u[:-1][keep], u[1:][keep], t[1:][keep]
    lam = np.asarray(eigenvalues)[:, :, None]
    p1, p2 = _phi(lam * h)
    drive = h * (u0 * p1 + (u1 - u0) * p2)  # integral over each segment, per mode
    decay = np.exp(lam * (profile.duration - t1))
    return np.asarray(beta) * np.einsum("vmk,vmk->vm", decay, drive)


def pair_index(eigenvalues: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Indices ``(pos, neg, rest)`` pairing each eigenvalue of positive imaginary part with
    its conjugate (to 1e-12), the real ones in ``rest``; None if they do not pair.

    Args:
        eigenvalues: ``lambda`` (m) [1/s].
    """
    lam = np.asarray(eigenvalues)
    up, down = lam.imag > 0, lam.imag < 0
    pos, neg = np.nonzero(up)[0], np.nonzero(down)[0]
    if pos.size != neg.size or pos.size == 0:
        return None
    pos = pos[np.lexsort((lam[pos].imag, lam[pos].real))]
    neg = neg[np.lexsort((-lam[neg].imag, lam[neg].real))]
    if np.max(np.abs(lam[neg] - np.conj(lam[pos]))) > 1e-12 * np.max(np.abs(lam)):
        return None
    return pos, neg, np.nonzero(~(up | down))[0]


def merge_pairs(eigenvalues: np.ndarray, coefficients: np.ndarray, pairs) -> tuple:
    """Each conjugate pair as one term: ``Re(c e^(lambda tau)) + Re(c' e^(conj(lambda) tau))
    = Re((c + conj(c')) e^(lambda tau))`` exactly (last axes: modes).

    Args:
        eigenvalues: ``lambda`` (..., m).
        coefficients: ``c`` (..., p, m).
        pairs: :func:`pair_index` of the eigenvalues.
    """
    pos, neg, rest = pairs
    lam, coeff = np.asarray(eigenvalues), np.asarray(coefficients)
    merged = coeff[..., pos] + np.conj(coeff[..., neg])
    return (
        np.concatenate([lam[..., pos], lam[..., rest]], axis=-1),
        np.concatenate([merged, coeff[..., rest]], axis=-1),
    )


def _phi(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(e^x - 1)/x`` and ``(e^x - 1 - x)/x^2``, by series near 0."""
    small = np.abs(x) < 1e-3
    xs = np.where(small, 1.0, x)
    e = np.exp(xs)
    p1 = np.where(small, 1 + x / 2 + x * x / 6 + x**3 / 24, (e - 1) / xs)
    p2 = np.where(small, 0.5 + x / 6 + x * x / 24 + x**3 / 120, (e - 1 - xs) / (xs * xs))
    return p1, p2


def _right_values(profile: Profile, x: np.ndarray) -> np.ndarray:
    from platvib.apps.move.profiles import _limit

    return _limit(profile.time_s, profile.acceleration, x, "right")


def _left_values(profile: Profile, x: np.ndarray) -> np.ndarray:
    from platvib.apps.move.profiles import _limit

    return _limit(profile.time_s, profile.acceleration, x, "left")


@dataclass(frozen=True)
class Decay:
    """A free decay ``y_r(tau) = Re sum_j c_rj exp(lambda_j tau)``, tau >= 0.

    Attributes:
        eigenvalues: ``lambda_j`` [1/s].
        coefficients: ``c`` (p x 2n).
    """

    eigenvalues: np.ndarray
    coefficients: np.ndarray

    def at(self, tau: np.ndarray) -> np.ndarray:
        """Outputs at ``tau`` (p x len(tau)).

        Args:
            tau: Times after the decay starts [s].
        """
        tau = np.asarray(tau, dtype=float)
        lam, coeff = self._merged
        return (coeff @ np.exp(lam[:, None] * tau[None, :])).real

    @cached_property
    def _merged(self) -> tuple[np.ndarray, np.ndarray]:
        """Eigenvalues and coefficients with each conjugate pair as one term:
        ``Re(c e^(lambda tau)) + Re(c' e^(conj(lambda) tau)) = Re((c + conj(c')) e^(lambda
        tau))`` exactly, so :meth:`at` takes half the exponentials. Unpaired eigenvalues
        (real ones, or a pair not conjugate to 1e-12) are kept as they are."""
        lam, coeff = self.eigenvalues, self.coefficients
        pairs = pair_index(lam)
        if pairs is None:
            return lam, coeff
        return merge_pairs(lam, coeff, pairs)

    def envelope(self, tau: np.ndarray) -> np.ndarray:
        """Upper bound of |y_r| at and after ``tau`` (p x len(tau)).

        Args:
            tau: Times after the decay starts [s].
        """
        tau = np.asarray(tau, dtype=float)
        return np.abs(self.coefficients) @ np.exp(self.eigenvalues.real[:, None] * tau[None, :])

    def _step(self) -> float:
        """Sampling step: 1/32 of the fastest oscillation or decay time among the modes that
        carry 0.1 % or more of the largest coefficient (a mode below it changes no peak by
        more than that, however it is sampled) [s]."""
        weight = np.abs(self.coefficients).max(axis=0)
        if not weight.size or weight.max() == 0:
            return 1.0
        fastest = float(np.max(np.abs(self.eigenvalues[weight >= 1e-3 * weight.max()])))
        return 2 * math.pi / fastest / 32

    def _horizon(self, level: np.ndarray) -> float:
        """A time after which every output's envelope is under ``level`` (per output) [s]."""
        taus = self._step() * 1.25 ** np.arange(120)
        below = np.all(self.envelope(taus) <= np.asarray(level)[:, None], axis=0)
        return float(taus[np.argmax(below)]) if below.any() else float(taus[-1])

    def peaks(self, refine: bool = True) -> np.ndarray:
        """The peak |y_r| over tau >= 0 of every output (p), certified to 1e-10 of
        ``sum_j |c_rj|`` (:func:`decay_peaks`).

        Args:
            refine: Kept for callers; the peak is always the certified one (no coarser
                sampled value is cheaper).
        """
        lam, coeff = self._merged
        return decay_peaks(lam[None, :], coeff[None, :, :])[0]

    def settle_time(self, tolerance: float) -> float:
        """The time after which the norm of the outputs stays within ``tolerance`` [s].

        Args:
            tolerance: Bound on the norm of the outputs [m].
        """
        level = np.full(
            self.coefficients.shape[0], tolerance / math.sqrt(self.coefficients.shape[0])
        )
        horizon = self._horizon(level)  # beyond it the norm is under the tolerance
        dt = self._step()
        n = int(horizon / dt) + 2
        if n > MAX_SETTLE_SAMPLES:
            raise IllConditionedError(
                f"the settle time to {tolerance:g} m needs {n:.3g} samples (at most "
                f"{MAX_SETTLE_SAMPLES:.0e}): a mode decays over {horizon:.3g} s",
                field="tolerance",
            )
        last = None
        # in chunks from the end (memory bounded on long tails): the last sample over the
        # tolerance is in the first chunk that has one, most often the first or second (the
        # horizon is where the envelope, a bound of the decay, passes the tolerance)
        end, size = n, SETTLE_CHUNK_FIRST
        while end > 0:
            grid = dt * np.arange(max(end - size, 0), end)
            over = np.nonzero(np.sqrt(np.sum(self.at(grid) ** 2, axis=0)) > tolerance)[0]
            if over.size:
                last = grid[over[-1]]
                break
            end, size = end - size, min(2 * size, SETTLE_CHUNK)
        if last is None:
            return 0.0
        # the last crossing in [last, last + dt], to dt / SETTLE_SPLIT**3 (3e-8 of a step;
        # 50 one-point bisection steps cost 50 evaluations of the decay, these three)
        lo, hi = last, last + dt
        for _ in range(3):
            grid = np.linspace(lo, hi, SETTLE_SPLIT + 1)
            over = np.nonzero(np.sqrt(np.sum(self.at(grid[1:-1]) ** 2, axis=0)) > tolerance)[0]
            k = int(over[-1]) + 1 if over.size else 0
            lo, hi = grid[k], grid[k + 1]
        return float(hi)


def modal_system(
    M: np.ndarray, C: np.ndarray, K: np.ndarray, b: np.ndarray, E: np.ndarray
) -> ModalSystem:
    """The eigenbasis of ``M q'' + C q' + K q = -b u``, outputs ``y = E q``.

    Args:
        M: Mass matrix (n x n).
        C: Damping matrix.
        K: Stiffness matrix.
        b: Input vector (n): the load is ``-b u``.
        E: Output rows (p x n).

    Raises:
        IllConditionedError: a (nearly) defective first-order matrix, whose eigenbasis
            would not give the response to the accuracy promised.
    """
    lam, beta, g = modal_systems(M[None], C[None], K[None], b[None], E[None])
    return ModalSystem(eigenvalues=lam[0], beta=beta[0], G=g[0])


def modal_systems(
    M: np.ndarray, C: np.ndarray, K: np.ndarray, b: np.ndarray, E: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`modal_system` of N systems at once (one stacked eigen-decomposition).

    Args:
        M: Mass matrices (N x n x n).
        C: Damping matrices.
        K: Stiffness matrices.
        b: Input vectors (N x n).
        E: Output rows (N x p x n).

    Returns:
        Eigenvalues (N x 2n), modal inputs (N x 2n), output rows in the eigenbasis (N x p x 2n).

    Raises:
        IllConditionedError: a (nearly) defective first-order matrix.
    """
    n = M.shape[-1]
    a = first_order(M, C, K)
    bvec = np.concatenate([np.zeros(b.shape), -np.linalg.solve(M, b[..., None])[..., 0]], axis=-1)
    lam, vec = np.linalg.eig(a)
    cond = np.linalg.cond(vec)
    bad = ~np.isfinite(cond) | (cond > 1e8)
    if bad.any():
        worst = float(cond[bad][0])
        raise IllConditionedError(
            f"the modes are nearly defective (eigenvector condition {worst:.3g}): the modal "
            "time response would not be accurate"
        )
    beta = np.linalg.solve(vec, bvec.astype(complex)[..., None])[..., 0]
    g = np.concatenate([E, np.zeros(E.shape[:-1] + (n,))], axis=-1) @ vec
    return lam, beta, g


#: The peak search's coarse grid: a step ``h`` with ``h^2/8 sum_j |c_j| |lambda_j|^2`` (how far
#: the decay can rise above the chord between two samples) at most PEAK_CURVATURE of
#: ``sum_j |c_j|``: about 10 samples per period of the modes that carry the decay.
PEAK_CURVATURE = 0.05
#: Samples per block of the coarse grid (first block; later blocks up to PEAK_BLOCK_MAX), the
#: least split of an interval still in doubt (up to 64 when few are), and the certified
#: accuracy (of ``sum_j |c_j|``).
PEAK_BLOCK = 64
PEAK_BLOCK_MAX = 4096
PEAK_SPLIT = 8
PEAK_RTOL = 1e-10


def decay_peaks(
    eigenvalues: np.ndarray, coefficients: np.ndarray, *, per_output: bool = True
) -> np.ndarray:
    """The true peaks over ``tau >= 0`` of many free decays at once, certified.

    Decay ``v``, output ``r``: ``y_vr(tau) = Re sum_j c_vrj exp(lambda_vj tau)`` (every
    ``Re lambda < 0``). A branch and bound on the exact function: samples at a step set by
    the decay's own curvature bound ``|y''(tau)| <= sum_j |c_j| |lambda_j|^2 exp(Re lambda_j
    tau)`` (so on an interval of length ``h``, ``|y|`` exceeds its larger end by at most
    ``h^2/8`` times that bound), a block at a time until the envelope ``sum_j |c_j|
    exp(Re lambda_j tau)`` is under the largest sample; every interval whose bound could
    still exceed the largest sample is split in PEAK_SPLIT and bounded again, until none can
    by more than PEAK_RTOL of ``sum_j |c_j|``. The result is a value of the function (never
    above the true peak) and at most that far under it.

    Long because the sampling phase is one vectorised loop over every decay still in doubt,
    whose state (steps, block bases, the best sample, the intervals in doubt) is shared by its
    stages; the splitting phase is its own function (:func:`_split_doubtful`).

    Args:
        eigenvalues: ``lambda`` (V x m) [1/s].
        coefficients: ``c`` (V x p x m).
        per_output: Each output's peak (V x p); else only the largest over the outputs (V),
            which lets the search drop an output whose bound is under another's sample.

    Raises:
        ArgumentError: a decay would need more than MAX_PEAK_SAMPLES samples.
    """
    lam = np.asarray(eigenvalues, dtype=complex)
    coeff = np.asarray(coefficients, dtype=complex)
    n_v = coeff.shape[0]
    absc = np.abs(coeff)
    mag2 = np.abs(lam) ** 2
    sig = lam.real
    total = absc.sum(axis=2)  # the envelope at 0: bounds |y| everywhere (V x p)
    growing = (sig >= 0) & (absc.max(axis=1) > 0)
    if growing.any():
        raise ArgumentError(
            f"a mode does not decay (eigenvalue real part {float(sig[growing].max()):+.3g} "
            "1/s): no number of samples finds the residual's peak; is a joint or the isolator "
            "far softer than the rest (stiffness in other units)?",
            field="stiffness",
        )
    curv = np.einsum("vpm,vm->vp", absc, mag2)
    ok = (total > 0) & (curv > 0)
    h_row = np.sqrt(8 * PEAK_CURVATURE * np.where(ok, total, 1.0) / np.where(ok, curv, 1.0))
    step = np.where(ok, h_row, np.inf).min(axis=1)  # one step per decay, for all its outputs
    step = np.where(np.isfinite(step), step, 1.0)
    scale = total if per_output else np.broadcast_to(total.max(axis=1, keepdims=True), total.shape)
    tol = PEAK_RTOL * scale
    best = np.abs(coeff.sum(axis=2).real)  # tau = 0

    def level(b: np.ndarray) -> np.ndarray:
        return b if per_output else np.broadcast_to(b.max(axis=1, keepdims=True), b.shape)

    def block_base(size: int) -> np.ndarray:  # exp(lambda h k), k < size: powers of one step
        w = np.broadcast_to(np.exp(lam * step[:, None])[:, :, None], lam.shape + (size,)).copy()
        w[:, :, 0] = 1.0
        return np.multiply.accumulate(w, axis=2)

    size = PEAK_BLOCK
    base = block_base(size)
    active = np.nonzero(total.max(axis=1) > 0)[0]
    start = np.zeros(n_v)  # time of each decay's next block [s]
    found = []  # intervals in doubt: decay, output, left end, |y| at both ends, bound
    first = True
    while active.size:
        t0 = start[active]
        grid = base[active] * np.exp(lam[active] * t0[:, None])[:, :, None]
        y = np.abs(np.matmul(coeff[active], grid).real)  # V' x p x K
        b = np.maximum(best[active], y.max(axis=2))
        best[active] = b
        ref = level(b)
        rise = (step[active, None] ** 2 / 8) * np.einsum(
            "vpm,vm->vp", absc[active], mag2[active] * np.exp(sig[active] * t0[:, None])
        )
        ends = np.maximum(y[:, :, :-1], y[:, :, 1:])
        vi, ri, ki = np.nonzero(ends + rise[:, :, None] > (ref + tol[active])[:, :, None])
        if vi.size:
            found.append(
                (
                    active[vi],
                    ri,
                    t0[vi] + step[active[vi]] * ki,
                    np.stack([y[vi, ri, ki], y[vi, ri, ki + 1]], axis=1),
                    rise[vi, ri],
                )
            )
        t_end = t0 + step[active] * (size - 1)
        env = np.einsum("vpm,vm->vp", absc[active], np.exp(sig[active] * t_end[:, None]))
        done = np.all(env <= ref, axis=1)
        start[active] = t_end
        if first:  # the grid this search needs, bounded before it runs; larger blocks after
            first = False
            need = _samples_bound(sig[active], absc[active], total[active], ref, step[active])
            if need.sum() > MAX_PEAK_SAMPLES or need.max() > PEAK_BLOCK:  # the exact count
                need = _samples_needed(lam[active], absc[active], ref, step[active])
            want = int(min(max(need.max() / 4, PEAK_BLOCK), PEAK_BLOCK_MAX))
            want = max(min(want, 2_000_000 // max(lam.size, 1)), PEAK_BLOCK)
            if want > size:
                size = want
                base = block_base(size)
        active = active[~done]
    if found:
        _split_doubtful(lam, coeff, best, level, tol, step, found)
    return best if per_output else best.max(axis=1)


def _split_doubtful(lam, coeff, best, level, tol, step, found) -> None:
    """Split the intervals in doubt until none can exceed ``best`` by more than ``tol``
    (``best`` updated in place)."""
    v, r, left, ends, rise = (np.concatenate([f[i] for f in found]) for i in range(5))
    length = step[v]
    while True:
        keep = ends.max(axis=1) + rise > level(best)[v, r] + tol[v, r]
        if not keep.any():
            return
        v, r, left, ends, rise, length = (x[keep] for x in (v, r, left, ends, rise, length))
        # few intervals: split finer (fewer rounds of small numpy calls), many: PEAK_SPLIT
        split = int(min(max(PEAK_SPLIT, 2048 // v.size), 64))
        # exp(lambda (left + k delta)) = exp(lambda left) exp(lambda delta k): delta is one
        # decay's step over the splits so far, the same for all its intervals
        decays, first, inv = np.unique(v, return_index=True, return_inverse=True)
        delta = length[first] / split
        powers = np.exp(lam[decays][:, :, None] * (delta[:, None, None] * np.arange(1, split)))
        at_left = coeff[v, r] * np.exp(lam[v] * left[:, None])
        inner = np.abs(np.einsum("nm,nmk->nk", at_left, powers[inv]).real)
        np.maximum.at(best, (v, r), inner.max(axis=1))
        pts = np.concatenate([ends[:, :1], inner, ends[:, 1:]], axis=1)
        length = length / split
        left = (left[:, None] + length[:, None] * np.arange(split)).ravel()
        v, r = np.repeat(v, split), np.repeat(r, split)
        length = np.repeat(length, split)
        ends = np.stack([pts[:, :-1].ravel(), pts[:, 1:].ravel()], axis=1)
        rise = np.repeat(rise / split**2, split)


def _samples_bound(sig, absc, total, level, step) -> np.ndarray:
    """An upper bound of :func:`_samples_needed` (the envelope under ``sum_j |c_j|`` times
    the slowest decay among the modes present) without evaluating it."""
    present = absc.max(axis=1) > 0
    slowest = np.where(present, sig, -np.inf).max(axis=1)  # closest to 0
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(total > 0, total / np.maximum(level, 1e-300), 1.0)
        horizon = np.log(np.maximum(ratio, 1.0)).max(axis=1) / -slowest
    return np.where(np.isfinite(horizon), horizon, np.inf) / step + 1


def _samples_needed(lam, absc, level, step) -> np.ndarray:
    """Samples of each decay until its envelope is under ``level``; raises when all the
    decays together need more than MAX_PEAK_SAMPLES (a mode decaying over hours beside a kHz
    one would need terabytes)."""
    taus = step[:, None] * 1.25 ** np.arange(80)  # V x T: past MAX_PEAK_SAMPLES steps
    env = np.matmul(absc, np.exp(lam.real[:, :, None] * taus[:, None, :]))
    below = np.all(env <= level[:, :, None], axis=1)
    horizon = np.where(
        below.any(axis=1), taus[np.arange(taus.shape[0]), np.argmax(below, axis=1)], taus[:, -1]
    )
    n = horizon / step
    worst = int(np.argmax(n))
    if n.sum() > MAX_PEAK_SAMPLES:  # over all the decays searched at once
        raise ArgumentError(
            f"the slowest mode decays over {horizon[worst]:.3g} s while the fastest needs "
            f"steps of {step[worst]:.3g} s: {n[worst]:.3g} samples to find the residual's peak "
            f"(at most {MAX_PEAK_SAMPLES:.0e}); is a joint or the isolator far softer than the "
            "rest (stiffness in other units)?",
            field="stiffness",
        )
    return n
