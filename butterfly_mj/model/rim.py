"""The plate rim as a polar curve: a Fourier series in the rim point's own polar angle.

The rim is ``r(v) = delta(v) [sin v, cos v]`` in the plate frame, v measured clockwise from the
plate's +y axis (so v is the polar angle of the rim point itself), with

    delta(v) = c0 + sum_k (a_k cos k v + b_k sin k v)     [m].

The report's rim (eq. 2.1) is the two-term case ``delta = delta0 - delta2 cos 2v``
(:meth:`RimSeries.report`); the NTNU lab robot's has cosine terms up to k = 8. The ball rides on
the outside: its centre runs on the offset curve ``rho = r + R n_out`` where ``n_out = k x t`` is
the outward unit normal (the report's ``n = t x k`` points inward for this clockwise
parametrisation, erratum 10).

One evaluation serves every user: :meth:`RimSeries.delta` and :meth:`RimSeries.components` are
written once against a small math namespace (:mod:`butterfly_mj.model.xp`: Python floats or
numpy arrays), so the geometry tables, the plate mesh and the per-step MuJoCo contact update all
run the same formulas. Everything is closed form, exact to rounding.

Example
-------
>>> from butterfly_mj.model.xp import SCALAR
>>> rim = RimSeries.report(0.1095, 0.0405)
>>> round(float(rim.delta(0.0)[0]), 6)          # the top waist: delta0 - delta2
0.069
>>> rim.delta(0.0, xp=SCALAR)[0] == float(rim.delta(0.0)[0])   # floats and arrays agree
True
"""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from butterfly_mj.errors import UserInputError
from butterfly_mj.model.xp import VECTOR

__all__ = ["RimSeries", "RimFitError", "rotate_left", "cross"]

Array = NDArray[np.float64]


class RimFitError(UserInputError):
    """Rim points that cannot be fitted (too few, not around the hinge, not finite)."""


def rotate_left(v: Array) -> Array:
    """k x v for in-plane vectors ``v`` of shape ``(..., 2)``: a +90 degree rotation."""
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


