#!/usr/bin/env python
"""One configuration at a time, against Exudyn (issue 16 item 6), measured in the same run.

The same model is built twice from the model file's data: by platvib (generated URDF ->
Pinocchio) and here, independently, as an Exudyn ``ObjectKinematicTree`` straight from the
D-H rows, inertial data and joint stiffness of the file (no platvib matrix is passed to
Exudyn). Per configuration, each side starts from the joint values and ends with
eigenvalues:

- platvib: ``linearize(spec, q)`` + ``modes(lin)`` (natural frequencies, mass-normalised
  shapes, damped eigenvalues, frequencies and damping ratios, all four read; what a modal
  analysis does not need, such as the tool Jacobian or the participation factors, is
  computed on first access and not timed here), and
  ``linearize(spec, q)`` + ``undamped(lin)`` (natural frequencies and shapes only);
- Exudyn, natural: set the joint values, ``ComputeODE2Eigenvalues(mbs)`` (mass matrix,
  stiffness by its Jacobian, ``scipy.linalg.eigh``);
- Exudyn, damped: the same with ``computeComplexEigenvalues=True`` (the first-order
  eigenproblem with the damping matrix; the joint dampers are set from the damping rule
  ``c = 2 zeta sqrt(k M_ii(q))`` with Exudyn's own mass matrix at the configuration).

Answers are compared (natural frequencies; damped eigenvalues), and the calls are timed
interleaved, round after round, in CPU time; each figure is the best and the median round
(the machine may be shared: the load average is printed). Exudyn's stiffness is a
numerical Jacobian, so the two agree to about 1e-9, not to machine precision.

Usage: ``python scripts/bench_exudyn.py [--rounds N] [--model paper]``
(needs the ``bench`` extra: ``pip install -e ".[bench]"``).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
import timeit

import numpy as np


def best_of(funcs: dict, number: int, rounds: int) -> dict[str, tuple[float, float]]:
    """(best, median) CPU seconds per call of each function, measured interleaved (CPU time of
    this process: on a shared machine, time spent preempted does not count)."""
    samples: dict[str, list[float]] = {name: [] for name in funcs}
    for _ in range(rounds):
        for name, func in funcs.items():
            timer = timeit.Timer(func, timer=time.process_time)
            samples[name].append(timer.timeit(number) / number)
    return {name: (min(s), statistics.median(s)) for name, s in samples.items()}


def _rz(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rx(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _inertia(v) -> np.ndarray:
    ixx, iyy, izz, ixy, ixz, iyz = v
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


class ExudynModel:
    """The spec as an Exudyn kinematic tree: ``[z_s prismatic] + revolute D-H joints``.

    Joint j's frame is link j-1's D-H frame before its ``Rz(theta + q)``; link j's body frame
    is that frame after the rotation, so its CoM and inertia (given in D-H frame j) are
    mapped by ``Rz(theta) Tz(d) Tx(a) Rx(alpha)``. Joint springs are the kinematic tree's
    P gains about the analysed configuration (zero static force; the stiffness is the same),
    dampers its D gains.
    """

    def __init__(self, spec, q: tuple[float, ...]) -> None:
        import exudyn as exu
        import exudyn.itemInterface as ei

        if spec.arm is not None or spec.platform.rocking:
            raise SystemExit("bench_exudyn: needs a D-H model with a heave-only platform")
        if spec.isolator is not None and spec.isolator.has_tyre:
            raise SystemExit("bench_exudyn: a model without tyres, please")
        self.exu = exu
        self.isolated = spec.isolator is not None
        types, parents, rots, offsets = [], [], [], []
        masses, coms, inertias, k, zeta = [], [], [], [], []
        height = [0.0, 0.0, spec.platform.height]
        if self.isolated:  # z_s: the sprung platform on the isolator, z_u held (the input)
            iso = spec.isolator
            types.append(exu.JointType.PrismaticZ)
            parents.append(-1)
            rots.append(np.eye(3))
            offsets.append(height)
            masses.append(spec.platform.mass)
            coms.append([0.0, 0.0, 0.0])
            inertias.append(_inertia(spec.platform.inertia))
            k.append(iso.stiffness)
            zeta.append(iso.damping_ratio)
        tail = (np.eye(3), np.zeros(3) if self.isolated else np.array(height))
        for link in spec.links:
            if link.joint != "revolute" or any(abs(x) > 0 for x in spec.platform.mount_xyz):
                raise SystemExit("bench_exudyn: revolute D-H joints on an unshifted mount only")
            parents.append(len(types) - 1)
            types.append(exu.JointType.RevoluteZ)
            rots.append(tail[0])
            offsets.append(tail[1])
            rot = _rz(link.theta) @ _rx(link.alpha)
            pos = _rz(link.theta) @ np.array([link.a, 0.0, link.d])
            masses.append(link.mass)
            coms.append(pos + rot @ np.array(link.com))
            inertias.append(rot @ _inertia(link.inertia) @ rot.T)
            k.append(link.stiffness)
            zeta.append(link.damping_ratio)
            tail = (rot, pos)
        n = self.n = len(types)
        self.zeta = np.array([z if z is not None else 0.0 for z in zeta])
        self.k = np.array(k)
        q_all = self.coordinates(q)
        sc = exu.SystemContainer()
        mbs = sc.AddSystem()
        node = mbs.AddNode(
            ei.NodeGenericODE2(
                referenceCoordinates=[0.0] * n,
                initialCoordinates=q_all,
                initialCoordinates_t=[0.0] * n,
                numberOfODE2Coordinates=n,
            )
        )
        self.tree = mbs.AddObject(
            ei.ObjectKinematicTree(
                nodeNumber=node,
                jointTypes=types,
                linkParents=parents,
                jointTransformations=exu.Matrix3DList(rots),
                jointOffsets=exu.Vector3DList(offsets),
                linkInertiasCOM=exu.Matrix3DList(inertias),
                linkCOMs=exu.Vector3DList(coms),
                linkMasses=masses,
                baseOffset=[0.0, 0.0, 0.0],
                gravity=[0.0, 0.0, -spec.gravity],
                jointPControlVector=list(k),
                jointDControlVector=[0.0] * n,
                jointPositionOffsetVector=q_all,
                jointVelocityOffsetVector=[0.0] * n,
            )
        )
        mbs.Assemble()
        self.sc, self.mbs = sc, mbs
        self.settings = exu.SimulationSettings()
        if hasattr(self.settings, "solution"):  # no solution/ directory (Exudyn >= 1.10 name)
            self.settings.solution.file.write = False
        else:
            self.settings.solutionSettings.writeSolutionToFile = False
        self.set_dampers(q)

    def coordinates(self, q) -> list[float]:
        return ([0.0] if self.isolated else []) + [float(v) for v in q]

    def set_dampers(self, q) -> None:
        """D gains from the damping rule with Exudyn's mass matrix at ``q`` (set up, untimed)."""
        self.set_configuration(q)
        self.exu.config.printToConsole = False  # the bare static solver says "unsuccessful"
        solver = self.exu.MainSolverStatic()
        solver.InitializeSolver(self.mbs, self.settings)
        solver.ComputeMassMatrix(self.mbs)
        m_diag = np.diag(np.array(solver.GetSystemMassMatrix()))
        solver.FinalizeSolver(self.mbs, self.settings)
        self.exu.config.printToConsole = True
        c = 2.0 * self.zeta * np.sqrt(self.k * m_diag)
        self.mbs.SetObjectParameter(self.tree, "jointDControlVector", list(c))
        self.mbs.Assemble()

    def set_configuration(self, q) -> None:
        self.mbs.systemData.SetODE2Coordinates(
            self.coordinates(q), configuration=self.exu.ConfigurationType.Initial
        )

    def natural(self, q) -> np.ndarray:
        """Natural angular frequencies [rad/s] at ``q`` (eigenvectors computed, as Exudyn does)."""
        from exudyn.solver import ComputeODE2Eigenvalues

        self.set_configuration(q)
        w2, _ = ComputeODE2Eigenvalues(self.mbs, self.settings)
        return np.sqrt(np.abs(w2))

    def damped(self, q) -> np.ndarray:
        """All 2n first-order eigenvalues at ``q`` [1/s]."""
        from exudyn.solver import ComputeODE2Eigenvalues

        self.set_configuration(q)
        lam, _ = ComputeODE2Eigenvalues(
            self.mbs, self.settings, computeComplexEigenvalues=True, useAbsoluteValues=False
        )
        return np.asarray(lam)


