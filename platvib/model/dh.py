"""Standard Denavit-Hartenberg transforms (numpy only).

``A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``; joint i moves about (or along)
``z_{i-1}``: a revolute joint variable is added to ``theta_i``, a prismatic one to
``d_i`` (``docs/conventions.md``).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "dh_transform",
    "matrix_rpy",
    "pose_matrix",
    "rpy_matrix",
    "trans",
]


def trans(x: float, y: float, z: float) -> np.ndarray:
    """4x4 homogeneous translation [m].

    Args:
        x: [m].
        y: [m].
        z: [m].
    """
    t = np.eye(4)
    t[:3, 3] = (x, y, z)
    return t


def dh_transform(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """The D-H link transform ``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` (4x4).

    Args:
        theta: Rotation about z [rad].
        d: Translation along z [m].
        a: Translation along the new x [m].
        alpha: Rotation about the new x [rad].
    """
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """3x3 rotation of URDF's fixed-axis roll-pitch-yaw: ``Rz(yaw) Ry(pitch) Rx(roll)``.

    Args:
        roll: About x [rad].
        pitch: About y [rad].
        yaw: About z [rad].
    """
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_rpy(rot: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw of a 3x3 rotation (inverse of :func:`rpy_matrix`).

    Args:
        rot: A 3x3 rotation matrix.
    """
    r = np.asarray(rot, dtype=float)
    sp = -r[2, 0]
    if abs(sp) < 1.0 - 1e-12:
        pitch = float(np.arcsin(np.clip(sp, -1.0, 1.0)))
        roll = float(np.arctan2(r[2, 1], r[2, 2]))
        yaw = float(np.arctan2(r[1, 0], r[0, 0]))
    else:  # gimbal lock: put everything in yaw
        pitch = float(np.copysign(np.pi / 2, sp))
        roll = 0.0
        yaw = float(np.arctan2(-r[0, 1], r[1, 1]))
    return roll, pitch, yaw


def pose_matrix(xyz, rpy) -> np.ndarray:
    """4x4 homogeneous transform of a URDF ``<origin xyz rpy>``.

    Args:
        xyz: Translation [m].
        rpy: URDF roll, pitch, yaw [rad].
    """
    t = np.eye(4)
    t[:3, :3] = rpy_matrix(*rpy)
    t[:3, 3] = xyz
    return t
