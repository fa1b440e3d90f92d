"""Shared test helpers: small ModelSpec objects built in Python, random D-H chains.

``make_link`` and ``make_spec`` build validated specs with short keyword calls;
``random_chain`` draws a physically valid random D-H chain (revolute and prismatic
rows, box-shaped links with rotated inertia tensors, a random mount) from a seeded
generator. Import them in a test module with ``from conftest import make_spec``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pytest

from platvib.model.spec import Isolator, Link, ModelSpec, Platform


def make_link(
    joint: str = "revolute",
    *,
    name: str | None = None,
    theta: float = 0.0,
    d: float = 0.0,
    a: float = 0.0,
    alpha: float = 0.0,
    mass: float = 1.0,
    com: Sequence[float] = (0.0, 0.0, 0.0),
    inertia: Sequence[float] = (1e-3, 1e-3, 1e-3),
    stiffness: float = 1.0e4,
    damping: float | None = None,
    damping_ratio: float | None = None,
    range: tuple[float, float] | None = None,
) -> dict:
    """Keyword arguments of one :class:`~platvib.model.spec.Link` (make_spec fills in the name).

    Without ``damping`` or ``damping_ratio`` the link gets ``damping_ratio = 0.05``.
    """
    if damping is None and damping_ratio is None:
        damping_ratio = 0.05
    inertia = tuple(float(v) for v in inertia)
    if len(inertia) == 3:
        inertia = inertia + (0.0, 0.0, 0.0)
    return dict(
        name=name,
        joint=joint,
        theta=float(theta),
        d=float(d),
        a=float(a),
        alpha=float(alpha),
        mass=float(mass),
        com=tuple(float(v) for v in com),
        inertia=inertia,
        stiffness=float(stiffness),
        damping=damping,
        damping_ratio=damping_ratio,
        range=range,
    )


def make_spec(
    links: Sequence[dict | Link],
    *,
    name: str = "test",
    gravity: float = 9.81,
    platform_mass: float = 100.0,
    platform_inertia: Sequence[float] = (5.0, 6.0, 7.0),
    height: float = 0.2,
    mount_xyz: Sequence[float] = (0.0, 0.0, 0.0),
    mount_rpy: Sequence[float] = (0.0, 0.0, 0.0),
    isolator: dict | Isolator | None = None,
    configurations: dict[str, Sequence[float]] | None = None,
) -> ModelSpec:
    """A validated ModelSpec built in Python.

    Args:
        links: Dicts from :func:`make_link` (or Link objects), in chain order.
        name: Model name.
        gravity: [m/s^2].
        platform_mass: [kg].
        platform_inertia: 3 principal or 6 values [kg m^2].
        height: Platform CoM above the ground or unsprung frame [m].
        mount_xyz: Arm frame 0 in the platform frame [m].
        mount_rpy: Arm frame 0 in the platform frame, URDF roll-pitch-yaw [rad].
        isolator: Keyword arguments of :class:`~platvib.model.spec.Isolator` (``unsprung_inertia``
            defaults to (1, 1, 1) kg m^2), an Isolator, or None for rigid wheels.
        configurations: Named arm configurations.
    """
    built = []
    for i, link in enumerate(links, start=1):
        if isinstance(link, Link):
            built.append(link)
            continue
        kw = dict(link)
        if kw.get("name") is None:
            kw["name"] = f"theta{i}" if kw["joint"] == "revolute" else f"d{i}"
        built.append(Link(**kw))
    pin6 = tuple(float(v) for v in platform_inertia)
    if len(pin6) == 3:
        pin6 = pin6 + (0.0, 0.0, 0.0)
    iso = isolator
    if isinstance(isolator, dict):
        kw = dict(isolator)
        inertia = tuple(float(v) for v in kw.pop("unsprung_inertia", (1.0, 1.0, 1.0)))
        if len(inertia) == 3:
            inertia = inertia + (0.0, 0.0, 0.0)
        if "damping" not in kw and "damping_ratio" not in kw:
            kw["damping_ratio"] = 0.2
        iso = Isolator(unsprung_inertia=inertia, **kw)
    return ModelSpec(
        name=name,
        description="built by tests/conftest.py",
        gravity=float(gravity),
        platform=Platform(
            mass=float(platform_mass),
            inertia=pin6,
            height=float(height),
            mount_xyz=tuple(float(v) for v in mount_xyz),
            mount_rpy=tuple(float(v) for v in mount_rpy),
        ),
        isolator=iso,
        links=tuple(built),
        configurations={k: tuple(float(x) for x in v) for k, v in (configurations or {}).items()},
    )


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A uniformly random 3x3 rotation matrix (QR of a Gaussian matrix)."""
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def random_box_inertia(rng: np.random.Generator, mass: float) -> tuple[float, ...]:
    """Inertia of a random box of ``mass`` about its CoM, randomly rotated (6 values)."""
    a, b, c = rng.uniform(0.02, 0.5, size=3)
    principal = mass / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    rot = random_rotation(rng)
    t = rot @ np.diag(principal) @ rot.T
    return (t[0, 0], t[1, 1], t[2, 2], t[0, 1], t[0, 2], t[1, 2])


def random_chain(
    rng: np.random.Generator,
    n_links: int,
    *,
    isolated: bool = False,
    gravity: float = 9.81,
    prismatic_share: float = 0.3,
) -> ModelSpec:
    """A physically valid random D-H chain on a platform (seeded by ``rng``).

    Rows are revolute or prismatic (probability ``prismatic_share``), with random
    theta, d, a, alpha, mass, CoM and a rotated box inertia; the mount is random.
    """
    links = []
    for _ in range(n_links):
        joint = "prismatic" if rng.random() < prismatic_share else "revolute"
        mass = float(rng.uniform(0.2, 8.0))
        links.append(
            make_link(
                joint,
                theta=rng.uniform(-math.pi, math.pi),
                d=rng.uniform(-0.3, 0.3),
                a=rng.uniform(-0.5, 0.5),
                alpha=rng.uniform(-math.pi, math.pi),
                mass=mass,
                com=rng.uniform(-0.2, 0.2, size=3),
                inertia=random_box_inertia(rng, mass),
                stiffness=float(rng.uniform(2e3, 2e4)),
                damping_ratio=float(rng.uniform(0.01, 0.2)),
            )
        )
    platform_mass = float(rng.uniform(50.0, 300.0))
    isolator = None
    if isolated:
        u_mass = float(rng.uniform(10.0, 50.0))
        isolator = dict(
            unsprung_mass=u_mass,
            unsprung_inertia=random_box_inertia(rng, u_mass),
            stiffness=float(rng.uniform(5e4, 3e5)),
            damping_ratio=0.2,
        )
    return make_spec(
        links,
        name="random",
        gravity=gravity,
        platform_mass=platform_mass,
        platform_inertia=random_box_inertia(rng, platform_mass),
        height=float(rng.uniform(0.1, 0.5)),
        mount_xyz=rng.uniform(-0.3, 0.3, size=3),
        mount_rpy=rng.uniform(-math.pi, math.pi, size=3),
        isolator=isolator,
    )


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded random generator (the same draws on every run)."""
    return np.random.default_rng(20261213)
