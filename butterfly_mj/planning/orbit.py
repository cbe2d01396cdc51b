"""The periodic orbit of the second kind on a VHC, by two independent methods (report ch. 3).

:func:`plan_orbit` returns a :class:`PeriodicOrbit` from (phi0, phi0'), computed by the exact
solution of the integral of motion (:mod:`butterfly_mj.planning.reduced`) and, independently, by
time integration of the zero dynamics; the two periods are both reported. The report's eq. 4.4
(corrected: phi0'^2, not phi0^2) is ``I0 = phi'^2 - exp(-Psi)(H0 - J)``, zero on the orbit.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from butterfly_mj.errors import UserInputError
from butterfly_mj.model.quadrature import cumulative_integral
from butterfly_mj.planning.reduced import FeasibilityError, ReducedDynamics, ZeroDynamics
from butterfly_mj.planning.vhc import VHC

__all__ = [
    "PeriodicOrbit",
    "plan_orbit",
    "START_STATES",
    "start_state",
    "FeasibilityError",
    "ReducedDynamics",
    "ZeroDynamics",
]

Array = NDArray[np.float64]
TWO_PI = 2.0 * np.pi


@dataclasses.dataclass
class PeriodicOrbit:
    """A periodic motion of the second kind on the constraint.

    Attributes
    ----------
    reduced : ReducedDynamics
    zero : ZeroDynamics
    phi0, phidot0 : float
        Initial condition [rad, rad/s].
    level : float
        Value of the integral of motion H on the orbit.
    period : float
        T from the exact solution, int dphi / phi'(phi) [s].
    period_time_integration : float
        T from integrating the zero dynamics in time [s].
    phidot_max, phidot_min : float
        Extremes of phi' on the orbit [rad/s].
    separatrix_margin : float
        (H - H_sep) / (H_sep - min J): 0 on the separatrix.
    phidot_mismatch : float
        Largest ``|phi'(time integration) - phi'(exact)|`` at the time samples [rad/s].
    """

    reduced: ReducedDynamics
    zero: ZeroDynamics
    phi0: float
    phidot0: float
    level: float
    period: float
    period_time_integration: float
    phidot_max: float
    phidot_min: float
    separatrix_margin: float
    phidot_mismatch: float
    _phidot_spline: CubicSpline = dataclasses.field(repr=False)
    _time_spline: CubicSpline = dataclasses.field(repr=False)

    @property
    def vhc(self) -> VHC:
        return self.reduced.vhc

    def phidot(self, phi: ArrayLike) -> Array:
        """``phi'*(phi)`` [rad/s], any phi."""
        phi = np.asarray(phi, dtype=float)
        return self._phidot_spline(np.mod(phi - self.phi0, TWO_PI))

    def dphidot(self, phi: ArrayLike) -> Array:
        """``d phi'*/d phi`` [1/s], from the zero dynamics (exact, no spline derivative)."""
        phi = np.asarray(phi, dtype=float)
        v = self.phidot(phi)
        a, b, g = self.reduced.coefficients(phi)
        return -(b * v * v + g) / (a * v)

    def phiddot(self, phi: ArrayLike) -> Array:
        """phi''* on the orbit [rad/s^2]."""
        phi = np.asarray(phi, dtype=float)
        v = self.phidot(phi)
        a, b, g = self.reduced.coefficients(phi)
        return -(b * v * v + g) / a

    def state(self, phi: ArrayLike) -> Array:
        """Orbit states (Theta, phi, Theta' phi', phi') at ``phi``, shape ``(..., 4)``."""
        phi = np.asarray(phi, dtype=float)
        th, d1, _ = self.vhc.evaluate(phi)
        v = self.phidot(phi)
        return np.stack([th, phi, d1 * v, v], axis=-1)

    def integral_of_motion(self, phi: ArrayLike, phidot: ArrayLike) -> Array:
        """Eq. 4.4 (corrected): ``I0 = phi'^2 - phi'*(phi)^2`` on the level of this orbit
        [rad^2/s^2]; zero on the orbit, conserved by the zero dynamics only through H."""
        phi = np.asarray(phi, dtype=float)
        return np.asarray(phidot, float) ** 2 - self.zero.velocity_squared(phi, self.level)

    def phi_of_time(self, t: ArrayLike) -> Array:
        """phi*(t) with phi*(0) = phi0 [rad], any t."""
        t = np.asarray(t, dtype=float)
        laps = np.floor(t / self.period)
        return self.phi0 + TWO_PI * laps + self._time_spline(t - laps * self.period)

    def plate_motion(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """(theta*(t), theta*'(t), theta*''(t)) of the plates on the orbit [rad, rad/s, rad/s^2]
        (a prescribed plate motion, :data:`butterfly_mj.model.analytic_sim.PlateMotion`)."""
        phi = self.phi_of_time(t)
        th, d1, d2 = self.vhc.evaluate(phi)
        v, a = self.phidot(phi), self.phiddot(phi)
        return th, d1 * v, d2 * v * v + d1 * a

    def describe(self) -> dict[str, Any]:
        return {**self.vhc.describe(), "phi0": self.phi0, "phidot0": self.phidot0}


#: Where a closed-loop run starts: on the orbit at phi0, or at rest.
START_STATES = ("orbit", "rest")


def start_state(orbit: PeriodicOrbit, start: str) -> Array:
    """The initial generalized state: on the orbit at phi0, or at rest (q = 0)."""
    if start == "orbit":
        return orbit.state(np.array(orbit.phi0))
    if start == "rest":
        return np.zeros(4)
    raise UserInputError(f"--start: expected one of {', '.join(START_STATES)}, got {start!r}")


def plan_orbit(
    reduced: ReducedDynamics,
    phi0: float,
    phidot0: float,
    *,
    n_grid: int = 4096,
    zero: ZeroDynamics | None = None,
    cross_check: bool = True,
) -> PeriodicOrbit:
    """The periodic orbit of the second kind through (phi0, phidot0).

    ``zero`` reuses the zero dynamics of ``reduced`` (a search over levels of one VHC);
    ``cross_check=False`` skips the independent time integration (its fields are then NaN).

    Raises
    ------
    FeasibilityError
        alpha changes sign (condition 3.7), phi' reaches zero (below the separatrix: not a
        rotation), or the motion does not repeat after a lap (an asymmetric VHC has a single
        periodic rotation; its phi0' is named).
    """
    if not (np.isfinite(phi0) and np.isfinite(phidot0)):
        raise UserInputError(f"phi0, phidot0: must be finite, got {phi0!r}, {phidot0!r}")
    if phidot0 <= 0:
        raise UserInputError(
            f"phidot0: must be positive (the ball rolls in the direction of increasing phi),"
            f" got {phidot0!r}"
        )
    zero = zero or ZeroDynamics(reduced, n_grid=n_grid)
    n_grid = zero.grid.size - 1
    level = float(zero.integral_of_motion(phi0, phidot0))
    lap = np.linspace(phi0, phi0 + TWO_PI, n_grid + 1)
    y = zero.velocity_squared(lap, level)
    h_sep = zero.separatrix_level(phi0)
    if np.min(y) <= 0.0:
        where = float(np.mod(lap[np.argmin(y)], TWO_PI))
        phidot_sep = float(np.sqrt(max(zero.velocity_squared(phi0, h_sep), 0.0)))
        raise FeasibilityError(
            f"phidot0 = {phidot0:.6g} rad/s is below the separatrix: phi' reaches zero near"
            f" phi = {where:.4f} rad, so the ball turns back (a motion of the first kind, not a"
            f" rotation); at phi0 = {phi0:.4g} rad a rotation needs phidot0 > {phidot_sep:.6g}"
            " rad/s"
        )
    mismatch = abs(y[-1] - phidot0**2) / phidot0**2
    if mismatch > 1e-8:
        growth = np.exp(-zero.psi_lap)
        periodic_y0 = None
        if abs(growth - 1.0) > 1e-12:
            jl = float(zero.j(phi0 + TWO_PI) - zero.j(phi0)) * np.exp(-zero.psi(phi0))
            periodic_y0 = -jl * growth / (1.0 - growth)
        hint = (
            f"; its only periodic rotation starts at phidot0 = {np.sqrt(periodic_y0):.6g} rad/s"
            if periodic_y0 is not None and periodic_y0 > 0
            else ""
        )
        raise FeasibilityError(
            f"the motion from (phi0, phidot0) = ({phi0}, {phidot0}) does not repeat after a lap"
            f" (phi'^2 changes by {mismatch:.2e} relative){hint}"
        )
    phidot = np.sqrt(y)
    phidot[-1] = phidot[0]  # periodic to 1e-8 (checked above); exact for the spline
    rel = lap - phi0

    def inverse_speed(x: Array) -> Array:
        return 1.0 / np.sqrt(zero.velocity_squared(x, level))

    times = cumulative_integral(inverse_speed, lap)
    period = float(times[-1])
    phidot_spline = CubicSpline(rel, phidot, bc_type="periodic")
    time_spline = CubicSpline(times, rel)

    period_ti, phidot_mismatch = (
        _time_integration_check(reduced, phi0, phidot0, period, phidot_spline)
        if cross_check
        else (float("nan"), float("nan"))
    )
    j_min = float(np.min(zero.j(lap)))
    margin = (level - h_sep) / (h_sep - j_min) if h_sep > j_min else float("inf")
    return PeriodicOrbit(
        reduced=reduced,
        zero=zero,
        phi0=float(phi0),
        phidot0=float(phidot0),
        level=level,
        period=period,
        period_time_integration=period_ti,
        phidot_max=float(np.max(phidot)),
        phidot_min=float(np.min(phidot)),
        separatrix_margin=float(margin),
        phidot_mismatch=phidot_mismatch,
        _phidot_spline=phidot_spline,
        _time_spline=time_spline,
    )


def _time_integration_check(reduced, phi0, phidot0, period, phidot_spline) -> tuple[float, float]:
    """The period and the largest phi' difference from integrating the zero dynamics
    alpha phi'' + beta phi'^2 + gamma = 0 in time (independent of the exact solution)."""

    def rhs(t: float, x: Array) -> Array:
        a, b, g = reduced.coefficients(np.array([x[0]]))
        return np.array([x[1], float(-(b[0] * x[1] ** 2 + g[0]) / a[0])])

    def lap_done(t: float, x: Array) -> float:
        return x[0] - phi0 - TWO_PI

    lap_done.terminal = True  # type: ignore[attr-defined]
    sol = solve_ivp(
        rhs, (0.0, 10 * period), [phi0, phidot0], method="DOP853", rtol=1e-12, atol=1e-12,
        events=lap_done, dense_output=True,
    )  # fmt: skip
    if not sol.t_events[0].size:
        raise FeasibilityError("time integration of the zero dynamics did not complete a lap")
    period_ti = float(sol.t_events[0][0])
    phi_t, phidot_t = sol.sol(np.linspace(0.0, period_ti, 400))
    return period_ti, float(np.max(np.abs(phidot_t - phidot_spline(phi_t - phi0))))