def _upper(lam: np.ndarray) -> np.ndarray:
    """The eigenvalues with ``Im > 0``, ascending in ``Im`` (an underdamped model)."""
    up = lam[lam.imag > 0]
    return up[np.argsort(up.imag)]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rounds", type=int, default=40, help="interleaved rounds per figure")
    parser.add_argument("--number", type=int, default=50, help="calls per round")
    parser.add_argument("--model", default="paper", help="built-in model or model file")
    args = parser.parse_args()
    try:
        import exudyn
    except ImportError:
        print("bench_exudyn: exudyn is not installed (pip install -e '.[bench]')", file=sys.stderr)
        return 2

    from platvib.analysis.linear import linearize
    from platvib.analysis.modes import modes, undamped
    from platvib.model.spec import load_model

    spec0 = load_model(args.model)
    load = os.getloadavg()[0]
    print(
        f"platvib vs Exudyn {exudyn.__version__}, model {spec0.name!r}: {os.cpu_count()} CPUs, "
        f"load average {load:.2f} at start; {args.rounds} rounds x {args.number} calls"
    )
    verdicts = []
    for label, spec in [
        ("rigid wheels (7 DOFs, 6 free)", spec0.rigid()),
        ("isolated (8 DOFs, 7 free)", spec0),
    ]:
        q = spec.configuration(None)
        exu_model = ExudynModel(spec, q)
        lin = linearize(spec, q)
        res = modes(lin)
        w_exu = np.sort(exu_model.natural(q))
        lam_exu = _upper(exu_model.damped(q))
        d_nat = np.abs(w_exu / res.omega - 1).max()
        d_damp = np.abs(lam_exu / _upper(res.eigenvalues) - 1).max()

        def ours(spec=spec, q=q):
            r = modes(linearize(spec, q))
            return r.omega, r.shapes, r.damped_frequencies_hz, r.damping_ratios

        times = best_of(
            {
                "platvib linearize + modes": ours,
                "platvib linearize + undamped": lambda spec=spec, q=q: undamped(linearize(spec, q)),
                "exudyn natural": lambda m=exu_model, q=q: m.natural(q),
                "exudyn natural + damped": lambda m=exu_model, q=q: m.damped(q),
                "platvib linearize": lambda spec=spec, q=q: linearize(spec, q),
                "platvib modes": lambda lin=lin: modes(lin),
            },
            number=args.number,
            rounds=args.rounds,
        )
        print(f"\n{label}")
        print(f"  natural frequencies agree with Exudyn to {d_nat:.1e} (relative)")
        print(f"  damped eigenvalues agree with Exudyn to {d_damp:.1e} (relative)")
        for name, (b, m) in times.items():
            print(f"  {name:28s} best {b * 1e6:8.1f} us  median {m * 1e6:8.1f} us")
        for ours_name in ("platvib linearize + modes", "platvib linearize + undamped"):
            best, med = times[ours_name]
            for name in ("exudyn natural", "exudyn natural + damped"):
                b, m = times[name]
                verdicts.append((label, ours_name, name, b / best, m / med))
    print("\nplatvib faster than Exudyn by (Exudyn time / platvib time, same run):")
    for label, ours_name, name, rb, rm in verdicts:
        print(f"  {label:30s} {ours_name:29s} vs {name:24s} {rb:5.2f}x best, {rm:5.2f}x median")
    print("target: platvib linearize + modes (natural and damped) >= 2x Exudyn natural")
    for label, ours_name, name, rb, rm in verdicts:
        if ours_name.endswith("modes") and name == "exudyn natural":
            verdict = "MET" if min(rb, rm) >= 2 else "NOT MET"
            print(f"  {label:30s} {rb:5.2f}x best, {rm:5.2f}x median: {verdict}")
    print(f"load average {os.getloadavg()[0]:.2f} at end")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
