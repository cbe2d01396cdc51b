"""Balancing the ball at an unstable equilibrium: a sampled-data LQR on the analytic linearisation.

The equilibria and their linearisation are :mod:`butterfly_mj.model.equilibria`'s. The law holds
the torque over each control period h, so the gains are those of the zero-order-hold discretisation
(``scipy.signal.cont2discrete``, then ``scipy.linalg.solve_discrete_are``):

    u_k = u_eq - K (x_k - x_eq)

The region of attraction is estimated on the nonlinear analytic model: the largest level c of the
closed loop's quadratic Lyapunov function V = dx' P dx (P of the discrete Riccati equation) on
which, at every sampled state of the shell c/4 <= V <= c, one held period decreases V, the torque
stays within the limit and the ball stays on the rim (F_n > 0). It is a sampled estimate (a few
thousand states), not a certificate.

Example
-------
>>> from butterfly_mj.model.params import RobotParams
>>> law = design_balance(RobotParams(), "waist")
>>> bool(abs(law.closed_loop_multipliers()).max() < 1.0)
True
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import solve_discrete_are
from scipy.signal import cont2discrete

from butterfly_mj.errors import UserInputError
from butterfly_mj.model.dynamics import GeneralizedModel
from butterfly_mj.model.equilibria import Equilibrium, equilibrium, linearize
from butterfly_mj.model.params import RobotParams
from butterfly_mj.model.sampled_sim import simulate_sampled

__all__ = ["BALANCE_Q", "BALANCE_R", "BalanceLQR", "design_balance", "VELOCITY_TIME_S"]

Array = NDArray[np.float64]

#: Default weights: the angles [1/rad^2] over the rates [s^2/rad^2], and the torque [1/(N m)^2].
BALANCE_Q = (10.0, 100.0, 0.1, 0.1)
BALANCE_R = 1.0e4

#: The time [s] that turns the rate error into the third deviation coordinate (see
#: :meth:`BalanceLQR.transverse`).
VELOCITY_TIME_S = 0.1


@dataclasses.dataclass
class BalanceLQR:
    """u = u_eq - K (x - x_eq), held over each control period (see the module docstring).

    Attributes
    ----------
    equilibrium : Equilibrium
    gain : ndarray, shape (4,)
        K [N m / rad, N m s / rad].
    A, B : ndarray, shapes (4, 4) and (4,)
        The continuous linearisation it was designed on.
    P : ndarray, shape (4, 4)
        The discrete Riccati solution (the Lyapunov function's matrix).
    hold_period : float
        The control period the gains are for [s].
    torque_limit : float or None
        Saturation [N m].
    source : dict
        Weights and method, for logs.
    orbit : None
        A balancing law stabilises no orbit (the runners' :class:`~butterfly_mj.control.
        Controller` member).
    params : RobotParams
        The robot the gains were designed on.
    """

    equilibrium: Equilibrium
    gain: Array
    A: Array
    B: Array
    P: Array
    hold_period: float
    torque_limit: float | None = None
    source: dict[str, Any] = dataclasses.field(default_factory=dict)
    orbit: None = None
    params: RobotParams | None = None

    def __post_init__(self) -> None:
        self._x_eq = self.equilibrium.state.tolist()
        self._k = self.gain.tolist()
        self._u_eq = self.equilibrium.torque

    def closed_loop_multipliers(self) -> NDArray[np.complex128]:
        """Eigenvalues of the sampled closed loop A_d - B_d K, shape (4,)."""
        A_d, B_d = discretize(self.A, self.B, self.hold_period)
        return np.linalg.eigvals(A_d - np.outer(B_d, self.gain))

    def torque_from_floats(self, theta: float, phi: float, dtheta: float, dphi: float) -> float:
        """The torque of one state [N m] (the runners' per-period fast path)."""
        e, k = self._x_eq, self._k
        u = self._u_eq - (k[0] * (theta - e[0]) + k[1] * (phi - e[1]) + k[2] * dtheta
                          + k[3] * dphi)  # fmt: skip
        if self.torque_limit is not None:
            u = min(max(u, -self.torque_limit), self.torque_limit)
        return u

    def __call__(self, state: ArrayLike) -> float | Array:
        """Torque [N m] of one state (4,) (a float) or of states (n, 4) (an (n,) array)."""
        x = np.asarray(state, dtype=float)
        if x.shape == (4,):
            return self.torque_from_floats(*x.tolist())
        u = self._u_eq - (x - self.equilibrium.state) @ self.gain
        if self.torque_limit is not None:
            u = np.clip(u, -self.torque_limit, self.torque_limit)
        return u

    def transverse(self, states: ArrayLike) -> Array:
        """The deviation (theta - theta_eq, phi - phi_eq, T ``|(theta', phi')|``), shape (n, 3),
        T = :data:`VELOCITY_TIME_S`: the three coordinates that vanish only at the equilibrium,
        so the runners' transverse-norm verdicts (attracted, converged) judge balancing too."""
        x = np.atleast_2d(np.asarray(states, dtype=float))
        e = self.equilibrium
        rate = VELOCITY_TIME_S * np.hypot(x[..., 2], x[..., 3])
        return np.stack([x[..., 0] - e.theta, x[..., 1] - e.phi, rate], axis=-1)

    def torque_and_transverse(self, states: ArrayLike) -> tuple[Array, Array]:
        x = np.atleast_2d(np.asarray(states, dtype=float))
        return np.atleast_1d(self(x)), self.transverse(x)

    def lyapunov(self, states: ArrayLike) -> Array:
        """V = dx' P dx of states (..., 4)."""
        dx = np.asarray(states, dtype=float) - self.equilibrium.state
        return np.einsum("...i,ij,...j->...", dx, self.P, dx)

    def describe(self) -> dict[str, Any]:
        return {
            "type": "BalanceLQR",
            "equilibrium": self.equilibrium.describe(),
            "gain": self.gain.tolist(),
            "hold_period_s": self.hold_period,
            "torque_limit_Nm": self.torque_limit,
            "closed_loop_multipliers_abs": np.abs(self.closed_loop_multipliers()).tolist(),
            "gains_source": self.source,
        }

    # ------------------------------------------------------------------ region of attraction
    def region_of_attraction(
        self, params: RobotParams | None = None, *, samples: int = 4000, seed: int = 0
    ) -> dict[str, Any]:
        """The sampled Lyapunov estimate of the region of attraction (module docstring).

        Parameters
        ----------
        params : RobotParams, optional
            The plant (default: the one the gains were designed on).
        samples : int
            States per level tried.
        seed : int

        Returns
        -------
        dict
            ``level`` (c), ``max_phi_rad`` and ``max_theta_rad`` (the largest ``|dphi|`` and
            ``|dtheta|`` on the level set), ``phi_alone_rad`` and ``theta_alone_rad`` (the largest
            offset of that angle alone, the others at the equilibrium), ``samples``,
            ``levels_tried``.
        """
        params = params or self.params
        model = GeneralizedModel(params)
        rng = np.random.default_rng(seed)
        directions = rng.standard_normal((samples, 4))
        L = np.linalg.cholesky(np.linalg.inv(self.P))  # V(L w) = |w|^2
        unit = directions / np.linalg.norm(directions, axis=1, keepdims=True)
        shells = np.sqrt(rng.uniform(0.25, 1.0, samples))[:, None]
        tried = 0

        def holds(level: float) -> bool:
            nonlocal tried
            tried += 1
            x = self.equilibrium.state + math.sqrt(level) * (shells * unit) @ L.T
            # one held period of the nonlinear loop (classical RK4, 4 substeps); a state whose
            # F_n is negative at the start is stopped there
            run = simulate_sampled(model, self, x, self.hold_period, substeps=4,
                                   control_period=self.hold_period)  # fmt: skip
            if run.lost_contact.any():
                return False
            return bool(np.all(self.lyapunov(run.states[:, 1]) < self.lyapunov(x)))

        lo, hi = 0.0, 1.0
        while holds(hi) and hi < 1e6:
            lo, hi = hi, hi * 4.0
        for _ in range(30):
            mid = 0.5 * (lo + hi) if lo > 0 else hi * 0.25
            if lo == 0.0 and mid < 1e-12:
                break
            if holds(mid):
                lo = mid
            else:
                hi = mid
            if lo > 0 and hi / lo < 1.02:
                break
        half_widths = np.sqrt(lo * np.diag(np.linalg.inv(self.P)))
        return {
            "level": lo,
            "max_theta_rad": float(half_widths[0]),
            "max_phi_rad": float(half_widths[1]),
            "theta_alone_rad": float(np.sqrt(lo / self.P[0, 0])),
            "phi_alone_rad": float(np.sqrt(lo / self.P[1, 1])),
            "samples": samples,
            "levels_tried": tried,
        }


def discretize(A: Array, B: Array, h: float) -> tuple[Array, Array]:
    """The zero-order-hold discretisation (A_d (4, 4), B_d (4,)) over ``h`` [s]."""
    A_d, B_d, *_ = cont2discrete((A, B[:, None], np.eye(4), np.zeros((4, 1))), h, "zoh")
    return A_d, B_d[:, 0]


def design_balance(
    params: RobotParams,
    where: str | float = "waist",
    *,
    Q: ArrayLike = BALANCE_Q,
    R: float = BALANCE_R,
    control_rate: float = 1000.0,
    torque_limit: float | None = None,
) -> BalanceLQR:
    """The balancing LQR at the equilibrium ``where`` (a name of
    :data:`~butterfly_mj.model.equilibria.NAMED_EQUILIBRIA` or a ball angle [rad]).

    Parameters
    ----------
    params : RobotParams
        The robot (its equilibria and linearisation).
    where : str or float
        The equilibrium: a name (``waist``, ``lobe``, ...) or the ball angle phi [rad].
    Q : array_like, shape (4,)
        Diagonal state weight (theta, phi, theta', phi').
    R : float
        Torque weight.
    control_rate : float
        Control periods per second [Hz]; the gains hold the torque 1 / control_rate.
    torque_limit : float, optional
        Saturation of the plate torque [N m].

    Returns
    -------
    BalanceLQR
        The law, its equilibrium, gains and Lyapunov matrix.

    Raises
    ------
    UserInputError
        For a non-positive weight or rate, or an unknown equilibrium.
    """
    q = np.asarray(Q, dtype=float)
    if q.shape != (4,) or not np.all(np.isfinite(q)) or np.any(q < 0) or not q.any():
        raise UserInputError(f"Q: expected 4 non-negative weights, not all zero, got {Q!r}")
    if not (math.isfinite(R) and R > 0):
        raise UserInputError(f"R: the torque weight must be positive, got {R!r}")
    if not (math.isfinite(control_rate) and control_rate > 0):
        raise UserInputError(f"control_rate: must be positive, got {control_rate!r}")
    eq = equilibrium(params, where)
    A, B = linearize(params, eq.theta, eq.phi)
    h = 1.0 / control_rate
    A_d, B_d = discretize(A, B, h)
    P = solve_discrete_are(A_d, B_d[:, None], np.diag(q), np.array([[R]]))
    gain = (B_d @ P @ A_d) / (R + B_d @ P @ B_d)  # one input: the solve is a division
    source = {"method": "discrete LQR (zero-order hold)", "Q": q.tolist(), "R": R}
    return BalanceLQR(eq, gain, A, B, P, h, torque_limit, source, params=params)
