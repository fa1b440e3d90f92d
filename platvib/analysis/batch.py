"""The vectorised batch engine: modes, peak tool response and sag of many configurations at once.

For an arm given by a D-H table, every quantity of :func:`platvib.analysis.linear.linearize` is
computed for a whole stack of ``N`` configurations in numpy, without a Python loop per
configuration (only loops over links and joints):

- forward kinematics of the chain (platform frame, mount, D-H rows) for all rows at once;
- the mass matrix (the seed paper's ``M = sum_i m_i Jv_i^T Jv_i + Jw_i^T R_i I_i R_i^T Jw_i``)
  from composite bodies, as in the CRBA: with the joint twists ``S_j`` about the arm base and
  ``h_k = I^c_k S_k`` the momentum of links k..n under a unit rate of joint k,
  ``M_jk = S_j . h_k`` (``j <= k``); the platform DOFs (vertical translations) are filled
  in closed form (``M[z, k]`` is the vertical part of ``h_k``);
- the generalised gravity ``g = dV/dq`` and the gravity stiffness ``dg/dq`` as the Hessian of
  ``V = g sum_i m_i z_ci(q)``: with ``W_k`` the linear part of ``h_k`` (the mass-weighted CoM
  Jacobian of links k..n), ``d2V/dq_j dq_k = g e_z . (a_j x W_k)`` for ``j <= k`` and
  revolute ``j`` (zero for prismatic ``j``);
- the tool Jacobian, the design's damping rule (:func:`platvib.model.damping.joint_damping`
  on ``M_ii(q)``);
- batch Cholesky reduction ``Kt = L^-1 K L^-T`` (numpy over the stack, one operation per
  matrix entry) and ``numpy.linalg.eigvalsh`` on the stack
  (natural frequencies), ``numpy.linalg.eig`` of the first-order matrices (damping ratios),
  and the peak of ``|ee_z / input|`` over a frequency grid by complex modal superposition
  ``(K + sC + s^2 M)^-1 = L^-T sum_r v_r v_r^T / (a_r (s - lambda_r)) L^-1`` with
  ``a_r = v_r^T (2 lambda_r I + Ct) v_r`` (exact for a symmetric quadratic eigenproblem with
  simple eigenvalues); a row with two eigenvalues within 1e-2 of each other (relative: equal
  frequencies, a critically damped mode) is solved directly on the grid,
  ``(K + sC + s^2 M) q = (b_k + s b_c + s^2 b_m) x``, as :func:`platvib.analysis.frf.frf` does.

Each row equals what :func:`platvib.analysis.modes.modes` (and
:func:`platvib.analysis.frf.frf` for the peak)
give on the Pinocchio path for that configuration; the tests check it to 1e-9, repeated
frequencies and critical damping included. One exception: the effective-mass fractions of
modes with a repeated frequency are not unique (any basis of their common eigenspace is a
set of mode shapes; only their sum is defined), and for nearly repeated ones they are
ill-conditioned (the two paths differ by about 5e-18 / the relative frequency separation
in the tests), so ``mass_frac`` of such modes matches :func:`platvib.analysis.modes.modes` only in
sum (to 1e-9 individually from a separation of about 1e-8 up).

A model whose arm is not a D-H table (``spec.links`` empty: a URDF arm) takes its matrices
from Pinocchio instead, one set of Pinocchio calls per configuration into stacked arrays
(:func:`platvib.analysis.linear.linearize_stack`, the kernel of ``linearize`` for N poses:
each row's free block is ``linearize``'s ``M``, ``C``, ``K`` bit for bit), and goes through
the same stacked modal pipeline from the Cholesky reduction on. Only a rocking
(heave-pitch-roll) platform, whose mount and tyre springs are blocks and whose input is one
column per wheel, is evaluated one configuration at a time
(:func:`platvib.analysis.batch_fallback.fallback_evaluate`); so are, on any model, the few
rows whose spectrum is too wide for one direct solve.

Example:
    >>> import numpy as np
    >>> from platvib.model.spec import load_model
    >>> from platvib.analysis.batch import BatchEngine
    >>> engine = BatchEngine(load_model("paper").rigid())
    >>> table = engine.frame(np.zeros((3, 6)) + 0.3, fields=("f",))
    >>> list(table.columns[:8])
    ['theta1', 'theta2', 'theta3', 'theta4', 'theta5', 'theta6', 'f1_hz', 'f2_hz']
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from platvib.analysis.batch_fallback import fallback_evaluate
from platvib.analysis.batch_peaks import PeakInputs, peak_ee_z
from platvib.analysis.conditioning import wide_rows
from platvib.analysis.linear import linearize_stack
from platvib.analysis.modes import damped_modes, select_rows
from platvib.analysis.statespace import first_order
from platvib.constants import TWO_PI
from platvib.errors import ArgumentError
from platvib.model.damping import spring_table
from platvib.model.names import sweep_columns
from platvib.model.spec import ModelSpec

__all__ = [
    "BatchEngine",
    "BatchMatrices",
    "BLOCK",
    "CLOSE_EIGENVALUES",
    "column_names",
    "evaluate",
    "FIELDS",
    "is_dh_arm",
    "parse_fields",
    "TWO_PI",
]


#: Configurations evaluated together inside the engine (larger inputs are split).
BLOCK = 4096
#: Field groups a sweep can compute (``--fields``), in column order.
FIELDS = ("f", "zeta", "mass", "peak", "sag")
_FIELD_HELP = {
    "f": "natural frequencies f1_hz ... fN_hz [Hz]",
    "zeta": "damping ratios zeta1 ... zetaN of the damped modes",
    "mass": "effective-mass fractions mass_frac1 ... mass_fracN (for modes with a repeated "
    "frequency only their sum is defined: the split between them is arbitrary)",
    "peak": "peak_ee_z [m/m]: the true maximum of |ee_z / input| over the band (not a grid "
    "sample), its frequency peak_ee_z_hz [Hz], and peak_ee_z_at_edge (1: the maximum is the "
    "band's end, the response still rising there: not a resonance)",
    "sag": "sag_m: magnitude of the static tool sag J K_joint^-1 g (joint compliance) [m]",
}


def parse_fields(fields: str | Sequence[str] | None) -> tuple[str, ...]:
    """Field groups from ``"f,zeta"`` or a sequence, in canonical order (None: all).

    Args:
        fields: Comma-separated groups among f, zeta, mass, peak, sag, a sequence of them, or None.

    Raises:
        ArgumentError: an unknown field name (the message lists the valid ones).
    """
    if fields is None:
        return FIELDS
    items = [f.strip() for f in fields.split(",")] if isinstance(fields, str) else list(fields)
    items = [f for f in items if f]
    for f in items:
        if f not in FIELDS:
            raise ArgumentError(f"unknown field {f!r} (valid: {', '.join(FIELDS)})", field="fields")
    if not items:
        raise ArgumentError(f"no field given (valid: {', '.join(FIELDS)})", field="fields")
    return tuple(f for f in FIELDS if f in items)


def column_names(spec: ModelSpec, fields: Sequence[str] = FIELDS) -> list[str]:
    """The columns of a sweep table: joint values, then the chosen field groups.

    The computed columns' names come from :func:`platvib.model.names.sweep_columns`, which
    also reserves them: no joint may take one of them.

    Args:
        spec: The model.
        fields: Field groups (see :func:`parse_fields`).
    """
    return list(spec.joint_names) + sweep_columns(
        [g for g in FIELDS if g in fields], len(spec.free_dof_names())
    )


def is_dh_arm(spec: ModelSpec) -> bool:
    """True when the vectorised D-H kinematics build the model's matrices: a D-H arm on a
    heave-only platform.

    A URDF arm on a heave platform takes its matrices from Pinocchio
    (:func:`platvib.analysis.linear.linearize_stack`) into the same stacked modal pipeline;
    a rocking heave-pitch-roll platform is evaluated one configuration at a time.

    Args:
        spec: The model.
    """
    links = getattr(spec, "links", ())
    if not links or getattr(spec, "arm", None) is not None:
        return False
    if getattr(spec.platform, "rocking", False):
        return False
    return tuple(link.name for link in links) == tuple(spec.joint_names)


@dataclass(frozen=True, eq=False)
class BatchMatrices:
    """Full-DOF quantities of N configurations (rows of the first axis).

    Attributes:
        M_full: Mass matrices, ``(N, n_all, n_all)``.
        K_full: Spring + gravity stiffness, ``(N, n_all, n_all)``.
        C_full: Damping (diagonal), ``(N, n_all, n_all)``.
        K_spring: Spring stiffness diagonals, ``(N, n_all)``.
        gravity_load: Generalised gravity g(q), ``(N, n_all)``.
        tool_jacobian: Translational tool Jacobian, ``(N, 3, n_all)``.
        tool_position: Tool point in the ground frame, ``(N, 3)`` [m].
    """

    M_full: np.ndarray
    K_full: np.ndarray
    C_full: np.ndarray
    K_spring: np.ndarray
    gravity_load: np.ndarray
    tool_jacobian: np.ndarray
    tool_position: np.ndarray


class BatchEngine:
    """Modes of many configurations of one model variant at once.

    Args:
        spec: The model, already rigid / gravity-free as wanted (``spec.rigid()``,
            ``spec.without_gravity()``).
        frequency_hz: Frequency grid of the peak tool response [Hz] (default: 1-100 Hz,
            100 points, as :func:`platvib.analysis.frf.frf`).
        vectorised: Build the matrices by the vectorised D-H kinematics (True) or by
            Pinocchio (False: :func:`platvib.analysis.linear.linearize_stack`, one set of
            Pinocchio calls per configuration); default: vectorised when the arm is a D-H
            table. Either way a heave platform's rows go through one stacked modal pipeline;
            a rocking platform's one configuration at a time (``stacked`` is False).
    """

    def __init__(
        self,
        spec: ModelSpec,
        frequency_hz: np.ndarray | None = None,
        *,
        vectorised: bool | None = None,
    ):
        from platvib.analysis.frf import frequency_grid

        self.spec = spec
        self.frequency_hz = (
            frequency_grid() if frequency_hz is None else np.asarray(frequency_hz, dtype=float)
        )
        dh = is_dh_arm(spec)
        if vectorised and not dh:
            raise ArgumentError("the vectorised engine needs a D-H arm", field="vectorised")
        self.vectorised = dh if vectorised is None else bool(vectorised)
        #: One stacked modal pipeline over the rows (heave platforms), else one
        #: configuration at a time (a rocking platform: block springs, wheel inputs).
        self.stacked = not getattr(spec.platform, "rocking", False)
        self.joint_names = tuple(spec.joint_names)
        self.dof_names = tuple(spec.dof_names())
        self.free_names = tuple(spec.free_dof_names())
        self.input_name = spec.input_dof()
        self.n_plat = len(self.dof_names) - len(self.joint_names)
        self.free_idx = np.array([self.dof_names.index(n) for n in self.free_names], dtype=int)
        self._springs_table = spring_table(spec, self.dof_names)  # the damping rule's inputs
        if self.stacked:
            # the input is the first chain DOF (or none, under a tyre): the free DOFs are a slice
            self._free_slice = slice(int(self.free_idx[0]), None)
            tail = np.arange(self.free_idx[0], len(self.dof_names))
            if not np.array_equal(self.free_idx, tail):
                raise RuntimeError(f"internal: free DOFs {self.free_names} are not a chain tail")
        if self.vectorised:
            self._prepare_dh()

    # ------------------------------------------------------------------ set-up
    def _prepare_dh(self) -> None:
        from platvib.model.dh import pose_matrix
        from platvib.model.urdf import link_constant, link_inertial_in_joint_frame

        spec = self.spec
        base = pose_matrix(spec.platform.mount_xyz, spec.platform.mount_rpy)
        base[2, 3] += spec.platform.height
        self._r0 = base[:3, :3].copy()
        self._p0 = base[:3, 3].copy()
        self._links = []
        for link in spec.links:
            b = link_constant(link)
            com, inertia = link_inertial_in_joint_frame(link)
            self._links.append(
                (
                    link.joint == "revolute",
                    float(link.mass),
                    com,
                    inertia,
                    b[:3, :3].copy(),
                    b[:3, 3].copy(),
                )
            )
        arm_mass = sum(link.mass for link in spec.links)
        # mass carried by each platform DOF (everything above it)
        self._plat_mass = np.zeros((self.n_plat, self.n_plat))
        if self.n_plat == 2:
            m_u = spec.isolator.unsprung_mass
            above_s = spec.platform.mass + arm_mass
            self._plat_mass[:] = [[m_u + above_s, above_s], [above_s, above_s]]
        else:
            self._plat_mass[0, 0] = spec.platform.mass + arm_mass
        self._plat_weight = np.diag(self._plat_mass).copy()  # mass above each platform DOF

    # ------------------------------------------------------------------ matrices
    def matrices(self, q: np.ndarray) -> BatchMatrices:
        """Full-DOF mass, stiffness, damping, gravity and tool Jacobian of N configurations
        (from the D-H kinematics, or from :func:`platvib.analysis.linear.linearize_stack`).

        Args:
            q: Arm joint values, ``(N, n_joints)`` [rad or m].

        Raises:
            ArgumentError: a rocking platform (its springs are blocks: see ``linearize``).
        """
        q = np.asarray(q, dtype=float)
        if self.vectorised:
            return self._to_matrices(self._soa(q))
        if not self.stacked:
            raise ArgumentError(
                "matrices() covers heave platforms; use platvib.analysis.linear.linearize",
                field="q",
            )
        return BatchMatrices(**linearize_stack(self.spec, q))

    def _stack(self, q: np.ndarray, full: bool) -> tuple:
        """The free blocks of M and K in (row, column, N) layout, and with ``full`` every
        :class:`BatchMatrices` field (else None): from the D-H kinematics or from Pinocchio.

        Args:
            q: Arm joint values, ``(N, n_joints)`` [rad or m].
            full: Also the damping, gravity load and tool terms.
        """
        fi = self._free_slice
        if self.vectorised:
            parts = self._soa(q, full=full)
            mats = self._to_matrices(parts) if full else None
            return parts["m_t"][fi, fi], parts["k_t"][fi, fi], mats
        stack = linearize_stack(self.spec, q, full)
        m_t = np.ascontiguousarray(stack["M_full"][:, fi, fi].transpose(1, 2, 0))
        k_t = np.ascontiguousarray(stack["K_full"][:, fi, fi].transpose(1, 2, 0))
        return m_t, k_t, BatchMatrices(**stack) if full else None

    def _soa(self, q: np.ndarray, full: bool = True) -> dict:
        """The matrices in (row, column, N) layout (``m_t``, ``k_t``, ``jac_t``) and per row.

        The arm block is assembled from composite bodies: with the joint twists ``S_j``
        (about the arm base) and ``h_k = I^c_k S_k`` the momentum of the links beyond joint k
        under a unit rate of joint k, ``M_jk = S_j . h_k`` for ``j <= k``; the linear part of
        ``h_k`` is ``W_k``, which also gives ``M[z, k]``, ``g`` and ``dg/dq``.

        Args:
            q: Arm joint values, ``(N, n_joints)`` [rad or m].
            full: Also the tool Jacobian and position.
        """
        n_cfg, n_j = q.shape
        nplat = self.n_plat
        n_all = nplat + n_j
        links = self._links
        omega, vel, first, second, tool = _chain_pass(links, self._r0, q)
        # composite bodies k..n: mass, first and second moments (suffix sums)
        masses = np.array([link[1] for link in links])
        mass_k = np.cumsum(masses[::-1])[::-1]
        first_k = _suffix_sum(first)
        second_k = _suffix_sum(second)
        # momentum of body k..n under a unit rate of joint k: linear W_k, angular about the base
        lin = _cross(omega, first_k) + mass_k[:, None, None] * vel
        ang = np.einsum("kabn,kbn->kan", second_k, omega) + _cross(first_k, vel)
        wz = lin[:, 2]  # (n_j, N): M[z, k] and g_k / g
        # assembled in (row, column, N) layout: M_jk = S_j . h_k for j <= k, mirrored
        upper = np.triu(np.ones((n_j, n_j), dtype=bool))[:, :, None]
        m_arm = np.einsum("jan,kan->jkn", omega, ang)
        m_arm += np.einsum("jan,kan->jkn", vel, lin)
        m_t = np.empty((n_all, n_all, n_cfg))
        m_t[:nplat, :nplat] = self._plat_mass[:, :, None]
        np.copyto(m_t[nplat:, nplat:], np.where(upper, m_arm, m_arm.transpose(1, 0, 2)))
        # gravity stiffness dg/dq_jk = g e_z . (a_j x W_k) for j <= k (zero for prismatic j)
        grav = float(self.spec.gravity)
        k_t = np.zeros((n_all, n_all, n_cfg))
        if grav > 0:
            h = omega[:, None, 0] * lin[None, :, 1]
            h -= omega[:, None, 1] * lin[None, :, 0]
            h *= grav
            np.copyto(k_t[nplat:, nplat:], np.where(upper, h, h.transpose(1, 0, 2)))
        m_t[:nplat, nplat:] = wz
        m_t[nplat:, :nplat] = wz[:, None, :]
        # generalised gravity g = dV/dq
        g_full = np.zeros((n_cfg, n_all))
        g_full[:, :nplat] = grav * self._plat_weight
        g_full[:, nplat:] = grav * wz.T
        # springs and damping
        idx = np.arange(n_all)
        k_spring, c_diag = self._springs(m_t[idx, idx].T)
        k_t[idx, idx] += k_spring.T
        parts = {"m_t": m_t, "k_t": k_t, "k_spring": k_spring, "c_diag": c_diag, "g": g_full}
        if full:
            # tool Jacobian: the twists' velocity at the tool point
            jac_t = np.zeros((3, n_all, n_cfg))
            jac_t[2, :nplat] = 1.0
            jac_t[:, nplat:] = (vel + _cross(omega, tool[None])).transpose(1, 0, 2)
            parts["jac_t"] = jac_t
            parts["tool"] = tool + self._p0[:, None]
        return parts

    def _to_matrices(self, parts: dict) -> BatchMatrices:
        n_cfg, n_all = parts["c_diag"].shape
        idx = np.arange(n_all)
        c_full = np.zeros((n_cfg, n_all, n_all))
        c_full[:, idx, idx] = parts["c_diag"]
        return BatchMatrices(
            M_full=np.ascontiguousarray(parts["m_t"].transpose(2, 0, 1)),
            K_full=np.ascontiguousarray(parts["k_t"].transpose(2, 0, 1)),
            C_full=c_full,
            K_spring=parts["k_spring"],
            gravity_load=parts["g"],
            tool_jacobian=np.ascontiguousarray(parts["jac_t"].transpose(2, 0, 1)),
            tool_position=parts["tool"].T.copy(),
        )

    def _springs(self, diag: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Spring stiffness and damping diagonals ``(N, n_all)`` by the design's damping rule.

        Args:
            diag: Diagonals of the mass matrices, ``(N, n_all)``.
        """
        table = self._springs_table
        return np.broadcast_to(table.stiffness, diag.shape).copy(), table.damping_diagonal(diag)

    # ------------------------------------------------------------------ results
    def columns(self, fields: Sequence[str] = FIELDS) -> list[str]:
        """Column names of :meth:`evaluate` for these field groups.

        Args:
            fields: Field groups (see :func:`parse_fields`).
        """
        return column_names(self.spec, fields)

    def evaluate(self, q: np.ndarray, fields: Sequence[str] = FIELDS) -> dict[str, np.ndarray]:
        """Every chosen column for N configurations.

        Args:
            q: Arm joint values, ``(N, n_joints)`` [rad or m].
            fields: Field groups (see :data:`FIELDS`).

        Returns:
            Columns by name (joint values first), each of length N. The modal columns of a
            statically unstable configuration (K not positive definite) are NaN.
        """
        fields = parse_fields(fields)
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if q.shape[1] != len(self.joint_names):
            raise ArgumentError(
                f"q needs {len(self.joint_names)} columns ({', '.join(self.joint_names)}), "
                f"got {q.shape[1]}",
                field="q",
            )
        try:
            return self._evaluate_blocks(q, fields)
        except np.linalg.LinAlgError as exc:  # e.g. coaxial near-massless links: no answer
            from platvib.errors import IllConditionedError

            raise IllConditionedError(
                f"the modes cannot be computed ({exc}) for configurations near "
                f"{', '.join(f'{v:.4g}' for v in q[0])}: is the arm degenerate (near-massless "
                "links on one axis, or masses and inertias in other units)?",
                file=self.spec.source,
            ) from None

    def _evaluate_blocks(self, q: np.ndarray, fields: Sequence[str]) -> dict[str, np.ndarray]:
        if not self.stacked:
            return fallback_evaluate(self, q, fields)
        if q.shape[0] <= BLOCK:
            return self._evaluate_batch(q, fields)
        # blocks small enough for the working arrays to stay in cache (about 1.4x faster)
        parts = [self._evaluate_batch(q[s : s + BLOCK], fields) for s in range(0, len(q), BLOCK)]
        return {name: np.concatenate([p[name] for p in parts]) for name in parts[0]}

    def frame(self, q: np.ndarray, fields: Sequence[str] = FIELDS):
        """:meth:`evaluate` as a pandas DataFrame.

        Args:
            q: Configurations, ``(N, n_joints)`` [rad or m].
            fields: Field groups (see :func:`parse_fields`).
        """
        import pandas as pd

        return pd.DataFrame(self.evaluate(q, fields))

    def _evaluate_batch(self, q: np.ndarray, fields: Sequence[str]) -> dict[str, np.ndarray]:
        others = any(f in fields for f in ("zeta", "mass", "peak", "sag"))
        m_ff, k_ff, mats = self._stack(q, full=others)
        fi = self._free_slice
        n = self.free_idx.size
        out: dict[str, np.ndarray] = {
            name: q[:, i].copy() for i, name in enumerate(self.joint_names)
        }
        need_modes = any(f in fields for f in ("f", "zeta", "mass", "peak"))
        if need_modes:
            chol_t, kt_t = _reduce_soa(m_ff, k_ff)
            kt = np.ascontiguousarray(kt_t.transpose(2, 0, 1))
            # eigenvalues alone (eigvalsh) whatever the fields, so that f*_hz do not depend on them
            w2 = np.linalg.eigvalsh(kt)
            if "mass" in fields:
                y = np.linalg.eigh(kt)[1]
            unstable = w2[:, 0] <= 0
            if others:
                m = mats.M_full[:, fi, fi]
                k = mats.K_full[:, fi, fi]
                linv = np.linalg.inv(np.ascontiguousarray(chol_t.transpose(2, 0, 1)))
                linv_t = linv.transpose(0, 2, 1)
            if "f" in fields:
                with np.errstate(invalid="ignore"):
                    omega = np.sqrt(w2)
                omega[unstable] = np.nan
                for r in range(n):
                    out[f"f{r + 1}_hz"] = omega[:, r] / TWO_PI
            if "zeta" in fields or "peak" in fields:
                c = np.einsum("nii->ni", mats.C_full)[:, fi]  # C is diagonal
                ct = (linv * c[:, None, :]) @ linv_t
                a = first_order(None, ct, kt)  # mass-reduced coordinates
                if "peak" in fields:
                    lam, vec = np.linalg.eig(a)
                else:
                    lam = np.linalg.eigvals(a)
                if "zeta" in fields:
                    sel = select_rows(lam, n)
                    zeta = -sel.real / np.abs(sel)
                    # a row with real roots has an overdamped mode: one entry per mode, as modes()
                    for row in np.flatnonzero(np.any(sel.imag == 0, axis=1) & ~unstable):
                        basis = np.linalg.eigh(kt[row])[1]
                        zeta[row] = damped_modes(a[row], basis)[1]
                    zeta[unstable] = np.nan
                    for r in range(n):
                        out[f"zeta{r + 1}"] = zeta[:, r]
            if "mass" in fields:
                col = mats.M_full[:, fi, 0]
                part = np.einsum("nir,ni->nr", y, np.einsum("nij,nj->ni", linv, col))
                frac = part**2 / mats.M_full[:, 0, 0][:, None]
                frac[unstable] = np.nan
                for r in range(n):
                    out[f"mass_frac{r + 1}"] = frac[:, r]
            if "peak" in fields:
                peak, peak_hz, edge = self._peak(mats, m, k, c, ct, linv, lam, vec, unstable)
                out["peak_ee_z"] = peak
                out["peak_ee_z_hz"] = peak_hz
                out["peak_ee_z_at_edge"] = np.where(unstable, np.nan, edge.astype(float))
            # rows too wide for one direct solve: again one by one, by modes() (never NaN)
            rows = wide_rows(w2, lam if "zeta" in fields or "peak" in fields else None)
            for name, values in fallback_evaluate(self, q[rows], fields).items():
                if name in out and name not in self.joint_names:
                    out[name][rows] = values
        if "sag" in fields:  # the design's J K_joint^-1 g: the arm joints deflect, nothing else
            gl = mats.gravity_load[:, fi]
            arm = self.free_idx >= mats.K_spring.shape[1] - len(self.spec.joints)
            dq = np.where(arm, -gl / mats.K_spring[:, fi], 0.0)
            sag = np.einsum("nai,ni->na", mats.tool_jacobian[:, :, fi], dq)
            out["sag_m"] = np.linalg.norm(sag, axis=1)
        return out

    def _input_vectors(self, mats: BatchMatrices):
        """``b_m, b_c, b_k`` (N, n) and the tool's direct term on ee_z (N,)."""
        fi = self.free_idx
        n_cfg = mats.M_full.shape[0]
        if self.input_name in self.dof_names:
            b = self.dof_names.index(self.input_name)
            b_m = -mats.M_full[:, fi, b]
            b_c = -mats.C_full[:, fi, b]
            b_k = -mats.K_full[:, fi, b]
            direct = mats.tool_jacobian[:, 2, b]
        else:  # tyre: ground under the tyre spring of z_u
            iso = self.spec.isolator
            b_m = np.zeros((n_cfg, fi.size))
            b_c = np.zeros((n_cfg, fi.size))
            b_k = np.zeros((n_cfg, fi.size))
            b_k[:, 0] = iso.tyre_stiffness
            b_c[:, 0] = iso.tyre_damping
            direct = np.zeros(n_cfg)
        return b_m, b_c, b_k, direct

    def _peak(self, mats, m, k, c, ct, linv, lam, vec, unstable):
        """True peak |ee_z / input| over the band, its frequency [Hz] and the band-edge flag.

        See :mod:`platvib.analysis.batch_peaks`: modal superposition on rows of simple
        eigenvalues; rows with a (nearly) repeated eigenvalue (:func:`_close_eigenvalues`:
        two equal frequencies, a critically damped mode) by a direct solve instead (not the
        ``unstable`` rows, whose peak is NaN anyway).
        """
        fi = self._free_slice
        n = self.free_idx.size
        b_m, b_c, b_k, direct = self._input_vectors(mats)
        inputs = PeakInputs(
            m=m, k=k, c=c, ct=ct, linv=linv, lam=lam, vec=vec, poles=select_rows(lam, n),
            b_m=b_m, b_c=b_c, b_k=b_k, erow=mats.tool_jacobian[:, 2, fi], direct=direct,
        )  # fmt: skip
        close = _close_eigenvalues(lam) & ~unstable
        band = (TWO_PI * float(self.frequency_hz[0]), TWO_PI * float(self.frequency_hz[-1]))
        peak, omega, edge = peak_ee_z(inputs, close, unstable, band)
        return peak, omega / TWO_PI, edge


