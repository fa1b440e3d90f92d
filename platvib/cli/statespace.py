"""``platvib statespace``: the linear model as A, B, C, D with named states, inputs, outputs.

Writes ``dx/dt = A x + B u``, ``y = C x + D u`` from the ground input displacement ``u`` [m]
(the model's input: the in-phase wheels, ``z_s``, ``z_u`` or ``z_g``) to the outputs, as
``.json``, ``.npz`` (NumPy) or ``.mat`` (MATLAB, ``scipy.io.savemat``). The states are
``z = q_f - D0 u`` and ``v = dz/dt - M^-1 B1 u`` (``D0 = M^-1 b_m``, ``B1 = b_c - C D0``): the
free DOFs shifted by their quasi-static following of the input, so that the
base-acceleration input needs no derivative of ``u``. ``C (j omega I - A)^-1 B + D`` is
the frequency response of ``platvib frf``.
"""

from __future__ import annotations

from pathlib import Path

from platvib.cli.common import add_alias, add_model_args, emit_json, info, load

__all__ = ["FORMATS", "register", "run", "state_space_document", "write_state_space"]

#: File suffixes the command writes.
FORMATS = (".json", ".npz", ".mat")

#: How the states are defined (written into every file).
STATE_DEFINITION = (
    "x = [z; v], z = q_f - D0 u, v = dz/dt - M^-1 B1 u, D0 = M^-1 b_m, B1 = b_c - C_damp D0 "
    "(q_f: free DOFs [m, rad], u: input displacement [m])"
)


def register(sub) -> None:
    p = sub.add_parser(
        "statespace",
        help="write the linear model as A, B, C, D (.json, .npz or .mat)",
        description=__doc__,
    )
    add_model_args(p)
    p.add_argument(
        "-o",
        "--out",
        dest="output_file",
        required=True,
        metavar="FILE.json|npz|mat",
        help="file to write; the suffix chooses the format",
    )
    add_alias(p, "--output-file", "--out")
    p.add_argument(
        "--outputs",
        metavar="NAMES",
        help="comma-separated outputs (default: every free DOF, then ee_x, ee_y, ee_z)",
    )
    p.set_defaults(func=run)


def _state_unit(name: str, lin) -> str:
    return "rad" if lin.output_units(name) == "rad/m" else "m"


def state_space_document(lin, outputs) -> dict:
    """The realisation and its names as plain data.

    Args:
        lin: :class:`platvib.analysis.linear.LinearModel`.
        outputs: Output names (see ``LinearModel.output_map``).

    Returns:
        A dict with ``A``, ``B``, ``C``, ``D`` (NumPy arrays), the names ``states``,
        ``inputs``, ``outputs``, their units, and the model and configuration.
    """
    a, b, c, d = lin.state_space(tuple(outputs))
    units = [_state_unit(s, lin) for s in lin.free_names]
    return {
        "model": lin.spec.name,
        "variant": lin.variant,
        "gravity": lin.gravity,
        "q": dict(lin.q),
        "A": a,
        "B": b,
        "C": c,
        "D": d,
        "states": [f"{s}" for s in lin.free_names] + [f"{s}_dot" for s in lin.free_names],
        "state_units": units + [f"{u}/s" for u in units],
        "inputs": [lin.input_name],
        "input_units": ["m"],
        "outputs": list(outputs),
        "output_units": [lin.output_units(o).split("/")[0] for o in outputs],
        "state_definition": STATE_DEFINITION,
    }


def write_state_space(doc: dict, path: str | Path) -> Path:
    """Write a :func:`state_space_document` as ``.json``, ``.npz`` or ``.mat``.

    Raises:
        ArgumentError: an unknown suffix.
    """
    import numpy as np

    from platvib.errors import ArgumentError

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise ArgumentError(
            f"the file must end in {', '.join(FORMATS)}", file=str(path), field="-o"
        )
    from platvib.fileio import atomic_write

    # file objects, not names: numpy and scipy would add their own suffix to out.NPZ / F.MAT
    # (what is said written is what is written); a temporary renamed once complete
    with atomic_write(path, "w" if suffix == ".json" else "wb", field="-o") as fh:
        if suffix == ".json":
            import json

            plain = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in doc.items()}
            fh.write(json.dumps(plain, indent=1) + "\n")
        elif suffix == ".npz":
            arrays = {k: np.asarray(v) for k, v in doc.items() if k != "q"}
            arrays["q_names"] = np.array(list(doc["q"]))
            arrays["q"] = np.array(list(doc["q"].values()), dtype=float)
            np.savez(fh, **arrays)
        else:
            from scipy.io import savemat

            savemat(fh, _mat_document(doc), oned_as="column")
    return path


def _mat_document(doc: dict) -> dict:
    """The document as MATLAB variables (names as cell arrays of char)."""
    import numpy as np

    mat = {}
    for key, value in doc.items():
        if key == "q":
            mat["q_names"] = np.array(list(value), dtype=object)
            mat["q"] = np.array(list(value.values()), dtype=float)
        elif isinstance(value, list):
            mat[key] = np.array(value, dtype=object)
        else:
            mat[key] = value
    return mat


def run(args) -> int:
    from platvib.analysis.linear import linearize
    from platvib.errors import ArgumentError

    spec, q = load(args)
    lin = linearize(spec, q)
    if args.outputs:
        outputs = [o.strip() for o in args.outputs.split(",") if o.strip()]
        if not outputs:
            raise ArgumentError("give output names, comma separated", field="--outputs")
        lin.output_map(outputs)  # unknown names: the error lists the valid ones
    else:
        outputs = list(lin.free_names) + ["ee_x", "ee_y", "ee_z"]
    doc = state_space_document(lin, outputs)
    path = write_state_space(doc, args.output_file)
    n = len(doc["states"])
    text = (
        f"wrote {path}: {n} states, {len(doc['inputs'])} input ({lin.input_name} [m]), "
        f"{len(outputs)} outputs"
    )
    if args.json:
        info(args, text)
        emit_json(
            {
                "file": str(path),
                "states": doc["states"],
                "inputs": doc["inputs"],
                "outputs": doc["outputs"],
            }
        )
    else:
        print(text)
    return 0
