"""Model updating: weighted nonlinear least squares of the parameters to measured modes.

The residuals are ``(f_model - f_measured) / std_hz`` for every measured mode (and
``(zeta_model - zeta_measured) / std`` for measured damping ratios when damping is fitted),
minimised over ``ln p`` by scipy's ``least_squares`` (trust region) with the analytic
sensitivities of :mod:`platvib.apps.identify.sensitivity`.

Honest output: the covariance of ``ln p`` is ``(J^T J)^-1`` of the weighted Jacobian at the
solution, written with its singular values ``s_i`` and right singular vectors ``v_i`` as
``var(ln p_j) = sum_i v_ij^2 / s_i^2``; a direction with ``s_i < 1e-9 s_max`` carries no
information and a parameter with weight on it has an unbounded standard deviation. When the
scatter exceeds the stated ``std_hz`` (``chi2 / dof > 1``) the standard deviations are
widened by ``sqrt(chi2 / dof)``, never narrowed. A parameter is *identifiable* when its
standard deviation is below a limit that suits its kind (:class:`Limits`): a stiffness (or a
damping coefficient) by its relative standard deviation (default 1 %, 10 % for a damping
coefficient); a damping ratio by its absolute one (default 0.005, or 10 % of it if that is
larger), since a ratio of 0.15 known to +-0.002 is determined although that is 1.3 %.
Any other parameter is reported as not identifiable: the
data barely move it, and the updated model file keeps the value it had. Every parameter the data
see at all is fitted (holding a weakly determined one at a wrong value would bias the
others); every standard deviation is the marginal one of all of them together. A
non-identifiable parameter's fitted value is reported apart (``fitted``), never as the
answer: ``parameters`` and the updated file give it its model value, and the residuals and
chi-square of that *updated* model (``updated_after_hz``, ``updated_chi2``) are reported beside
the fit's own, so that what is printed, written and reported is one model.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from platvib.apps.identify.data import ModalData
from platvib.apps.identify.sensitivity import Parameter, PoseModels, select_parameters
from platvib.errors import ArgumentError, DataError
from platvib.model.spec import ModelSpec

__all__ = ["FitResult", "Limits", "fit", "updated_spec"]

#: Singular values below this fraction of the largest carry no information.
RCOND = 1e-9
#: Default identifiability limit: largest relative standard deviation (1 sigma).
MAX_REL_STD = 0.01
#: The fit keeps every parameter within this factor of its start.
BOUND_FACTOR = 100.0
#: Default identifiability limit of a damping ratio: largest absolute standard deviation.
MAX_ZETA_STD = 0.005
#: ... or this fraction of the ratio, if larger; also the relative limit of a damping coefficient.
MAX_DAMPING_REL_STD = 0.1


@dataclass(frozen=True)
class Limits:
    """Identifiability limits per kind of parameter (1 sigma).

    Attributes:
        stiffness_rel: Largest relative std of a stiffness.
        zeta_abs: Largest absolute std of a damping ratio (or ``damping_rel`` of it if larger).
        damping_rel: Largest relative std of a damping coefficient; also the relative
            alternative for a damping ratio.
    """

    stiffness_rel: float = MAX_REL_STD
    zeta_abs: float = MAX_ZETA_STD
    damping_rel: float = MAX_DAMPING_REL_STD

    def __post_init__(self):
        for name in ("stiffness_rel", "zeta_abs", "damping_rel"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ArgumentError(f"must be a positive number, got {v!r}", field=name)

    def identifiable(self, params, values: np.ndarray, rel: np.ndarray) -> np.ndarray:
        """Per parameter: is its std within the limit of its kind.

        Args:
            params: The parameters (their ``kind``).
            values: Their fitted values [SI].
            rel: Their relative standard deviations.
        """
        out = np.zeros(len(params), dtype=bool)
        for i, p in enumerate(params):
            if not math.isfinite(rel[i]):
                continue
            if p.kind == "stiffness":
                out[i] = rel[i] <= self.stiffness_rel
            elif p.kind == "damping_ratio":
                out[i] = values[i] * rel[i] <= max(self.zeta_abs, self.damping_rel * values[i])
            else:
                out[i] = rel[i] <= self.damping_rel
        return out

    def describe(self) -> str:
        """The limits in words (for the report)."""
        return (
            f"stiffness: relative std <= {100 * self.stiffness_rel:g} %; damping ratio: std <= "
            f"{self.zeta_abs:g} or {100 * self.damping_rel:g} % of it; damping coefficient: "
            f"relative std <= {100 * self.damping_rel:g} %"
        )


@dataclass(frozen=True, eq=False)
class FitResult:
    """The result of :func:`fit`.

    Attributes:
        spec: The model as analysed (before the update).
        data: The measurements.
        params: The fitted parameters (with their values before the update).
        values: Fitted values [SI].
        std: Standard deviations [SI] (inf: not determined at all).
        rel_std: Relative standard deviations (of ``ln p``).
        identifiable: Per parameter: determined to ``max_rel_std`` or better.
        singular_values: Of the weighted, log-scaled sensitivity matrix.
        singular_vectors: Its right singular vectors (rows), in parameter order.
        index: Model mode (0-based) paired with each measurement.
        before_hz: Model frequency of each measurement before the update [Hz].
        after_hz: The same after [Hz].
        residual_hz: ``after_hz - frequency_hz`` [Hz].
        damping_before: Model damping ratio per measurement before (NaN if not measured).
        damping_after: The same after.
        chi2: Sum of squared weighted residuals (frequencies and damping ratios).
        dof: Measurements minus parameters.
        scale: Factor applied to the standard deviations (``max(1, sqrt(chi2/dof))``).
        warnings: Mode-order crossings, defaults assumed, bounds reached.
        max_rel_std: The stiffness identifiability limit used (``limits.stiffness_rel``).
        nfev: Model evaluations of the fit.
        limits: The identifiability limits used, per kind.
        updated_after_hz: Model frequency of each measurement with the updated model (fitted
            where identifiable, kept where not): the model the updated file holds [Hz].
        updated_damping_after: Its damping ratio per measurement (NaN if not measured).
        updated_chi2: Chi-square of the updated model against the data.
    """

    spec: ModelSpec
    data: ModalData
    params: tuple[Parameter, ...]
    values: np.ndarray
    std: np.ndarray
    rel_std: np.ndarray
    identifiable: np.ndarray
    singular_values: np.ndarray
    singular_vectors: np.ndarray
    index: np.ndarray
    before_hz: np.ndarray
    after_hz: np.ndarray
    residual_hz: np.ndarray
    damping_before: np.ndarray
    damping_after: np.ndarray
    chi2: float
    dof: int
    scale: float
    warnings: tuple[str, ...] = ()
    max_rel_std: float = MAX_REL_STD
    nfev: int = 0
    limits: Limits = field(default_factory=Limits)
    updated_after_hz: np.ndarray | None = None
    updated_damping_after: np.ndarray | None = None
    updated_chi2: float = math.nan
    _extra: dict = field(default_factory=dict, repr=False)

    @property
    def names(self) -> list[str]:
        """Parameter names (``theta2.stiffness``, ...)."""
        return [p.name for p in self.params]

    @property
    def residual_rms_hz(self) -> float:
        """RMS of the frequency residuals after the update [Hz]."""
        return float(np.sqrt(np.mean(self.residual_hz**2)))

    @property
    def updated_residual_rms_hz(self) -> float:
        """RMS of the frequency residuals of the updated model (the one written) [Hz]."""
        after = self.after_hz if self.updated_after_hz is None else self.updated_after_hz
        return float(np.sqrt(np.mean((after - self.data.frequency_hz) ** 2)))

    @property
    def initial(self) -> np.ndarray:
        """Parameter values before the update [SI]."""
        return np.array([p.value for p in self.params])

    def updated_values(self) -> dict[str, float]:
        """Values the updated model takes: fitted where identifiable, else as before."""
        return {
            p.name: float(v if ok else p.value)
            for p, v, ok in zip(self.params, self.values, self.identifiable)
        }

    def updated_spec(self) -> ModelSpec:
        """The analysed model with the identifiable parameters updated."""
        return updated_spec(self.spec, self.params, self.updated_values())


def updated_spec(
    spec: ModelSpec, params: Sequence[Parameter], values: dict[str, float]
) -> ModelSpec:
    """A model with parameter values replaced (joints by name, ``isolator``).

    Args:
        spec: The model.
        params: The parameters (as :func:`select_parameters` gives them).
        values: New values by parameter name [SI].
    """
    import dataclasses

    changes: dict[str, dict[str, float]] = {}
    for p in params:
        if p.name in values:
            changes.setdefault(p.owner, {})[p.kind] = float(values[p.name])
    iso = changes.pop("isolator", None)
    if iso:
        spec = spec.with_isolator(**iso)
    if not changes:
        return spec
    joints = [
        dataclasses.replace(j, **changes[j.name]) if j.name in changes else j for j in spec.joints
    ]
    if spec.arm is not None:
        return dataclasses.replace(spec, arm=spec.arm.with_joint_data(joints))
    return dataclasses.replace(spec, links=tuple(joints))


def _match_modes(data: ModalData, pm: PoseModels, phi: np.ndarray) -> np.ndarray:
    """The model mode (0-based) of each measurement: by order, or by MAC with shapes.

    With ``shape_<dof>`` columns the measured modes of a pose are assigned one-to-one to the
    model modes that maximise the sum of MAC values (Hungarian assignment) over the measured
    DOFs; without them, measured mode r is model mode r.

    Args:
        data: The measurements.
        pm: The model at the measured poses.
        phi: Mass-normalised model shapes at every pose, ``(n_poses, n, n)``.
    """
    index = data.mode - 1
    if data.shapes is None or not data.shape_dofs:
        return index.copy()
    from scipy.optimize import linear_sum_assignment

    rows = [pm.free_names.index(d) for d in data.shape_dofs]
    index = index.copy()
    for pose in range(pm.n_poses):
        meas = np.flatnonzero(data.pose == pose)
        a = data.shapes[meas]  # (k, d)
        b = phi[pose][rows]  # (d, n)
        num = (a @ b) ** 2
        den = np.sum(a * a, axis=1)[:, None] * np.sum(b * b, axis=0)[None, :]
        mac = num / np.where(den > 0, den, np.inf)
        r, c = linear_sum_assignment(-mac)
        index[meas[r]] = c
    return index


class _Problem:
    """Weighted residuals and Jacobian in ``x = ln p`` (cached for the last x)."""

    def __init__(self, data: ModalData, pm: PoseModels, with_damping: bool):
        self.data, self.pm = data, pm
        self.sigma = data.frequency_std()
        self.index = data.mode - 1
        self.damp = None
        if with_damping:
            z = data.damping_ratio
            if z is None:
                raise DataError(
                    "fitting damping needs a damping_ratio column",
                    file=data.source,
                    field="damping_ratio",
                )
            rows = np.flatnonzero(np.isfinite(z))
            self.damp = (rows, z[rows], data.damping_std_or_default()[rows])
        self._x = None

    def evaluate(self, x: np.ndarray):
        if self._x is not None and np.array_equal(x, self._x):
            return self._last
        v = np.exp(x)
        f, phi, dfdp = self.pm.undamped(v)
        d = self.data
        r = (f[d.pose, self.index] - d.frequency_hz) / self.sigma
        jac = dfdp[d.pose, self.index] / self.sigma[:, None]
        zeta = None
        if self.damp is not None:
            rows, zm, zs = self.damp
            zeta, dz = self.pm.damping_ratios(v, phi)
            zr = zeta[d.pose[rows], self.index[rows]]
            jz = dz[d.pose[rows], self.index[rows]]
            r = np.concatenate([r, np.nan_to_num((zr - zm) / zs, nan=1e6)])
            jac = np.vstack([jac, np.nan_to_num(jz / zs[:, None])])
        self._x = x.copy()
        self._last = (r, jac, f, phi, zeta)
        return self._last

    def residuals(self, x):
        return self.evaluate(x)[0]

    def jacobian(self, x):
        return self.evaluate(x)[1]


def _covariance(jac: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Relative standard deviations from the SVD of the weighted Jacobian (see module)."""
    _, s, vt = np.linalg.svd(jac, full_matrices=False)
    if s.size == 0 or s[0] == 0:
        return np.full(jac.shape[1], np.inf), s, vt
    ok = s > RCOND * s[0]
    var = np.sum(vt[ok] ** 2 / s[ok, None] ** 2, axis=0)
    null = np.sum(vt[~ok] ** 2, axis=0) if np.any(~ok) else np.zeros(jac.shape[1])
    rel = np.sqrt(var)
    rel[null > 1e-6] = np.inf
    return rel, s, vt


