"""The plate rim as an analytic polar curve in the rim angle vartheta.

The rim (eq. 2.1) is ``r(vartheta) = delta(vartheta) [sin vartheta, cos vartheta]`` in the plate
frame, with ``delta = delta0 - delta2 cos(2 vartheta)`` and vartheta measured clockwise from the
plate's +y axis. The ball rides on the outside: its centre runs on the offset curve
``rho = r + R n_out`` where ``n_out = k x t`` is the outward unit normal (the report's ``n = t x k``
points inward for this clockwise parametrisation, erratum 10).

Everything here is closed form in vartheta, exact to rounding. :mod:`butterfly_mj.model.geometry` turns
it into fast functions of the ball angle phi. All functions broadcast over ``vartheta`` (any
shape ``S``); vector results have shape ``S + (2,)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "delta_derivatives",
    "point_derivatives",
    "curvature",
    "curvature_derivative",
    "offset_point",
    "offset_tangent",
    "offset_second_derivative",
    "rotate_left",
    "cross",
]

Array = NDArray[np.float64]


def rotate_left(v: Array) -> Array:
    """k x v for in-plane vectors ``v`` of shape ``(..., 2)``: a +90 degree rotation."""
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


def cross(a: Array, b: Array) -> Array:
    """z-component of a x b for in-plane vectors of shape ``(..., 2)``."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def delta_derivatives(vartheta: ArrayLike, delta0: float, delta2: float) -> list[Array]:
    """delta and its first three derivatives with respect to vartheta [m, m/rad^k]."""
    vt = np.asarray(vartheta, dtype=float)
    c2, s2 = np.cos(2 * vt), np.sin(2 * vt)
    return [delta0 - delta2 * c2, 2 * delta2 * s2, 4 * delta2 * c2, -8 * delta2 * s2]


def point_derivatives(vartheta: ArrayLike, delta0: float, delta2: float) -> list[Array]:
    """r, r', r'', r''' with respect to vartheta, each of shape ``S + (2,)`` [m]."""
    vt = np.asarray(vartheta, dtype=float)
    d0, d1, d2, d3 = (x[..., None] for x in delta_derivatives(vt, delta0, delta2))
    e = np.stack([np.sin(vt), np.cos(vt)], axis=-1)  # e'' = -e
    de = np.stack([np.cos(vt), -np.sin(vt)], axis=-1)
    r0 = d0 * e
    r1 = d1 * e + d0 * de
    r2 = d2 * e + 2 * d1 * de - d0 * e
    r3 = d3 * e + 3 * d2 * de - 3 * d1 * e - d0 * de
    return [r0, r1, r2, r3]


def curvature(vartheta: ArrayLike, delta0: float, delta2: float) -> Array:
    """Signed curvature of the rim [1/m]: positive where convex, negative in the waists."""
    _, r1, r2, _ = point_derivatives(vartheta, delta0, delta2)
    speed = np.linalg.norm(r1, axis=-1)
    # Clockwise parametrisation: a convex arc turns right, so r' x r'' < 0 there.
    return -cross(r1, r2) / speed**3


def curvature_derivative(vartheta: ArrayLike, delta0: float, delta2: float) -> Array:
    """d(curvature)/d(vartheta) [1/(m rad)]."""
    _, r1, r2, r3 = point_derivatives(vartheta, delta0, delta2)
    speed2 = np.sum(r1 * r1, axis=-1)
    x = cross(r1, r2)
    dx = cross(r1, r3)
    return -dx / speed2**1.5 + 3.0 * x * np.sum(r1 * r2, axis=-1) / speed2**2.5


def offset_point(vartheta: ArrayLike, delta0: float, delta2: float, radius: float) -> Array:
    """Ball-centre curve rho = r + R n_out [m], shape ``S + (2,)``."""
    r0, r1, _, _ = point_derivatives(vartheta, delta0, delta2)
    t = r1 / np.linalg.norm(r1, axis=-1, keepdims=True)
    return r0 + radius * rotate_left(t)


def offset_tangent(vartheta: ArrayLike, delta0: float, delta2: float, radius: float) -> Array:
    """d(rho)/d(vartheta) = (1 + R c) r' [m/rad]: an offset curve shares the rim's tangent."""
    _, r1, _, _ = point_derivatives(vartheta, delta0, delta2)
    c = curvature(vartheta, delta0, delta2)
    return (1.0 + radius * c)[..., None] * r1


def offset_second_derivative(
    vartheta: ArrayLike, delta0: float, delta2: float, radius: float
) -> Array:
    """d^2(rho)/d(vartheta)^2 = R c' r' + (1 + R c) r'' [m/rad^2]."""
    _, r1, r2, _ = point_derivatives(vartheta, delta0, delta2)
    c = curvature(vartheta, delta0, delta2)
    dc = curvature_derivative(vartheta, delta0, delta2)
    return (radius * dc)[..., None] * r1 + (1.0 + radius * c)[..., None] * r2
