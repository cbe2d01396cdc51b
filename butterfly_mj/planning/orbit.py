"""Motion planning with a virtual holonomic constraint theta = Theta(phi) (the report's ch. 3).

Reduced dynamics
    On the constraint, the ball's equation (second row of M q'' + C q' + G = [u, 0]) becomes
    ``alpha phi'' + beta phi'^2 + gamma = 0`` with (divided by s', as eq. 3.5):

    * ``alpha = (m x1 - J_b/R) Theta' + (m + J_b/R^2) s'``
    * ``beta  = (m x1 - J_b/R) Theta'' - m x5 Theta'^2 + (m + J_b/R^2) s''``
    * ``gamma = m g [sin Theta, cos Theta] . tau`` (erratum 4: Theta, not phi).

    Condition 3.7 is alpha != 0 for every phi.

Integral of motion
    With Y = phi'^2, dY/dphi = -2 (beta/alpha) Y - 2 gamma/alpha is linear, so
    ``H(phi, phi') = exp(Psi(phi)) phi'^2 + J(phi)`` is conserved, where
    ``Psi = int_0^phi 2 beta/alpha`` and ``J = int_0^phi exp(Psi) 2 gamma/alpha``. The report's
    eq. 4.4 (corrected: phi0'^2, not phi0^2) is ``I0 = phi'^2 - exp(-Psi)(H0 - J)``, zero on the
    orbit. Equilibria are the zeros of gamma; ``w = gamma'/alpha > 0`` is a center, ``w < 0`` a
    saddle (erratum 5). A rotation (orbit of the second kind) needs H0 above every saddle's level.

Periodic orbit
    :func:`plan_orbit` returns a :class:`PeriodicOrbit` from (phi0, phi0'), computed by the exact
    solution above and, independently, by time integration of the zero dynamics; the two periods
    are both reported.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline
from scipy.optimize import brentq

from butterfly_mj.errors import UserInputError
from butterfly_mj.model.dynamics import ExcessiveModel, GeneralizedModel, contact_forces
from butterfly_mj.model.geometry import RimGeometry
from butterfly_mj.model.params import RobotParams
from butterfly_mj.model.quadrature import cumulative_integral
from butterfly_mj.planning.vhc import VHC

__all__ = [
    "FeasibilityError",
    "ReducedDynamics",
    "ZeroDynamics",
    "PeriodicOrbit",
    "plan_orbit",
    "orbit_feasibility",
]

Array = NDArray[np.float64]
TWO_PI = 2.0 * np.pi


class FeasibilityError(UserInputError):
    """The requested VHC or initial condition admits no periodic motion of the second kind."""


def _sign_changes(f, grid: Array) -> list[float]:
    """Roots of a periodic f in [0, 2 pi), bracketed on ``grid`` (shifted by half a step so that
    a root at 0 is interior) and refined by Brent's method."""
    grid = grid - 0.5 * (grid[1] - grid[0])
    values = f(grid)
    idx = np.flatnonzero(np.sign(values[:-1]) * np.sign(values[1:]) <= 0)
    roots = []
    for i in idx:
        a, b = grid[i], grid[i + 1]
        if values[i] == 0.0:
            roots.append(float(a))
        elif values[i + 1] != 0.0:
            roots.append(float(brentq(lambda x: float(f(np.array([x]))[0]), a, b, xtol=1e-14)))
    wrapped = {round(float(np.mod(r, TWO_PI)), 10) for r in roots}
    return sorted({0.0 if abs(r - TWO_PI) < 1e-9 or abs(r) < 1e-10 else r for r in wrapped})