def fit(
    spec: ModelSpec,
    data: ModalData,
    params: Sequence[Parameter] | None = None,
    *,
    kinds: Sequence[str] = ("stiffness",),
    joints: Sequence[str] | None = None,
    max_rel_std: float = MAX_REL_STD,
    limits: Limits | None = None,
) -> FitResult:
    """Fit parameters of a model to measured modes.

    Args:
        spec: The model (rigid / gravity-free already applied, as measured).
        data: The measured modes (:func:`platvib.apps.identify.data.read_modal_csv`).
        params: The parameters (default: :func:`select_parameters` of ``kinds``, ``joints``).
        kinds: ``("stiffness",)`` or ``("stiffness", "damping")``.
        joints: Joints (and ``isolator``) whose parameters are fitted (default: all).
        max_rel_std: Identifiability limit on the relative std of a stiffness (ignored when
            ``limits`` is given).
        limits: Identifiability limits per kind (default: :class:`Limits` with
            ``stiffness_rel = max_rel_std``).

    Raises:
        DataError: fewer measurements than parameters, data for another model.
        UnstableError: the model is unstable at a measured pose.
    """

    if limits is None:
        limits = Limits(stiffness_rel=max_rel_std)
    if params is None:
        params = select_parameters(spec, kinds, joints)
    params = tuple(params)
    if tuple(data.joint_names) != tuple(spec.joint_names):
        raise DataError(
            f"the data's joints {list(data.joint_names)} are not the model's "
            f"{list(spec.joint_names)}",
            file=data.source,
        )
    with_damping = any(p.kind != "stiffness" for p in params)
    pm = PoseModels(spec, params, data.poses)
    if data.mode.max() > pm.n:
        raise DataError(
            f"mode {int(data.mode.max())} beyond the model's {pm.n} free DOFs",
            file=data.source,
            field="mode",
        )
    prob = _Problem(data, pm, with_damping)
    x0 = np.log(pm.p0)
    n_res = len(prob.residuals(x0))
    if n_res < len(params):
        raise DataError(
            f"{n_res} measurements cannot determine {len(params)} parameters "
            f"({', '.join(p.name for p in params)}): measure more modes or poses, or fit fewer "
            "(joints)",
            file=data.source,
        )
    _, _, f0, phi0, zeta0 = prob.evaluate(x0)
    prob.index = _match_modes(data, pm, phi0)
    before = f0[data.pose, prob.index]
    damp_before = _damping_per_row(data, prob.index, zeta0)
    # parameters the data do not see at all (a null direction) are not moved
    fixed = ~np.isfinite(_covariance(prob.jacobian(x0))[0])
    free = ~fixed
    lo, hi = x0 - math.log(BOUND_FACTOR), x0 + math.log(BOUND_FACTOR)
    x, nfev = _solve(prob, x0, free, lo, hi)
    r, jac, f1, phi1, zeta1 = prob.evaluate(x)
    return _result(
        (spec, data, params, pm, prob),
        (x, r, jac, f1, phi0, phi1, zeta1, before, damp_before),
        limits=limits,
        nfev=nfev,
        bounds=(lo, hi),
        fixed=fixed,
    )


