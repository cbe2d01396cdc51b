"""Geometry of the ball-centre curve as fast periodic functions of the ball angle phi.

The ball angle phi = atan2(rho_x, rho_y) is measured clockwise from the plate's +y axis to the
ball centre rho (the ideal curve of Sec. 2.1). This module gives, for any phi (any array shape
``S``):

* rho(phi) [m], its arc length s(phi) [m], s' = ds/dphi and s'' [m/rad, m/rad^2];
* the Frenet frame: tau = d rho/ds (direction of increasing phi), the outward normal
  n_out = k x tau, kappa = d tau/ds and xi = d kappa/ds;
* the signed curvature of rho (positive where convex) and its derivative along s;
* the scalar products x1 ... x11 of eq. 2.17.

How it is computed: every quantity is closed form in the rim angle vartheta
(:mod:`butterfly_mj.model.rim`); a Newton solve maps phi -> vartheta exactly on a fine uniform phi
grid, and a periodic cubic spline (``scipy.interpolate.CubicSpline``) interpolates each quantity
separately, so no derivative is taken of an interpolant (derivatives of interpolants amplify the
grid's rounding noise). :meth:`RimGeometry.exact` evaluates the closed form at any phi and is the
reference the spline is tested against (relative error about 1e-12 on the default grid).

Example
-------
>>> from butterfly_mj.model.params import RobotParams
>>> geom = RimGeometry.from_params(RobotParams())
>>> at = geom.evaluate([0.0, 0.5])
>>> at.rho.shape, at.x1.shape
((2, 2), (2,))
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline

from butterfly_mj import cache
from butterfly_mj.errors import UserInputError
from butterfly_mj.model import rim
from butterfly_mj.model.params import RobotParams
from butterfly_mj.model.quadrature import cumulative_integral
from butterfly_mj.model.rim import RimSeries

__all__ = ["RimGeometry", "GeometryAt"]

Array = NDArray[np.float64]
TWO_PI = 2.0 * np.pi

# Columns of the interpolation table (all periodic in phi).
_COLUMNS = (
    "vartheta_minus_phi",
    "s_periodic",
    "ds",
    "dds",
    "rho_x",
    "rho_y",
    "tau_x",
    "tau_y",
    "curvature",
    "dcurvature_ds",
)
_COL = {name: i for i, name in enumerate(_COLUMNS)}


@dataclasses.dataclass(frozen=True)
class GeometryAt:
    """Geometry evaluated at ball angles ``phi`` of shape ``S``.

    Attributes
    ----------
    phi, vartheta : ndarray, shape S
        Ball angle and the matching rim angle [rad].
    s, ds, dds : ndarray, shape S
        Arc length s [m] (s(0) = 0, growing by the perimeter each turn), s' [m/rad], s'' [m/rad^2].
    rho, tau, n : ndarray, shape S + (2,)
        Ball centre [m], unit tangent, outward unit normal, in the plate frame.
    curvature, dcurvature_ds : ndarray, shape S
        Signed curvature of rho [1/m] (positive where convex) and its derivative along s [1/m^2].
    """

    phi: Array
    vartheta: Array
    s: Array
    ds: Array
    dds: Array
    rho: Array
    tau: Array
    n: Array
    curvature: Array
    dcurvature_ds: Array

    @property
    def kappa(self) -> Array:
        """d tau / ds = -curvature * n_out [1/m], shape S + (2,)."""
        return -self.curvature[..., None] * self.n

    @property
    def xi(self) -> Array:
        """d kappa / ds = -curvature' n_out - curvature^2 tau [1/m^2], shape S + (2,)."""
        c = self.curvature[..., None]
        return -self.dcurvature_ds[..., None] * self.n - c * c * self.tau

    # The scalar products of eq. 2.17 (k is the out-of-plane unit vector).
    @property
    def x1(self) -> Array:
        """k . (rho x tau) [m]."""
        return rim.cross(self.rho, self.tau)

    @property
    def x2(self) -> Array:
        """k . (tau x kappa) [1/m]."""
        return rim.cross(self.tau, self.kappa)

    @property
    def x3(self) -> Array:
        """k . (rho x kappa) [-]."""
        return rim.cross(self.rho, self.kappa)

    @property
    def x4(self) -> Array:
        """k . (tau x xi) [1/m^2]."""
        return rim.cross(self.tau, self.xi)

    @property
    def x5(self) -> Array:
        """rho . tau [m]."""
        return np.sum(self.rho * self.tau, axis=-1)

    @property
    def x6(self) -> Array:
        """rho . kappa [-]."""
        return np.sum(self.rho * self.kappa, axis=-1)

    @property
    def x7(self) -> Array:
        """rho . xi [1/m]."""
        return np.sum(self.rho * self.xi, axis=-1)

    @property
    def x8(self) -> Array:
        """tau . xi [1/m^2]."""
        return np.sum(self.tau * self.xi, axis=-1)

    @property
    def x9(self) -> Array:
        """kappa . xi [1/m^3]."""
        return np.sum(self.kappa * self.xi, axis=-1)

    @property
    def x10(self) -> Array:
        """rho . rho [m^2]."""
        return np.sum(self.rho * self.rho, axis=-1)

    @property
    def x11(self) -> Array:
        """kappa . kappa [1/m^2]."""
        return np.sum(self.kappa * self.kappa, axis=-1)


