"""The tool's deviation under a platform acceleration profile, exactly.

``M q'' + C q' + K q = -b u(t)`` with ``u`` piecewise linear (:class:`Profile`) is solved in
the eigenbasis of the first-order matrix: each mode ``z' = lambda z + beta u`` is integrated
in closed form over every segment (the exact discretisation with a first-order hold, the
same numbers as the matrix exponential ``expm([[A, B, 0], [0, 0, 1], [0, 0, 0]] h)`` without
computing one per step length). After the profile ends the motion is a free decay
``y(tau) = Re sum_j c_j exp(lambda_j tau)``, whose true peak and settle time are found on
the exact function: sampled finer than the fastest period, bounded beyond the sampled span by
the envelope ``sum_j |c_j| exp(Re lambda_j tau)``, refined between samples.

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

#: Settle-time grid: evaluated in chunks of SETTLE_CHUNK samples, at most MAX_SETTLE_SAMPLES
#: in all (a minute of a tool at 100 kHz sampling; time and memory bounded).
SETTLE_CHUNK = 100_000
MAX_SETTLE_SAMPLES = 20_000_000
#: Most samples of the grid the residual's peak is searched on (a chunk of PEAK_CHUNK at a time):
#: a mode decaying over hours beside a kHz one would need terabytes.
MAX_PEAK_SAMPLES = 20_000_000
PEAK_CHUNK = 100_000

__all__ = ["ModalSystem", "Decay", "modal_system"]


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
        t, u = profile.time_s, profile.acceleration
        h = np.diff(t)
        keep = h > 0
        h, u0, u1, t1 = h[keep], u[:-1][keep], u[1:][keep], t[1:][keep]
        lam = self.eigenvalues[:, None]
        x = lam * h[None, :]
        p1, p2 = _phi(x)
        drive = h * (u0 * p1 + (u1 - u0) * p2)  # integral over the segment, per mode
        decay = np.exp(lam * (profile.duration - t1)[None, :])
        return self.beta * np.sum(decay * drive, axis=1)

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
        up = lam.imag > 0
        down = lam.imag < 0
        pos, neg = np.nonzero(up)[0], np.nonzero(down)[0]
        if pos.size != neg.size or pos.size == 0:
            return lam, coeff
        pos = pos[np.lexsort((lam[pos].imag, lam[pos].real))]
        neg = neg[np.lexsort((-lam[neg].imag, lam[neg].real))]
        if np.max(np.abs(lam[neg] - np.conj(lam[pos]))) > 1e-12 * np.max(np.abs(lam)):
            return lam, coeff
        rest = np.nonzero(~(up | down))[0]
        merged = coeff[:, pos] + np.conj(coeff[:, neg])
        return (
            np.concatenate([lam[pos], lam[rest]]),
            np.concatenate([merged, coeff[:, rest]], axis=1),
        )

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
        """The peak |y_r| over tau >= 0 of every output (p).

        Args:
            refine: Refine each sampled maximum on the exact function (else the largest
                sample of a grid of 32 per fastest period: at most 0.5 % low).
        """
        dt = self._step()
        best = np.abs(self.at([0.0])[:, 0])
        span = 0.0
        where = np.zeros(best.size)
        while True:
            horizon = self._horizon(best)
            if horizon <= span:
                break
            n = int(math.ceil((horizon - span) / dt)) + 1
            if n > MAX_PEAK_SAMPLES:
                raise ArgumentError(
                    f"the slowest mode decays over {horizon:.3g} s while the fastest needs "
                    f"steps of {dt:.3g} s: {n:.3g} samples to find the residual's peak (at most "
                    f"{MAX_PEAK_SAMPLES:.0e}); is a joint or the isolator far softer than the "
                    "rest (stiffness in other units)?",
                    field="stiffness",
                )
            for lo in range(0, n, PEAK_CHUNK):  # bounded memory: a chunk of samples at a time
                grid = span + dt * np.arange(lo, min(lo + PEAK_CHUNK, n))
                y = np.abs(self.at(grid))
                k = np.argmax(y, axis=1)
                top = y[np.arange(best.size), k]
                better = top > best
                best = np.where(better, top, best)
                where = np.where(better, grid[k], where)
            span = float(grid[-1])
        if refine:
            best = np.maximum(best, self._refine(where, dt))
        return best

    def _refine(self, tau: np.ndarray, dt: float) -> np.ndarray:
        """Local maxima of |y_r| near ``tau[r]``: the exact function on 33 points over
        ``tau +- dt``, three times narrowed to the best one's neighbours (a bracket of
        ``2 dt / 16^4``: the peak to about 1e-11)."""
        offsets = np.linspace(-1.0, 1.0, 33)
        rows = np.arange(tau.size)[:, None]
        half = dt
        centre = tau.copy()
        best = np.zeros(tau.size)
        lam, coeff = self._merged
        for _ in range(4):
            s = np.maximum(centre[:, None] + half * offsets[None, :], 0.0)  # p x 65
            y = np.abs(
                np.einsum(
                    "rj,rjk->rk",
                    coeff,
                    np.exp(lam[None, :, None] * s[:, None, :]),
                ).real
            )
            k = np.argmax(y, axis=1)
            best = np.maximum(best, y[rows[:, 0], k])
            centre = s[rows[:, 0], k]
            half = half / 16
        return best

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
        for start in range(0, n, SETTLE_CHUNK):  # in chunks: memory bounded on long tails
            grid = dt * np.arange(start, min(start + SETTLE_CHUNK, n))
            over = np.nonzero(np.sqrt(np.sum(self.at(grid) ** 2, axis=0)) > tolerance)[0]
            if over.size:
                last = grid[over[-1]]
        if last is None:
            return 0.0
        lo, hi = last, last + dt
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            if math.sqrt(float(np.sum(self.at([mid]) ** 2))) > tolerance:
                lo = mid
            else:
                hi = mid
        return hi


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
    n = M.shape[0]
    minv = np.linalg.inv(M)
    a = first_order(M, C, K)
    bvec = np.concatenate([np.zeros(n), -minv @ b])
    lam, vec = np.linalg.eig(a)
    cond = np.linalg.cond(vec)
    if not math.isfinite(cond) or cond > 1e8:
        raise IllConditionedError(
            f"the modes are nearly defective (eigenvector condition {cond:.3g}): the modal "
            "time response would not be accurate"
        )
    beta = np.linalg.solve(vec, bvec.astype(complex))
    g = np.concatenate([E, np.zeros_like(E)], axis=1) @ vec
    return ModalSystem(eigenvalues=lam, beta=beta, G=g)