def _solve(prob: _Problem, x0, free, lo, hi) -> tuple[np.ndarray, int]:
    """Least squares over the free ``ln p``, re-pairing by MAC until the pairing settles."""
    from scipy.optimize import least_squares

    x, nfev = x0.copy(), 0
    for _ in range(3):  # refit while MAC matching changes
        if np.any(free):
            sol = least_squares(
                lambda z: prob.residuals(_embed(x0, free, z)),
                x[free],
                jac=lambda z: prob.jacobian(_embed(x0, free, z))[:, free],
                bounds=(lo[free], hi[free]),
                method="trf",
                xtol=1e-14,
                ftol=1e-14,
                gtol=1e-14,
                max_nfev=200,
            )
            x, nfev = _embed(x0, free, sol.x), nfev + sol.nfev
        new = _match_modes(prob.data, prob.pm, prob.evaluate(x)[3])
        if np.array_equal(new, prob.index):
            break
        prob.index = new
    return x, nfev


def _embed(x0: np.ndarray, free: np.ndarray, z: np.ndarray) -> np.ndarray:
    x = x0.copy()
    x[free] = z
    return x


def _damping_per_row(data: ModalData, index: np.ndarray, zeta) -> np.ndarray:
    out = np.full(data.n, np.nan)
    if zeta is not None and data.damping_ratio is not None:
        out = zeta[data.pose, index]
        out = np.where(np.isfinite(data.damping_ratio), out, np.nan)
    return out


