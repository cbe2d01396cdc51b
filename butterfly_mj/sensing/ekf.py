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
    bias_psd, bias_sigma : float
        A third state, a slowly wandering bias of the model's phi'' (the analytic model against
        the plant: soft contact, unmodelled losses): the spectral density of its random walk
        [(rad/s^2)^2 / s] and its initial standard deviation [rad/s^2]; 0 and 0 (the default)
        make it the two-state filter.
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
        bias_psd: float = 0.0,
        bias_sigma: float = 0.0,
        history: int = 256,
        geometry: RimGeometry | None = None,
    ) -> None:
        if not (dt > 0 and sigma_phi > 0 and min(accel_psd, bias_psd, bias_sigma) >= 0
                and history >= 1):  # fmt: skip
            raise UserInputError(
                "estimator: need dt > 0, sigma_phi > 0, accel_psd, bias_psd, bias_sigma >= 0"
                " and history >= 1"
            )
        geometry = geometry or RimGeometry.from_params(params)
        grid = np.linspace(0.0, TWO_PI, 4097)
        geo = geometry.evaluate(grid)
        self._geo = PeriodicTable(0.0, TWO_PI, np.column_stack(geometry_columns(geo)))
        # d ln|rho| / d phi: how fast the ball centre's distance from the hinge changes
        slope = np.sum(geo.rho * geo.tau, axis=-1) * geo.ds / np.sum(geo.rho**2, axis=-1)
        self._radius_slope = PeriodicTable(0.0, TWO_PI, slope[:, None])
        self._k = InertiaConstants.of(params)
        self.dt, self.R = dt, sigma_phi**2
        q = accel_psd / dt
        g = np.array([0.5 * dt * dt, dt, 0.0])
        self._Q = q * np.outer(g, g)
        self._Q[2, 2] = bias_psd * dt
        self._bias0 = bias_sigma**2
        # (state before the step, its covariance, inputs of the step) for each past step
        self._past: collections.deque = collections.deque(maxlen=history)
        self.reset(0.0, 0.0, (1.0, 0.0, 1.0))

    # --- the model -----------------------------------------------------------------------------
    def acceleration(self, theta: float, phi: float, dtheta: float, dphi: float, u: float) -> float:
        """phi'' of the generalized model [rad/s^2]."""
        _, a_phi, _, b_phi = drift_and_input(
            self._k, self._geo.row(phi), theta, dtheta, dphi, SCALAR
        )
        return a_phi + b_phi * u

    def radius_slope(self, phi: float) -> float:
        """d ln|rho| / d phi at ``phi``: the relative rate of change of the ball centre's
        distance from the hinge along the rim [1/rad]."""
        return self._radius_slope.row(phi)[0]

    def _step(self, s, enc0, enc1, u) -> tuple[float, float, float]:
        """Heun's rule over one period, encoder readings enc0 = (theta, theta') at its start and
        enc1 at its end, torque u held; s = (phi, phi', acceleration bias)."""
        return self._heun(s, enc0, enc1, u)[0]

    def _heun(self, s, enc0, enc1, u) -> tuple[tuple[float, float, float], float]:
        """:meth:`_step` and the model's phi'' at the start (the Jacobian needs it too)."""
        dt = self.dt
        phi, dphi, bias = s
        a_start = self.acceleration(enc0[0], phi, enc0[1], dphi, u)
        a0 = a_start + bias
        end = (phi + dt * dphi + 0.5 * dt * dt * a0, dphi + dt * a0)
        a1 = self.acceleration(enc1[0], end[0], enc1[1], end[1], u) + bias
        new = (phi + dt * dphi + dt * dt * (2.0 * a0 + a1) / 6.0, dphi + 0.5 * dt * (a0 + a1), bias)
        return new, a_start

    def _propagate(self, s, P, enc0, enc1, u):
        """(state, covariance) one period later."""
        new, a = self._heun(s, enc0, enc1, u)
        dt = self.dt
        # Jacobian of the step by finite differences of the acceleration at the start (the
        # covariance needs first order only).
        a_phi = (self.acceleration(enc0[0], s[0] + _EPS_PHI, enc0[1], s[1], u) - a) / _EPS_PHI
        a_dphi = (self.acceleration(enc0[0], s[0], enc0[1], s[1] + _EPS_DPHI, u) - a) / _EPS_DPHI
        h = 0.5 * dt * dt
        F = np.array(
            [[1.0 + h * a_phi, dt + h * a_dphi, h], [dt * a_phi, 1.0 + dt * a_dphi, dt],
             [0.0, 0.0, 1.0]]
        )  # fmt: skip
        return new, F @ P @ F.T + self._Q

    # --- the filter ----------------------------------------------------------------------------
    def reset(self, phi: float, dphi: float, P: tuple[float, float, float] | None = None) -> None:
        """Start from (phi, phi') with covariance ``P = (P11, P12, P22)`` (default: the frame
        noise on phi, 1 (rad/s)^2 on phi'), no acceleration bias."""
        p11, p12, p22 = P if P is not None else (self.R, 0.0, 1.0)
        self._s = (float(phi), float(dphi), 0.0)
        self._P = np.array([[p11, p12, 0.0], [p12, p22, 0.0], [0.0, 0.0, self._bias0]])
        self._past.clear()

    def predict(self, enc0: tuple[float, float], enc1: tuple[float, float], u: float) -> None:
        """Advance one control period: encoder (theta, theta') at its start and its end [rad,
        rad/s], torque u held over it [N m]."""
        self._past.append((self._s, self._P, enc0, enc1, u))
        self._s, self._P = self._propagate(self._s, self._P, enc0, enc1, u)

    def update(self, phi_measured: float, *, steps_ago: int = 0) -> float:
        """Fuse a phi measurement [rad] of the state ``steps_ago`` control periods before now;
        returns the innovation [rad]."""
        if steps_ago > len(self._past):
            raise UserInputError(
                f"estimator: a frame {steps_ago} periods old is older than the history kept"
                f" ({self._past.maxlen} periods)"
            )
        s, P = (self._s, self._P) if steps_ago == 0 else self._past[-steps_ago][:2]
        innovation = phi_measured - s[0]
        gain = P[:, 0] / (P[0, 0] + self.R)
        g0, g1, g2 = gain.tolist()
        s = (s[0] + g0 * innovation, s[1] + g1 * innovation, s[2] + g2 * innovation)
        P = P - np.outer(gain, P[0])
        # re-propagate to now through the stored inputs, rewriting the history
        n = len(self._past)
        for i in range(n - steps_ago, n):
            _, _, enc0, enc1, u = self._past[i]
            self._past[i] = (s, P, enc0, enc1, u)
            s, P = self._propagate(s, P, enc0, enc1, u)
        self._s, self._P = s, P
        return innovation

    @property
    def x(self) -> tuple[float, float]:
        """The estimate (phi, phi') [rad, rad/s]."""
        return self._s[:2]

    @property
    def P(self) -> tuple[float, float, float]:
        """Its covariance (P11, P12, P22)."""
        return float(self._P[0, 0]), float(self._P[0, 1]), float(self._P[1, 1])

    @property
    def bias(self) -> float:
        """The estimated acceleration bias [rad/s^2] (the model's error)."""
        return self._s[2]

    @property
    def phi(self) -> float:
        return self.x[0]

    @property
    def dphi(self) -> float:
        return self.x[1]
