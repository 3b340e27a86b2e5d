"""UR5e model data: official standard-DH geometry, link masses, centres of mass, inertias, limits.

Geometry, masses and centres of mass are Universal Robots' published DH values for the
UR5e (*pub*; note a3 = -0.3922 and the e-series masses, not the older UR5 numbers). The
principal inertias of the upper arm and forearm are the ROS description's (*pub*), with
the smallest axis along the link (*est*: the axis mapping); the other links are small
(<= 0.007 kg·m² on every axis) and are given *est* values of that size.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]

GRAVITY = 9.81  # m/s², along -z of the base frame


def _arr(*values: float) -> F64:
    return np.array(values, dtype=np.float64)


@dataclass(frozen=True)
class UR5eModel:
    """Kinematic and dynamic parameters of a UR5e (standard DH, SI units)."""

    a: F64 = field(default_factory=lambda: _arr(0.0, -0.425, -0.3922, 0.0, 0.0, 0.0))
    d: F64 = field(default_factory=lambda: _arr(0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996))
    alpha: F64 = field(default_factory=lambda: _arr(np.pi / 2, 0.0, 0.0, np.pi / 2,
                                                    -np.pi / 2, 0.0))
    mass: F64 = field(default_factory=lambda: _arr(3.761, 8.058, 2.846, 1.37, 1.3, 0.365))
    # Centre of mass of link i in DH frame i, m (rows).
    com: F64 = field(default_factory=lambda: np.array([
        [0.0, -0.02561, 0.00193],
        [0.2125, 0.0, 0.11336],
        [0.15, 0.0, 0.0265],
        [0.0, -0.0018, 0.01634],
        [0.0, 0.0018, 0.01634],
        [0.0, 0.0, -0.001159],
    ]))
    # Principal inertias about the COM, axes aligned with DH frame i, kg·m² (rows).
    inertia: F64 = field(default_factory=lambda: np.array([
        [0.0067, 0.0064, 0.0067],  # est, <= 0.007
        [0.0151, 0.3339, 0.3325],  # pub (ROS), smallest along the link (DH x)
        [0.0040, 0.0788, 0.0785],  # pub (ROS), smallest along the link (DH x)
        [0.0020, 0.0020, 0.0015],  # est
        [0.0020, 0.0020, 0.0015],  # est
        [0.0003, 0.0003, 0.0004],  # est
    ]))
    velocity_limit: F64 = field(default_factory=lambda: np.full(6, np.pi))  # 180 °/s, pub
    torque_limit: F64 = field(default_factory=lambda: _arr(150, 150, 150, 28, 28, 28))  # pub


UR5E = UR5eModel()


def cross(a: F64, b: F64) -> F64:
    """Return the cross product over the last axis (faster than numpy.cross on small stacks)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def matvec(m: F64, v: F64) -> F64:
    """Return m @ v for stacks of 3 × 3 matrices and 3-vectors (elementwise, no batched matmul)."""
    return np.asarray(m[..., 0] * v[..., 0, None] + m[..., 1] * v[..., 1, None]
                      + m[..., 2] * v[..., 2, None])


def tmatvec(m: F64, v: F64) -> F64:
    """Return mᵀ @ v for stacks of 3 × 3 matrices and 3-vectors."""
    return np.asarray(m[..., 0, :] * v[..., 0, None] + m[..., 1, :] * v[..., 1, None]
                      + m[..., 2, :] * v[..., 2, None])
