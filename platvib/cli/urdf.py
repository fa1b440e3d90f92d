"""``platvib urdf``: write the generated URDF of a model (rigid with --rigid)."""

from __future__ import annotations

import sys

from platvib.cli.common import add_alias, add_json_arg, add_model_name, emit_json, info, load

__all__ = ["register", "run"]


def register(sub) -> None:
    p = sub.add_parser("urdf", help="write the generated URDF", description=__doc__)
    add_model_name(p)
    p.add_argument("--rigid", action="store_true", help="the rigid-wheel variant (no isolator)")
    p.add_argument(
        "-o", "--out", dest="output", metavar="FILE", help="output file (default: stdout)"
    )
    add_alias(p, "--output", "--out")
    add_json_arg(p)
    p.set_defaults(func=run, config=None, q=None, no_gravity=False)


def run(args) -> int:
    from platvib.model.urdf import generate_urdf

    spec, _ = load(args)
    text = generate_urdf(spec)
    if args.output:
        from platvib.fileio import atomic_write

        with atomic_write(args.output, "w", encoding="utf-8", field="-o") as fh:
            fh.write(text)
        info(args, f"wrote {args.output}")
    if args.json:  # the URDF inside the document when no file was asked for
        doc = {"model": spec.name, "variant": spec.variant}
        doc.update({"file": args.output} if args.output else {"urdf": text})
        emit_json(doc)
    elif not args.output:
        sys.stdout.write(text)
    return 0