class ReducedDynamics:
    """alpha, beta, gamma of the zero dynamics for one VHC.

    Parameters
    ----------
    params : RobotParams
    vhc : VHC
    geometry : RimGeometry, optional
    """

    def __init__(self, params: RobotParams, vhc: VHC, geometry: RimGeometry | None = None) -> None:
        self.params = params
        self.vhc = vhc
        self.geometry = geometry or RimGeometry.from_params(params)
        R = params.effective_radius
        self._jb_r = params.J_b / R
        self._m_eff = params.m + params.J_b / R**2

    def coefficients(self, phi: ArrayLike) -> tuple[Array, Array, Array]:
        """(alpha, beta, gamma) at ``phi`` [kg m, kg m, N]."""
        phi = np.asarray(phi, dtype=float)
        geo = self.geometry.evaluate(phi)
        th, d1, d2 = self.vhc.evaluate(phi)
        m = self.params.m
        coupling = m * geo.x1 - self._jb_r
        alpha = coupling * d1 + self._m_eff * geo.ds
        beta = coupling * d2 - m * geo.x5 * d1**2 + self._m_eff * geo.dds
        gamma = m * self.params.g * (np.sin(th) * geo.tau[..., 0] + np.cos(th) * geo.tau[..., 1])
        return alpha, beta, gamma

    def alpha(self, phi: ArrayLike) -> Array:
        return self.coefficients(phi)[0]

    def alpha_zeros(self, n: int = 20000) -> list[float]:
        """Every phi in [0, 2 pi) where alpha vanishes (condition 3.7 fails there)."""
        return _sign_changes(self.alpha, np.linspace(0.0, TWO_PI, n + 1))

    def check_condition_37(self) -> None:
        """Raise :class:`FeasibilityError` naming where alpha vanishes, if it does."""
        zeros = self.alpha_zeros()
        if zeros:
            listed = ", ".join(f"{z:.4f}" for z in zeros[:8])
            more = f" (and {len(zeros) - 8} more)" if len(zeros) > 8 else ""
            raise FeasibilityError(
                f"VHC {self.vhc.describe()} violates condition 3.7: alpha(phi) changes sign,"
                f" vanishing at phi = {listed}{more} rad, so the zero dynamics are singular and"
                " there is no periodic motion (rolling radius"
                f" R = {self.params.effective_radius:.6g} m)"
            )

    def equilibria(self) -> list[dict[str, Any]]:
        """Zeros of gamma in [0, 2 pi) with their type: 'center' (gamma'/alpha > 0) or 'saddle'."""
        gamma = lambda x: self.coefficients(x)[2]  # noqa: E731
        out = []
        h = 1e-6
        for phi in _sign_changes(gamma, np.linspace(0.0, TWO_PI, 4001)):
            a, _, _ = self.coefficients(np.array([phi]))
            dgamma = (gamma(np.array([phi + h])) - gamma(np.array([phi - h])))[0] / (2 * h)
            w = float(dgamma / a[0])
            out.append({"phi": phi, "type": "center" if w > 0 else "saddle", "w": w})
        return out


class ZeroDynamics:
    """The integral of motion H(phi, phi') of the zero dynamics on a fine grid.

    Parameters
    ----------
    reduced : ReducedDynamics
        Must satisfy condition 3.7 (checked).
    n_grid : int
        Uniform phi intervals over one lap.
    """

    def __init__(self, reduced: ReducedDynamics, *, n_grid: int = 4096) -> None:
        reduced.check_condition_37()
        self.reduced = reduced
        grid = np.linspace(0.0, TWO_PI, n_grid + 1)

        def exponent_rate(x: Array) -> Array:
            a, b, _ = reduced.coefficients(x)
            return 2 * b / a

        psi = cumulative_integral(exponent_rate, grid)
        self.psi_lap = float(psi[-1])
        # Psi minus its secular part is periodic: spline it, then integrate J with it.
        slope = self.psi_lap / TWO_PI
        self._psi_periodic = CubicSpline(grid, psi - slope * grid, bc_type="periodic")
        self._psi_slope = slope

        def j_rate(x: Array) -> Array:
            a, _, g = reduced.coefficients(x)
            return np.exp(self._psi_on_lap(x)) * 2 * g / a

        j = cumulative_integral(j_rate, grid)
        self.j_lap = float(j[-1])
        self._j_grid = j
        self._j_spline = CubicSpline(grid, j)  # not periodic in general (J(2pi) = j_lap)
        self.grid = grid

    def _psi_on_lap(self, x: Array) -> Array:
        return self._psi_periodic(x) + self._psi_slope * x

    def psi(self, phi: ArrayLike) -> Array:
        """Psi(phi) = int_0^phi 2 beta/alpha, any phi."""
        phi = np.asarray(phi, dtype=float)
        return self._psi_periodic(np.mod(phi, TWO_PI)) + self._psi_slope * phi

    def j(self, phi: ArrayLike) -> Array:
        """J(phi) = int_0^phi exp(Psi) 2 gamma/alpha, any phi (lap recursion)."""
        phi = np.asarray(phi, dtype=float)
        k = np.floor(phi / TWO_PI)
        base = self._j_spline(phi - k * TWO_PI)
        growth = np.exp(self.psi_lap)
        if abs(self.psi_lap) < 1e-13:
            laps = k
        else:
            laps = (growth**k - 1.0) / (growth - 1.0)
        return self.j_lap * laps + growth**k * base

    def integral_of_motion(self, phi: ArrayLike, phidot: ArrayLike) -> Array:
        """H(phi, phi') = exp(Psi) phi'^2 + J [rad^2/s^2]: constant along the zero dynamics."""
        return np.exp(self.psi(phi)) * np.asarray(phidot, float) ** 2 + self.j(phi)

    def velocity_squared(self, phi: ArrayLike, level: float) -> Array:
        """phi'^2 on the level set H = ``level``."""
        return np.exp(-self.psi(phi)) * (level - self.j(phi))

    def separatrix(self, phi: ArrayLike, saddle_phi: float) -> Array:
        """Upper branch phi'(phi) of the separatrix through the saddle at ``saddle_phi``
        [rad/s]; NaN where that level set does not reach."""
        y = self.velocity_squared(phi, float(self.j(saddle_phi)))
        return np.where(y >= 0, np.sqrt(np.abs(y)), np.nan)

    @property
    def is_symmetric(self) -> bool:
        """True when every rotation is periodic (Psi and J vanish over a lap)."""
        scale = float(np.max(np.abs(self._j_grid))) or 1.0
        return abs(self.psi_lap) < 1e-9 and abs(self.j_lap) < 1e-9 * scale

    def separatrix_level(self, phi0: float = 0.0) -> float:
        """Smallest H of a rotation through one lap from phi0: the highest saddle's level."""
        lap = np.linspace(phi0, phi0 + TWO_PI, self.grid.size)
        return float(np.max(self.j(lap)))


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
        Largest |phi'(time integration) - phi'(exact)| at the time samples [rad/s].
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
        """phi'*(phi) [rad/s], any phi."""
        phi = np.asarray(phi, dtype=float)
        return self._phidot_spline(np.mod(phi - self.phi0, TWO_PI))

    def dphidot(self, phi: ArrayLike) -> Array:
        """d phi'*/d phi [1/s], from the zero dynamics (exact, no spline derivative)."""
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
        """Eq. 4.4 (corrected): I0 = phi'^2 - phi'*(phi)^2 on the level of this orbit
        [rad^2/s^2]; zero on the orbit, conserved by the zero dynamics only through H."""
        phi = np.asarray(phi, dtype=float)
        return np.asarray(phidot, float) ** 2 - self.zero.velocity_squared(phi, self.level)

    def phi_of_time(self, t: ArrayLike) -> Array:
        """phi*(t) with phi*(0) = phi0 [rad], any t."""
        t = np.asarray(t, dtype=float)
        laps = np.floor(t / self.period)
        return self.phi0 + TWO_PI * laps + self._time_spline(t - laps * self.period)

    def describe(self) -> dict[str, Any]:
        return {**self.vhc.describe(), "phi0": self.phi0, "phidot0": self.phidot0}


