"""Transverse coordinates and the transverse linearisation along a planned orbit (report ch. 4).

Coordinates (eq. 4.3)
    ``y = theta - Theta(phi)``, ``y' = theta' - Theta'(phi) phi'``, ``z = phi' - phi'*(phi)``;
    the ball angle phi is the position along the orbit. The map state <-> (phi, x_perp) is a
    bijection on the whole state space (unit Jacobian determinant), so the coordinates stay
    defined when phi' dips negative during a start from rest.

Partial feedback linearisation
    ``u = (v - P1) / K1`` gives ``y'' = v`` (K1, P1 from the generalized model).

Transverse dynamics, derived here from the ball's equation (the second row of the model, which
carries no input) rather than the report's eq. 4.9-4.10 (errata 6 and 7)::

    alpha phi'' = -c v - c Theta'' phi'^2 + m x5 theta'^2 - m_eff s'' phi'^2
                  - m g [sin theta, cos theta] . tau

with ``c = m x1 - J_b/R``, ``m_eff = m + J_b/R^2`` and alpha of eq. 3.5; then
``z' = phi'' - (d phi'*/d phi) phi'``. Linearised at x_perp = 0::

    A = [[0, 1, 0], [0, 0, 0], [a31, a32, a33]],   B = [0, 1, -c/alpha]
    a31 = -m g [cos Theta, -sin Theta] . tau / alpha,   a32 = 2 m x5 Theta' phi'* / alpha,
    a33 = (-beta phi'* + gamma / phi'*) / alpha.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from butterfly_mj.model.dynamics import GeneralizedModel
from butterfly_mj.planning.orbit import PeriodicOrbit

__all__ = ["TransverseModel"]

Array = NDArray[np.float64]


class TransverseModel:
    """Transverse coordinates, feedback linearisation and linearisation for one orbit.

    Parameters
    ----------
    orbit : PeriodicOrbit
    """

    def __init__(self, orbit: PeriodicOrbit) -> None:
        self.orbit = orbit
        reduced = orbit.reduced
        self.params = reduced.params
        self.model = GeneralizedModel(reduced.params, reduced.geometry)
        R = self.params.effective_radius
        self._jb_r = self.params.J_b / R
        self._m_eff = self.params.m + self.params.J_b / R**2

    # ------------------------------------------------------------------ coordinates
    def coordinates(self, state: ArrayLike) -> tuple[Array, Array]:
        """(phi, x_perp) of states ``(..., 4)``; x_perp has shape ``(..., 3)`` = (y, y', z)."""
        x = np.asarray(state, dtype=float)
        theta, phi, dtheta, dphi = np.moveaxis(x, -1, 0)
        th, d1, _ = self.orbit.vhc.evaluate(phi)
        xp = np.stack([theta - th, dtheta - d1 * dphi, dphi - self.orbit.phidot(phi)], axis=-1)
        return phi, xp

    def state(self, phi: ArrayLike, x_perp: ArrayLike) -> Array:
        """Inverse of :meth:`coordinates`: states ``(..., 4)``."""
        phi = np.asarray(phi, dtype=float)
        xp = np.asarray(x_perp, dtype=float)
        th, d1, _ = self.orbit.vhc.evaluate(phi)
        dphi = self.orbit.phidot(phi) + xp[..., 2]
        return np.stack([th + xp[..., 0], phi, d1 * dphi + xp[..., 1], dphi], axis=-1)

    def coordinates_integral(self, state: ArrayLike) -> tuple[Array, Array]:
        """(phi, (y, y', I)) with the integral-of-motion coordinate I = phi'^2 - phi'*(phi)^2
        (eq. 4.4, corrected) in place of z; I is defined for motions of both kinds."""
        x = np.asarray(state, dtype=float)
        phi, xp = self.coordinates(x)
        integral = self.orbit.integral_of_motion(phi, x[..., 3])
        return phi, np.stack([xp[..., 0], xp[..., 1], integral], axis=-1)

    def state_from_integral(self, phi: ArrayLike, x_int: ArrayLike) -> Array:
        """Inverse of :meth:`coordinates_integral` for phi' >= 0 (I >= -phi'*^2)."""
        phi = np.asarray(phi, dtype=float)
        xi = np.asarray(x_int, dtype=float)
        y_sq = xi[..., 2] + self.orbit.phidot(phi) ** 2
        if np.any(y_sq < 0):
            raise ValueError("x_int: I < -phi'*^2 has no real phi'")
        z = np.sqrt(y_sq) - self.orbit.phidot(phi)
        return self.state(phi, np.stack([xi[..., 0], xi[..., 1], z], axis=-1))

    # ------------------------------------------------------------------ feedback linearisation
    def feedback_terms(self, state: ArrayLike) -> tuple[Array, Array]:
        """K1, P1 with y'' = P1 + K1 u, for states ``(..., 4)``."""
        x = np.asarray(state, dtype=float)
        phi, dphi = x[..., 1], x[..., 3]
        _, d1, d2 = self.orbit.vhc.evaluate(phi)
        a0, b = self.model.split_dynamics(x)
        P1 = a0[..., 0] - d2 * dphi**2 - d1 * a0[..., 1]
        K1 = b[..., 0] - d1 * b[..., 1]
        return K1, P1

    def torque(self, state: ArrayLike, v: ArrayLike) -> Array:
        """Plate torque giving y'' = v [N m]."""
        K1, P1 = self.feedback_terms(state)
        return (np.asarray(v, float) - P1) / K1

    # ------------------------------------------------------------------ transverse dynamics
    def transverse_rhs(self, phi: ArrayLike, x_perp: ArrayLike, v: ArrayLike) -> Array:
        """Nonlinear d x_perp/dt under y'' = v, shape ``(..., 3)`` (through the full model)."""
        state = self.state(phi, x_perp)
        u = self.torque(state, v)
        acc = self.model.accelerations(state, u)
        phi = np.asarray(phi, dtype=float)
        dphi = state[..., 3]
        xp = np.asarray(x_perp, dtype=float)
        dz = acc[..., 1] - self.orbit.dphidot(phi) * dphi
        return np.stack([xp[..., 1], np.broadcast_to(v, dz.shape), dz], axis=-1)

    def linearization(self, phi: ArrayLike) -> tuple[Array, Array]:
        """A(phi), B(phi) of the transverse linearisation, shapes ``S + (3, 3)``, ``S + (3,)``."""
        phi = np.asarray(phi, dtype=float)
        orbit = self.orbit
        geo = orbit.reduced.geometry.evaluate(phi)
        th, d1, _ = orbit.vhc.evaluate(phi)
        alpha, beta, gamma = orbit.reduced.coefficients(phi)
        v = orbit.phidot(phi)
        p = self.params
        coupling = p.m * geo.x1 - self._jb_r
        A = np.zeros(phi.shape + (3, 3))
        A[..., 0, 1] = 1.0
        A[..., 2, 0] = (
            -p.m * p.g * (np.cos(th) * geo.tau[..., 0] - np.sin(th) * geo.tau[..., 1]) / alpha
        )
        A[..., 2, 1] = 2 * p.m * geo.x5 * d1 * v / alpha
        A[..., 2, 2] = (-beta * v + gamma / v) / alpha
        B = np.zeros(phi.shape + (3,))
        B[..., 1] = 1.0
        B[..., 2] = -coupling / alpha
        return A, B

    def linearization_in_time(self, n: int = 2000) -> tuple[Array, Array, Array]:
        """Samples t in [0, T), A(phi*(t)), B(phi*(t)) along the orbit."""
        t = np.linspace(0.0, self.orbit.period, n, endpoint=False)
        A, B = self.linearization(self.orbit.phi_of_time(t))
        return t, A, B
