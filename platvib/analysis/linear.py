"""The linear model ``M q_f'' + C q_f' + K q_f = b_k x + b_c x' + b_m x''`` at one configuration.

``M(q)`` comes from Pinocchio's CRBA; ``K`` is the joint + isolator (+ tyre) stiffness
plus, with gravity, the gravity stiffness ``dg/dq`` at the loaded equilibrium (the
servos hold the links at ``q``); ``C`` follows the damping rule (docs/conventions.md)
``c_i = 2 zeta_i sqrt(k_i M_ii(q))`` where a damping ratio is given. The DOFs are
partitioned into the prescribed input ``x`` and the free DOFs ``q_f`` (the seed
paper's M1 and M2): for rigid wheels and for the isolator the input is a chain DOF
and enters as ``b_m = -M_fb`` (base acceleration); under a tyre it is the ground
displacement ``z_g`` and enters through the tyre spring and damper.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence
from dataclasses import MISSING, dataclass, field, fields, replace

import numpy as np

from platvib.analysis.conditioning import undamped_eigen
from platvib.analysis.kernel import Plan
from platvib.analysis.statespace import first_order
from platvib.errors import ConfigurationError, IllConditionedError, OutputError, UnstableError
from platvib.model.damping import joint_damping, reference_mass, spring_table
from platvib.model.names import TOOL_OUTPUTS
from platvib.model.spec import ModelSpec

__all__ = [
    "linearize",
    "linearize_stack",
    "LinearModel",
]

#: Outputs of the tool point: absolute displacement in the ground frame.


@dataclass(frozen=True, eq=False)
class LinearModel:
    """The linearised model of a spec at one arm configuration.

    Attributes:
        spec: The model spec (variant and gravity as analysed).
        q: Arm joint values [rad or m], by joint name.
        dof_names: All DOFs, chain order.
        free_names: The free DOFs (rows and columns of ``M``, ``C``, ``K``).
        input_name: The prescribed input: ``z_s``, ``z_u`` or ``z_g``.
        M: Free-DOF mass matrix (M_ff, the paper's M1).
        C: Free-DOF damping matrix.
        K: Free-DOF stiffness: springs + gravity stiffness.
        K_spring: Free-DOF spring stiffness only (joints, isolator, tyre).
        b_m: Input vector on x'' (``-M_fb``, the paper's -M2; zero under a tyre).
        b_c: Input vector on x'.
        b_k: Input vector on x.
        M_full: Mass matrix over all DOFs [kg, kg m, kg m^2].
        gravity_load: Generalised gravity g(q) over the free DOFs [N, N m].
        tool_jacobian: 3 x n_free translational Jacobian of the tool (ground axes).
        tool_input: 3-vector: tool displacement per unit input with the free DOFs held.
        tool_position: Tool point in the ground frame at the configuration [m].
        prescribed_names: With a rocking platform, the chain DOFs that follow the wheels
            (``z_s, pitch_s, roll_s`` or ``z_u, pitch_u, roll_u``); empty otherwise.
        P: Prescribed-DOF motion per unit wheel height (``len(prescribed_names) x N``), or None.
        B_m, B_c, B_k: Input matrices per wheel (``n x N``), or None (heave: see
            :meth:`input_matrices`). The default vectors are ``b = B @ ones(N)``.
        tool_input_matrix: ``3 x N`` tool displacement per unit wheel height, free DOFs held.
    """

    spec: ModelSpec
    q: dict[str, float]
    dof_names: tuple[str, ...]
    free_names: tuple[str, ...]
    input_name: str
    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    K_spring: np.ndarray
    b_m: np.ndarray
    b_c: np.ndarray
    b_k: np.ndarray
    M_full: np.ndarray
    gravity_load: np.ndarray
    tool_jacobian: np.ndarray
    tool_input: np.ndarray
    tool_position: np.ndarray
    #: Derived values (stability, index maps) of this very model. Whatever is passed, each
    #: instance starts with a fresh dict, so that a ``dataclasses.replace`` copy with another
    #: ``K`` never inherits what was found for the original.
    _cache: dict = field(default_factory=dict, repr=False, compare=False)
    prescribed_names: tuple[str, ...] = ()
    P: np.ndarray | None = None
    B_m: np.ndarray | None = None
    B_c: np.ndarray | None = None
    B_k: np.ndarray | None = None
    tool_input_matrix: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "_cache", {})

    def __getattr__(self, name: str):
        """A field the per-spec plan of :func:`linearize` deferred (the input vectors, the
        gravity load, the tool's Jacobian and position: what a modal analysis does not read),
        computed with the others on first access. Called only when ``name`` is not set."""
        state = self.__dict__
        lazy = state.get("_lazy")
        if lazy is not None:
            plan, args = lazy
            state.update(plan.deferred(*args))
            state.pop("_lazy", None)
            if name in state:
                return state[name]
        raise AttributeError(f"'LinearModel' object has no attribute {name!r}")

    def __getstate__(self) -> dict:
        """The instance dict for pickling and copying, deferred fields computed (a copy
        does not carry the plan and its Pinocchio model along)."""
        if "_lazy" in self.__dict__:
            self.__getattr__("K_spring")
        return self.__dict__

    def __repr__(self) -> str:
        return (
            f"LinearModel(model={self.spec.name!r}, variant={self.variant!r}, "
            f"gravity={self.gravity}, input={self.input_name!r}, "
            f"free={_name_list(self.free_names)}, natural_hz={_frequency_list(self)})"
        )

    # ------------------------------------------------------------------ info
    @property
    def n(self) -> int:
        """Number of free DOFs."""
        return len(self.free_names)

    @property
    def variant(self) -> str:
        """``rigid`` or ``isolated``."""
        return self.spec.variant

    @property
    def gravity(self) -> bool:
        """True when the gravity stiffness is included."""
        return self.spec.gravity > 0

    def output_names(self) -> tuple[str, ...]:
        """Every output a frequency response can have."""
        return self.dof_names + (("z_g",) if self.input_name == "z_g" else ()) + TOOL_OUTPUTS

    def output_units(self, name: str) -> str:
        """Units of a displacement response to this output (``rad/m`` or ``m/m``).

        Args:
            name: An output name (see :meth:`output_map`).
        """
        for link in self.spec.joints:
            if link.name == name:
                return "rad/m" if link.joint == "revolute" else "m/m"
        if name in ("pitch_s", "roll_s", "pitch_u", "roll_u"):
            return "rad/m"
        self.output_map([name])
        return "m/m"

    def output_map(self, names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """Rows and direct terms that map (q_f, x) to outputs.

        Args:
            names: Output names: DOF names, ``z_g`` (tyre input) or ``ee_x``/``ee_y``/``ee_z``.

        Returns:
            ``(E, e)`` with ``y = E q_f + e x``; E is ``len(names) x n``, e has ``len(names)``.

        Raises:
            OutputError: an unknown output name (the message lists the valid ones).
        """
        rows = np.zeros((len(names), self.n))
        direct = np.zeros(len(names))
        for i, name in enumerate(names):
            if name in self.free_names:
                rows[i, self.free_names.index(name)] = 1.0
            elif name == self.input_name:
                direct[i] = 1.0
            elif name in self.prescribed_names:  # pitch/roll that follow the wheels
                direct[i] = self.P[self.prescribed_names.index(name)].sum()
            elif name in TOOL_OUTPUTS:
                k = TOOL_OUTPUTS.index(name)
                rows[i] = self.tool_jacobian[k]
                direct[i] = self.tool_input[k]
            else:
                raise OutputError(
                    f"unknown output {name!r} (valid: {', '.join(self.output_names())})",
                    field="output",
                )
        return rows, direct

    # ------------------------------------------------------------------ inputs per wheel
    def input_names(self) -> tuple[str, ...]:
        """Names of the per-wheel inputs (``wheel:1`` ... ``wheel:N``)."""
        from platvib.model.platform import wheel_names

        return wheel_names(self.spec)

    def input_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(B_m, B_c, B_k, tool_input_matrix)`` per wheel, ``(n, N)`` and ``(3, N)``.

        For ``motion = "heave"`` every wheel carries ``1/N`` of the input (the body
        follows the mean wheel height), so the columns add up to ``b_m, b_c, b_k``.
        """
        if self.B_m is not None:
            return self.B_m, self.B_c, self.B_k, self.tool_input_matrix
        share = np.full((1, len(self.input_names())), 1.0 / len(self.input_names()))
        return (
            self.b_m[:, None] * share,
            self.b_c[:, None] * share,
            self.b_k[:, None] * share,
            self.tool_input[:, None] * share,
        )

    def output_map_inputs(self, names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """As :meth:`output_map` per wheel: ``y = E q_f + D w`` with D ``len(names) x N``.

        Args:
            names: Output names (see :meth:`output_map`).
        """
        rows, _ = self.output_map(names)
        n_in = len(self.input_names())
        direct = np.zeros((len(names), n_in))
        tool_in = self.input_matrices()[3]
        for i, name in enumerate(names):
            if name in self.free_names:
                continue
            if name in TOOL_OUTPUTS:
                direct[i] = tool_in[TOOL_OUTPUTS.index(name)]
            elif name in self.prescribed_names:
                direct[i] = self.P[self.prescribed_names.index(name)]
            elif name == self.input_name:  # heave input or ground: the mean wheel height
                direct[i] = 1.0 / n_in
        return rows, direct

    # ------------------------------------------------------------------ state space
    def state_space(self, outputs: Sequence[str] = ("ee_z",)) -> tuple[np.ndarray, ...]:
        """A realisation ``(A, B, C, D)`` from the input displacement x to the outputs.

        The states are ``z = q_f - D0 x`` and ``v = z' - M^-1 B1 x`` with
        ``D0 = M^-1 b_m`` and ``B1 = b_c - C D0``, so that the base-acceleration input
        needs no derivative of x (the response is proper, not strictly proper).

        Args:
            outputs: Output names (see :meth:`output_map`).

        Returns:
            ``A`` (2n x 2n), ``B`` (2n x 1), ``C`` (p x 2n), ``D`` (p x 1).
        """
        n = self.n
        minv = np.linalg.inv(self.M)
        d0 = minv @ self.b_m
        b1 = self.b_c - self.C @ d0
        b0 = self.b_k - self.K @ d0
        a = first_order(self.M, self.C, self.K)
        b = np.zeros((2 * n, 1))
        mb1 = minv @ b1
        b[:n, 0] = mb1
        b[n:, 0] = minv @ (b0 - self.C @ mb1)
        rows, direct = self.output_map(outputs)
        c = np.zeros((len(outputs), 2 * n))
        c[:, :n] = rows
        d = (rows @ d0 + direct).reshape(-1, 1)
        return a, b, c, d

    def to_control(self, outputs: Sequence[str] = ("ee_z",)):
        """The model as a python-control ``StateSpace`` (input: ground displacement [m]).

        Args:
            outputs: Output names (see :meth:`output_map`).
        """
        import control

        a, b, c, d = self.state_space(outputs)
        return control.ss(
            a,
            b,
            c,
            d,
            inputs=[self.input_name],
            outputs=list(outputs),
            states=[f"{s}{suffix}" for suffix in ("", "_dot") for s in self.free_names],
        )

    def first_order(self) -> np.ndarray:
        """The 2n x 2n first-order matrix of the free vibration ``[[0, I], [-M^-1 K, -M^-1 C]]``."""
        return first_order(self.M, self.C, self.K)

    # ------------------------------------------------------------------ parameter updates
    def with_isolator(self, **changes) -> LinearModel:
        """The linear model of ``spec.with_isolator(**changes)`` at the same configuration.

        The mass matrix (CRBA), the gravity stiffness and the input vectors do not depend on
        the isolator's spring and damper: on a heave platform a change of ``stiffness``,
        ``damping`` or ``damping_ratio`` only replaces ``K``, ``K_spring`` and ``C`` at
        ``z_s`` (the damping rule on ``M[z_s, z_s]``), with no new linearisation. Any other
        change (a tyre, masses, mounts of a rocking platform) linearises the new model again.

        Args:
            **changes: Isolator fields, e.g. ``stiffness=2e5`` [N/m], ``damping_ratio=0.3``
                or ``damping=800`` [N s/m].

        Returns:
            A new model (this one is unchanged).

        Raises:
            SpecError: the model has no isolator (a rigid variant).
        """
        spec = self.spec.with_isolator(**changes)
        cheap = {"stiffness", "damping", "damping_ratio"}
        if spec.platform.rocking or "z_s" not in self.free_names or set(changes) - cheap:
            return self._linearized_again(spec)
        iso = spec.isolator
        i_s = self.dof_names.index("z_s")
        m_s = reference_mass(self.M_full, i_s)
        c = joint_damping(iso.stiffness, iso.damping, iso.damping_ratio, m_s)
        return self._with_springs(spec, {"z_s": (iso.stiffness - self.spec.isolator.stiffness, c)})

    def with_joint_stiffness(self, stiffness: dict[str, float]) -> LinearModel:
        """The linear model with joint spring stiffnesses replaced, at the same configuration.

        Only ``K``, ``K_spring`` and the damping of those joints change (a joint given a
        damping ratio keeps it: ``c = 2 zeta sqrt(k M_ii(q))`` with the new ``k``); the mass
        matrix and the gravity stiffness are kept (no new linearisation).

        Args:
            stiffness: New stiffness by joint name [N m/rad or N/m].

        Returns:
            A new model whose ``spec`` holds the new stiffnesses.

        Raises:
            ConfigurationError: an unknown joint name.
        """
        joints = {j.name: j for j in self.spec.joints}
        unknown = sorted(set(stiffness) - set(joints))
        if unknown:
            raise ConfigurationError(
                f"unknown joints {unknown} (joints: {', '.join(joints)})",
                file=self.spec.source,
                field="stiffness",
            )
        new = [
            replace(j, stiffness=float(stiffness[j.name])) if j.name in stiffness else j
            for j in self.spec.joints
        ]
        if self.spec.arm is not None:
            spec = replace(self.spec, arm=self.spec.arm.with_joint_data(new))
        else:
            spec = replace(self.spec, links=tuple(new))
        springs = {}
        for name, k in stiffness.items():
            old, i = joints[name], self.dof_names.index(name)
            c = joint_damping(k, old.damping, old.damping_ratio, reference_mass(self.M_full, i))
            springs[name] = (float(k) - old.stiffness, c)
        return self._with_springs(spec, springs)

    def _with_springs(self, spec: ModelSpec, springs: dict) -> LinearModel:
        """This model with ``spec``, and for each free DOF ``name -> (dk, c)`` the spring
        stiffness raised by ``dk`` and the damping set to ``c`` (diagonal springs)."""
        state = dict(self.__getstate__())  # every deferred field computed first
        k, k_spring, c = self.K.copy(), self.K_spring.copy(), self.C.copy()
        for name, (dk, c_new) in springs.items():
            j = self.free_names.index(name)
            k[j, j] += dk
            k_spring[j, j] += dk
            c[j, j] = c_new
        state.update(spec=spec, K=k, K_spring=k_spring, C=c)
        return _trusted(state)

    def _linearized_again(self, spec: ModelSpec) -> LinearModel:
        """``spec`` (already the analysed variant) linearised at this configuration."""
        return linearize(spec, [self.q[name] for name in spec.joint_names])


def _q_arm(
    spec: ModelSpec, q: Sequence[float] | dict | None, config: str | None
) -> tuple[float, ...]:
    if q is None:  # a named configuration (validated when the spec was built): a lookup
        values = spec.configurations.get("default" if config is None else config)
        if values is not None:
            return values
    elif not isinstance(q, dict):  # explicit values: the common case checked here, the
        values = tuple(map(float, q))  # rest (and every message) left to configuration()
        if len(values) == len(spec.joints) and math.isfinite(sum(values)):
            return values
        return spec.configuration(config, values)
    else:
        unknown = set(q) - set(spec.joint_names)
        if unknown:
            raise ConfigurationError(
                f"unknown joints {sorted(unknown)} (joints: {', '.join(spec.joint_names)})",
                file=spec.source,
                field="q",
            )
        base = dict(zip(spec.joint_names, spec.configuration(config)))
        base.update({k: float(v) for k, v in q.items()})
        q = [base[n] for n in spec.joint_names]
    return spec.configuration(config, q)


#: The damping rule's former home (the rule is :func:`platvib.model.damping.joint_damping`).
damping_coefficient = joint_damping


def _name_list(names: Sequence[str], most: int = 8) -> str:
    shown = ", ".join(names[:most])
    return f"[{shown}{', ...' if len(names) > most else ''}] ({len(names)})"


def _frequency_list(lin: LinearModel, most: int = 8) -> str:
    """The natural frequencies [Hz] for a repr, or why there are none."""
    try:  # the modes' own solver (a plain eigvals of M^-1 K is wrong over wide spectra)
        w2, _ = undamped_eigen(lin.M, lin.K, lin.free_names, lin.spec.source, lin.gravity)
    except UnstableError:
        return "statically unstable"
    except IllConditionedError:
        return "ill-conditioned"
    hz = np.sqrt(w2) / (2.0 * math.pi)
    shown = ", ".join(f"{v:.4g}" for v in hz[:most])
    return f"[{shown}{', ...' if hz.size > most else ''}]"


def linearize(
    spec: ModelSpec,
    q: Sequence[float] | dict | None = None,
    *,
    config: str | None = None,
    gravity: bool = True,
    rigid: bool = False,
) -> LinearModel:
    """Linearise a model at an arm configuration.

    Args:
        spec: The model.
        q: Arm joint values [rad or m] (one per link, or a dict of some joints over ``config``).
        config: A configuration name of the model (default ``"default"``).
        gravity: Include the gravity stiffness (False: the seed paper's model).
        rigid: Drop the isolator (Table I model).

    Returns:
        The linear model over the free DOFs.
    """
    q_arm = _q_arm(spec, q, config)
    plan = _plan(spec, rigid, gravity)
    if plan is not None:  # a heave platform: the per-spec plan (same numbers, bit for bit)
        return plan.linearize(q_arm)
    if rigid:
        spec = spec.rigid()
    if not gravity and spec.gravity != 0:
        spec = spec.without_gravity()
    full = _assemble(spec, q_arm)
    if spec.platform.rocking:
        return _partition_rocking(full)
    return _partition_heave(full)


def linearize_stack(spec: ModelSpec, q: np.ndarray, full: bool = True) -> dict[str, np.ndarray]:
    """The full-DOF matrices of N configurations of a heave platform, stacked: the kernel of
    :func:`linearize` for N poses (its per-spec plan, the damping rule applied once over the
    stack), whose free blocks equal :func:`linearize`'s ``M``, ``C``, ``K`` row by row, bit
    for bit.

    Args:
        spec: The model, as analysed (variant and gravity).
        q: Arm joint values, ``(N, n_joints)`` [rad or m].
        full: Also the gravity load and the tool's Jacobian and position.

    Returns:
        The fields of :class:`platvib.analysis.batch.BatchMatrices` by name (see
        :meth:`platvib.analysis.kernel.Plan.stack`); without ``full`` only ``M_full``,
        ``K_full``, ``C_full`` and ``K_spring``.

    Raises:
        ConfigurationError: a rocking platform (its springs are blocks, not diagonals: see
            :func:`linearize`), or ``q`` without one column per joint.
    """
    plan = _plan(spec, False, True)
    if plan is None:
        raise ConfigurationError(
            "the stacked linear model covers heave platforms; a rocking platform is "
            "linearised one configuration at a time",
            file=spec.source,
            field="q",
        )
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != len(spec.joints):
        raise ConfigurationError(
            f"q needs shape (N, {len(spec.joints)}) ({', '.join(spec.joint_names)}), got {q.shape}",
            file=spec.source,
            field="q",
        )
    return plan.stack(q, full)


class _Plan(Plan):
    """The kernel's :class:`~platvib.analysis.kernel.Plan` with the linear model of one
    configuration (:meth:`linearize`): the fields every model of the plan shares, built
    once."""

    def __init__(self, spec: ModelSpec) -> None:
        super().__init__(spec)
        names = self.names
        # the fields of every model of this plan, and the defaults (see _trusted)
        self.constant = {
            **_DEFAULTS,
            "spec": spec,
            "dof_names": names,
            "free_names": self.free_names,
            "input_name": self.input_name,
        }

    def linearize(self, q_arm: tuple[float, ...]) -> LinearModel:
        """The linear model at arm values ``q_arm`` (validated by the caller).

        Each line is one array operation on small arrays, whose fixed cost per call is most
        of the time here: hence the precomputed indices, the direct construction, and the
        fields a modal analysis does not read (:data:`_DEFERRED`) left to
        :meth:`deferred`, on first access."""
        qv = np.array((*self.q_platform, *q_arm), dtype=float)
        m_full, dg = self.rb.stiffness_terms(qv, self.gravity)
        c_free = self.c_free.copy()
        c_free.put(self.c_put, self.rule(m_full.take(self.m_take)))  # C_ii from M_ii(q)
        ff = self.ff
        if dg is not None:  # K = 0.5 (dg + dg^T) + springs on the free block, as _assemble's
            block = dg[ff]
            k_free = np.add(block, block.T)
            k_free *= 0.5
            k_free += self.k_spring_free
        else:
            k_free = self.k_spring_free.copy()
        obj = object.__new__(LinearModel)  # no __init__: see _trusted
        state = obj.__dict__
        state.update(self.constant)
        state["q"] = dict(zip(self.joint_names, q_arm))
        state["M"] = m_full[ff].copy()
        state["C"] = c_free
        state["K"] = k_free
        state["M_full"] = m_full
        state["_lazy"] = (self, (qv, m_full, dg))
        state["_cache"] = {}
        return obj


#: Fields a per-spec plan computes on first access (see :meth:`LinearModel.__getattr__`).
_DEFERRED = frozenset(
    "K_spring b_m b_c b_k gravity_load tool_jacobian tool_input tool_position".split()
)
#: The defaults of :class:`LinearModel`'s optional fields (see :func:`_trusted`).
_DEFAULTS = {f.name: f.default for f in fields(LinearModel) if f.default is not MISSING}


def _trusted(values: dict) -> LinearModel:
    """A :class:`LinearModel` from values built here, without the dataclass ``__init__``.

    The frozen ``__init__`` sets each of its 23 fields through ``object.__setattr__``, which
    costs more than a whole plan linearisation's arithmetic; this fills the instance dict in
    one step instead. ``values`` must hold every field without a default, or those but the
    :data:`_DEFERRED` ones and ``_lazy = (plan, args)``, ``plan.deferred(*args)`` giving the
    rest (tests compare the result with the constructor's); ``_cache`` starts empty, as
    ``__post_init__`` does."""
    obj = object.__new__(LinearModel)
    state = obj.__dict__
    state.update(_DEFAULTS)
    state.update(values)
    state["_cache"] = {}
    return obj


#: Plans by ``(id(spec), rigid, gravity)``, with a weak reference that tells a live spec from
#: a recycled id (hashing a spec by value costs more than the whole linearisation).
_PLANS: dict[tuple[int, bool, bool], tuple[weakref.ref, _Plan]] = {}


def _plan(spec: ModelSpec, rigid: bool, gravity: bool) -> _Plan | None:
    """The cached :class:`_Plan` of a spec and variant (None for a rocking platform)."""
    key = (id(spec), bool(rigid), bool(gravity))
    hit = _PLANS.get(key)
    if hit is not None and hit[0]() is spec:
        return hit[1]
    if spec.platform.rocking:
        return None
    analysed = spec.rigid() if rigid else spec
    if not gravity and analysed.gravity != 0:
        analysed = analysed.without_gravity()
    plan = _Plan(analysed)
    if len(_PLANS) >= 64:
        _PLANS.clear()
    _PLANS[key] = (weakref.ref(spec), plan)
    return plan


@dataclass(frozen=True)
class _Assembly:
    """The matrices over all DOFs of the chain, before the input DOFs are taken out."""

    spec: ModelSpec
    q_arm: tuple[float, ...]
    names: tuple[str, ...]
    M: np.ndarray
    C: np.ndarray
    K: np.ndarray  # springs + gravity stiffness (+ preload stiffness of mounts and tyres)
    K_spring: np.ndarray
    gravity: np.ndarray
    jacobian: np.ndarray
    tool_position: np.ndarray
    tyre_inputs: tuple[np.ndarray, np.ndarray] | None  # rocking tyres: (G_k, G_c) per wheel


def _assemble(spec: ModelSpec, q_arm: tuple[float, ...]) -> _Assembly:
    """One assembly for heave and rocking platforms: mass (CRBA), springs, dampers, gravity.

    Joints carry their spring and damper (the damping rule on ``M_ii(q)``); the isolator is
    a scalar spring on ``z_s`` (and a tyre on ``z_u``) for a heave platform, or the mount
    and tyre blocks ``sum T_i^T k_i T_i`` on a rocking one (:mod:`platvib.model.platform`),
    whose static preload adds a geometric stiffness with gravity (on ``K``, not on
    ``K_spring``: it scales with the weight, not with the springs).
    """
    from platvib.model import platform as plat
    from platvib.model.multibody import build

    rb = build(spec)
    qv = rb.q_full(q_arm)
    m_full = rb.mass_matrix(qv)
    names = rb.dof_names
    n_all = len(names)
    # the diagonal springs and dampers (joints; a heave platform's isolator and tyre)
    table = spring_table(spec, names)
    k_full = np.diag(table.stiffness)
    c_full = np.diag(table.damping_diagonal(np.diag(m_full)))
    iso = spec.isolator
    tyre_inputs = None
    if iso is not None and spec.platform.rocking:
        sprung = [names.index(n) for n in ("z_s", "pitch_s", "roll_s")]
        k3, c3 = plat.mount_matrices(iso, reference_mass(m_full, sprung[0]))
        k_full[np.ix_(sprung, sprung)] += k3
        c_full[np.ix_(sprung, sprung)] += c3
        if iso.has_tyre:
            unsprung = [names.index(n) for n in ("z_u", "pitch_u", "roll_u")]
            kt, ct, g_k, g_c = plat.tyre_matrices(spec)
            k_full[np.ix_(unsprung, unsprung)] += kt
            c_full[np.ix_(unsprung, unsprung)] += ct
            tyre_inputs = (g_k, g_c)
    k_spring = k_full.copy()
    if spec.gravity > 0:
        g_full = rb.gravity(qv)
        k_full = k_full + rb.gravity_derivative(qv)
        if spec.platform.rocking:
            k_full = k_full + plat.preload_stiffness(spec, names, g_full)
    else:
        g_full = np.zeros(n_all)
    return _Assembly(
        spec=spec,
        q_arm=tuple(q_arm),
        names=names,
        M=m_full,
        C=c_full,
        K=k_full,
        K_spring=k_spring,
        gravity=g_full,
        jacobian=rb.tool_jacobian(qv),
        tool_position=rb.tool_position(qv),
        tyre_inputs=tyre_inputs,
    )


def _common_fields(full: _Assembly, free: list[int]) -> dict:
    ix = np.ix_(free, free)
    return {
        "spec": full.spec,
        "q": dict(zip(full.spec.joint_names, full.q_arm)),
        "dof_names": full.names,
        "free_names": tuple(full.names[i] for i in free),
        "input_name": full.spec.input_dof(),
        "M": full.M[ix],
        "C": full.C[ix],
        "K": full.K[ix],
        "K_spring": full.K_spring[ix],
        "M_full": full.M,
        "gravity_load": full.gravity[free],
        "tool_jacobian": full.jacobian[:, free],
        "tool_position": full.tool_position,
    }


def _partition_heave(full: _Assembly) -> LinearModel:
    """Heave platform: the input DOF (``z_s`` or ``z_u``) is prescribed, or under a tyre the
    ground loads ``z_u`` through the tyre's spring and damper."""
    names, n_all = full.names, len(full.names)
    input_name = full.spec.input_dof()
    if input_name in names:
        b = names.index(input_name)
        free = [i for i in range(n_all) if i != b]
        b_m, b_c, b_k = -full.M[free, b], -full.C[free, b], -full.K[free, b]
        tool_input = full.jacobian[:, b].copy()
    else:  # tyre: the input is the ground under the tyre spring of z_u
        iso = full.spec.isolator
        free = list(range(n_all))
        b_m, b_c, b_k = np.zeros(n_all), np.zeros(n_all), np.zeros(n_all)
        b_k[0] = iso.tyre_stiffness
        b_c[0] = iso.tyre_damping
        tool_input = np.zeros(3)
    return LinearModel(
        **_common_fields(full, free), b_m=b_m, b_c=b_c, b_k=b_k, tool_input=tool_input
    )


def _partition_rocking(full: _Assembly) -> LinearModel:
    """Rocking platform: the prescribed body follows the wheels by ``q_b = P w`` (each wheel
    an input column), or under tyres every wheel's ground displacement loads the unsprung
    body (see :mod:`platvib.model.platform`)."""
    from platvib.model import platform as plat

    spec, names = full.spec, full.names
    n_wheels = len(plat.wheel_points(spec))
    prescribed = spec.prescribed_dof_names()
    b_idx = [names.index(n) for n in prescribed]
    free = [i for i in range(len(names)) if i not in b_idx]
    if prescribed:
        p_map = plat.wheel_kinematics(spec)
        bb = np.ix_(free, b_idx)
        big_m, big_c, big_k = -full.M[bb] @ p_map, -full.C[bb] @ p_map, -full.K[bb] @ p_map
        tool_in = full.jacobian[:, b_idx] @ p_map
    else:  # tyres: every wheel's ground displacement loads the unsprung body
        p_map = None
        unsprung = [names.index(n) for n in ("z_u", "pitch_u", "roll_u")]
        big_m, big_c, big_k = (np.zeros((len(names), n_wheels)) for _ in range(3))
        big_k[unsprung], big_c[unsprung] = full.tyre_inputs
        tool_in = np.zeros((3, n_wheels))
    ones = np.ones(n_wheels)
    return LinearModel(
        **_common_fields(full, free),
        b_m=big_m @ ones,
        b_c=big_c @ ones,
        b_k=big_k @ ones,
        tool_input=tool_in @ ones,
        prescribed_names=prescribed,
        P=p_map,
        B_m=big_m,
        B_c=big_c,
        B_k=big_k,
        tool_input_matrix=tool_in,
    )
