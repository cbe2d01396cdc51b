"""Delay-aware extended Kalman filter of the ball's angle and speed (phi, phi').

The real robot measures the plates with an encoder and the ball with a camera whose frames arrive
late (about 8 ms) and seldom (60 Hz) against the 1 kHz control loop. :class:`BallEKF` keeps the
ball state between frames with the generalized model: the encoder's theta, theta' and the known
plate torque u are inputs, and ``phi'' = a_phi(theta, phi, theta', phi') + b_phi(phi) u``
(:func:`~butterfly_mj.model.dynamics.drift_and_input`) is integrated over each control period by
Heun's rule with the encoder readings at both ends of the period. A frame exposed ``k`` control
periods ago is fused where it belongs: the filter steps back through a short history of its own
estimates and inputs, updates the estimate of the exposure time, and re-propagates to now.

Noise model: a white acceleration disturbance of spectral density ``accel_psd`` [(rad/s^2)^2 s]
on phi'' (unmodelled forces, the integration error of the step), discretised as
``Q = q G G^T`` with ``G = (dt^2 / 2, dt)`` and ``q = accel_psd / dt``, and a frame noise of
``sigma_phi`` [rad] per measurement.

Example
-------
>>> from butterfly_mj.model.params import RobotParams
>>> ekf = BallEKF(RobotParams(), dt=1e-3, sigma_phi=1e-3)
>>> ekf.reset(0.1, 0.0)
>>> for _ in range(5):
...     ekf.predict((0.0, 0.0), (0.0, 0.0), 0.0)
>>> innovation = ekf.update(0.1, steps_ago=2)   # a frame exposed 2 ms ago
>>> round(ekf.phi, 3)
0.1
"""

from __future__ import annotations

import collections
import math

import numpy as np

from butterfly_mj.errors import UserInputError
from butterfly_mj.model.dynamics import InertiaConstants, drift_and_input, geometry_columns
from butterfly_mj.model.geometry import RimGeometry
from butterfly_mj.model.params import RobotParams
from butterfly_mj.model.table import PeriodicTable
from butterfly_mj.model.xp import SCALAR

__all__ = ["BallEKF"]

TWO_PI = 2.0 * math.pi
_EPS_PHI = 1e-6  # finite-difference steps of the Jacobian [rad], [rad/s]
_EPS_DPHI = 1e-6


