"""The stabilisation diagram and the automatic choice of the physical modes.

A fit at each model order gives poles ``lambda`` (continuous time [rad/s]) and a shape per
pole. A pole is *stable* when the next lower order has a pole within ``df`` in frequency,
``dz`` in damping ratio and MAC above ``mac`` of its shape. The stable poles of all orders
are clustered (agglomerative, average linkage, distance ``|f_a - f_b| / f + (1 - MAC)``),
and a cluster is a physical mode when it holds poles from at least ``min_fraction`` of the
orders (spurious and noise poles move with the order and do not gather). No frequency is
given in advance and no pole is picked by hand. A mode's estimate is the median over its
cluster of frequency and damping ratio; its shape that of the member nearest this median.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.cluster import hierarchy

from platvib.model.damping import pole

__all__ = ["Diagram", "Mode", "cluster_modes", "mac", "mpc", "stabilisation"]


def mac(a: np.ndarray, b: np.ndarray) -> float:
    """Modal assurance criterion of two (complex) shapes [-].

    Args:
        a: One shape.
        b: The other.
    """
    a, b = np.ravel(a), np.ravel(b)
    den = np.vdot(a, a).real * np.vdot(b, b).real
    return float(abs(np.vdot(a, b)) ** 2 / den) if den > 0 else 0.0


def mpc(shape: np.ndarray) -> float:
    """Modal phase collinearity of a complex shape [-] (1: a real, normal mode).

    Args:
        shape: The complex shape.
    """
    x = np.ravel(shape)
    re, im = x.real, x.imag
    sxx, syy, sxy = re @ re, im @ im, re @ im
    if sxx + syy == 0:
        return 0.0
    # the eigenvalues of the real/imaginary scatter: ((l1 - l2) / (l1 + l2))^2
    return float(((sxx - syy) ** 2 + 4 * sxy**2) / (sxx + syy) ** 2)


@dataclass(frozen=True, eq=False)
class Diagram:
    """Poles of every order (the stabilisation diagram).

    Attributes:
        orders: Model order of each pole (n_p,).
        poles: Continuous-time poles [rad/s] (n_p,), upper half plane.
        shapes: Shape of each pole at the outputs (n_p, n_out).
        stable: Whether the pole is stable in frequency, damping and shape (n_p,).
        chosen: Index of the cluster (mode) each pole belongs to, -1 if none (n_p,).
    """

    orders: np.ndarray
    poles: np.ndarray
    shapes: np.ndarray
    stable: np.ndarray
    chosen: np.ndarray

    @property
    def frequency_hz(self) -> np.ndarray:
        """Undamped natural frequency of each pole [Hz]."""
        return np.abs(self.poles) / (2 * np.pi)

    @property
    def damping_ratio(self) -> np.ndarray:
        """Damping ratio of each pole [-]."""
        return -self.poles.real / np.abs(self.poles)


@dataclass(frozen=True)
class Mode:
    """One identified mode (before uncertainty and shapes by LSFD)."""

    pole: complex
    shape: np.ndarray
    members: np.ndarray  # indices into the diagram


def stabilisation(
    per_order: list[tuple[int, np.ndarray, np.ndarray]],
    band_hz: tuple[float, float],
    *,
    df: float = 0.01,
    dz: float = 0.05,
    mac_min: float = 0.98,
    max_damping: float = 0.2,
) -> Diagram:
    """Collect the poles of every order inside the band and flag the stable ones.

    Args:
        per_order: ``(order, poles [rad/s], shapes (n_p, n_out))`` per model order, ascending.
        band_hz: Frequencies kept [Hz].
        df: Relative frequency change allowed from the previous order.
        dz: Relative damping-ratio change allowed.
        mac_min: Least MAC of the shapes.
        max_damping: Poles more damped than this are not structural and are dropped.
    """
    orders, poles, shapes, stable = [], [], [], []
    prev = None
    for order, lam, sh in per_order:
        f = np.abs(lam) / (2 * np.pi)
        z = -lam.real / np.abs(lam)
        keep = (lam.imag > 0) & (z > 0) & (z < max_damping)
        keep &= (f >= band_hz[0]) & (f <= band_hz[1])
        lam, sh, f, z = lam[keep], sh[keep], f[keep], z[keep]
        st = np.zeros(lam.size, bool)
        if prev is not None and prev[0].size:
            pf, pz, psh = prev
            for i in range(lam.size):
                rel = np.abs(pf - f[i]) / f[i]
                for j in np.flatnonzero(rel < df):
                    if abs(pz[j] - z[i]) / z[i] < dz and mac(psh[j], sh[i]) > mac_min:
                        st[i] = True
                        break
        prev = (f, z, sh)
        orders.append(np.full(lam.size, order))
        poles.append(lam)
        shapes.append(sh)
        stable.append(st)
    n_out = per_order[0][2].shape[1] if per_order else 0
    return Diagram(
        np.concatenate(orders) if orders else np.zeros(0, int),
        np.concatenate(poles) if poles else np.zeros(0, complex),
        np.concatenate(shapes) if shapes else np.zeros((0, n_out), complex),
        np.concatenate(stable) if stable else np.zeros(0, bool),
        np.full(sum(p.size for p in poles), -1),
    )


def cluster_modes(
    diagram: Diagram,
    *,
    distance: float = 0.006,
    min_fraction: float = 0.3,
) -> tuple[Diagram, list[Mode]]:
    """Cluster the stable poles into modes (see the module docstring).

    Args:
        diagram: The stabilisation diagram.
        distance: Cluster cut of ``|df| / f + (1 - MAC)``.
        min_fraction: Least share of the diagram's orders a mode's cluster must span.

    Returns:
        The diagram with ``chosen`` filled, and the modes ascending in frequency.
    """
    idx = np.flatnonzero(diagram.stable)
    chosen = np.full(diagram.poles.size, -1)
    if idx.size < 2:
        return Diagram(diagram.orders, diagram.poles, diagram.shapes, diagram.stable, chosen), []
    f = diagram.frequency_hz[idx]
    sh = diagram.shapes[idx]
    n = idx.size
    norm = sh / np.linalg.norm(sh, axis=1, keepdims=True)
    macs = np.abs(norm.conj() @ norm.T) ** 2
    d = np.abs(f[:, None] - f[None, :]) / (0.5 * (f[:, None] + f[None, :])) + (1 - macs)
    d = np.clip((d + d.T) / 2, 0, None)
    np.fill_diagonal(d, 0.0)
    cond = d[np.triu_indices(n, 1)]
    labels = hierarchy.fcluster(hierarchy.linkage(cond, "average"), distance, "distance")
    n_orders = np.unique(diagram.orders).size
    groups = _merge_split([idx[labels == lab] for lab in np.unique(labels)], diagram, distance)
    modes = []
    for members in groups:
        if np.unique(diagram.orders[members]).size < max(3, min_fraction * n_orders):
            continue
        fm = np.median(diagram.frequency_hz[members])
        zm = np.median(diagram.damping_ratio[members])
        lam = complex(pole(2 * np.pi * fm, zm))
        near = members[np.argmin(np.abs(diagram.poles[members] - lam))]
        modes.append(Mode(complex(lam), diagram.shapes[near], members))
    modes.sort(key=lambda m: abs(m.pole))
    for k, m in enumerate(modes):
        chosen[m.members] = k
    return Diagram(diagram.orders, diagram.poles, diagram.shapes, diagram.stable, chosen), modes


def _merge_split(groups: list[np.ndarray], diagram: Diagram, distance: float) -> list:
    """Join clusters that are one mode cut in two: medians within ``distance`` in frequency,
    shapes alike (MAC > 0.9) and hardly an order in common (a mode has one pole per order)."""
    f = diagram.frequency_hz
    groups = sorted(groups, key=lambda g: np.median(f[g]))
    merged = True
    while merged:
        merged = False
        for a in range(len(groups) - 1):
            ga, gb = groups[a], groups[a + 1]
            fa, fb = np.median(f[ga]), np.median(f[gb])
            if abs(fa - fb) > distance * 0.5 * (fa + fb):
                continue
            common = np.intersect1d(diagram.orders[ga], diagram.orders[gb]).size
            if common > 0.2 * min(ga.size, gb.size):
                continue
            sa = diagram.shapes[ga[np.argmin(np.abs(f[ga] - fa))]]
            sb = diagram.shapes[gb[np.argmin(np.abs(f[gb] - fb))]]
            if mac(sa, sb) > 0.9:
                groups[a : a + 2] = [np.concatenate([ga, gb])]
                merged = True
                break
    return groups
