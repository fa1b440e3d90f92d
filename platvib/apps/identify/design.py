"""Experiment design: the poses whose measured modes best determine the parameters.

The Fisher information of the first K natural frequencies at a set of poses, in
log-parameters, is ``F = sum_poses S^T W S`` with ``S`` the sensitivity ``d f / d ln p``
(``K x n_params``) and ``W = diag(1 / std^2)``, ``std = rel_noise * f``. The D-criterion
``log det F`` is maximised over N distinct poses out of M candidates (drawn uniformly inside
the joint ranges, or read from a sweep), greedily (one pose at a time; a tiny ridge makes the
first, singular steps well defined) and then by exchange (Fedorov: swap a chosen pose for the
candidate that raises the criterion most, until no swap helps). Only poses the robot can take
are candidates (:func:`platvib.analysis.feasibility.check_poses`: every link above the floor,
out of the platform box and of each other, within the joint ranges): drawn ones are drawn until
M of them are feasible, given ones (a sweep) are filtered, and the warnings say how many were
dropped. ``F^-1`` predicts the
standard deviation of each ``ln p``, i.e. the relative standard deviation of a fit
(:func:`platvib.apps.identify.fit.fit`) of data measured at those poses.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from platvib.apps.identify.sensitivity import Parameter, PoseModels, select_parameters
from platvib.errors import ArgumentError, DataError
from platvib.model.spec import ModelSpec

__all__ = [
    "DesignResult",
    "candidate_poses",
    "d_criterion",
    "design",
]


@dataclass(frozen=True, eq=False)
class DesignResult:
    """The result of :func:`design`.

    Attributes:
        spec: The model.
        params: The parameters to determine.
        poses: The chosen poses, ``(N, n_joints)`` [rad or m].
        chosen: Their indices among the candidates.
        candidates: All candidate poses (stable ones), ``(M, n_joints)``.
        d_criterion: ``log det F`` of the chosen poses (-inf: singular).
        random_d: The criterion of random N-pose sets of the candidates.
        expected_rel_std: Predicted relative standard deviation of each parameter.
        n_modes: Modes measured per pose (K).
        rel_noise: Relative frequency standard deviation assumed.
        warnings: Candidates dropped, singular designs.
        feasibility: ``{"drawn": ..., "feasible": ..., "notes": [...]}``: how the
            candidates were screened (empty when the check was off).
    """

    spec: ModelSpec
    params: tuple[Parameter, ...]
    poses: np.ndarray
    chosen: np.ndarray
    candidates: np.ndarray
    d_criterion: float
    random_d: np.ndarray
    expected_rel_std: np.ndarray
    n_modes: int
    rel_noise: float
    warnings: tuple[str, ...] = ()
    feasibility: dict = field(default_factory=dict)

    @property
    def random_median_d(self) -> float:
        """Median D-criterion of the random N-pose sets."""
        finite = np.where(np.isfinite(self.random_d), self.random_d, -np.inf)
        return float(np.median(finite))

    @property
    def expected_std(self) -> np.ndarray:
        """Predicted standard deviation of each parameter [SI]."""
        return np.array([p.value for p in self.params]) * self.expected_rel_std


def candidate_poses(spec: ModelSpec, n: int, seed: int = 0) -> np.ndarray:
    """``n`` poses drawn uniformly inside the joint ranges (default range ``[-pi, pi]``).

    Args:
        spec: The model.
        n: Number of poses.
        seed: Seed of the draw.
    """
    if n < 1:
        raise ArgumentError(f"needs at least 1 candidate, got {n}", field="candidates")
    rng = np.random.default_rng(seed)
    lo, hi = np.array([spec.joint_range(j) for j in spec.joint_names]).T
    return rng.uniform(lo, hi, size=(n, len(lo)))


#: Draws per wanted candidate before giving up on a model whose poses are almost all infeasible.
MAX_DRAWS_PER_CANDIDATE = 50
#: Most candidate poses of a design: each holds its model (M, K, factors) and its Fisher
#: block, about 7.4 kB measured on the paper model (6 joints, isolator, the feasibility draws
#: included: 7.4 GB at 1e6), 0.37 GB at the cap.
MAX_CANDIDATES = 50_000
#: Peak memory per candidate [bytes] (measured, as above).
BYTES_PER_CANDIDATE = 7.4e3


def _check_count(n: int) -> None:
    if n > MAX_CANDIDATES:
        raise ArgumentError(
            f"{n} candidates would need about {BYTES_PER_CANDIDATE * n / 1e9:.2g} GB; at most "
            f"{MAX_CANDIDATES} (about {BYTES_PER_CANDIDATE * MAX_CANDIDATES / 1e9:.2g} GB)",
            field="candidates",
        )


def _feasible_candidates(spec: ModelSpec, n: int, seed: int = 0) -> tuple[np.ndarray, dict]:
    """``n`` feasible poses drawn uniformly inside the joint ranges (rejection sampling).

    Args:
        spec: The model.
        n: Number of feasible poses wanted.
        seed: Seed of the draw.

    Returns:
        The poses ``(n, n_joints)`` and ``{"drawn", "feasible", "notes"}``.

    Raises:
        ArgumentError: fewer than ``n`` feasible poses in ``MAX_DRAWS_PER_CANDIDATE * n`` draws.
    """
    from platvib.analysis.feasibility import draw_feasible

    if n < 1:
        raise ArgumentError(f"needs at least 1 candidate, got {n}", field="candidates")
    rng = np.random.default_rng(seed)
    lo, hi = np.array([spec.joint_range(j) for j in spec.joint_names]).T
    budget = MAX_DRAWS_PER_CANDIDATE * n

    def batch(need, rate, drawn):  # enough for what is missing at the last batch's rate
        if rate is None:
            return n
        return int(min(max(need / max(rate, 0.02) * 1.2, 16), budget - drawn + 1))

    cand, drawn, notes = draw_feasible(
        spec, n, lambda k: rng.uniform(lo, hi, size=(k, len(lo))), batch, budget
    )
    if len(cand) < n:
        raise ArgumentError(
            f"only {len(cand)} of {drawn} drawn poses are feasible (links above the floor, out "
            f"of the platform and of each other), fewer than the {n} candidates asked",
            field="candidates",
        )
    return cand, {"drawn": drawn, "feasible": n, "notes": list(notes)}


def _fisher_blocks(
    spec: ModelSpec,
    params: Sequence[Parameter],
    poses: np.ndarray,
    n_modes: int,
    rel_noise: float = 1e-3,
) -> tuple[np.ndarray, np.ndarray]:
    """Weighted sensitivities of the first K frequencies at each pose.

    Args:
        spec: The model (rigid / gravity-free already applied).
        params: The parameters.
        poses: Arm joint values, ``(N, n_joints)`` [rad or m].
        n_modes: The lowest modes measured per pose (K).
        rel_noise: Relative standard deviation of a measured frequency.

    Returns:
        ``S_w`` ``(N, K, n_params)`` = ``(d f / d ln p) / (rel_noise f)``, and a mask of the
        poses where the model is statically stable (unstable rows are zero).
    """
    pm = PoseModels(spec, params, poses)
    if not 1 <= n_modes <= pm.n:
        raise ArgumentError(f"needs 1 to {pm.n} modes, got {n_modes}", field="n_modes")
    kt = pm.linv @ pm.stiffness(pm.p0) @ pm.linv.transpose(0, 2, 1)
    lam = np.linalg.eigvalsh(kt)
    stable = np.all(lam > 0, axis=1)
    s_w = np.zeros((pm.n_poses, n_modes, len(params)))
    if np.any(stable):
        f, _, dfdp = pm.subset(stable).undamped(pm.p0)
        s_w[stable] = dfdp[:, :n_modes] / (rel_noise * f[:, :n_modes, None])
    return s_w, stable


def d_criterion(info: np.ndarray) -> np.ndarray:
    """``log det`` of information matrices; -inf where singular.

    Args:
        info: Fisher information matrices, ``(..., P, P)``.
    """
    sign, logdet = np.linalg.slogdet(info)
    return np.where(sign > 0, logdet, -np.inf)


def _greedy_exchange(blocks: np.ndarray, n: int, max_passes: int = 50) -> np.ndarray:
    """Indices of n distinct candidates maximising log det of the summed blocks."""
    m, p, _ = blocks.shape
    ridge = 1e-9 * np.trace(blocks.mean(axis=0)) / p * np.eye(p)
    chosen: list[int] = []
    info = ridge.copy()
    for _ in range(n):
        score = d_criterion(info[None] + blocks)
        score[chosen] = -np.inf
        best = int(np.argmax(score))
        chosen.append(best)
        info = info + blocks[best]
    current = float(d_criterion(info))
    for _ in range(max_passes):
        improved = False
        for slot in range(n):
            base = info - blocks[chosen[slot]]
            score = d_criterion(base[None] + blocks)
            score[chosen] = -np.inf
            best = int(np.argmax(score))
            if score[best] > current + 1e-10 * max(1.0, abs(current)):
                chosen[slot] = best
                info = base + blocks[best]
                current = float(score[best])
                improved = True
        if not improved:
            break
    return np.array(chosen, dtype=int)


def _candidate_array(spec: ModelSpec, candidates, seed: int, feasible: bool):
    """The candidate poses, the screening's record and its warnings."""
    from platvib.analysis.feasibility import check_poses

    if isinstance(candidates, (int, np.integer)):
        _check_count(int(candidates))
        if not feasible:
            return candidate_poses(spec, int(candidates), seed), {}, []
        cand, info = _feasible_candidates(spec, int(candidates), seed)
        warn = []
        if info["drawn"] > info["feasible"]:
            warn.append(
                f"{info['drawn'] - info['feasible']} of {info['drawn']} drawn poses dropped: "
                "a link below the floor, in the platform, in another link or out of range"
            )
        return cand, info, warn
    cand = np.atleast_2d(np.asarray(candidates, dtype=float))
    if cand.ndim != 2 or cand.shape[1] != len(spec.joint_names) or not np.all(np.isfinite(cand)):
        raise DataError(
            f"candidate poses must be finite, {len(spec.joint_names)} joint values each",
            field="candidates",
        )
    _check_count(len(cand))
    if not feasible:
        return cand, {}, []
    res = check_poses(spec, cand)
    info = {"drawn": len(cand), "feasible": int(res.feasible.sum()), "notes": list(res.notes)}
    warn = [f"candidates: {res.summary()}; dropped"] if not res.feasible.all() else []
    return cand[res.feasible], info, warn