def _result(problem, solution, *, limits, nfev, bounds, fixed) -> FitResult:
    """Assemble the honest output of a converged fit (std, identifiability, warnings)."""
    spec, data, params, pm, prob = problem
    x, r, jac, f1, phi0, phi1, zeta1, before, damp_before = solution
    lo, hi = bounds
    chi2 = float(r @ r)
    rel, s, vt = _covariance(jac)
    n_eff = int(np.sum(s > RCOND * s[0])) if s.size else 0
    dof = len(r) - n_eff
    scale = max(1.0, math.sqrt(chi2 / dof)) if dof > 0 else 1.0
    rel = rel * scale
    values = np.exp(x)
    ident = limits.identifiable(params, values, rel)
    warnings = _warnings(data, pm, prob.index, phi0, phi1, f1)
    if data.std_hz is None:
        warnings.insert(0, "no std_hz column: assumed 0.1 % of each frequency")
    if prob.damp is not None and data.damping_std is None:
        warnings.insert(0, "no damping_ratio_std column: assumed 10 % of each damping ratio")
    for p, xi, a, b, held, ok in zip(params, x, lo, hi, fixed, ident):
        if held:
            warnings.append(f"{p.name}: no measured mode depends on it; kept at its model value")
        elif min(xi - a, b - xi) < 1e-6 and ok:
            warnings.append(
                f"{p.name} reached the fit's bound ({BOUND_FACTOR:g}x its model value): "
                "the model and the data disagree more than a stiffness can explain"
            )
    if dof > 0 and chi2 / dof > 4.0:
        warnings.append(
            f"chi2/dof = {chi2 / dof:.3g}: the model cannot fit the data within std_hz "
            "(wrong mode pairing, missing physics or optimistic std); std widened by "
            f"{scale:.3g}"
        )
    after = f1[data.pose, prob.index]
    upd_after, upd_damp, upd_chi2 = after, _damping_per_row(data, prob.index, zeta1), chi2
    if not ident.all():  # the model the file holds: kept parameters at their model values
        x_upd = np.where(ident, x, np.log(pm.p0))
        r_u, _, f_u, _, zeta_u = prob.evaluate(x_upd)
        upd_after, upd_chi2 = f_u[data.pose, prob.index], float(r_u @ r_u)
        upd_damp = _damping_per_row(data, prob.index, zeta_u)
    return FitResult(
        spec=spec,
        data=data,
        params=params,
        values=values,
        std=values * rel,
        rel_std=rel,
        identifiable=ident,
        singular_values=s,
        singular_vectors=vt,
        index=prob.index.copy(),
        before_hz=before,
        after_hz=after,
        residual_hz=after - data.frequency_hz,
        damping_before=damp_before,
        damping_after=_damping_per_row(data, prob.index, zeta1),
        chi2=chi2,
        dof=dof,
        scale=scale,
        warnings=tuple(warnings),
        max_rel_std=limits.stiffness_rel,
        nfev=nfev,
        limits=limits,
        updated_after_hz=upd_after,
        updated_damping_after=upd_damp,
        updated_chi2=upd_chi2,
    )


