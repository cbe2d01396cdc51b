"""Simulators of the analytic models (``scipy.integrate.solve_ivp``).

Both take a plate-torque law ``torque(t, state) -> u`` with the generalized state
(theta, phi, theta', phi') and return a run object with the samples at ``t_eval``::

    >>> from butterfly_mj.model.params import RobotParams
    >>> from butterfly_mj.model.dynamics import GeneralizedModel
    >>> run = simulate_generalized(GeneralizedModel(RobotParams()), [0, 0.3, 0, 0], 0.1)
    >>> run.states.shape[1]
    4

The generalized simulator also integrates the work of the torque, ``int u theta' dt``, as an extra
state, so the energy balance E(t) - E(0) = work(t) can be checked to the integrator's tolerance.
The excessive simulator integrates the constrained model (eq. 2.21) with Baumgarte stabilisation
and records the multipliers (F_n, F_s) at every sample.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

from butterfly_mj.model.dynamics import ExcessiveModel, GeneralizedModel

__all__ = [
    "GeneralizedRun",
    "ExcessiveRun",
    "PlateMotion",
    "simulate_generalized",
    "simulate_excessive",
    "simulate_prescribed",
]

Array = NDArray[np.float64]
TorqueLaw = Callable[[float, Array], float]
#: Prescribed plate motion: t [s] (float or array) -> (theta, theta', theta'') [rad, rad/s, rad/s^2]
PlateMotion = Callable[[ArrayLike], tuple[Array, Array, Array]]


@dataclasses.dataclass
class GeneralizedRun:
    """Samples of a generalized-model run.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Times [s].
    states : ndarray, shape (n, 4)
        (theta, phi, theta', phi').
    work : ndarray, shape (n,)
        Work done by the plate torque since t = 0 [J].
    energy : ndarray, shape (n,)
        Total energy [J].
    """

    t: Array
    states: Array
    work: Array
    energy: Array


@dataclasses.dataclass
class ExcessiveRun:
    """Samples of an excessive-model run.

    Attributes
    ----------
    t : ndarray, shape (n,)
    q, dq : ndarray, shape (n, 4)
        (theta, s, w, psi) and rates.
    states : ndarray, shape (n, 4)
        The same motion in generalized coordinates.
    forces : ndarray, shape (n, k)
        Multipliers (F_n, F_s [, lock force]) [N].
    constraint_error : ndarray, shape (n, k)
        Position-level constraint violations [m or rad].
    energy : ndarray, shape (n,)
        Total energy [J].
    torque : ndarray, shape (n,)
        Plate torque [N m].
    lifted_off : bool
        The run ended where F_n crossed zero (``stop_at_lift_off``).
    """

    t: Array
    q: Array
    dq: Array
    states: Array
    forces: Array
    constraint_error: Array
    energy: Array
    torque: Array
    lifted_off: bool = False


def _time_grid(duration: float, t_eval: ArrayLike | None, sample_rate: float) -> Array:
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"duration: must be positive and finite, got {duration!r}")
    if t_eval is not None:
        return np.asarray(t_eval, dtype=float)
    n = max(2, int(round(duration * sample_rate)) + 1)
    return np.linspace(0.0, duration, n)


def simulate_generalized(
    model: GeneralizedModel,
    x0: ArrayLike,
    duration: float,
    *,
    torque: TorqueLaw | None = None,
    lock: str | None = None,
    method: str = "DOP853",
    rtol: float = 1e-11,
    atol: float = 1e-12,
    t_eval: ArrayLike | None = None,
    sample_rate: float = 1000.0,
) -> GeneralizedRun:
    """Integrate the generalized model from state ``x0`` for ``duration`` seconds.

    Parameters
    ----------
    model : GeneralizedModel
    x0 : array_like, shape (4,)
        Initial (theta, phi, theta', phi').
    duration : float
        [s].
    torque : callable, optional
        ``u(t, state)`` [N m]; zero when omitted.
    lock : {None, "theta", "phi"}
        Hold the plates or glue the ball (see :meth:`GeneralizedModel.accelerations`).
    method, rtol, atol
        Passed to ``solve_ivp``.
    t_eval : array_like, optional
        Sample times; default ``sample_rate`` samples per second.
    """
    x0 = np.asarray(x0, dtype=float)
    t_eval = _time_grid(duration, t_eval, sample_rate)

    def rhs(t: float, y: Array) -> Array:
        u = 0.0 if torque is None else float(torque(t, y[:4]))
        acc = model.accelerations(y[:4], u, lock=lock)
        power = 0.0 if lock == "theta" else u * y[2]
        return np.array([y[2], y[3], acc[0], acc[1], power])

    sol = solve_ivp(
        rhs,
        (0.0, float(t_eval[-1])),
        np.append(x0, 0.0),
        method=method,
        rtol=rtol,
        atol=atol,
        t_eval=t_eval,
    )
    if not sol.success:
        raise RuntimeError(f"simulate_generalized: integration failed: {sol.message}")
    states = sol.y[:4].T
    return GeneralizedRun(t=sol.t, states=states, work=sol.y[4], energy=model.energy(states))


def simulate_excessive(
    model: ExcessiveModel,
    x0: ArrayLike,
    duration: float,
    *,
    torque: TorqueLaw | None = None,
    lock: str | None = None,
    baumgarte: tuple[float, float] = (1.0, 100.0),
    method: str = "DOP853",
    rtol: float = 1e-11,
    atol: float = 1e-12,
    t_eval: ArrayLike | None = None,
    sample_rate: float = 1000.0,
    stop_at_lift_off: bool = False,
) -> ExcessiveRun:
    """Integrate the constrained excessive model from generalized state ``x0``.

    Parameters
    ----------
    model : ExcessiveModel
    x0 : array_like, shape (4,)
        Initial generalized state; the ball starts in contact (w = 0) and rolling.
    duration : float
        [s].
    torque : callable, optional
        ``u(t, state)`` with the generalized state [N m].
    lock : {None, "theta", "ball"}
        Extra constraint: hold the plates, or glue the ball to them.
    baumgarte : (zeta, omega)
        Constraint stabilisation: damping ratio [-] and frequency [rad/s].
    stop_at_lift_off : bool
        End the run where the normal-force multiplier F_n crosses zero: the model is bilateral,
        the real ball leaves the rim there (``ExcessiveRun.lifted_off`` tells).
    """
    q0, dq0 = model.from_generalized(np.asarray(x0, dtype=float))
    t_eval = _time_grid(duration, t_eval, sample_rate)
    W = model.constraint_matrix(lock)
    reference = W @ q0  # position-level value of each constraint row at the start
    reference[0] = 0.0  # contact: w = 0 exactly

    def torque_at(t: float, q: Array, dq: Array) -> float:
        if torque is None:
            return 0.0
        return float(torque(t, model.to_generalized(q, dq)))

    def rhs(t: float, y: Array) -> Array:
        q, dq = y[:4], y[4:]
        ddq, _ = model.solve(
            q,
            dq,
            torque_at(t, q, dq),
            lock=lock,
            constraint_error=W @ q - reference,
            baumgarte=baumgarte,
        )
        return np.concatenate([dq, ddq])

    def normal_force(t: float, y: Array) -> float:
        q, dq = y[:4], y[4:]
        _, lam = model.solve(q, dq, torque_at(t, q, dq), lock=lock,
                             constraint_error=W @ q - reference, baumgarte=baumgarte)  # fmt: skip
        return float(lam[0])

    normal_force.terminal, normal_force.direction = True, -1  # type: ignore[attr-defined]
    sol = solve_ivp(
        rhs,
        (0.0, float(t_eval[-1])),
        np.concatenate([q0, dq0]),
        method=method,
        rtol=rtol,
        atol=atol,
        t_eval=t_eval,
        events=normal_force if stop_at_lift_off else None,
    )
    if not sol.success:
        raise RuntimeError(f"simulate_excessive: integration failed: {sol.message}")
    q, dq = sol.y[:4].T, sol.y[4:].T
    u = np.array([torque_at(t, qi, dqi) for t, qi, dqi in zip(sol.t, q, dq, strict=True)])
    error = q @ W.T - reference
    _, lam = model.solve(q, dq, u, lock=lock, constraint_error=error, baumgarte=baumgarte)
    return ExcessiveRun(
        t=sol.t,
        q=q,
        dq=dq,
        states=model.to_generalized(q, dq),
        forces=lam,
        constraint_error=error,
        energy=model.energy(q, dq),
        torque=u,
        lifted_off=bool(stop_at_lift_off and sol.status == 1),
    )


def simulate_prescribed(
    model: GeneralizedModel,
    motion: PlateMotion,
    phi0: float,
    phidot0: float,
    t_eval: ArrayLike,
    *,
    rtol: float = 1e-10,
    atol: float = 1e-12,
) -> Array:
    """The ball under prescribed plate motion: integrate (phi, phi') with theta(t) given.

    Parameters
    ----------
    motion : callable
        ``motion(t) -> (theta, theta', theta'')``.
    phi0, phidot0 : float
        The ball's state at ``t_eval[0]`` [rad, rad/s].
    t_eval : array_like, shape (n,)
        Increasing sample times [s].

    Returns
    -------
    ndarray, shape (n, 4)
        Generalized states (theta, phi, theta', phi') at ``t_eval``.
    """
    t_eval = np.asarray(t_eval, dtype=float)

    def state(t: float, y: Array) -> Array:
        th, dth, _ = (float(np.asarray(v)) for v in motion(t))
        return np.array([th, y[0], dth, y[1]])

    def rhs(t: float, y: Array) -> Array:
        ddth = float(np.asarray(motion(t)[2]))
        return np.array([y[1], float(model.ball_acceleration(state(t, y), ddth))])

    sol = solve_ivp(
        rhs, (t_eval[0], t_eval[-1]), [phi0, phidot0], method="DOP853", rtol=rtol, atol=atol,
        t_eval=t_eval,
    )  # fmt: skip
    if not sol.success:
        raise RuntimeError(f"simulate_prescribed: integration failed: {sol.message}")
    th, dth, _ = motion(sol.t)
    return np.column_stack([th, sol.y[0], dth, sol.y[1]])