def design(
    spec: ModelSpec,
    n_poses: int,
    *,
    candidates: int | np.ndarray = 2000,
    n_modes: int = 4,
    params: Sequence[Parameter] | None = None,
    joints: Sequence[str] | None = None,
    rel_noise: float = 1e-3,
    seed: int = 0,
    n_random: int = 200,
    feasible: bool = True,
) -> DesignResult:
    """Choose N poses that maximise the D-criterion of the first K modes' frequencies.

    Args:
        spec: The model (rigid / gravity-free already applied).
        n_poses: Poses to measure (N).
        candidates: A number M of candidates drawn inside the joint ranges, or the
            candidate poses themselves ``(M, n_joints)`` (e.g. a sweep's joint columns).
        n_modes: Modes measured per pose (K, the lowest ones).
        params: The parameters (default: the stiffness of ``joints``, all by default).
        joints: Joints (and ``isolator``) whose stiffness is to be determined.
        rel_noise: Relative standard deviation of a measured frequency.
        seed: Seed of the candidate draw and of the random comparison sets.
        n_random: Random N-pose sets for the comparison median.
        feasible: Keep only poses the robot can take (default; False: every pose in range).

    Raises:
        ArgumentError: N < 1, fewer candidates than N, K out of range.
    """
    if params is None:
        params = select_parameters(spec, ("stiffness",), joints)
    params = tuple(params)
    if n_poses < 1:
        raise ArgumentError(f"needs at least 1 pose, got {n_poses}", field="n_poses")
    if not rel_noise > 0:
        raise ArgumentError(f"must be positive, got {rel_noise}", field="rel_noise")
    cand, screened, warnings = _candidate_array(spec, candidates, seed, feasible)
    if len(cand) == 0:
        raise ArgumentError("no candidate pose is feasible", field="candidates")
    s_w, stable = _fisher_blocks(spec, params, cand, n_modes, rel_noise)
    if not np.all(stable):
        warnings.append(f"{int((~stable).sum())} statically unstable candidates dropped")
    cand, s_w = cand[stable], s_w[stable]
    if len(cand) < n_poses:
        raise ArgumentError(
            f"{len(cand)} usable candidates for {n_poses} poses", field="candidates"
        )
    if n_poses * n_modes < len(params):
        warnings.append(
            f"{n_poses} poses x {n_modes} modes < {len(params)} parameters: the information "
            "is singular; measure more"
        )
    blocks = np.einsum("mkp,mkq->mpq", s_w, s_w)
    chosen = _greedy_exchange(blocks, n_poses)
    info = blocks[chosen].sum(axis=0)
    crit = float(d_criterion(info))
    rng = np.random.default_rng(seed + 1)
    sets = np.array([rng.choice(len(cand), n_poses, replace=False) for _ in range(n_random)])
    random_d = d_criterion(blocks[sets].sum(axis=1))
    if np.isfinite(crit):
        rel = np.sqrt(np.clip(np.diag(np.linalg.inv(info)), 0, None))
    else:
        rel = np.full(len(params), np.inf)
        warnings.append("the chosen poses cannot determine every parameter (singular design)")
    return DesignResult(
        spec=spec,
        params=params,
        poses=cand[chosen],
        chosen=chosen,
        candidates=cand,
        d_criterion=crit,
        random_d=random_d,
        expected_rel_std=rel,
        n_modes=n_modes,
        rel_noise=rel_noise,
        warnings=tuple(warnings),
        feasibility=screened,
    )