def _warnings(data, pm, index, phi0, phi1, f1) -> list[str]:
    """Mode-order crossings between the data, the model before and after the update."""
    out = []
    shapes = data.shapes is not None and len(data.shape_dofs) > 0
    for pose in range(pm.n_poses):
        rows = np.flatnonzero(data.pose == pose)
        q = np.round(pm.q[pose], 4).tolist()
        if shapes:
            for i in rows:
                if index[i] != data.mode[i] - 1:
                    out.append(
                        f"pose {pose + 1} (q = {q}): measured mode {data.mode[i]} pairs with "
                        f"model mode {index[i] + 1} by MAC (mode-order crossing)"
                    )
        else:
            # track the model's modes from before to after the update by mass-weighted MAC
            overlap = np.abs(phi0[pose].T @ pm.M[pose] @ phi1[pose])
            for i in rows:
                r = data.mode[i] - 1
                moved = int(np.argmax(overlap[r]))
                if moved != r and overlap[r, moved] > 0.5:
                    out.append(
                        f"pose {pose + 1} (q = {q}): the update moves the model's mode {r + 1} "
                        f"to position {moved + 1} (mode-order crossing): pairing by order may "
                        "be wrong; give shape_<dof> columns to pair by MAC"
                    )
        order = np.argsort(data.mode[rows])
        fm = data.frequency_hz[rows][order]
        if np.any(np.diff(fm) < 0):
            out.append(
                f"pose {pose + 1} (q = {q}): measured frequencies do not ascend with the mode "
                "number"
            )
    return out
