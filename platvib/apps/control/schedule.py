"""Gain scheduling over the workspace: a grid of the joints that matter, or the dominant
frequency the stiffness observer follows.

- ``grid``: the controller is designed at the nodes of a grid over the (by default two)
  joints that move the first arm mode the most (:func:`joints_that_matter`), the other
  joints at the design configuration; at a configuration its matrices are interpolated
  multi-linearly between the nodes (the designs share one state definition, so the
  interpolation of ``A_c, B_c, C_c, D_c`` is meaningful; its stability is checked, not
  assumed).
- ``observer``: one family of designs along the joint that matters most, indexed by their
  dominant frequency (the first arm mode, the frequency the joint stiffness observer of
  :mod:`platvib.apps.estimation` estimates); at a configuration the controller is
  interpolated at the *estimated* dominant frequency, the true one times
  ``1 + observer_error`` (0: an ideal observer).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from platvib.analysis.linear import LinearModel, linearize
from platvib.apps.control.loop import Controller
from platvib.errors import ArgumentError

__all__ = [
    "FrequencySchedule",
    "GridSchedule",
    "joints_that_matter",
    "mix",
]


def mix(controllers: Sequence[Controller], weights: Sequence[float]) -> Controller:
    """The weighted sum of controllers of one structure (weights sum to 1).

    Args:
        controllers: The controllers, one structure.
        weights: Their weights (summing to 1).
    """
    first = controllers[0]
    mats = {}
    for key in ("A", "B", "C", "D"):
        mats[key] = sum(w * getattr(c, key) for c, w in zip(controllers, weights))
    return Controller(first.name, first.inputs, first.noise, info=dict(first.info), **mats)


def _dominant_frequency(lin: LinearModel) -> float:
    """The first arm mode [Hz]: the lowest natural frequency dominated by an arm joint.

    Args:
        lin: The linear model at the configuration.
    """
    from platvib.analysis.modes import dominant_dofs, modes

    res = modes(lin)
    joints = set(lin.spec.joint_names)
    for f_hz, dof in zip(res.natural_frequencies_hz, dominant_dofs(res)):
        if lin.free_names[dof] in joints:
            return float(f_hz)
    return float(res.natural_frequencies_hz[-1])


def joints_that_matter(spec, q0: Sequence[float], count: int = 2, points: int = 5) -> list[str]:
    """The joints whose motion over their range moves the first arm mode the most.

    Each joint is swept over ``points`` values of its range, the others at ``q0``; the
    joints are ranked by the spread of ``ln f`` of :func:`_dominant_frequency`.

    Args:
        spec: The model (with an isolator).
        q0: The other joints' values [rad or m].
        count: How many joints to return.
        points: Values per joint over its range.
    """
    spread = []
    for i, name in enumerate(spec.joint_names):
        lo, hi = spec.joint_range(name)
        freqs = []
        for v in np.linspace(lo, hi, points):
            q = list(q0)
            q[i] = float(v)
            freqs.append(_dominant_frequency(linearize(spec, q)))
        spread.append(float(np.ptp(np.log(freqs))))
    order = np.argsort(spread)[::-1]
    return [spec.joint_names[i] for i in order[:count]]


def _bracket(nodes: np.ndarray, value: float) -> tuple[int, float]:
    """Left node index and the weight of the right one, clipped to the nodes' span."""
    v = float(np.clip(value, nodes[0], nodes[-1]))
    i = int(np.clip(np.searchsorted(nodes, v) - 1, 0, nodes.size - 2))
    return i, (v - nodes[i]) / (nodes[i + 1] - nodes[i])


@dataclass(frozen=True, eq=False)
class GridSchedule:
    """Controllers on a grid of joints, interpolated multi-linearly.

    Attributes:
        joints: The scheduled joint names.
        nodes: The grid values per joint [rad or m].
        controllers: Designs at the nodes, a dict ``index tuple -> Controller``.
    """

    joints: tuple[str, ...]
    nodes: tuple[np.ndarray, ...]
    controllers: dict

    @classmethod
    def design(
        cls,
        spec,
        q0: Sequence[float],
        make: Callable[[Sequence[float]], Controller],
        joints: Sequence[str],
        points: int = 5,
    ) -> GridSchedule:
        """Design ``make(q)`` at every node of a ``points^len(joints)`` grid around ``q0``."""
        if points < 2:
            raise ArgumentError(f"need >= 2 grid points, got {points}", field="grid")
        idx = [spec.joint_names.index(j) for j in joints]
        nodes = tuple(np.linspace(*spec.joint_range(j), points) for j in joints)
        ctrls = {}
        for key in np.ndindex(*(points,) * len(joints)):
            q = list(q0)
            for i, k in zip(idx, key):
                q[i] = float(nodes[idx.index(i)][k])
            ctrls[key] = make(q)
        return cls(tuple(joints), nodes, ctrls)

    def controller_at(self, q: dict) -> Controller:
        """The interpolated controller at the configuration ``q`` (joint name -> value).

        Args:
            q: Arm joint values by joint name [rad or m].
        """
        brackets = [_bracket(nd, q[j]) for j, nd in zip(self.joints, self.nodes)]
        ctrls, weights = [], []
        for corner in np.ndindex(*(2,) * len(self.joints)):
            w = 1.0
            key = []
            for (i, t), c in zip(brackets, corner):
                w *= t if c else 1.0 - t
                key.append(i + c)
            if w > 0:
                ctrls.append(self.controllers[tuple(key)])
                weights.append(w)
        return mix(ctrls, weights)


@dataclass(frozen=True, eq=False)
class FrequencySchedule:
    """Controllers indexed by the dominant frequency, interpolated linearly in it.

    Attributes:
        frequency_hz: Dominant frequencies of the designs [Hz], ascending.
        controllers: The designs, in that order.
        observer_error: Relative error of the observer's estimate (0: ideal).
    """

    frequency_hz: np.ndarray
    controllers: tuple[Controller, ...]
    observer_error: float = 0.0

    @classmethod
    def design(
        cls,
        spec,
        q0: Sequence[float],
        joint: str,
        make: Callable[[Sequence[float]], Controller],
        points: int = 9,
        observer_error: float = 0.0,
    ) -> FrequencySchedule:
        """Designs along ``joint`` over its range (others at ``q0``), sorted by frequency."""
        i = spec.joint_names.index(joint)
        designs = {}
        for v in np.linspace(*spec.joint_range(joint), points):
            q = list(q0)
            q[i] = float(v)
            f_hz = round(_dominant_frequency(linearize(spec, q)), 9)
            designs.setdefault(f_hz, make(q))
        freqs = np.array(sorted(designs))
        if freqs.size < 2:
            raise ArgumentError(
                f"the dominant frequency does not move along {joint}: nothing to schedule",
                field="schedule",
            )
        return cls(freqs, tuple(designs[f] for f in freqs), float(observer_error))

    def estimate(self, lin: LinearModel) -> float:
        """The observer's estimate of the dominant frequency at a configuration [Hz].

        Args:
            lin: The linear model at the configuration.
        """
        return _dominant_frequency(lin) * (1.0 + self.observer_error)

    def controller_at(self, frequency_hz: float) -> Controller:
        """The controller interpolated at an (estimated) dominant frequency [Hz].

        Args:
            frequency_hz: The (estimated) dominant frequency [Hz].
        """
        i, t = _bracket(self.frequency_hz, frequency_hz)
        return mix([self.controllers[i], self.controllers[i + 1]], [1.0 - t, t])
