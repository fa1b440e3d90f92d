"""Workspace map of the built-in model: a grid sweep over theta2 x theta3 to Parquet and PNG.

An example of driving the sweep API from a batch script (the same engine as
``platvib sweep`` and ``platvib map``). It writes

- ``OUT/sweep/``: the Parquet parts and manifest (``platvib.apps.sweep.read_sweep`` reads them);
- ``OUT/map_f1_hz.png``, ``OUT/map_peak_ee_z.png``, ``OUT/map_sag_m.png``: heat maps;

and prints the poses with the lowest first natural frequency and the largest tool response.
Run it again with ``--resume`` after an interruption.

Usage::

    python scripts/sweep_workspace.py [--out platvib-out/workspace] [--n 64] [--rigid]
        [--workers 2] [--resume]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="paper", help="model name or file (default paper)")
    parser.add_argument("--out", default="platvib-out/workspace", help="output directory")
    parser.add_argument("--n", type=int, default=64, help="grid points per joint (default 64)")
    parser.add_argument("--rigid", action="store_true", help="drop the isolator")
    parser.add_argument("--workers", type=int, default=1, help="local worker processes")
    parser.add_argument("--resume", action="store_true", help="continue an interrupted run")
    args = parser.parse_args(argv)

    from platvib.apps.sweep import read_manifest, sweep
    from platvib.plot.maps import grid_table, heatmap

    out = Path(args.out)
    table = sweep(
        args.model,
        out=out / "sweep",
        grid=f"theta2=-3.14159:3.14159:{args.n},theta3=-3.14159:3.14159:{args.n}",
        rigid=args.rigid,
        workers=args.workers,
        resume=args.resume,
        chunk_size=1024,
        progress=sys.stderr.isatty(),
    )
    manifest = read_manifest(out / "sweep")
    variant = manifest["arguments"]["variant"]
    for value in ("f1_hz", "peak_ee_z", "sag_m"):
        grid = grid_table(table, "theta2", "theta3", value)
        heatmap(
            grid,
            "theta2",
            "theta3",
            value,
            path=out / f"map_{value}.png",
            title=f"{value} over the workspace: {manifest['model']} ({variant})",
        )
    low = table.loc[table["f1_hz"].idxmin()]
    loud = table.loc[table["peak_ee_z"].idxmax()]
    print(f"{len(table)} configurations of {manifest['model']} ({variant}) in {out / 'sweep'}")
    print(
        f"f1 from {table['f1_hz'].min():.3f} to {table['f1_hz'].max():.3f} Hz; lowest at "
        f"theta2={low['theta2']:.3f}, theta3={low['theta3']:.3f} rad"
    )
    print(
        f"largest |ee_z/input| {loud['peak_ee_z']:.3f} at {loud['peak_ee_z_hz']:.1f} Hz, at "
        f"theta2={loud['theta2']:.3f}, theta3={loud['theta3']:.3f} rad"
    )
    print(f"maps: {', '.join(str(out / f'map_{v}.png') for v in ('f1_hz', 'peak_ee_z', 'sag_m'))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
