"""Reading model files: TOML into a validated :class:`~platvib.model.modelspec.ModelSpec`.

Everything is checked here, before Pinocchio sees it: Pinocchio does not validate inertia,
and urdfdom silently loads a zero mass for an inertial it cannot parse. Each error names the
file, the field (e.g. ``links[3].inertia``) and the problem.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from platvib.errors import ModelNotFoundError, SpecError
from platvib.model.actuator import read_actuator
from platvib.model.bodies import (
    MOTIONS,
    Isolator,
    Link,
    Mount,
    Platform,
    Wheel,
    _mount_summary,
)
from platvib.model.checks import JOINT_TYPES, MAX_LINKS, Checker, check_inertia
from platvib.model.modelspec import ModelSpec

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "BUILTIN_DIR",
    "builtin_models",
    "load_model",
    "parse_model",
    "resolve_model_path",
]

#: Directory of the built-in model files shipped inside the package.
BUILTIN_DIR = Path(__file__).parent / "builtin"


def builtin_models() -> list[str]:
    """Names of the built-in model files."""
    return sorted(p.stem for p in BUILTIN_DIR.glob("*.toml"))


_TOP_KEYS = (
    "name",
    "description",
    "gravity",
    "platform",
    "isolator",
    "links",
    "configurations",
    "arm",
    "payload",
)
_PLATFORM_KEYS = ("mass", "inertia", "height", "mount", "motion", "wheels", "size")
_WHEEL_KEYS = ("xyz",)
_ISO_MOUNT_KEYS = ("xyz", "stiffness", "damping", "damping_ratio")
_MOUNT_KEYS = ("xyz", "rpy")
_ISOLATOR_KEYS = (
    "unsprung_mass",
    "unsprung_inertia",
    "stiffness",
    "damping",
    "damping_ratio",
    "tyre_stiffness",
    "tyre_damping",
    "mounts",
    "actuator",
)
_LINK_KEYS = (
    "name",
    "joint",
    "theta",
    "d",
    "a",
    "alpha",
    "mass",
    "com",
    "inertia",
    "stiffness",
    "damping",
    "damping_ratio",
    "range",
)


def resolve_model_path(name_or_path: str | Path) -> Path:
    """The file of a built-in model name, or the path itself if it exists.

    Args:
        name_or_path: A built-in model name (``paper``) or a path to a TOML file.

    Raises:
        ModelNotFoundError: neither a built-in name nor an existing file.
    """
    text = str(name_or_path)
    builtin = BUILTIN_DIR / f"{text}.toml"
    if "/" not in text and "\\" not in text and not text.endswith(".toml") and builtin.is_file():
        return builtin
    path = Path(text)
    if path.is_file():
        return path
    if path.is_dir():
        raise ModelNotFoundError("is a directory, not a model file", file=text)
    raise ModelNotFoundError(
        f"no such model file, and not a built-in model (built-in: {', '.join(builtin_models())})",
        file=text,
    )


def load_model(name_or_path: str | Path = "paper") -> ModelSpec:
    """Read and validate a model file.

    Args:
        name_or_path: A built-in model name (``"paper"``) or a path to a TOML file.

    Returns:
        The validated model.

    Raises:
        ModelNotFoundError: no such file or built-in model.
        SpecError: the file is not valid TOML or not a valid model (names file and field).
    """
    path = resolve_model_path(name_or_path)
    shown = str(name_or_path) if path.parent == BUILTIN_DIR else str(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ModelNotFoundError(f"cannot read: {exc.strerror}", file=shown) from None
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise SpecError("not UTF-8 text", file=shown) from None
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"invalid TOML: {exc}", file=shown) from None
    except RecursionError:  # tomllib recurses once per level of nesting
        raise SpecError(
            "invalid TOML: arrays or tables nested too deeply (a model needs 3 levels)",
            file=shown,
        ) from None
    default_name = path.stem
    return parse_model(data, source=shown, default_name=default_name, base_dir=path.parent)


def parse_model(
    data: Mapping[str, Any],
    *,
    source: str | None = None,
    default_name: str = "model",
    base_dir: Path | None = None,
) -> ModelSpec:
    """Build a validated :class:`ModelSpec` from a parsed TOML document.

    Args:
        data: The document (as from ``tomllib``).
        source: File name for error messages.
        default_name: Name when the document gives none.
        base_dir: Directory that relative paths of the document (an ``[arm]`` URDF) start from.
    """
    chk = Checker(source)
    chk.table(data, "(top level)")
    chk.keys(data, "", _TOP_KEYS)
    name = chk.string(data, "name", "", default=default_name)
    description = chk.string(data, "description", "", default="")
    gravity = chk.number(data, "gravity", "", default=9.81, nonnegative=True, maximum=1e3)
    if "platform" not in data:
        raise chk.fail("platform", "missing (required table)")
    platform = _read_platform(chk, data["platform"])
    isolator = _read_isolator(chk, data["isolator"]) if "isolator" in data else None
    arm = None
    if "arm" in data:  # a URDF arm (platvib.model.arm) instead of D-H rows
        if "links" in data:
            raise chk.fail("arm", "give [arm] (a URDF arm) or [[links]] (D-H rows), not both")
        from platvib.model.arm import parse_arm_table

        arm = parse_arm_table(data["arm"], source=source, base_dir=base_dir, chk=chk)
    elif "links" not in data:
        raise chk.fail("links", "missing: the arm needs at least one [[links]] row")
    links = _read_links(chk, data["links"]) if arm is None else ()
    configurations: dict[str, tuple[float, ...]] = {}
    if "configurations" in data:
        ctab = chk.table(data["configurations"], "configurations")
        n_joints = len(links) if arm is None else len(arm.joints)
        for cname in ctab:
            configurations[cname] = chk.vector(ctab, cname, "configurations", (n_joints,))
    spec = _build(
        chk,
        "",
        ModelSpec,
        name=name,
        description=description,
        gravity=gravity,
        platform=platform,
        isolator=isolator,
        links=links,
        configurations=configurations,
        source=source,
        arm=arm,
    )
    if "payload" in data:  # merged into the last link (platvib.model.payload)
        from platvib.model.payload import read_payload

        spec = spec.with_payload(read_payload(chk, data["payload"]))
    return spec


def _read_platform(chk: Checker, raw: Any) -> Platform:
    """The ``[platform]`` table."""
    ptab = chk.table(raw, "platform")
    chk.keys(ptab, "platform", _PLATFORM_KEYS)
    mount_xyz: tuple[float, ...] = (0.0, 0.0, 0.0)
    mount_rpy: tuple[float, ...] = (0.0, 0.0, 0.0)
    if "mount" in ptab:
        mtab = chk.table(ptab["mount"], "platform.mount")
        chk.keys(mtab, "platform.mount", _MOUNT_KEYS)
        mount_xyz = chk.vector(mtab, "xyz", "platform.mount", (3,), default=mount_xyz)
        mount_rpy = chk.vector(mtab, "rpy", "platform.mount", (3,), default=mount_rpy)
        chk.lengths(mount_xyz, "platform.mount.xyz")
    pmass = chk.mass(ptab, "mass", "platform")
    pinertia = chk.vector(ptab, "inertia", "platform", (3, 6))
    pinertia = check_inertia(pinertia, file=chk.file, fieldname="platform.inertia")
    return _build(
        chk,
        "platform",
        Platform,
        mass=pmass,
        inertia=pinertia,
        height=chk.length(ptab, "height", "platform"),
        mount_xyz=mount_xyz,
        mount_rpy=mount_rpy,
        motion=chk.string(ptab, "motion", "platform", default="heave", choices=MOTIONS),
        wheels=_read_wheels(chk, ptab),
        size=chk.vector(ptab, "size", "platform", (3,), default=None),
    )


def _read_isolator(chk: Checker, raw: Any) -> Isolator:
    """The ``[isolator]`` table (one-mount shorthand or ``[[isolator.mounts]]``)."""
    itab = chk.table(raw, "isolator")
    chk.keys(itab, "isolator", _ISOLATOR_KEYS)
    uinertia = chk.vector(itab, "unsprung_inertia", "isolator", (3, 6))
    uinertia = check_inertia(uinertia, file=chk.file, fieldname="isolator.unsprung_inertia")
    mounts = _read_mounts(chk, itab)
    if mounts:
        for key in ("stiffness", "damping", "damping_ratio"):
            if key in itab:
                raise chk.fail(
                    f"isolator.{key}",
                    "give either the one-mount shorthand (stiffness, damping) "
                    "or [[isolator.mounts]], not both",
                )
        k_sum, damping, ratio = _mount_summary(mounts)
        itab = {**itab, "stiffness": k_sum}
    else:
        damping, ratio = _read_damping(chk, itab, "isolator")
    tyre_k = None
    if "tyre_stiffness" in itab:
        tyre_k = chk.number(itab, "tyre_stiffness", "isolator", positive=True, maximum=1e15)
    elif "tyre_damping" in itab:
        raise chk.fail("isolator.tyre_damping", "given without tyre_stiffness")
    return _build(
        chk,
        "isolator",
        Isolator,
        unsprung_mass=chk.mass(itab, "unsprung_mass", "isolator"),
        unsprung_inertia=uinertia,
        stiffness=chk.number(itab, "stiffness", "isolator", positive=True, maximum=1e15),
        damping=damping,
        damping_ratio=ratio,
        tyre_stiffness=tyre_k,
        tyre_damping=chk.number(
            itab, "tyre_damping", "isolator", default=0.0, nonnegative=True, maximum=1e15
        ),
        mounts=mounts,
        actuator=read_actuator(itab["actuator"], file=chk.file) if "actuator" in itab else None,
    )


def _read_links(chk: Checker, raw_links: Any) -> tuple[Link, ...]:
    """The ``[[links]]`` D-H rows."""
    if not isinstance(raw_links, list) or not all(isinstance(x, Mapping) for x in raw_links):
        raise chk.fail("links", "must be an array of tables ([[links]])")
    if not raw_links:
        raise chk.fail("links", "the arm needs at least one [[links]] row")
    if len(raw_links) > MAX_LINKS:
        raise chk.fail("links", f"{len(raw_links)} links exceed the cap of {MAX_LINKS}")
    return tuple(_read_link(chk, ltab, i) for i, ltab in enumerate(raw_links))


def _read_link(chk: Checker, ltab: Mapping[str, Any], i: int) -> Link:
    """One ``[[links]]`` row (the ``i``-th)."""
    pre = f"links[{i}]"
    chk.keys(ltab, pre, _LINK_KEYS)
    joint = chk.string(ltab, "joint", pre, default="revolute", choices=JOINT_TYPES)
    default_name = f"theta{i + 1}" if joint == "revolute" else f"d{i + 1}"
    lname = chk.string(ltab, "name", pre, default=default_name)
    if not lname.isidentifier():
        raise chk.fail(f"{pre}.name", f"must be an identifier (letters, digits, _), got {lname!r}")
    inertia = check_inertia(
        chk.vector(ltab, "inertia", pre, (3, 6)), file=chk.file, fieldname=f"{pre}.inertia"
    )
    damping, ratio = _read_damping(chk, ltab, pre)
    rng = None
    if "range" in ltab:
        rng = chk.vector(ltab, "range", pre, (2,))
        if not rng[0] < rng[1]:
            raise chk.fail(f"{pre}.range", f"must be [low, high] with low < high, got {list(rng)}")
    return _build(
        chk,
        pre,
        Link,
        name=lname,
        joint=joint,
        theta=chk.number(ltab, "theta", pre, default=0.0),
        d=chk.length(ltab, "d", pre, default=0.0),
        a=chk.length(ltab, "a", pre, default=0.0),
        alpha=chk.number(ltab, "alpha", pre, default=0.0),
        mass=chk.mass(ltab, "mass", pre),
        com=_com(chk, ltab, pre),
        inertia=inertia,
        stiffness=chk.number(ltab, "stiffness", pre, positive=True, maximum=1e15),
        damping=damping,
        damping_ratio=ratio,
        range=rng,
    )


def _array_of_tables(chk: Checker, tbl: Mapping[str, Any], key: str, where: str) -> list:
    raw = tbl.get(key, [])
    if not isinstance(raw, list) or not all(isinstance(x, Mapping) for x in raw):
        raise chk.fail(where, f"must be an array of tables ([[{where}]])")
    if len(raw) > MAX_LINKS:
        raise chk.fail(where, f"{len(raw)} entries exceed the cap of {MAX_LINKS}")
    return raw


def _com(chk: Checker, ltab: Mapping[str, Any], pre: str) -> tuple[float, ...]:
    com = chk.vector(ltab, "com", pre, (3,))
    chk.lengths(com, f"{pre}.com")
    return com


def _read_wheels(chk: Checker, ptab: Mapping[str, Any]) -> tuple[Wheel, ...]:
    wheels = []
    for i, wtab in enumerate(_array_of_tables(chk, ptab, "wheels", "platform.wheels")):
        pre = f"platform.wheels[{i}]"
        chk.keys(wtab, pre, _WHEEL_KEYS)
        xyz = chk.vector(wtab, "xyz", pre, (3,))
        chk.lengths(xyz, f"{pre}.xyz")
        wheels.append(_build(chk, pre, Wheel, xyz=xyz))
    return tuple(wheels)


def _read_mounts(chk: Checker, itab: Mapping[str, Any]) -> tuple[Mount, ...]:
    mounts = []
    for i, mtab in enumerate(_array_of_tables(chk, itab, "mounts", "isolator.mounts")):
        pre = f"isolator.mounts[{i}]"
        chk.keys(mtab, pre, _ISO_MOUNT_KEYS)
        damping, ratio = _read_damping(chk, mtab, pre)
        mounts.append(
            _build(
                chk,
                pre,
                Mount,
                xyz=chk.vector(mtab, "xyz", pre, (3,)),
                stiffness=chk.number(mtab, "stiffness", pre, positive=True, maximum=1e15),
                damping=damping,
                damping_ratio=ratio,
            )
        )
    if mounts:
        try:
            _mount_summary(mounts)
        except SpecError as exc:
            raise chk.fail("isolator.mounts", exc.message) from None
    return tuple(mounts)


def _read_damping(
    chk: Checker, tbl: Mapping[str, Any], prefix: str
) -> tuple[float | None, float | None]:
    if "damping" in tbl and "damping_ratio" in tbl:
        raise chk.fail(f"{prefix}.damping", "give either damping or damping_ratio, not both")
    if "damping" in tbl:
        return chk.number(tbl, "damping", prefix, nonnegative=True, maximum=1e15), None
    if "damping_ratio" in tbl:
        return None, chk.number(tbl, "damping_ratio", prefix, nonnegative=True, maximum=100.0)
    raise chk.fail(f"{prefix}.damping_ratio", "missing: give damping or damping_ratio")


def _build(chk: Checker, prefix: str, cls: type, **kwargs: Any) -> Any:
    """Construct a dataclass, re-raising its own validation error with the file and field path."""
    try:
        return cls(**kwargs)
    except SpecError as exc:
        fieldname = f"{prefix}.{exc.field}" if prefix and exc.field else (exc.field or prefix)
        raise SpecError(exc.message, file=chk.file, field=fieldname) from None
