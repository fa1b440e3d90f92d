"""The whole model: :class:`ModelSpec` (platform, optional isolator, arm) and its variants."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from platvib.errors import SpecError
from platvib.model.bodies import (
    Isolator,
    Link,
    Platform,
    _scaled_mounts,
    _validate_obj,
    isolator_from_mounts,
)

__all__ = ["ModelSpec"]


@dataclass(frozen=True)
class ModelSpec:
    """A whole model: platform, optional isolator, arm links, named configurations.

    Attributes:
        name: Model name.
        description: One line.
        gravity: Gravitational acceleration along -z [m/s^2]; 0 disables gravity stiffness.
        platform: The platform.
        isolator: The isolator, or None (rigid wheels: Table I model).
        links: The arm's D-H rows, in order.
        configurations: Named arm configurations (one value per link).
        source: File the spec was read from, for error messages.
        arm: A URDF arm (:class:`platvib.model.arm.UrdfArm`, from an ``[arm]`` table) instead of
            D-H ``links`` (then empty), or None.
        payload: The payload merged into the last link (:meth:`with_payload`), or None.
        payload_carrier: The carrying link (D-H ``Link`` or URDF tip link) as it was before the
            payload was merged (None without a payload).
    """

    name: str
    description: str
    gravity: float
    platform: Platform
    isolator: Isolator | None
    links: tuple[Link, ...]
    configurations: Mapping[str, tuple[float, ...]] = field(default_factory=dict, hash=False)
    source: str | None = field(default=None, compare=False)
    arm: Any = None
    payload: Any = None
    payload_carrier: Any = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        _validate_obj(self, "model")

    # --- names --------------------------------------------------------------
    @property
    def variant(self) -> str:
        """``"isolated"`` with an isolator, else ``"rigid"``."""
        return "isolated" if self.isolator is not None else "rigid"

    @property
    def joints(self) -> tuple[Link, ...]:
        """The arm joints in chain order: objects with ``name``, ``joint`` (revolute/prismatic),
        ``stiffness``, ``damping``, ``damping_ratio`` and ``range``. For a D-H arm these are the
        links themselves; use this (not ``links``) wherever only joint data is needed, so that
        arms described otherwise (e.g. from a URDF) work too."""
        return self.arm.joints if self.arm is not None else self.links

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the arm joints, in chain order."""
        return tuple(j.name for j in self.joints)

    def platform_dof_names(self) -> tuple[str, ...]:
        """Names of the platform DOFs in chain order (``z_u``, ``z_s``; with
        ``motion = "heave-pitch-roll"`` each body also has ``pitch_*`` and ``roll_*``)."""
        if self.platform.rocking:
            sprung = ("z_s", "pitch_s", "roll_s")
            return (("z_u", "pitch_u", "roll_u") + sprung) if self.isolator is not None else sprung
        return ("z_u", "z_s") if self.isolator is not None else ("z_s",)

    def prescribed_dof_names(self) -> tuple[str, ...]:
        """Chain DOFs that follow the ground (empty under tyres, where the input is ``z_g``).

        Rigid wheels: the sprung platform's ``z_s`` (and ``pitch_s``, ``roll_s``); with the
        isolator: the unsprung body's ``z_u`` (and ``pitch_u``, ``roll_u``).
        """
        inp = self.input_dof()
        if inp == "z_g":
            return ()
        if not self.platform.rocking:
            return (inp,)
        return ("z_s", "pitch_s", "roll_s") if inp == "z_s" else ("z_u", "pitch_u", "roll_u")

    def dof_names(self) -> tuple[str, ...]:
        """All DOF names in chain (and Pinocchio velocity) order."""
        return self.platform_dof_names() + self.joint_names

    def input_dof(self) -> str:
        """Name of the prescribed input: ``z_s``, ``z_u`` or ``z_g`` (ground under the tyre)."""
        if self.isolator is None:
            return "z_s"
        return "z_g" if self.isolator.has_tyre else "z_u"

    def free_dof_names(self) -> tuple[str, ...]:
        """DOFs that are free (not prescribed), in chain order."""
        fixed = self.prescribed_dof_names()
        return tuple(n for n in self.dof_names() if n not in fixed)

    # --- variants -----------------------------------------------------------
    def rigid(self) -> ModelSpec:
        """This model without its isolator (Table I: rigid wheels)."""
        return dataclasses.replace(self, isolator=None)

    def without_gravity(self) -> ModelSpec:
        """This model with gravity 0 (the seed paper's model)."""
        return dataclasses.replace(self, gravity=0.0)

    def with_payload(self, payload: Any) -> ModelSpec:
        """This model carrying ``payload`` at the tool instead of its own (if any).

        The payload (:class:`platvib.model.payload.Payload`: mass, CoM and inertia in the tool
        frame) is merged into the inertia of the last link (parallel axes), so every analysis
        sees it; a payload given before is replaced, not added to.

        Args:
            payload: The payload, or None for the unloaded arm.
        """
        from platvib.model.payload import merge, unmerge

        base = unmerge(self) if self.payload is not None else self
        return base if payload is None else merge(base, payload)

    def with_isolator(self, **changes: Any) -> ModelSpec:
        """This model with isolator fields replaced (e.g. ``stiffness=...``)."""
        if self.isolator is None:
            raise SpecError(
                "the model has no [isolator] section", file=self.source, field="isolator"
            )
        if "damping" in changes and "damping_ratio" not in changes:
            changes["damping_ratio"] = None
        if "damping_ratio" in changes and "damping" not in changes:
            changes["damping"] = None
        if self.isolator.mounts and "mounts" not in changes:
            changes["mounts"] = _scaled_mounts(self.isolator, changes)
        return dataclasses.replace(self, isolator=dataclasses.replace(self.isolator, **changes))

    def with_mounts(
        self,
        stiffness: float | None = None,
        damping: float | None = None,
        damping_ratio: float | None = None,
    ) -> ModelSpec:
        """Symmetric mounts: every mount gets one stiffness and one damping (``platvib isolate``).

        Args:
            stiffness: Stiffness of each mount [N/m] (None: keep).
            damping: Damping of each mount [N s/m] (exclusive with ``damping_ratio``).
            damping_ratio: Damping ratio of each mount.

        Raises:
            SpecError: the model has no ``[[isolator.mounts]]``.
        """
        if self.isolator is None or not self.isolator.mounts:
            raise SpecError(
                "the model has no [[isolator.mounts]]", file=self.source, field="isolator.mounts"
            )
        if damping is not None and damping_ratio is not None:
            raise SpecError("give damping or damping_ratio, not both", field="isolator.mounts")
        mounts = []
        for m in self.isolator.mounts:
            ch: dict[str, Any] = {}
            if stiffness is not None:
                ch["stiffness"] = float(stiffness)
            if damping is not None:
                ch.update(damping=float(damping), damping_ratio=None)
            if damping_ratio is not None:
                ch.update(damping=None, damping_ratio=float(damping_ratio))
            mounts.append(dataclasses.replace(m, **ch))
        iso = isolator_from_mounts(self.isolator, tuple(mounts), file=self.source)
        return dataclasses.replace(self, isolator=iso)

    def configuration(
        self, name: str | None = None, q: Sequence[float] | None = None
    ) -> tuple[float, ...]:
        """Arm joint values [rad or m] from a configuration name or explicit values.

        Args:
            name: A name of ``[configurations]`` (default ``"default"``, else all zeros).
            q: Explicit values, one per link (overrides ``name``).

        Raises:
            ConfigurationError: unknown name, wrong length, non-finite value.
        """
        from platvib.errors import ConfigurationError

        n = len(self.joints)
        if q is not None:
            values = tuple(map(float, q))
            if len(values) != n:
                raise ConfigurationError(
                    f"needs {n} values (one per joint: {', '.join(self.joint_names)}), "
                    f"got {len(values)}",
                    file=self.source,
                    field="q",
                )
            if not all(map(math.isfinite, values)):
                raise ConfigurationError("values must be finite", file=self.source, field="q")
            return values
        if name is None:
            return self.configurations.get("default", (0.0,) * n)
        if name not in self.configurations:
            known = ", ".join(sorted(self.configurations)) or "none"
            raise ConfigurationError(
                f"unknown configuration {name!r} (known: {known})",
                file=self.source,
                field="configurations",
            )
        return self.configurations[name]

    def joint_range(self, name: str) -> tuple[float, float]:
        """Range of an arm joint for sweeps [rad or m]; default [-pi, pi].

        Args:
            name: An arm joint's name.
        """
        for joint in self.joints:
            if joint.name == name:
                return joint.range if joint.range is not None else (-math.pi, math.pi)
        from platvib.errors import ConfigurationError

        raise ConfigurationError(
            f"no joint {name!r} (joints: {', '.join(self.joint_names)})",
            file=self.source,
            field="joint",
        )
