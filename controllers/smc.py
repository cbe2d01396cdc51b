"""Sliding-mode orbital stabilisation on a surface spanned by a stable Floquet subspace.

After the partial feedback linearisation y'' = v the transverse dynamics along the orbit are the
periodic linear system x' = A(t) x + B(t) v, x = (y, y', z) (:mod:`controllers.transverse`). With
any stabilising periodic feedback v = K x (here the transverse LQR's gains) the closed loop
A_cl = A + B K has three Floquet multipliers inside the unit circle. Take the fastest real one,
mu_f = exp(lambda_f T), and its left eigenvector w of the monodromy; then

    sigma(t)' = w' Phi(t)^-1 exp(lambda_f t)

is T-periodic, and along the closed loop s = sigma' x obeys s' = lambda_f s: the plane s = 0 is
invariant and spanned by the two slower Floquet modes, the closed loop's stable Floquet subspace
without its fastest direction (Surov & Freidovich, arXiv 2512.04249, take the sliding surface in
such a subspace). Since s' = lambda_f s + sigma'B (v - K x) for every v, the law

    v = K x - (lambda_f s + r(s)) / (sigma' B)

gives s' = -r(s), whatever the state: the reaching law ``r`` drives the state onto the surface
and the surface's own dynamics (those of the two slow modes, computed in
:func:`sliding_surface` as the monodromy of the flow restricted to the plane, not assumed) take it
to the orbit. Two reaching laws:

* ``smc`` (boundary layer): r(s) = k sat(s / epsilon), a switching law outside the layer
  |s| < epsilon and a linear one of rate k / epsilon inside, so it does not chatter;
* ``smc-twisting`` (super-twisting): r(s) = k1 |s|^(1/2) sgn(s) - w, w' = -k2 sgn(s), a
  continuous torque with a finite-time reaching; sgn is smoothed over |s| < 1e-4 (the digital loop
  would otherwise chatter at the control rate). It has memory (w), one value per simulation: the
  runners reset it per episode (:meth:`SlidingModeController.fresh`) and pass the rows of a
  batch.

sigma is computed in the ball angle (d/dphi = (d/dt) / phi'*), forward over three laps from the
eigenvector: the adjoint flow normalised by exp(lambda_f t) contracts every other direction by
exp((lambda_f - lambda_i) T) per lap, so the eigenvector's rounding dies out (power iteration).

Example
-------
>>> from butterfly_mj.model.params import RobotParams
>>> from butterfly_mj.planning.presets import orbit_from_preset
>>> from controllers import EPISODE_Q, stabilize
>>> lqr = stabilize(orbit_from_preset(RobotParams(), "designed"), Q=EPISODE_Q).controller
>>> smc = sliding_mode(lqr, "smc")
>>> bool(max(abs(smc.surface.surface_multipliers)) < 1.0)
True
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from butterfly_mj.errors import UserInputError
from butterfly_mj.fields import check, setting
from butterfly_mj.model.table import PeriodicTable
from controllers.lqr import TransverseLQR
from controllers.memory import PeriodMemory
from controllers.transverse import TransverseModel

__all__ = ["VARIANTS", "SlidingSurface", "SlidingModeController", "sliding_surface",
           "sliding_mode"]  # fmt: skip

Array = NDArray[np.float64]
TWO_PI = 2.0 * np.pi

#: The two sliding-mode laws by name (``--controller``, :mod:`controllers.orbital`).
VARIANTS = ("smc", "smc-twisting")

#: The half-width over which the super-twisting law's sgn(s) is smoothed, s / (|s| + delta).
SIGN_SMOOTHING = 1e-4


@dataclasses.dataclass(frozen=True)
class SlidingSurface:
    """The surface sigma(phi)' x = 0 along one lap.

    Attributes
    ----------
    phi : ndarray, shape (n,)
        Ball angles over one lap from phi0 [rad].
    sigma : ndarray, shape (n, 3)
        The surface's normal (mean norm 1, sigma' B > 0).
    sigma_B : ndarray, shape (n,)
        sigma' B: the input's reach onto s (never near 0: checked).
    exponent : float
        lambda_f, the rate of s under the feedback K [1/s].
    closed_loop_multipliers : ndarray, shape (3,), complex
        Of A + B K over one period.
    surface_multipliers : ndarray, shape (2,), complex
        Of the flow restricted to the surface, computed from the restricted monodromy.
    invariance_error : float
        |sigma(T)' Phi(T) E| / |Phi(T) E| for a basis E of the surface at phi0 (0 exactly).
    periodicity_error : float
        |sigma after a lap - sigma before| (relative).
    """

    phi: Array
    sigma: Array
    sigma_B: Array
    exponent: float
    closed_loop_multipliers: NDArray[np.complex128]
    surface_multipliers: NDArray[np.complex128]
    invariance_error: float
    periodicity_error: float

    def describe(self) -> dict[str, Any]:
        def pairs(z: Array) -> list[list[float]]:
            return [[float(v.real), float(v.imag)] for v in z]

        return {
            "exponent_per_s": self.exponent,
            "closed_loop_multipliers": pairs(self.closed_loop_multipliers),
            "surface_multipliers": pairs(self.surface_multipliers),
            "surface_multipliers_abs_max": float(np.abs(self.surface_multipliers).max()),
            "sigma_B_min": float(self.sigma_B.min()),
            "invariance_error": self.invariance_error,
            "periodicity_error": self.periodicity_error,
        }


def _closed_loop(law: TransverseLQR, n: int = 8192) -> tuple[Any, TransverseModel]:
    """A_cl(phi) / phi'*(phi), the closed loop's matrix per unit of ball angle, as a periodic
    cubic spline over one lap (the integrations call it thousands of times)."""
    model = TransverseModel(law.orbit)
    phi = law.orbit.phi0 + np.linspace(0.0, TWO_PI, n + 1)
    A, B = model.linearization(phi)
    closed = (A + B[:, :, None] * law.gains_at(phi)[:, None, :]) / law.orbit.phidot(phi)[
        :, None, None
    ]
    closed[-1] = closed[0]
    return CubicSpline(phi, closed, bc_type="periodic"), model


def _flow(rhs, y0: Array, phi0: float, laps: int, dense: bool = False):
    sol = solve_ivp(rhs, (phi0, phi0 + laps * TWO_PI), y0, method="DOP853", rtol=1e-11,
                    atol=1e-30, dense_output=dense)  # fmt: skip
    if not sol.success:
        raise RuntimeError(f"sliding surface: integration failed: {sol.message}")
    return sol


def sliding_surface(law: TransverseLQR, n: int = 4096) -> SlidingSurface:
    """The surface of the module docstring for the feedback of ``law`` (its gains K(phi)).

    Raises
    ------
    UserInputError
        If the closed loop has no real positive multiplier, or sigma' B changes sign along the
        orbit (the input cannot move s where it vanishes).
    """
    orbit = law.orbit
    matrix, model = _closed_loop(law)
    phi0, period = orbit.phi0, orbit.period

    def state_flow(phi: float, y: Array) -> Array:
        return (matrix(phi) @ y.reshape(3, -1)).ravel()

    monodromy = _flow(state_flow, np.eye(3).ravel(), phi0, 1).y[:, -1].reshape(3, 3)
    mult, left = np.linalg.eig(monodromy.T)
    real = [i for i in range(3) if abs(mult[i].imag) < 1e-12 * abs(mult[i]) and mult[i].real > 0]
    if not real:
        raise UserInputError("sliding surface: the closed loop has no real positive multiplier")
    fast = min(real, key=lambda i: abs(mult[i]))
    exponent = math.log(mult[fast].real) / period
    w = np.real(left[:, fast])

    def adjoint(phi: float, s: Array) -> Array:
        # d sigma / d phi = (lambda_f sigma - A_cl' sigma) / phi'*
        return exponent * s / orbit.phidot(np.array(phi)) - matrix(phi).T @ s

    sol = _flow(adjoint, w / np.linalg.norm(w), phi0, 3, dense=True)
    grid = phi0 + np.linspace(0.0, TWO_PI, n + 1)
    sigma = sol.sol(grid + 2 * TWO_PI).T
    previous = sol.sol(grid + TWO_PI).T
    periodicity = float(np.abs(sigma - previous).max() / np.abs(sigma).max())
    _, B = model.linearization(grid)
    sigma_B = np.einsum("ni,ni->n", sigma, B)
    if np.sign(sigma_B).min() != np.sign(sigma_B).max():
        raise UserInputError("sliding surface: sigma' B changes sign along the orbit")
    sigma = sigma * np.sign(sigma_B[0]) / np.linalg.norm(sigma, axis=1).mean()
    sigma_B = np.einsum("ni,ni->n", sigma, B)
    # The surface's own multipliers: the flow from a basis of the plane s = 0 at phi0.
    basis = np.linalg.svd(sigma[:1])[2][1:].T  # (3, 2), orthonormal, sigma(phi0)' basis = 0
    after = _flow(state_flow, basis.ravel(), phi0, 1).y[:, -1].reshape(3, 2)
    invariance = float(np.linalg.norm(sigma[-1] @ after) / np.linalg.norm(after))
    restricted = np.linalg.lstsq(basis, after, rcond=None)[0]  # after = basis @ restricted
    return SlidingSurface(
        phi=grid[:-1],
        sigma=sigma[:-1],
        sigma_B=sigma_B[:-1],
        exponent=exponent,
        closed_loop_multipliers=mult,
        surface_multipliers=np.linalg.eigvals(restricted),
        invariance_error=invariance,
        periodicity_error=periodicity,
    )


@dataclasses.dataclass
class SlidingModeController(PeriodMemory, TransverseLQR):
    """The transverse LQR's partial feedback linearisation with the sliding-mode transverse law
    (module docstring); the :class:`~butterfly_mj.control.Controller` members of the LQR.

    Parameters
    ----------
    orbit, phi_gain, gains, torque_limit, source, hold_period
        As :class:`~controllers.lqr.TransverseLQR` (the gains the law is built on).
    surface : SlidingSurface
    variant : {"smc", "smc-twisting"}
    rate : float
        ``smc``: the rate k / epsilon inside the boundary layer [1/s].
    layer : float
        ``smc``: the layer's half-width epsilon (units of s).
    k1, k2 : float
        ``smc-twisting``: the gains [s^(1/2)/s, 1/s^2 in units of s].
    """

    surface: SlidingSurface | None = None
    variant: str = setting("smc", "reaching law", choices=VARIANTS, flag="variant")
    rate: float = setting(20.0, "boundary-layer rate [1/s]", lo=0, open_lo=True, flag="rate")
    layer: float = setting(0.01, "boundary-layer half-width", lo=0, open_lo=True, flag="layer")
    k1: float = setting(2.0, "super-twisting k1", lo=0, open_lo=True, flag="k1")
    k2: float = setting(2.0, "super-twisting k2", lo=0, open_lo=True, flag="k2")

    def __post_init__(self) -> None:
        check(self)
        super().__post_init__()
        surface = self.surface
        orbit = self.orbit
        grid = orbit.phi0 + np.linspace(0.0, TWO_PI, surface.phi.size + 1)
        base = self._table(grid)
        sigma = np.vstack([surface.sigma, surface.sigma[:1]])
        inv_g = 1.0 / np.append(surface.sigma_B, surface.sigma_B[0])
        self._table = PeriodicTable(orbit.phi0, TWO_PI, np.column_stack([base, sigma, inv_g]))
        self._lambda = surface.exponent
        self._k = self.rate * self.layer
        self._reset_memory()  # the super-twisting integral w, read as self._now

    # the sliding-mode term of the law (TransverseLQR._law adds it to v)
    _reaches = True

    def _reaching(self, row: Any, y: Any, dy: Any, z: Any, xp) -> Any:
        s = row[18] * y + row[19] * dy + row[20] * z
        if self.variant == "smc":
            r = self._k * xp.clip(s / self.layer, -1.0, 1.0)
        else:
            r = self.k1 * xp.sqrt(abs(s)) * s / (abs(s) + SIGN_SMOOTHING) - self._now
        return -(self._lambda * s + r) * row[21]

    def sliding_variable(self, states: ArrayLike) -> Array:
        """s = sigma(phi)' x_perp of states (..., 4)."""
        x = np.asarray(states, dtype=float)
        table = self._table(x[..., 1])
        x_perp = self._transverse(x, np.moveaxis(table, -1, 0))
        return np.einsum("...i,...i->...", table[..., 18:21], x_perp)

    # ------------------------------------------------------------------ super-twisting memory
    @property
    def stateful(self) -> bool:
        """Whether the law has memory (super-twisting's w)."""
        return self.variant == "smc-twisting"

    def _after(self, memory: Array, states: Array) -> Array:
        """w after one control period: w - k2 sgn(s) h."""
        s = self.sliding_variable(states)
        return memory - self.k2 * (self.hold_period or 1e-3) * s / (np.abs(s) + SIGN_SMOOTHING)

    def describe(self) -> dict[str, Any]:
        gains = {"rate_per_s": self.rate, "layer": self.layer} if self.variant == "smc" else {
            "k1": self.k1, "k2": self.k2, "sign_smoothing": SIGN_SMOOTHING}  # fmt: skip
        return {**super().describe(), "type": "SlidingModeController", "variant": self.variant,
                "reaching": gains, "surface": self.surface.describe()}  # fmt: skip


def sliding_mode(law: TransverseLQR, variant: str = "smc", **gains: float) -> SlidingModeController:
    """The sliding-mode controller ``variant`` (:data:`VARIANTS`) on the surface of ``law``'s
    feedback (``gains``: ``rate``, ``layer``, ``k1``, ``k2`` of :class:`SlidingModeController`).
    """
    source = {**law.source, "controller": variant,
              "surface": "the LQR closed loop's slow Floquet subspace"}  # fmt: skip
    return SlidingModeController(
        law.orbit, law.phi_gain, law.gains, law.torque_limit, source, law.hold_period,
        surface=sliding_surface(law), variant=variant, **gains,
    )  # fmt: skip