def _chain_pass(links: list, r0: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, ...]:
    """Forward kinematics and link moments of N configurations, about the arm base.

    Args:
        links: Per link ``(revolute, mass, com, inertia, b_rot, b_pos)`` (engine set-up).
        r0: Rotation of the arm base in the ground frame, ``(3, 3)``.
        q: Arm joint values, ``(N, n_joints)`` [rad or m].

    Returns:
        ``(omega, vel, first, second, tool)``: the joint twists' angular and linear parts
        ``(n_j, 3, N)``, ``m_i c_i`` ``(n_j, 3, N)``, the second moments about the base
        ``(n_j, 3, 3, N)`` and the tool point from the arm base ``(3, N)``.
    """
    n_cfg, n_j = q.shape
    # structure of arrays: vectors (3, N), rotations (3, 3, N); positions from the arm base
    r = np.repeat(r0[:, :, None], n_cfg, axis=2)
    p = np.zeros((3, n_cfg))
    omega = np.zeros((n_j, 3, n_cfg))  # joint twists about the arm base: angular part
    vel = np.zeros((n_j, 3, n_cfg))  # and linear part (o x a, or a for prismatic)
    first = np.empty((n_j, 3, n_cfg))  # m_i c_i
    second = np.empty((n_j, 3, 3, n_cfg))  # I_i + m_i (|c_i|^2 1 - c_i c_i^T), about the base
    for i, (revolute, mass, com, inertia, b_rot, b_pos) in enumerate(links):
        z = r[:, 2]
        if revolute:
            omega[i] = z
            vel[i] = _cross(p, z)
            c = np.cos(q[:, i])
            s = np.sin(q[:, i])
            rj = np.empty_like(r)
            rj[:, 0] = c * r[:, 0] + s * r[:, 1]
            rj[:, 1] = c * r[:, 1] - s * r[:, 0]
            rj[:, 2] = z
            pj = p
        else:
            vel[i] = z
            rj = r
            pj = p + q[:, i] * z
        com_w = pj + _rot_vec(rj, com)
        first[i] = mass * com_w
        iw = np.einsum("acn,dcn->adn", np.einsum("abn,bc->acn", rj, inertia), rj)
        iw -= mass * (com_w[:, None] * com_w[None, :])
        sq = mass * _dot(com_w, com_w)
        for a in range(3):
            iw[a, a] += sq
        second[i] = iw
        r = _rot_rot(rj, b_rot)
        p = pj + _rot_vec(rj, b_pos)
    return omega, vel, first, second, p