def _closed_form(vartheta: Array, curve: RimSeries, radius: float) -> dict[str, Array]:
    """All phi-quantities at rim angles ``vartheta`` (closed form, exact to rounding)."""
    _, r1, r2 = curve.point_derivatives(vartheta, 2)
    c = curve.curvature(vartheta)
    dc = curve.curvature_derivative(vartheta)
    rho = curve.offset_point(vartheta, radius)
    drho = curve.offset_tangent(vartheta, radius)
    ddrho = curve.offset_second_derivative(vartheta, radius)
    speed = np.linalg.norm(r1, axis=-1)
    stretch = 1.0 + radius * c  # ds_rho / ds_rim > 0 (checked in RobotParams)
    rho2 = np.sum(rho * rho, axis=-1)
    # phi = atan2(rho_x, rho_y): its derivatives with respect to vartheta.
    dphi = rim.cross(drho, rho) / rho2
    ddphi = (
        rim.cross(ddrho, rho) / rho2
        - 2.0 * rim.cross(drho, rho) * np.sum(rho * drho, axis=-1) / rho2**2
    )
    sigma = stretch * speed  # ds/dvartheta
    dsigma = radius * dc * speed + stretch * np.sum(r1 * r2, axis=-1) / speed
    ds = sigma / dphi
    dds = dsigma / dphi**2 - sigma * ddphi / dphi**3
    tau = r1 / speed[..., None]
    phi = vartheta + np.angle(np.exp(1j * (np.arctan2(rho[..., 0], rho[..., 1]) - vartheta)))
    return {
        "phi": phi,
        "dphi_dvartheta": dphi,
        "sigma": sigma,
        "ds": ds,
        "dds": dds,
        "rho": rho,
        "tau": tau,
        "curvature": c / stretch,
        "dcurvature_ds": dc / stretch**2 / sigma,
    }