class BallEKF:
    """Estimate (phi, phi') from encoder readings, the torque and delayed phi samples.

    Parameters
    ----------
    params : RobotParams
    dt : float
        Control period: the interval of each :meth:`predict` [s].
    sigma_phi : float
        Standard deviation of one phi measurement [rad] (> 0).
    accel_psd : float
        Spectral density of the white disturbance on phi'' [(rad/s^2)^2 s].
    history : int
        Control periods of history kept for late frames (the longest delay it can fuse).
    geometry : RimGeometry, optional
    """

    def __init__(
        self,
        params: RobotParams,
        *,
        dt: float,
        sigma_phi: float,
        accel_psd: float = 0.005,
        history: int = 256,
        geometry: RimGeometry | None = None,
    ) -> None:
        if not (dt > 0 and sigma_phi > 0 and accel_psd >= 0 and history >= 1):
            raise UserInputError(
                "estimator: need dt > 0, sigma_phi > 0, accel_psd >= 0 and history >= 1"
            )
        geometry = geometry or RimGeometry.from_params(params)
        grid = np.linspace(0.0, TWO_PI, 4097)
        self._geo = PeriodicTable(
            0.0, TWO_PI, np.column_stack(geometry_columns(geometry.evaluate(grid)))
        )
        self._k = InertiaConstants.of(params)
        self.dt, self.R = dt, sigma_phi**2
        q = accel_psd / dt
        g0, g1 = 0.5 * dt * dt, dt
        self._Q = (q * g0 * g0, q * g0 * g1, q * g1 * g1)
        # (state after the step, covariance after it, inputs of the step) for each past step
        self._past: collections.deque = collections.deque(maxlen=history)
        self.x = (0.0, 0.0)
        self.P = (1.0, 0.0, 1.0)  # (P11, P12, P22)

    # --- the model -----------------------------------------------------------------------------
    def acceleration(self, theta: float, phi: float, dtheta: float, dphi: float, u: float) -> float:
        """phi'' of the generalized model [rad/s^2]."""
        _, a_phi, _, b_phi = drift_and_input(
            self._k, self._geo.row(phi), theta, dtheta, dphi, SCALAR
        )
        return a_phi + b_phi * u

    def _step(self, x, enc0, enc1, u) -> tuple[float, float]:
        """Heun's rule over one period, encoder readings enc0 = (theta, theta') at its start and
        enc1 at its end, torque u held."""
        dt = self.dt
        phi, dphi = x
        a0 = self.acceleration(enc0[0], phi, enc0[1], dphi, u)
        end = (phi + dt * dphi + 0.5 * dt * dt * a0, dphi + dt * a0)
        a1 = self.acceleration(enc1[0], end[0], enc1[1], end[1], u)
        return phi + dt * dphi + dt * dt * (2.0 * a0 + a1) / 6.0, dphi + 0.5 * dt * (a0 + a1)

    def _propagate(self, x, P, enc0, enc1, u):
        """(state, covariance) one period later."""
        new = self._step(x, enc0, enc1, u)
        dt = self.dt
        # Jacobian of the step by finite differences of the acceleration at the start (the
        # covariance needs first order only).
        a = self.acceleration(enc0[0], x[0], enc0[1], x[1], u)
        a_phi = (self.acceleration(enc0[0], x[0] + _EPS_PHI, enc0[1], x[1], u) - a) / _EPS_PHI
        a_dphi = (self.acceleration(enc0[0], x[0], enc0[1], x[1] + _EPS_DPHI, u) - a) / _EPS_DPHI
        h = 0.5 * dt * dt
        f11, f12, f21, f22 = 1.0 + h * a_phi, dt + h * a_dphi, dt * a_phi, 1.0 + dt * a_dphi
        p11, p12, p22 = P
        # F P F^T + Q, written out for the 2 x 2 case
        m11, m12 = f11 * p11 + f12 * p12, f11 * p12 + f12 * p22
        m21, m22 = f21 * p11 + f22 * p12, f21 * p12 + f22 * p22
        q11, q12, q22 = self._Q
        cov = (
            m11 * f11 + m12 * f12 + q11,
            m11 * f21 + m12 * f22 + q12,
            m21 * f21 + m22 * f22 + q22,
        )
        return new, cov

    # --- the filter ----------------------------------------------------------------------------
    def reset(self, phi: float, dphi: float, P: tuple[float, float, float] | None = None) -> None:
        """Start from (phi, phi') with covariance ``P = (P11, P12, P22)`` (default: the frame
        noise on phi, 1 (rad/s)^2 on phi')."""
        self.x = (float(phi), float(dphi))
        self.P = P if P is not None else (self.R, 0.0, 1.0)
        self._past.clear()

    def predict(self, enc0: tuple[float, float], enc1: tuple[float, float], u: float) -> None:
        """Advance one control period: encoder (theta, theta') at its start and its end [rad,
        rad/s], torque u held over it [N m]."""
        self._past.append((self.x, self.P, enc0, enc1, u))
        self.x, self.P = self._propagate(self.x, self.P, enc0, enc1, u)

    def update(self, phi_measured: float, *, steps_ago: int = 0) -> float:
        """Fuse a phi measurement [rad] of the state ``steps_ago`` control periods before now;
        returns the innovation [rad]."""
        if steps_ago > len(self._past):
            raise UserInputError(
                f"estimator: a frame {steps_ago} periods old is older than the history kept"
                f" ({self._past.maxlen} periods)"
            )
        if steps_ago == 0:
            x, P = self.x, self.P
        else:
            x, P = self._past[-steps_ago][:2]
        p11, p12, p22 = P
        innovation = phi_measured - x[0]
        s = p11 + self.R
        k1, k2 = p11 / s, p12 / s
        x = (x[0] + k1 * innovation, x[1] + k2 * innovation)
        P = ((1 - k1) * p11, (1 - k1) * p12, p22 - k2 * p12)
        # re-propagate to now through the stored inputs, rewriting the history
        n = len(self._past)
        for i in range(n - steps_ago, n):
            _, _, enc0, enc1, u = self._past[i]
            self._past[i] = (x, P, enc0, enc1, u)
            x, P = self._propagate(x, P, enc0, enc1, u)
        self.x, self.P = x, P
        return innovation

    @property
    def phi(self) -> float:
        return self.x[0]

    @property
    def dphi(self) -> float:
        return self.x[1]
