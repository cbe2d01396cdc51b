"""The analytic sampled-data closed loop: many states at once, the torque held per control period.

A real controller (and a MuJoCo episode) computes the plate torque from the state at the start of
each control period and holds it (zero-order hold). :func:`simulate_sampled` integrates the
generalized model that way for an array of initial states together: the controller is called once
per period on all live states (``controller((n, 4)) -> (n,)``), and each period is integrated with
``substeps`` classical Runge-Kutta steps at the held torque (the right-hand side is smooth within
a period, so RK4 is accurate to O(h^5) per step; 1 kHz needs no substeps).

The model is bilateral (the ball cannot leave the rim), so the real robot's unilateral contact is
judged on the multiplier: the normal force F_n of the excessive model for the state and the held
torque. With ``unilateral=True`` a state whose F_n falls below zero is stopped there (the ball
would leave the rim) and recorded as ``lost_contact``.

Example
-------
>>> import numpy as np
>>> from butterfly_mj.model.params import RobotParams
>>> from butterfly_mj.model.dynamics import GeneralizedModel
>>> model = GeneralizedModel(RobotParams())
>>> run = simulate_sampled(model, lambda x: np.zeros(len(x)), [[0, 0.3, 0, 0], [np.pi, 0, 0, 0]],
...                        0.5)
>>> run.lost_contact.tolist()          # the ball under upside-down plates falls off at once
[False, True]
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from butterfly_mj.control import fresh, rows_of
from butterfly_mj.errors import UserInputError
from butterfly_mj.model.dynamics import ExcessiveModel, GeneralizedModel, contact_forces

__all__ = ["SampledRun", "simulate_sampled"]

Array = NDArray[np.float64]


@dataclasses.dataclass
class SampledRun:
    """Samples at the control instants of ``n`` runs (k samples, a run stops at lift-off).

    Attributes
    ----------
    t : (k,) times [s];  states : (n, k, 4);  torque, Fn : (n, k) [N m, N] (NaN after a stop);
    lost_contact : (n,) bool;  end_time_s : (n,) [s];  diverged : (n,) bool (non-finite state).
    """

    t: Array
    states: Array
    torque: Array
    Fn: Array
    lost_contact: NDArray[np.bool_]
    diverged: NDArray[np.bool_]
    end_time_s: Array


def _rhs(model: GeneralizedModel, x: Array, u: Array) -> Array:
    acc = model.accelerations(x, u)
    return np.concatenate([x[:, 2:], acc], axis=1)


def simulate_sampled(
    model: GeneralizedModel,
    controller: Callable[[Array], Array],
    x0: ArrayLike,
    duration: float,
    *,
    control_period: float = 1e-3,
    substeps: int = 1,
    unilateral: bool = True,
    torque_limit: float | None = None,
    integrator: str = "rk4",
    progress: Callable[[int], None] | None = None,
    forces: bool = True,
) -> SampledRun:
    """Integrate the sampled-data closed loop from the states ``x0`` (n, 4); see the module
    docstring. ``progress`` is called with the control periods done, every 1000.
    ``forces=False`` (only with ``unilateral=False``) skips the multipliers: ``Fn`` stays NaN
    (a linearisation needs the states alone, and the multipliers cost as much as the steps)."""
    x = np.atleast_2d(np.asarray(x0, dtype=float)).copy()
    if x.shape[1] != 4 or not np.all(np.isfinite(x)):
        raise UserInputError("x0: expected finite states of shape (n, 4)")
    if not (control_period > 0 and duration > 0 and substeps >= 1):
        raise UserInputError("duration, control_period > 0 and substeps >= 1 required")
    if unilateral and not forces:
        raise UserInputError("forces=False: the unilateral contact is judged on F_n")
    exc = ExcessiveModel(model.params, model.geometry)
    n = x.shape[0]
    k = int(round(duration / control_period))
    h = control_period / substeps
    states = np.full((n, k + 1, 4), np.nan)
    torque = np.full((n, k + 1), np.nan)
    Fn = np.full((n, k + 1), np.nan)
    lost = np.zeros(n, bool)
    diverged = np.zeros(n, bool)
    end = np.full(n, k * control_period)
    live = np.arange(n)
    controller = fresh(controller, n)
    for i in range(k + 1):
        xs = x[live]
        finite = np.all(np.isfinite(xs), axis=1)
        if not finite.all():
            diverged[live[~finite]] = True
            end[live[~finite]] = i * control_period
            live, xs = live[finite], xs[finite]
        if not live.size:
            break
        u = np.asarray(controller(xs, **rows_of(controller, live)), dtype=float).reshape(-1)
        if torque_limit is not None:
            u = np.clip(u, -torque_limit, torque_limit)
        fn = contact_forces(exc, xs, u)[0] if forces else np.nan
        states[live, i], torque[live, i], Fn[live, i] = xs, u, fn
        if unilateral and np.any(fn < 0):
            off = fn < 0
            lost[live[off]] = True
            end[live[off]] = i * control_period
            live, xs, u = live[~off], xs[~off], u[~off]
        if i == k or not live.size:
            break
        if progress is not None and i % 1000 == 999:
            progress(1000)
        for _ in range(substeps):
            if integrator == "euler":  # semi-implicit Euler, MuJoCo's scheme: v first, then q
                v_new = xs[:, 2:] + h * model.accelerations(xs, u)
                xs = np.concatenate([xs[:, :2] + h * v_new, v_new], axis=1)
                continue
            k1 = _rhs(model, xs, u)  # classical RK4 at the held torque
            k2 = _rhs(model, xs + 0.5 * h * k1, u)
            k3 = _rhs(model, xs + 0.5 * h * k2, u)
            k4 = _rhs(model, xs + h * k3, u)
            xs = xs + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        x[live] = xs
    t = np.arange(k + 1) * control_period
    return SampledRun(t, states, torque, Fn, lost, diverged, end)
