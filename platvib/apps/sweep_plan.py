"""Sweep plans: the configurations, fields and chunking of a sweep, validated when built.

A :class:`SweepPlan` fixes every configuration by its arguments alone (grid indices, or the
seed and the chunk number), so that a resumed sweep equals an uninterrupted one row for row.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from platvib.analysis.batch import FIELDS, column_names
from platvib.apps.sweep_move import MoveColumns
from platvib.errors import ArgumentError
from platvib.model.names import MOVE_COLUMNS, PAYLOAD_COLUMN
from platvib.model.spec import ModelSpec

__all__ = [
    "DEFAULT_CHUNK",
    "KINDS",
    "MAX_CHUNK",
    "MAX_POINTS",
    "Axis",
    "SweepPlan",
    "make_plan",
    "model_hash",
    "parse_grid",
]

#: Largest number of configurations a sweep runs without ``force=True`` (``--allow-large``).
MAX_POINTS = 10**9
#: Configurations per chunk (one Parquet part) by default.
DEFAULT_CHUNK = 20_000
#: Memory a configuration takes while its part is computed (measured with the default
#: fields: 1.9 kB) [bytes], and the largest part: a part is held in memory whole, the sweep
#: is streamed part by part to disk (so MAX_POINTS bounds time and disk, not memory).
CHUNK_ROW_BYTES = 2000
MAX_CHUNK = 500_000
KINDS = ("grid", "random", "sobol")


@dataclass(frozen=True)
class Axis:
    """One swept joint: ``count`` values from ``low`` to ``high`` (grid) or a sampling range.

    Attributes:
        name: Joint name.
        low: Lowest value [rad or m].
        high: Highest value [rad or m].
        count: Grid points (0 for a sampled joint).
    """

    name: str
    low: float
    high: float
    count: int = 0

    def values(self) -> np.ndarray:
        """The grid values of this axis (all ``count`` of them)."""
        return self.values_at(np.arange(self.count, dtype=np.int64))

    def values_at(self, ix: np.ndarray) -> np.ndarray:
        """The grid values at indices ``ix``, bit for bit those of ``np.linspace``.

        Computes only the values asked for (a chunk's), not the whole axis: an axis of 10^9
        points costs nothing. As ``np.linspace``: ``ix * step + low`` with
        ``step = (high - low) / (count - 1)``, and the last index gives ``high`` exactly.

        Args:
            ix: Grid indices (integers in ``[0, count)``).
        """
        ix = np.asarray(ix, dtype=np.int64)
        if self.count == 1:
            return np.full(ix.shape, self.low, dtype=float)
        step = np.subtract(self.high, self.low, dtype=float) / (self.count - 1)
        v = ix.astype(float) * step + self.low
        v[ix == self.count - 1] = self.high
        return v


@dataclass(frozen=True)
class SweepPlan:
    """What a sweep computes, validated when built (see :func:`make_plan`).

    Attributes:
        spec: The model, rigid / gravity-free as analysed.
        model: The model as named by the user (built-in name or path).
        kind: ``grid``, ``random`` (uniform) or ``sobol`` (scrambled Sobol sequence).
        axes: Swept joints (grid axes, or sampled joints with their ranges).
        base_q: Values of every joint; the unswept joints stay here [rad or m].
        samples: Number of configurations of a random or Sobol sweep (0 for a grid).
        seed: Seed of the sampling.
        fields: Field groups (see :data:`platvib.analysis.batch.FIELDS`), then registered
            columns (:mod:`platvib.apps.sweep_columns`).
        fmin_hz: Lowest frequency of the peak search [Hz].
        fmax_hz: Highest frequency of the peak search [Hz].
        points: Frequencies of the (linear) peak-search grid.
        chunk_size: Configurations per chunk (one Parquet part).
        feasible: A random sweep draws only poses the robot can take
            (:func:`platvib.analysis.feasibility.check_poses`), by rejection per chunk.
        move: The standard move of the move columns (``sweep --move``), or None.
    """

    spec: ModelSpec
    model: str
    kind: str
    axes: tuple[Axis, ...]
    base_q: tuple[float, ...]
    samples: int = 0
    seed: int = 0
    fields: tuple[str, ...] = FIELDS
    fmin_hz: float = 1.0
    fmax_hz: float = 100.0
    points: int = 100
    chunk_size: int = DEFAULT_CHUNK
    feasible: bool = False
    move: MoveColumns | None = None

    @property
    def total(self) -> int:
        """Number of configurations."""
        if self.kind == "grid":
            return math.prod(a.count for a in self.axes)
        return self.samples

    @property
    def n_chunks(self) -> int:
        """Number of chunks."""
        return -(-self.total // self.chunk_size)

    def chunk_bounds(self, index: int) -> tuple[int, int]:
        """First and one-past-last point index of a chunk.

        Args:
            index: The chunk's index (0-based).
        """
        start = index * self.chunk_size
        return start, min(start + self.chunk_size, self.total)

    def frequency_hz(self) -> np.ndarray:
        """The frequency grid of the peak search [Hz]."""
        from platvib.analysis.frf import frequency_grid

        return frequency_grid(self.fmin_hz, self.fmax_hz, self.points)

    def columns(self) -> list[str]:
        """Columns of the table: ``point``, joint values, ``payload``, the fields, the move's."""
        from platvib.apps.sweep_columns import engine_fields

        groups = engine_fields(self.fields)
        cols = column_names(self.spec, groups) + [f for f in self.fields if f not in groups]
        if self.payload_axis is not None:
            cols.insert(len(self.spec.joint_names), PAYLOAD_COLUMN)
        return ["point"] + cols + (list(MOVE_COLUMNS) if self.move is not None else [])

    @property
    def payload_axis(self) -> Axis | None:
        """The ``payload`` grid axis [kg], or None."""
        return next((a for a in self.axes if a.name == PAYLOAD_COLUMN), None)

    def payloads(self, index: int) -> np.ndarray | None:
        """The payload mass of each row of a chunk [kg], or None without a payload axis.

        Args:
            index: The chunk's index (0-based).
        """
        if self.payload_axis is None:
            return None
        start, stop = self.chunk_bounds(index)
        points = np.arange(start, stop, dtype=np.int64)
        sub = np.unravel_index(points, tuple(a.count for a in self.axes))
        k = [a.name for a in self.axes].index(PAYLOAD_COLUMN)
        return self.axes[k].values_at(sub[k])

    def configurations(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """Point indices and joint values ``(rows, n_joints)`` of a chunk (deterministic).

        Args:
            index: The chunk's index (0-based).
        """
        start, stop = self.chunk_bounds(index)
        points = np.arange(start, stop, dtype=np.int64)
        q = np.tile(np.asarray(self.base_q, dtype=float), (points.size, 1))
        cols = [
            None if a.name == PAYLOAD_COLUMN else self.spec.joint_names.index(a.name)
            for a in self.axes
        ]
        if self.kind == "grid":
            sub = np.unravel_index(points, tuple(a.count for a in self.axes))
            for col, axis, ix in zip(cols, self.axes, sub):
                if col is not None:  # the payload axis is no joint
                    q[:, col] = axis.values_at(ix)
            return points, q
        low = np.array([a.low for a in self.axes])
        high = np.array([a.high for a in self.axes])
        if self.kind == "random" and self.feasible:
            return points, self._feasible_draw(index, q, cols, low, high)
        if self.kind == "random":
            rng = np.random.default_rng([self.seed, index])
            u = rng.random((points.size, len(self.axes)))
        else:
            import warnings

            from scipy.stats import qmc

            engine = qmc.Sobol(d=len(self.axes), scramble=True, seed=self.seed)
            if start:
                engine.fast_forward(start)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # balance warning for n not a power of 2
                u = engine.random(points.size)
        q[:, cols] = low + u * (high - low)
        return points, q

    def _feasible_draw(self, index, q, cols, low, high) -> np.ndarray:
        """The chunk's rows drawn uniformly among feasible poses (deterministic per chunk)."""
        from platvib.analysis.feasibility import draw_feasible

        rng = np.random.default_rng([self.seed, index, 1])
        n = len(q)

        def draw(k):  # the unswept joints stay at the plan's values
            batch = np.tile(q[:1], (k, 1))
            batch[:, cols] = low + rng.random((k, len(cols))) * (high - low)
            return batch

        rows, drawn, _ = draw_feasible(self.spec, n, draw, lambda *_: max(n, 16), 50 * n + 1)
        if len(rows) < n:
            raise ArgumentError(
                f"fewer than 1 in 50 sampled poses is feasible ({len(rows)} of "
                f"{drawn}): feasible=True cannot fill the sweep",
                field="feasible",
            )
        return rows

    def arguments(self) -> dict[str, Any]:
        """The arguments that define the table (compared on resume), JSON-ready."""
        extra = {"feasible": True} if self.feasible else {}
        if self.move is not None:  # only when given: manifests of older sweeps still match
            extra["move"] = self.move.arguments()
        return extra | {
            "kind": self.kind,
            "axes": [[a.name, a.low, a.high, a.count] for a in self.axes],
            "base_q": list(self.base_q),
            "samples": self.samples,
            "seed": self.seed if self.kind != "grid" else None,
            "fields": list(self.fields),
            "fmin_hz": self.fmin_hz,
            "fmax_hz": self.fmax_hz,
            "points": self.points,
            "chunk_size": self.chunk_size,
            "variant": self.spec.variant,
            "gravity": self.spec.gravity,
        }


def model_hash(spec: ModelSpec) -> str:
    """SHA-256 of a model's contents (not of its file name): two equal models hash alike.

    Args:
        spec: The model.
    """
    data = dataclasses.asdict(spec)
    data.pop("source", None)
    text = json.dumps(data, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()


def parse_grid(text: str, spec: ModelSpec) -> tuple[Axis, ...]:
    """Grid axes from ``"theta2=-3.14:3.14:64,theta3=-2:2:64"``.

    Each item is ``JOINT=LOW:HIGH:COUNT`` (``COUNT`` values from LOW to HIGH, both included),
    or ``JOINT=COUNT`` for the joint's whole range (the model's ``range``, default [-pi, pi]).
    ``payload=LOW:HIGH:COUNT`` sweeps the payload mass [kg] (see
    :mod:`platvib.apps.sweep_move`).

    Args:
        text: The ``--grid`` text.
        spec: The model (joint names and ranges).

    Raises:
        ArgumentError: unknown or repeated joint, malformed item, empty range, count < 1.
    """
    axes: list[Axis] = []
    items = [t.strip() for t in str(text).split(",") if t.strip()]
    if not items:
        raise ArgumentError("empty grid (write JOINT=LOW:HIGH:COUNT,...)", field="grid")
    for item in items:
        name, eq, rest = item.partition("=")
        name = name.strip()
        if not eq:
            raise ArgumentError(
                f"{item!r} is not JOINT=LOW:HIGH:COUNT (e.g. theta2=-3.14:3.14:64)", field="grid"
            )
        if name != PAYLOAD_COLUMN:
            _check_joint(spec, name, "grid")
        elif len(rest.split(":")) != 3:
            raise ArgumentError(
                f"{item!r} is not payload=LOW:HIGH:COUNT [kg] (e.g. payload=0:5:6)", field="grid"
            )
        if any(a.name == name for a in axes):
            raise ArgumentError(f"joint {name!r} is given twice", field="grid")
        parts = rest.split(":")
        try:
            if len(parts) == 1:
                low, high = spec.joint_range(name)
                count = int(parts[0])
            elif len(parts) == 3:
                low, high, count = float(parts[0]), float(parts[1]), int(parts[2])
            else:
                raise ValueError
        except ValueError:
            raise ArgumentError(
                f"{item!r} is not JOINT=LOW:HIGH:COUNT (e.g. theta2=-3.14:3.14:64)", field="grid"
            ) from None
        if not (math.isfinite(low) and math.isfinite(high)):
            raise ArgumentError(f"{item!r}: bounds must be finite", field="grid")
        if count < 1:
            raise ArgumentError(f"{item!r}: needs at least 1 point, got {count}", field="grid")
        if name == PAYLOAD_COLUMN and not low >= 0:
            raise ArgumentError(f"{item!r}: a payload mass must be >= 0 [kg]", field="grid")
        if count > 1 and not low < high:
            raise ArgumentError(
                f"{item!r}: empty range (need LOW < HIGH, got {low:g} >= {high:g})", field="grid"
            )
        axes.append(Axis(name, float(low), float(high) if count > 1 else float(low), count))
    return tuple(axes)


def _check_joint(spec: ModelSpec, name: str, field: str) -> None:
    if name not in spec.joint_names:
        raise ArgumentError(
            f"no joint {name!r} in model {spec.name!r} (joints: {', '.join(spec.joint_names)})",
            field=field,
        )


def make_plan(
    spec: ModelSpec,
    *,
    model: str | None = None,
    grid: str | Sequence[Axis] | None = None,
    samples: int | None = None,
    sobol: bool = False,
    seed: int = 0,
    joints: str | Sequence[str] | None = None,
    q: Sequence[float] | None = None,
    fields: str | Sequence[str] | None = None,
    fmin_hz: float = 1.0,
    fmax_hz: float = 100.0,
    points: int = 100,
    chunk_size: int | None = None,
    force: bool = False,
    feasible: bool = False,
    move: MoveColumns | None = None,
) -> SweepPlan:
    """Validate sweep arguments into a plan.

    Long because of its argument list and their documentation: the body is short.

    Args:
        spec: The model (already rigid / gravity-free as wanted).
        model: Its name as given by the user (default: the spec's name).
        grid: Grid axes (text as :func:`parse_grid`, or :class:`Axis` objects).
        samples: Number of sampled configurations (instead of ``grid``).
        sobol: Sample by a scrambled Sobol sequence (``scipy.stats.qmc``) instead of uniformly.
        seed: Seed of the sampling.
        joints: Joints to sample (default all), comma-separated or a sequence.
        q: Values of every joint; unswept joints stay here (default: the model's ``default``).
        fields: Field groups, e.g. ``"f,peak"`` (default all).
        fmin_hz: Lowest frequency of the peak search [Hz].
        fmax_hz: Highest frequency of the peak search [Hz].
        points: Frequencies of the peak search.
        chunk_size: Configurations per chunk (default :data:`DEFAULT_CHUNK`).
        force: Allow more than :data:`MAX_POINTS` configurations.
        feasible: Draw only poses the robot can take (random sampling only).
        move: Add the columns of this standard move (see :mod:`platvib.apps.sweep_move`).

    Raises:
        ArgumentError: a bad argument (unknown joint, empty range, too many points, ...).
    """
    from platvib.analysis.frf import frequency_grid

    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ArgumentError(f"needs an integer >= 0, got {seed!r}", field="seed")
    if (grid is None) == (samples is None):
        raise ArgumentError("give either a grid or a number of samples", field="grid/samples")
    base = tuple(float(v) for v in spec.configuration(None, q))
    if grid is not None:
        if sobol:
            raise ArgumentError("sobol=True samples; it does not apply to a grid", field="sobol")
        axes = parse_grid(grid, spec) if isinstance(grid, str) else tuple(grid)
        for a in axes:
            if a.name != PAYLOAD_COLUMN:
                _check_joint(spec, a.name, "grid")
        kind = "grid"
        total = math.prod(a.count for a in axes)
        samples = 0
    else:
        if isinstance(samples, bool) or int(samples) != samples or samples < 1:
            raise ArgumentError(f"needs a positive integer, got {samples!r}", field="samples")
        samples = int(samples)
        axes = _sampled_axes(spec, joints)
        kind = "sobol" if sobol else "random"
        total = samples
    chunk = _chunk_size(total, kind, force, chunk_size)
    frequency_grid(fmin_hz, fmax_hz, points)  # validates the bounds
    return SweepPlan(
        spec=spec,
        model=str(model if model is not None else spec.name),
        kind=kind,
        axes=axes,
        base_q=base,
        samples=samples,
        seed=int(seed),
        fields=_fields(spec, fields),
        fmin_hz=float(fmin_hz),
        fmax_hz=float(fmax_hz),
        points=int(points),
        chunk_size=chunk,
        feasible=_check_feasible(feasible, kind),
        move=move,
    )


def _fields(spec: ModelSpec, fields) -> tuple[str, ...]:
    """The plan's fields (:func:`platvib.apps.sweep_columns.parse_sweep_fields`); a registered
    column may not share a joint's name (the table holds both)."""
    from platvib.apps.sweep_columns import engine_fields, parse_sweep_fields

    out = parse_sweep_fields(fields)
    groups = engine_fields(out)
    for name in out:
        if name not in groups and name in spec.joint_names:
            raise ArgumentError(
                f"sweep column {name!r} is also a joint of the model: rename the joint",
                field="fields",
            )
    return out


def _check_feasible(feasible: bool, kind: str) -> bool:
    if feasible and kind != "random":
        raise ArgumentError(
            "feasible=True draws random samples by rejection: not with grid= or sobol=True",
            field="feasible",
        )
    return bool(feasible)


def _sampled_axes(spec: ModelSpec, joints: str | Sequence[str] | None) -> tuple[Axis, ...]:
    """The sampled joints (default all) with their ranges."""
    if joints is None:
        names = list(spec.joint_names)
    else:
        names = [j.strip() for j in joints.split(",")] if isinstance(joints, str) else joints
        names = [j for j in names if j]
        if not names:
            raise ArgumentError("no joint given", field="joints")
    axes_list = []
    for name in names:
        _check_joint(spec, name, "joints")
        if any(a.name == name for a in axes_list):
            raise ArgumentError(f"joint {name!r} is given twice", field="joints")
        low, high = spec.joint_range(name)
        axes_list.append(Axis(name, float(low), float(high), 0))
    return tuple(axes_list)


def _chunk_size(total: int, kind: str, force: bool, chunk_size: int | None) -> int:
    """The chunk size, after the cap on the number of configurations."""
    if total > MAX_POINTS and not force:
        raise ArgumentError(
            f"{total:.3g} configurations exceed {MAX_POINTS:.0e}: pass force=True if you mean it",
            field="grid" if kind == "grid" else "samples",
        )
    chunk = DEFAULT_CHUNK if chunk_size is None else int(chunk_size)
    if chunk < 1:
        raise ArgumentError(f"needs a positive integer, got {chunk_size!r}", field="chunk_size")
    if chunk > MAX_CHUNK:
        raise ArgumentError(
            f"{chunk} configurations in one part exceed {MAX_CHUNK:.0e} (a configuration "
            f"takes about {CHUNK_ROW_BYTES} bytes while its part is computed: "
            f"{MAX_CHUNK * CHUNK_ROW_BYTES / 1e9:.1g} GB at the cap, more with mode shapes)",
            field="chunk_size",
        )
    return chunk
