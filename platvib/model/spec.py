"""Model files: the frozen, validated description of a platform + isolator + arm.

The public face of :mod:`platvib.model.bodies` (the parts), :mod:`platvib.model.modelspec`
(the whole model) and :mod:`platvib.model.loading` (reading TOML), re-exported here.

A model file is TOML (``docs/conventions.md`` and the README list the fields). Everything
is checked here, before Pinocchio sees it: Pinocchio does not validate inertia,
and urdfdom silently loads a zero mass for an inertial it cannot parse. Each
error names the file, the field (e.g. ``links[3].inertia``) and the problem.

Example:
    >>> from platvib.model.spec import load_model
    >>> spec = load_model("paper")
    >>> spec.dof_names()
    ('z_u', 'z_s', 'theta1', 'theta2', 'theta3', 'theta4', 'theta5', 'theta6')
"""

from __future__ import annotations

from platvib.model.bodies import (
    Isolator,
    Link,
    Mount,
    Platform,
    Wheel,
    isolator_from_mounts,
)
from platvib.model.checks import MAX_LINKS
from platvib.model.loading import (
    BUILTIN_DIR,
    builtin_models,
    load_model,
    parse_model,
    resolve_model_path,
)
from platvib.model.modelspec import ModelSpec

__all__ = [
    "BUILTIN_DIR",
    "MAX_LINKS",
    "Isolator",
    "Link",
    "ModelSpec",
    "Mount",
    "Platform",
    "Wheel",
    "builtin_models",
    "isolator_from_mounts",
    "load_model",
    "parse_model",
    "resolve_model_path",
]