def cross(a: Array, b: Array) -> Array:
    """z-component of a x b for in-plane vectors of shape ``(..., 2)``."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _as_coefficients(name: str, values: Any) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise UserInputError(f"{name}: expected a list of numbers, got {values!r}") from None
    if not all(math.isfinite(v) for v in out):
        raise UserInputError(f"{name}: coefficients must be finite, got {values!r}")
    while out and out[-1] == 0.0:  # trailing zeros carry nothing; drop them (canonical form)
        out = out[:-1]
    return out


@dataclasses.dataclass(frozen=True)
class RimSeries:
    """delta(v) = c0 + sum_k (cos[k-1] cos kv + sin[k-1] sin kv) [m] (see the module docstring).

    Attributes
    ----------
    c0 : float
        Mean radius [m].
    cos, sin : tuple of float
        Coefficients of cos kv and sin kv for k = 1, 2, ... [m].
    """

    c0: float
    cos: tuple[float, ...] = ()
    sin: tuple[float, ...] = ()
    _terms: tuple[tuple[int, float, float], ...] = dataclasses.field(
        init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        if isinstance(self.c0, bool) or not isinstance(self.c0, (int, float)):
            raise UserInputError(f"rim_c0: must be a real number, got {self.c0!r}")
        if not (math.isfinite(self.c0) and self.c0 > 0):
            raise UserInputError(f"rim_c0: the mean rim radius must be positive, got {self.c0!r}")
        object.__setattr__(self, "c0", float(self.c0))
        object.__setattr__(self, "cos", _as_coefficients("rim cos", self.cos))
        object.__setattr__(self, "sin", _as_coefficients("rim sin", self.sin))
        n = max(len(self.cos), len(self.sin))
        a = self.cos + (0.0,) * (n - len(self.cos))
        b = self.sin + (0.0,) * (n - len(self.sin))
        terms = tuple((k + 1, a[k], b[k]) for k in range(n) if a[k] != 0.0 or b[k] != 0.0)
        object.__setattr__(self, "_terms", terms)

    # ------------------------------------------------------------------ construction
    @classmethod
    def report(cls, delta0: float, delta2: float) -> RimSeries:
        """The report's rim delta = delta0 - delta2 cos 2v (eq. 2.1)."""
        return cls(delta0, (0.0, -float(delta2)))

    @classmethod
    def fit(
        cls, points: ArrayLike, *, n_cos: int = 8, n_sin: int = 0
    ) -> tuple[RimSeries, dict[str, float]]:
        """Least-squares series through sampled rim points (plate frame, around the hinge).

        Parameters
        ----------
        points : array_like, shape (n, 2)
            Rim points (x, y) [m]; their polar angles v = atan2(x, y) need not be uniform.
        n_cos, n_sin : int
            Highest harmonic of the cosine and sine terms.

        Returns
        -------
        rim : RimSeries
        residual : dict
            ``rms_m`` and ``max_m``: radial misfit delta_fit(v_i) - |r_i| [m].
        """
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or not np.all(np.isfinite(pts)):
            raise RimFitError("rim points: expected finite (x, y) pairs, shape (n, 2)")
        n_unknown = 1 + n_cos + n_sin
        if n_cos < 0 or n_sin < 0 or pts.shape[0] < 2 * n_unknown:
            raise RimFitError(
                f"rim points: {pts.shape[0]} points cannot determine {n_unknown} coefficients"
                " (need at least twice as many points)"
            )
        radius = np.hypot(pts[:, 0], pts[:, 1])
        if np.min(radius) <= 0:
            raise RimFitError("rim points: a point lies on the hinge (radius 0)")
        v = np.arctan2(pts[:, 0], pts[:, 1])
        if np.max(np.diff(np.sort(np.append(v, v.min() + 2 * np.pi)))) > np.pi / 2:
            raise RimFitError("rim points: they must surround the hinge (a gap over 90 degrees)")
        columns = [np.ones_like(v)]
        columns += [np.cos(k * v) for k in range(1, n_cos + 1)]
        columns += [np.sin(k * v) for k in range(1, n_sin + 1)]
        design = np.column_stack(columns)
        coef, *_ = np.linalg.lstsq(design, radius, rcond=None)
        misfit = design @ coef - radius
        rim = cls(float(coef[0]), tuple(coef[1 : 1 + n_cos]), tuple(coef[1 + n_cos :]))
        return rim, {
            "rms_m": float(np.sqrt(np.mean(misfit**2))),
            "max_m": float(np.max(abs(misfit))),
        }

    def to_dict(self) -> dict[str, Any]:
        return {"c0": self.c0, "cos": list(self.cos), "sin": list(self.sin)}

    # ------------------------------------------------------------------ evaluation
    def _sums(self, v: Any, order: int, xp: SimpleNamespace) -> tuple:
        """(sin v, cos v, delta and its first three derivatives) at v. cos kv and sin kv come
        from the angle-addition recurrence on (cos v, sin v), so the rim costs two trigonometric
        calls whatever its number of terms (this runs for every physics step)."""
        s1, c1 = xp.sin(v), xp.cos(v)
        d0 = self.c0 + 0.0 * v
        d1 = d2 = d3 = 0.0 * v
        ck, sk, k = c1, s1, 1
        for kk, a, b in self._terms:
            while k < kk:
                ck, sk, k = ck * c1 - sk * s1, sk * c1 + ck * s1, k + 1
            even, odd = a * ck + b * sk, b * ck - a * sk  # the term and its quarter-turn
            d0 = d0 + even
            if order:
                d1 = d1 + kk * odd
                d2 = d2 - kk * kk * even
                d3 = d3 - kk * kk * kk * odd
        return s1, c1, d0, d1, d2, d3

    def delta(self, v: Any, order: int = 0, *, xp: SimpleNamespace = VECTOR) -> list[Any]:
        """delta and its derivatives up to ``order`` (at most 3) with respect to v.

        ``v`` is a float with ``xp=SCALAR`` or an array with ``xp=VECTOR`` (the default).
        """
        if xp is VECTOR:
            v = np.asarray(v, dtype=float)
        return list(self._sums(v, order, xp)[2 : 3 + order])

    def frame(self, v: Any, *, xp: SimpleNamespace = VECTOR) -> tuple:
        """(rx, ry, r'x, r'y, r''x, r''y) at v, flat: the hot path's form of
        :meth:`components` with order 2."""
        s, c, d0, d1, d2, _ = self._sums(v, 1, xp)
        # e = [sin v, cos v], e' = [cos v, -sin v], e'' = -e: Leibniz rule on r = delta e.
        f, g = d2 - d0, 2 * d1
        return d0 * s, d0 * c, d1 * s + d0 * c, d1 * c - d0 * s, f * s + g * c, f * c - g * s

    def components(
        self, v: Any, order: int = 2, *, xp: SimpleNamespace = VECTOR
    ) -> list[tuple[Any, Any]]:
        """(x, y) of r, r', ..., r^(order) at v (order at most 3), as pairs of floats or arrays."""
        if xp is VECTOR:
            v = np.asarray(v, dtype=float)
        s, c, d0, d1, d2, d3 = self._sums(v, order, xp)
        out = [(d0 * s, d0 * c)]
        if order >= 1:
            out.append((d1 * s + d0 * c, d1 * c - d0 * s))
        if order >= 2:
            f, g = d2 - d0, 2 * d1
            out.append((f * s + g * c, f * c - g * s))
        if order >= 3:
            f, g = d3 - 3 * d1, 3 * d2 - d0
            out.append((f * s + g * c, f * c - g * s))
        return out

    def point_derivatives(self, v: ArrayLike, order: int = 3) -> list[Array]:
        """r, r', ..., r^(order) with respect to v, each of shape ``S + (2,)`` [m]."""
        return [np.stack(p, axis=-1) for p in self.components(np.asarray(v, float), order)]

    def curvature(self, v: ArrayLike) -> Array:
        """Signed curvature of the rim [1/m]: positive where convex, negative in the waists."""
        _, r1, r2 = self.point_derivatives(v, 2)
        speed = np.linalg.norm(r1, axis=-1)
        # Clockwise parametrisation: a convex arc turns right, so r' x r'' < 0 there.
        return -cross(r1, r2) / speed**3

    def curvature_derivative(self, v: ArrayLike) -> Array:
        """d(curvature)/dv [1/(m rad)]."""
        _, r1, r2, r3 = self.point_derivatives(v, 3)
        speed2 = np.sum(r1 * r1, axis=-1)
        x = cross(r1, r2)
        dx = cross(r1, r3)
        return -dx / speed2**1.5 + 3.0 * x * np.sum(r1 * r2, axis=-1) / speed2**2.5

    def offset_point(self, v: ArrayLike, radius: float) -> Array:
        """Ball-centre curve rho = r + R n_out [m], shape ``S + (2,)``."""
        r0, r1 = self.point_derivatives(v, 1)
        t = r1 / np.linalg.norm(r1, axis=-1, keepdims=True)
        return r0 + radius * rotate_left(t)

    def offset_tangent(self, v: ArrayLike, radius: float) -> Array:
        """d(rho)/dv = (1 + R c) r' [m/rad]: an offset curve shares the rim's tangent."""
        _, r1 = self.point_derivatives(v, 1)
        return (1.0 + radius * self.curvature(v))[..., None] * r1

    def offset_second_derivative(self, v: ArrayLike, radius: float) -> Array:
        """d^2(rho)/dv^2 = R c' r' + (1 + R c) r'' [m/rad^2]."""
        _, r1, r2 = self.point_derivatives(v, 2)
        c = self.curvature(v)
        dc = self.curvature_derivative(v)
        return (radius * dc)[..., None] * r1 + (1.0 + radius * c)[..., None] * r2

    def max_radius(self) -> float:
        """An upper bound of delta over v [m] (c0 plus the sum of |coefficients|)."""
        return self.c0 + sum(math.hypot(a, b) for _, a, b in self._terms)