def _reduce_soa(m: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cholesky factor L of M and ``L^-1 K L^-T`` (symmetrised), in (row, column, N) layout.

    Numpy operations over the N configurations at once, one per matrix entry (no LAPACK call
    per configuration): the same arithmetic as ``cholesky`` + triangular solves.
    """
    n = m.shape[0]
    chol = np.zeros(m.shape)
    for j in range(n):
        col = m[j:, j].copy()
        for p in range(j):
            col -= chol[j:, p] * chol[j, p]
        d = np.sqrt(col[0])
        chol[j, j] = d
        chol[j + 1 :, j] = col[1:] / d
    inv_d = 1.0 / chol[np.arange(n), np.arange(n)]
    x = np.empty(k.shape)  # L^-1 K, row by row
    for i in range(n):
        r = k[i].copy()
        for j in range(i):
            r -= chol[i, j] * x[j]
        x[i] = r * inv_d[i]
    xt = x.transpose(1, 0, 2)  # K L^-T
    y = np.empty(k.shape)
    for i in range(n):
        r = xt[i].copy()
        for j in range(i):
            r -= chol[i, j] * y[j]
        y[i] = r * inv_d[i]
    return chol, 0.5 * (y + y.transpose(1, 0, 2))


def _suffix_sum(x: np.ndarray) -> np.ndarray:
    """``out[k] = x[k] + x[k+1] + ...`` along the first axis (composite bodies k..n)."""
    out = np.empty_like(x)
    out[-1] = x[-1]
    for k in range(x.shape[0] - 2, -1, -1):
        np.add(out[k + 1], x[k], out=out[k])
    return out


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of (..., 3, N) arrays (broadcasting over the leading axes)."""
    a0, a1, a2 = a[..., 0, :], a[..., 1, :], a[..., 2, :]
    b0, b1, b2 = b[..., 0, :], b[..., 1, :], b[..., 2, :]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=-2)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot product of (3, N) arrays, (N,)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _rot_vec(rot: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotations (3, 3, N) times a constant 3-vector, (3, N)."""
    return rot[:, 0] * v[0] + rot[:, 1] * v[1] + rot[:, 2] * v[2]


def _rot_rot(rot: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotations (3, 3, N) times a constant 3x3 matrix, (3, 3, N)."""
    out = np.empty_like(rot)
    for c in range(3):
        out[:, c] = rot[:, 0] * b[0, c] + rot[:, 1] * b[1, c] + rot[:, 2] * b[2, c]
    return out


#: Relative eigenvalue separation below which the peak is solved directly, not by modal sum.
CLOSE_EIGENVALUES = 1e-2


def _close_eigenvalues(lam: np.ndarray, rtol: float | None = None) -> np.ndarray:
    """Rows with two first-order eigenvalues closer than ``rtol`` relative to the larger one.

    The modal sum ``v_r v_r^T / (a_r (s - lambda_r))`` is exact only for simple eigenvalues.
    Its rounding error grows as the separation ``d = |lambda_i - lambda_j| / max|.|``
    shrinks: about 1e-18 / d for a semisimple pair (two joints tuned to one frequency) but
    about 2e-15 / d^2 for a near-defective pair (a mode near critical damping, whose two
    eigenvectors become parallel): 2e-11 at d = 9e-3 (zeta = 1 - 1e-5), 4.5e-7 at
    d = 2.8e-5 (zeta = 1 - 1e-10), measured against a direct solve. At ``rtol = 1e-2`` both
    kinds stay below about 2e-11; the rows flagged on the paper model are about 0.2 %.

    Args:
        lam: First-order eigenvalues, ``(N, 2n)``.
        rtol: Relative separation threshold (default :data:`CLOSE_EIGENVALUES`).

    Returns:
        Boolean flags, ``(N,)``.
    """
    rtol = CLOSE_EIGENVALUES if rtol is None else rtol
    r2 = rtol * rtol
    n_cfg, n2 = lam.shape
    out = np.empty(n_cfg, dtype=bool)
    # rows of n complex pairs (the usual case): only the n upper members against each other
    # (a lower member is as far from the other lower ones, and farther from the upper ones)
    # and each against its own conjugate (distance 2 |Im|); rows with a real root: every pair
    upper = lam.imag > 1e-9 * np.abs(lam)
    paired = np.count_nonzero(upper, axis=1) == n2 // 2
    top = lam[paired][upper[paired]].reshape(-1, n2 // 2)
    out[paired] = _any_close(top, r2) | np.any(4.0 * top.imag**2 < r2 * np.abs(top) ** 2, axis=1)
    out[~paired] = _any_close(lam[~paired], r2)
    return out


def _any_close(vals: np.ndarray, r2: float) -> np.ndarray:
    """Rows of ``vals`` (N, m) with two entries closer than ``sqrt(r2)`` times the larger."""
    re, im = vals.real, vals.imag
    mag2 = re * re + im * im
    i, j = np.triu_indices(vals.shape[1], 1)  # every pair once; squared moduli, no sqrt
    dist2 = (re[:, i] - re[:, j]) ** 2 + (im[:, i] - im[:, j]) ** 2
    return np.any(dist2 < r2 * np.maximum(mag2[:, i], mag2[:, j]), axis=1)


def evaluate(
    spec: ModelSpec,
    q: np.ndarray,
    fields: str | Sequence[str] | None = None,
    frequency_hz: np.ndarray | None = None,
):
    """Sweep columns of N configurations as a pandas DataFrame.

    Args:
        spec: The model (variant and gravity as analysed).
        q: Arm joint values ``(N, n_joints)`` [rad or m].
        fields: Field groups (default all; see :data:`FIELDS`).
        frequency_hz: Frequency grid of the peak tool response [Hz].
    """
    return BatchEngine(spec, frequency_hz).frame(q, parse_fields(fields))
