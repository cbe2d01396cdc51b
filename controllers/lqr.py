"""The runtime transverse-LQR controller and its design from an orbit.

The control law (report ch. 4): the transverse feedback v = K(phi) x_perp, applied through the
partial feedback linearisation u = (v - P1) / K1. On the orbit (x_perp = 0) this is exactly the
torque that keeps the VHC invariant (eq. 3.8); off the orbit it adds the transverse feedback.

Hot path: :meth:`TransverseLQR.__call__` evaluates one vector-valued periodic spline in phi (the
VHC, the orbit's phi'*, the gains and the geometry products the model needs) and then the
generalized model's accelerations through :func:`~butterfly_mj.model.dynamics.drift_and_input`
(the model's own implementation), for one state in Python floats or thousands at once in numpy.

Example
-------
>>> import numpy as np
>>> from butterfly_mj.model.params import RobotParams
>>> from butterfly_mj.planning.presets import orbit_from_preset
>>> from controllers.synthesis import stabilize
>>> ctrl = stabilize(orbit_from_preset(RobotParams(), "designed")).controller
>>> u = ctrl(np.zeros(4))        # the plate torque at rest [N m]
>>> abs(u) < 0.1
True
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline

from butterfly_mj.errors import UserInputError
from butterfly_mj.model.dynamics import InertiaConstants, drift_and_input, geometry_columns
from butterfly_mj.model.table import PeriodicTable
from butterfly_mj.model.xp import SCALAR, VECTOR
from butterfly_mj.planning.orbit import PeriodicOrbit

__all__ = ["TransverseLQR", "TABLE_COLUMNS"]

Array = NDArray[np.float64]
TWO_PI = 2.0 * np.pi

#: Columns of the lookup table in phi: the VHC, the orbit's speed, the gains, then the geometry
#: tuple of :func:`~butterfly_mj.model.dynamics.drift_and_input`.
TABLE_COLUMNS = (
    "Theta_minus_phi", "dTheta", "ddTheta", "phidot", "k_y", "k_dy", "k_z",
    "ds", "dds", "x1", "x3", "x5", "x10", "rho_x", "rho_y", "tau_x", "tau_y", "curvature",
)  # fmt: skip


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
    hold_period : float or None
        For a digital loop that holds the torque for this period [s]: the law is evaluated at
        the state predicted half a period ahead, the middle of the interval the torque acts on
        (a zero-order hold acts like a delay of half its period; uncompensated, it leaves a
        transverse residual proportional to the period). None: the law at the current state.
    """

    orbit: PeriodicOrbit
    phi_gain: Array
    gains: Array
    torque_limit: float | None = None
    source: dict[str, Any] = dataclasses.field(default_factory=dict)
    hold_period: float | None = None

    def __post_init__(self) -> None:
        if self.torque_limit is not None and not self.torque_limit > 0:
            raise UserInputError(f"torque_limit: must be positive, got {self.torque_limit!r}")
        orbit = self.orbit
        self._constants = InertiaConstants.of(orbit.reduced.params)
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
        table = np.column_stack(
            [th - phi, d1, d2, orbit.phidot(phi), k[:, 0], k[:, 1], k[:, 2]]
            + list(geometry_columns(geo))
        )
        # One lookup table in phi; its float fast path (PeriodicTable.row) serves one state.
        self._table = PeriodicTable(orbit.phi0, TWO_PI, table)

    def _columns(self, phi: Array) -> Array:
        """The table at ``phi`` (shape S), columns first: ``(k,) + S`` (contiguous rows for one
        axis of points, where the batched law runs)."""
        if phi.ndim == 1:
            return self._table.columns(phi)
        return np.moveaxis(self._table(phi), -1, 0)

    def transverse(self, state: ArrayLike) -> Array:
        """x_perp = (y, y', z) of states ``(..., 4)``."""
        x = np.asarray(state, dtype=float)
        return self._transverse(x, self._columns(x[..., 1]))

    @staticmethod
    def _transverse(x: Array, t: Array) -> Array:
        """x_perp ``(..., 3)`` of states ``(..., 4)`` and their table columns ``(k, ...)``."""
        return np.stack(
            [x[..., 0] - t[0] - x[..., 1], x[..., 2] - t[1] * x[..., 3], x[..., 3] - t[3]],
            axis=-1,
        )

    def transverse_from_floats(
        self, theta: float, phi: float, dtheta: float, dphi: float
    ) -> tuple[float, float, float]:
        """:meth:`transverse` of one state given as floats (one table row: the per-step path
        of an environment's reward)."""
        row = self._table.row(phi)
        return theta - row[0] - phi, dtheta - row[1] * dphi, dphi - row[3]

    def gains_at(self, phi: ArrayLike) -> Array:
        """K(phi) = (k_y, k_dy, k_z) as tabulated, shape ``S + (3,)``."""
        return self._table(np.asarray(phi, dtype=float))[..., 4:7]

    def _law(self, row: Any, theta: Any, phi: Any, dtheta: Any, dphi: Any, xp) -> tuple:
        """The control law u = (v - P1) / K1 with v = K x_perp, for one table row of floats or
        the columns of many (:data:`TABLE_COLUMNS`); also the accelerations it causes."""
        th_off, d1, d2, v_star, k_y, k_dy, k_z = row[:7]
        a_th, a_ph, b_th, b_ph = drift_and_input(self._constants, row[7:18], theta, dtheta, dphi,
                                                 xp)  # fmt: skip
        P1 = a_th - d2 * dphi * dphi - d1 * a_ph
        K1 = b_th - d1 * b_ph
        y, dy, z = theta - th_off - phi, dtheta - d1 * dphi, dphi - v_star  # x_perp
        v = k_y * y + k_dy * dy + k_z * z
        if self._reaches:
            v = v + self._reaching(row, y, dy, z, xp)
        u = (v - P1) / K1
        return u, a_th + b_th * u, a_ph + b_ph * u

    #: Whether :meth:`_law` adds :meth:`_reaching` (a class constant: the LQR's hot path skips it).
    _reaches: ClassVar[bool] = False

    def _reaching(self, row: Any, y: Any, dy: Any, z: Any, xp) -> Any:
        """A term added to v (none here; the sliding-mode law's reaching term,
        :class:`controllers.smc.SlidingModeController`)."""
        return 0.0

    def _midpoint(self, theta, phi, dtheta, dphi, a_th, a_ph) -> tuple:
        """The state half a hold period ahead (second order in the hold period)."""
        hh = 0.5 * self.hold_period
        q = 0.5 * hh * hh
        return (
            theta + hh * dtheta + q * a_th,
            phi + hh * dphi + q * a_ph,
            dtheta + hh * a_th,
            dphi + hh * a_ph,
        )

    def torque_from_floats(self, theta: float, phi: float, dtheta: float, dphi: float) -> float:
        """Plate torque for one state given as floats [N m]: the per-step hot path of a single
        simulation (one table row, then :meth:`_law` on floats, where numpy's per-call overhead
        would cost more than the arithmetic)."""
        u, a_th, a_ph = self._law(self._table.row(phi), theta, phi, dtheta, dphi, SCALAR)
        if self.hold_period is not None:
            mid = self._midpoint(theta, phi, dtheta, dphi, a_th, a_ph)
            u = self._law(self._table.row(mid[1]), *mid, SCALAR)[0]
        if self.torque_limit is not None:
            u = min(max(u, -self.torque_limit), self.torque_limit)
        return u

    def __call__(self, state: ArrayLike) -> Array | float:
        """Plate torque [N m] for states ``(..., 4)`` = (theta, phi, theta', phi'); a float for
        a single state."""
        x = np.asarray(state, dtype=float)
        if x.shape == (4,):
            return self.torque_from_floats(*x.tolist())
        cols = (x[..., 0], x[..., 1], x[..., 2], x[..., 3])
        u, a_th, a_ph = self._law(self._columns(cols[1]), *cols, VECTOR)
        if self.hold_period is not None:
            mid = self._midpoint(*cols, a_th, a_ph)
            u = self._law(self._columns(mid[1]), *mid, VECTOR)[0]
        if self.torque_limit is not None:
            u = np.clip(u, -self.torque_limit, self.torque_limit)
        return u

    def torque_and_transverse(self, states: ArrayLike) -> tuple[Array, Array]:
        """Torques ``(n,)`` [N m] and x_perp ``(n, 3)`` of states ``(n, 4)``, sharing the table
        lookup at the states (a sweep needs both every control period)."""
        x = np.asarray(states, dtype=float)
        cols = (x[..., 0], x[..., 1], x[..., 2], x[..., 3])
        table = self._columns(cols[1])
        u, a_th, a_ph = self._law(table, *cols, VECTOR)
        if self.hold_period is not None:
            mid = self._midpoint(*cols, a_th, a_ph)
            u = self._law(self._columns(mid[1]), *mid, VECTOR)[0]
        if self.torque_limit is not None:
            u = np.clip(u, -self.torque_limit, self.torque_limit)
        return u, self._transverse(x, table)

    def describe(self) -> dict[str, Any]:
        return {
            "type": "TransverseLQR",
            "orbit": self.orbit.describe(),
            "torque_limit_Nm": self.torque_limit,
            "hold_period_s": self.hold_period,
            "gains_source": self.source,
        }
