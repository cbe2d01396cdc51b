"""The runtime transverse-LQR controller and its design from an orbit.

The control law (report ch. 4): the transverse feedback v = K(phi) x_perp, applied through the
partial feedback linearisation u = (v - P1) / K1. On the orbit (x_perp = 0) this is exactly the
torque that keeps the VHC invariant (eq. 3.8); off the orbit it adds the transverse feedback.

Hot path: :meth:`TransverseLQR.__call__` evaluates one vector-valued periodic spline in phi (the
VHC, the orbit's phi'*, the gains and the geometry products the model needs) and then a few dozen
vectorised flops, for one state or thousands at once.

Example
-------
>>> from butterfly_mj.model.params import RobotParams
>>> ctrl = design_transverse_lqr(RobotParams(), "surov2015")       # doctest: +SKIP
>>> ctrl(np.zeros(4))                                               # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline

from butterfly_mj.model.geometry import RimGeometry
from butterfly_mj.model.params import RobotParams
from butterfly_mj.planning.orbit import PeriodicOrbit, ReducedDynamics, plan_orbit
from butterfly_mj.planning.vhc import PRESETS, make_vhc

__all__ = ["TransverseLQR", "orbit_from_preset"]

Array = NDArray[np.float64]
TWO_PI = 2.0 * np.pi

_FIELDS = (
    "Theta",
    "dTheta",
    "ddTheta",
    "phidot",
    "k_y",
    "k_dy",
    "k_z",
    "ds",
    "dds",
    "x1",
    "x3",
    "x5",
    "x10",
    "rho_x",
    "rho_y",
    "tau_x",
    "tau_y",
)
_I = {name: i for i, name in enumerate(_FIELDS)}


def orbit_from_preset(params: RobotParams, name: str) -> PeriodicOrbit:
    """Plan the orbit of a named VHC preset (``report``, ``surov2015``, ``designed``)."""
    preset = PRESETS[name]
    geometry = RimGeometry.from_params(params)
    vhc = make_vhc(preset.family, preset.a, preset.b, geometry)
    return plan_orbit(ReducedDynamics(params, vhc, geometry), preset.phi0, preset.phidot0)


@dataclasses.dataclass
class TransverseLQR:
    """Transverse feedback with gains K(phi) along an orbit.

    Parameters
    ----------
    orbit : PeriodicOrbit
    phi_gain : ndarray, shape (n,)
        Increasing ball angles spanning one lap at which the gains are given [rad].
    gains : ndarray, shape (n, 3)
        K(phi) = (k_y, k_dy, k_z), with v = K x_perp.
    torque_limit : float or None
        Symmetric saturation of the plate torque [N m].
    source : dict
        How the gains were obtained (solver, weights), for logs.
    """

    orbit: PeriodicOrbit
    phi_gain: Array
    gains: Array
    torque_limit: float | None = None
    source: dict[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.torque_limit is not None and not self.torque_limit > 0:
            raise ValueError(f"torque_limit: must be positive, got {self.torque_limit!r}")
        orbit = self.orbit
        p = orbit.reduced.params
        R = p.effective_radius
        self._m, self._mg = p.m, p.m * p.g
        self._i0 = p.J_p + p.J_b
        self._jb_r = p.J_b / R
        self._m_eff = p.m + p.J_b / R**2
        n = 4096
        phi = orbit.phi0 + np.linspace(0.0, TWO_PI, n + 1)
        th, d1, d2 = orbit.vhc.evaluate(phi)
        geo = orbit.reduced.geometry.evaluate(phi)
        rel, first = np.unique(np.mod(self.phi_gain - orbit.phi0, TWO_PI), return_index=True)
        gains = self.gains[first]
        # Periodic spline of the gains over one lap (close the loop at 2 pi).
        gain_spline = CubicSpline(
            np.append(rel, rel[0] + TWO_PI), np.vstack([gains, gains[:1]]), bc_type="periodic"
        )
        k = gain_spline(phi - orbit.phi0)
        cols = {
            "Theta": th - phi,
            "dTheta": d1,
            "ddTheta": d2,
            "phidot": orbit.phidot(phi),
            "k_y": k[:, 0],
            "k_dy": k[:, 1],
            "k_z": k[:, 2],
            "ds": geo.ds,
            "dds": geo.dds,
            "x1": geo.x1,
            "x3": geo.x3,
            "x5": geo.x5,
            "x10": geo.x10,
            "rho_x": geo.rho[:, 0],
            "rho_y": geo.rho[:, 1],
            "tau_x": geo.tau[:, 0],
            "tau_y": geo.tau[:, 1],
        }
        table = np.column_stack([cols[f] for f in _FIELDS])
        table[-1] = table[0]
        self._table = CubicSpline(phi - orbit.phi0, table, bc_type="periodic")
        # Scalar fast path: the spline's piecewise-cubic coefficients on the uniform grid, so that
        # one state costs one row lookup and Python float arithmetic (see _call_scalar).
        self._coef = np.ascontiguousarray(np.moveaxis(self._table.c, 0, 1))  # (n, 4, fields)
        self._h = TWO_PI / n
        self._n = n

    def _lookup(self, phi: Array) -> Array:
        return self._table(np.mod(phi - self.orbit.phi0, TWO_PI))

    def transverse(self, state: ArrayLike) -> Array:
        """x_perp = (y, y', z) of states ``(..., 4)``."""
        x = np.asarray(state, dtype=float)
        t = self._lookup(x[..., 1])
        return self._transverse(x, t)

    @staticmethod
    def _transverse(x: Array, t: Array) -> Array:
        theta_ref = t[..., _I["Theta"]] + x[..., 1]
        return np.stack(
            [
                x[..., 0] - theta_ref,
                x[..., 2] - t[..., _I["dTheta"]] * x[..., 3],
                x[..., 3] - t[..., _I["phidot"]],
            ],
            axis=-1,
        )

    def _call_scalar(self, theta: float, phi: float, dtheta: float, dphi: float) -> float:
        """One state, in Python floats: the per-step hot path of a single simulation, where
        numpy's per-call overhead would cost more than the arithmetic (same formulas as
        :meth:`__call__`)."""
        x = (phi - self.orbit.phi0) % TWO_PI
        i = min(int(x / self._h), self._n - 1)
        t = x - i * self._h
        c = self._coef[i]
        (th_off, d1, d2, v_star, k_y, k_dy, k_z, ds, dds, x1, x3, x5, x10, rx, ry, tx, ty) = (
            ((c[0] * t + c[1]) * t + c[2]) * t + c[3]
        ).tolist()
        m = self._m
        coupling = m * x1 - self._jb_r
        m11 = self._i0 + m * x10
        m12 = ds * coupling
        m22 = self._m_eff * ds * ds
        d11 = 2 * m * ds * x5
        d12 = dds * coupling + m * ds * ds * x3
        d22 = 2 * self._m_eff * ds * dds
        cs, sn = math.cos(theta), math.sin(theta)
        r1 = -(d11 * dtheta * dphi + d12 * dphi * dphi) - self._mg * (cs * rx - sn * ry)
        r2 = -(-0.5 * d11 * dtheta * dtheta + 0.5 * d22 * dphi * dphi) - self._mg * ds * (
            sn * tx + cs * ty
        )
        det = m11 * m22 - m12 * m12
        a_theta = (m22 * r1 - m12 * r2) / det
        a_phi = (m11 * r2 - m12 * r1) / det
        P1 = a_theta - d2 * dphi * dphi - d1 * a_phi
        K1 = (m22 + d1 * m12) / det
        v = k_y * (theta - th_off - phi) + k_dy * (dtheta - d1 * dphi) + k_z * (dphi - v_star)
        u = (v - P1) / K1
        if self.torque_limit is not None:
            u = min(max(u, -self.torque_limit), self.torque_limit)
        return u

    def __call__(self, state: ArrayLike) -> Array | float:
        """Plate torque [N m] for states ``(..., 4)`` = (theta, phi, theta', phi'); a float for
        a single state."""
        x = np.asarray(state, dtype=float)
        if x.shape == (4,):
            return self._call_scalar(*x.tolist())
        theta, phi, dtheta, dphi = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
        t = self._lookup(phi)
        col = lambda name: t[..., _I[name]]  # noqa: E731
        m = self._m
        ds, dds = col("ds"), col("dds")
        coupling = m * col("x1") - self._jb_r
        m11 = self._i0 + m * col("x10")
        m12 = ds * coupling
        m22 = self._m_eff * ds * ds
        d11 = 2 * m * ds * col("x5")
        d12 = dds * coupling + m * ds * ds * col("x3")
        d22 = 2 * self._m_eff * ds * dds
        c, s = np.cos(theta), np.sin(theta)
        r1 = -(d11 * dtheta * dphi + d12 * dphi**2) - self._mg * (
            c * col("rho_x") - s * col("rho_y")
        )
        r2 = -(-0.5 * d11 * dtheta**2 + 0.5 * d22 * dphi**2) - self._mg * ds * (
            s * col("tau_x") + c * col("tau_y")
        )
        det = m11 * m22 - m12 * m12
        a_theta = (m22 * r1 - m12 * r2) / det
        a_phi = (m11 * r2 - m12 * r1) / det
        b_theta, b_phi = m22 / det, -m12 / det
        d1 = col("dTheta")
        P1 = a_theta - col("ddTheta") * dphi**2 - d1 * a_phi
        K1 = b_theta - d1 * b_phi
        xp = self._transverse(x, t)
        v = col("k_y") * xp[..., 0] + col("k_dy") * xp[..., 1] + col("k_z") * xp[..., 2]
        u = (v - P1) / K1
        if self.torque_limit is not None:
            u = np.clip(u, -self.torque_limit, self.torque_limit)
        return u

    def describe(self) -> dict[str, Any]:
        return {
            "type": "TransverseLQR",
            "orbit": self.orbit.describe(),
            "torque_limit_Nm": self.torque_limit,
            "gains_source": self.source,
        }