def plan_orbit(
    reduced: ReducedDynamics, phi0: float, phidot0: float, *, n_grid: int = 4096
) -> PeriodicOrbit:
    """The periodic orbit of the second kind through (phi0, phidot0).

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
    zero = ZeroDynamics(reduced, n_grid=n_grid)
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

    # Independent check: integrate alpha phi'' + beta phi'^2 + gamma = 0 in time.
    def rhs(t: float, x: Array) -> Array:
        a, b, g = reduced.coefficients(np.array([x[0]]))
        return np.array([x[1], float(-(b[0] * x[1] ** 2 + g[0]) / a[0])])

    def lap_done(t: float, x: Array) -> float:
        return x[0] - phi0 - TWO_PI

    lap_done.terminal = True  # type: ignore[attr-defined]
    sol = solve_ivp(
        rhs,
        (0.0, 10 * period),
        [phi0, phidot0],
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
        events=lap_done,
        dense_output=True,
    )
    if not sol.t_events[0].size:
        raise FeasibilityError("time integration of the zero dynamics did not complete a lap")
    period_ti = float(sol.t_events[0][0])
    t_check = np.linspace(0.0, period_ti, 400)
    phi_t, phidot_t = sol.sol(t_check)
    phidot_mismatch = float(np.max(np.abs(phidot_t - phidot_spline(phi_t - phi0))))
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


def invariance_torque(model: GeneralizedModel, orbit: PeriodicOrbit, phi: ArrayLike) -> Array:
    """Torque that keeps the VHC invariant on the orbit (eq. 3.8, from the first row) [N m]."""
    phi = np.asarray(phi, dtype=float)
    x = orbit.state(phi)
    _, d1, d2 = orbit.vhc.evaluate(phi)
    v = x[..., 3]
    phidd = orbit.phiddot(phi)
    qdd = np.stack([d2 * v * v + d1 * phidd, phidd], axis=-1)
    geo = model.geometry.evaluate(phi)
    M = model.mass_matrix(phi, geo)
    first = np.einsum("...j,...j->...", M[..., 0, :], qdd)
    bias = model.coriolis(phi, x[..., 2], v, geo) + model.gravity(x[..., 0], phi, geo)
    return first + bias[..., 0]


def orbit_feasibility(orbit: PeriodicOrbit, *, n: int = 2001) -> dict[str, Any]:
    """Contact forces and torque along the orbit (constrained model, invariance torque).

    Returns
    -------
    dict with arrays ``phi``, ``Fn``, ``Fs``, ``u`` (shape (n,)) and the scalars ``Fn_min_N``,
    ``friction_ratio_max`` (max |F_s|/F_n; inf where F_n <= 0), ``u_peak_Nm``.
    """
    params = orbit.reduced.params
    geometry = orbit.reduced.geometry
    phi = np.linspace(orbit.phi0, orbit.phi0 + TWO_PI, n)
    u = invariance_torque(GeneralizedModel(params, geometry), orbit, phi)
    Fn, Fs = contact_forces(ExcessiveModel(params, geometry), orbit.state(phi), u)
    ratio = np.where(Fn > 0, np.abs(Fs) / np.where(Fn > 0, Fn, 1.0), np.inf)
    return {
        "phi": phi,
        "Fn": Fn,
        "Fs": Fs,
        "u": u,
        "Fn_min_N": float(np.min(Fn)),
        "friction_ratio_max": float(np.max(ratio)),
        "u_peak_Nm": float(np.max(np.abs(u))),
    }
