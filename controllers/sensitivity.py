"""How much a constant error in the measured ball angle costs the closed loop (linear analysis).

A camera whose phi reads ``b`` too high makes the controller act on ``(theta, phi + b, ...)``.
Along the orbit the torque changes by ``b du/dphi`` (the controller's own law, differentiated by
a finite difference), which drives the transverse linearisation as ``K1 B du/dphi``:
``dx/dt = (A + B K) x + K1 B (du/dphi) b``, with ``y'' = P1 + K1 u`` and the gains K per unit of
v = y''. Its periodic solution (from the monodromy: ``x(0) = (I - Phi)^-1 x_p``) gives the
transverse norm per unit of bias, ``max_t |x(t)| / b``: the number ``camera budget`` compares with
MuJoCo runs with a biased camera.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from butterfly_mj.planning.orbit import PeriodicOrbit
from controllers.lqr import TransverseLQR
from controllers.transverse import TransverseModel

__all__ = ["bias_sensitivity"]


def bias_sensitivity(orbit: PeriodicOrbit, controller: TransverseLQR, *, n: int = 2000,
                     eps: float = 1e-6) -> dict[str, Any]:  # fmt: skip
    """The periodic response of the transverse coordinates to a constant phi bias.

    Returns
    -------
    dict
        ``per_mrad``: largest |x_perp| over the period per mrad of bias; ``x_perp_max_per_rad``:
        the largest of each coordinate (y, y', z) per rad; ``torque_per_mrad``: the largest
        torque change [N m per mrad].
    """
    tm = TransverseModel(orbit)
    t, A, B = tm.linearization_in_time(n)
    phi = orbit.phi_of_time(t)
    states = orbit.state(phi)
    K = controller.gains_at(phi)
    K1, _ = tm.feedback_terms(states)
    shifted = states.copy()
    shifted[:, 1] += eps
    du = (np.asarray(controller(shifted)) - np.asarray(controller(states))) / eps
    closed = A + B[:, :, None] * K[:, None, :]
    drive = K1[:, None] * B * du[:, None]
    T = orbit.period
    tt = np.append(t, T)
    a_of = CubicSpline(tt, np.concatenate([closed, closed[:1]]), bc_type="periodic")
    d_of = CubicSpline(tt, np.concatenate([drive, drive[:1]]), bc_type="periodic")

    def rhs(s: float, y: np.ndarray) -> np.ndarray:
        a = a_of(s)
        x, phi_m = y[:3], y[3:].reshape(3, 3)
        return np.concatenate([a @ x + d_of(s), (a @ phi_m).ravel()])

    tol = dict(rtol=1e-10, atol=1e-12)
    first = solve_ivp(rhs, (0.0, T), np.concatenate([np.zeros(3), np.eye(3).ravel()]), **tol)
    monodromy, particular = first.y[3:, -1].reshape(3, 3), first.y[:3, -1]
    x0 = np.linalg.solve(np.eye(3) - monodromy, particular)
    periodic = solve_ivp(lambda s, x: a_of(s) @ x + d_of(s), (0.0, T), x0, dense_output=True,
                         **tol)  # fmt: skip
    x = periodic.sol(np.linspace(0.0, T, 2000)).T
    return {
        "per_mrad": float(np.max(np.linalg.norm(x, axis=1))) * 1e-3,
        "x_perp_max_per_rad": np.max(np.abs(x), axis=0).tolist(),
        "torque_per_mrad": float(np.max(np.abs(du))) * 1e-3,
        "periodic_closure": float(np.linalg.norm(periodic.y[:, -1] - x0)),
    }
