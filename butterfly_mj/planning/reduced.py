"""Reduced (zero) dynamics on a virtual holonomic constraint theta = Theta(phi) (report ch. 3).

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
    ``Psi = int_0^phi 2 beta/alpha`` and ``J = int_0^phi exp(Psi) 2 gamma/alpha``. Equilibria are
    the zeros of gamma; ``w = gamma'/alpha > 0`` is a center, ``w < 0`` a saddle (erratum 5). A
    rotation (orbit of the second kind) needs H above every saddle's level.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline
from scipy.optimize import brentq

from butterfly_mj.errors import UserInputError
from butterfly_mj.model.geometry import RimGeometry
from butterfly_mj.model.params import RobotParams
from butterfly_mj.model.quadrature import cumulative_integral
from butterfly_mj.planning.vhc import VHC

__all__ = ["FeasibilityError", "ReducedDynamics", "ZeroDynamics"]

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
            root = brentq(lambda x: float(f(np.array([x]))[0]), a, b, xtol=1e-14)
            roots.append(float(root))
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