class RimGeometry:
    """Ball-centre curve geometry for one set of parameters (see the module docstring).

    Parameters
    ----------
    params : RobotParams
        Uses ``rim`` and ``effective_radius``.
    n_grid : int, keyword-only
        Number of uniform phi intervals of the interpolation grid (default 16384).
    """

    def __init__(
        self, params: RobotParams, *, n_grid: int = 16384, _tables: dict | None = None
    ) -> None:
        if n_grid < 64:
            raise UserInputError(f"n_grid: must be at least 64, got {n_grid}")
        self.params = params
        self.n_grid = n_grid
        self._coef = (params.rim, params.effective_radius)
        tables = _tables if _tables is not None else self._build_tables(n_grid)
        self.perimeter = tables["perimeter"]
        self._spline = tables["spline"]
        self._s_grid = tables["s_grid"]
        self._phi_grid = tables["phi_grid"]

    def __reduce__(self):
        # A geometry is a pure function of its parameters: pickle the parameters (orbits and
        # controllers in the set-up cache then share one geometry instead of a 5 MB copy each).
        return (_cached_geometry, (self.params, self.n_grid))

    def _build_tables(self, n_grid: int) -> dict:
        self.perimeter = self._arc_length(np.array([TWO_PI]))[0]
        phi_grid = np.linspace(0.0, TWO_PI, n_grid + 1)
        vartheta = self.vartheta_exact(phi_grid)
        q = _closed_form(vartheta, *self._coef)
        s = self._arc_length(vartheta)
        table = np.empty((n_grid + 1, len(_COLUMNS)))
        table[:, _COL["vartheta_minus_phi"]] = vartheta - phi_grid
        table[:, _COL["s_periodic"]] = s - self.perimeter * phi_grid / TWO_PI
        for name in ("ds", "dds", "curvature", "dcurvature_ds"):
            table[:, _COL[name]] = q[name]
        table[:, _COL["rho_x"]], table[:, _COL["rho_y"]] = q["rho"][:, 0], q["rho"][:, 1]
        table[:, _COL["tau_x"]], table[:, _COL["tau_y"]] = q["tau"][:, 0], q["tau"][:, 1]
        table[-1] = table[0]  # exact periodicity for the spline
        return {
            "perimeter": self.perimeter,
            "spline": CubicSpline(phi_grid, table, axis=0, bc_type="periodic"),
            "s_grid": s,
            "phi_grid": phi_grid,
        }

    @classmethod
    def from_params(cls, params: RobotParams, *, n_grid: int = 16384) -> RimGeometry:
        """Cached constructor: one geometry per distinct parameter set (in this process, and
        its tables in the set-up cache, :mod:`butterfly_mj.cache`)."""
        return _cached_geometry(params, n_grid)

    # ----------------------------------------------------------------- exact (reference) side
    def vartheta_exact(self, phi: ArrayLike, *, tol: float = 1e-15, max_iter: int = 30) -> Array:
        """Rim angle vartheta for ball angle phi, by Newton's method on the closed form [rad]."""
        phi = np.asarray(phi, dtype=float)
        vt = phi.copy()
        for _ in range(max_iter):
            q = _closed_form(vt, *self._coef)
            step = (q["phi"] - phi) / q["dphi_dvartheta"]
            vt = vt - step
            if np.all(np.abs(step) <= tol * np.maximum(1.0, np.abs(phi))):
                return vt
        raise RuntimeError("vartheta_exact: Newton iteration did not converge")

    def _arc_length(self, vartheta: Array) -> Array:
        """s(vartheta) = integral of ds/dvartheta from 0 [m], exact to rounding."""
        vt = np.asarray(vartheta, dtype=float)
        points = np.concatenate([[0.0], vt.ravel()])
        order = np.argsort(points, kind="stable")
        cumulative = cumulative_integral(
            lambda x: _closed_form(x, *self._coef)["sigma"], points[order]
        )
        s_sorted = np.empty_like(points)
        s_sorted[order] = cumulative
        return (s_sorted[1:] - s_sorted[0]).reshape(vt.shape)

    def exact(self, phi: ArrayLike) -> GeometryAt:
        """Closed-form geometry at ``phi`` (slow; the reference for :meth:`evaluate`)."""
        phi = np.asarray(phi, dtype=float)
        vt = self.vartheta_exact(phi)
        q = _closed_form(vt, *self._coef)
        tau = q["tau"]
        return GeometryAt(
            phi=phi,
            vartheta=vt,
            s=self._arc_length(vt),
            ds=q["ds"],
            dds=q["dds"],
            rho=q["rho"],
            tau=tau,
            n=rim.rotate_left(tau),
            curvature=q["curvature"],
            dcurvature_ds=q["dcurvature_ds"],
        )

    # ----------------------------------------------------------------- fast (spline) side
    def table(self, phi: ArrayLike) -> Array:
        """Raw interpolated columns at ``phi``: shape ``S + (10,)`` (see ``_COLUMNS``)."""
        phi = np.asarray(phi, dtype=float)
        return self._spline(np.mod(phi, TWO_PI))

    def evaluate(self, phi: ArrayLike) -> GeometryAt:
        """Geometry at ``phi`` of any shape, from the periodic splines."""
        phi = np.asarray(phi, dtype=float)
        t = self.table(phi)
        tau = np.stack([t[..., _COL["tau_x"]], t[..., _COL["tau_y"]]], axis=-1)
        # Re-normalise: the spline of a unit vector is unit only to interpolation accuracy.
        tau = tau / np.linalg.norm(tau, axis=-1, keepdims=True)
        return GeometryAt(
            phi=phi,
            vartheta=phi + t[..., _COL["vartheta_minus_phi"]],
            s=self.s(phi, _table=t),
            ds=t[..., _COL["ds"]],
            dds=t[..., _COL["dds"]],
            rho=np.stack([t[..., _COL["rho_x"]], t[..., _COL["rho_y"]]], axis=-1),
            tau=tau,
            n=rim.rotate_left(tau),
            curvature=t[..., _COL["curvature"]],
            dcurvature_ds=t[..., _COL["dcurvature_ds"]],
        )

    def s(self, phi: ArrayLike, *, _table: Array | None = None) -> Array:
        """Arc length from phi = 0 [m]; grows by the perimeter each turn."""
        phi = np.asarray(phi, dtype=float)
        t = self.table(phi) if _table is None else _table
        return self.perimeter * phi / TWO_PI + t[..., _COL["s_periodic"]]

    def phi_of_s(self, s: ArrayLike, *, tol: float = 1e-14, max_iter: int = 20) -> Array:
        """Inverse of :meth:`s`: the ball angle at arc length ``s`` [rad] (Newton, s' > 0)."""
        s = np.asarray(s, dtype=float)
        turns = np.floor(s / self.perimeter)
        s_in = s - turns * self.perimeter
        phi = np.interp(s_in, self._s_grid, self._phi_grid)
        for _ in range(max_iter):
            t = self.table(phi)
            step = (self.s(phi, _table=t) - s_in) / t[..., _COL["ds"]]
            phi = phi - step
            if np.all(np.abs(step) <= tol):
                break
        return phi + TWO_PI * turns


@functools.lru_cache(maxsize=8)
def _cached_geometry(params: RobotParams, n_grid: int) -> RimGeometry:
    inputs = {"params": params.to_dict(), "n_grid": n_grid}

    def build() -> dict:
        bare = RimGeometry.__new__(RimGeometry)  # just the closed form, to build the tables
        bare._coef = (params.rim, params.effective_radius)
        return bare._build_tables(n_grid)

    return RimGeometry(params, n_grid=n_grid, _tables=cache.cached("geometry", inputs, build))
