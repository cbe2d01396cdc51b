"""MuJoCo's own linearisation of the robot at a state, in the generalized coordinates.

MuJoCo's ``mjd_transitionFD`` differentiates one physics step of the whole engine state
(the hinge, the ball's free joint: ``2 nv`` tangent coordinates) by finite differences, contacts
and their soft constraints included. :func:`mujoco_linearization` maps that step Jacobian to the
four generalized coordinates through the package's own state maps, differentiated at the same
state: ``ButterflyMujoco.set_state`` (generalized -> engine, E) and ``read_state``
(engine -> generalized, P). The reduced step ``P A_step E`` of MuJoCo's semi-implicit Euler step
``v+ = v + h a(q, v)``, ``q+ = q + h v+`` has velocity rows ``[h da/dq, I + h da/dv]``, so the
continuous Jacobians are read off exactly:

    da/dq = A_g[2:, :2] / h,   da/dv = (A_g[2:, 2:] - I) / h,   da/du = B_g[2:] / h

(valid at rest, where the velocity rows of E and P do not depend on the positions). The step's
own first-order error (about 3e-4 /s in the velocity columns at 0.25 ms, halving with the step)
is removed by Richardson extrapolation over the steps h and h/2: ``2 J(h/2) - J(h)``.

Measured at the named equilibria of both robots (waist, lobe), every entry agrees with the
analytic linearisation (:func:`butterfly_mj.model.equilibria.linearize`) within 0.01 % or 1e-6
absolute. Away from the rim's symmetry points (phi = 0.7 rad) the reduction does not converge
with the time step (the slow modes' images mix): it is used at the named equilibria only.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from butterfly_mj.model.params import RobotParams
from butterfly_mj.mujoco.runtime import ButterflyMujoco

__all__ = ["mujoco_linearization"]

Array = NDArray[np.float64]


def mujoco_linearization(
    params: RobotParams,
    state: ArrayLike,
    torque: float,
    *,
    timestep: float | None = None,
    eps: float = 1e-6,
) -> tuple[Array, Array]:
    """(A (4, 4), B (4,)) of the MuJoCo model at the generalized ``state`` under ``torque``,
    extrapolated from the time steps ``timestep`` and ``timestep / 2`` (module docstring).

    Parameters
    ----------
    params : RobotParams
    state : array_like, shape (4,)
        (theta, phi, theta', phi'), at rest (see the module docstring).
    torque : float
        The plate torque held [N m].
    timestep : float, optional
        MuJoCo's time step [s] (default: the model's).
    eps : float
        Finite-difference step of the maps and of ``mjd_transitionFD``.
    """
    sim = ButterflyMujoco.from_params(params, timestep=timestep)
    h = float(sim.model.opt.timestep)
    A_h, B_h = _step_linearization(sim, state, torque, eps)
    A_half, B_half = _step_linearization(
        ButterflyMujoco.from_params(params, timestep=0.5 * h), state, torque, eps
    )
    return 2.0 * A_half - A_h, 2.0 * B_half - B_h


def _step_linearization(
    sim: ButterflyMujoco, state: ArrayLike, torque: float, eps: float
) -> tuple[Array, Array]:
    """(A, B) of one time step of ``sim`` (first order in the step)."""
    m, d = sim.model, sim.data
    x0 = np.asarray(state, dtype=float)
    nv = m.nv
    sim.set_state(x0)
    q0, v0 = d.qpos.copy(), d.qvel.copy()
    turns, last_phi = sim._turns, sim._last_phi

    def generalized(dx: Array) -> Array:
        q = q0.copy()
        mujoco.mj_integratePos(m, q, dx[:nv], 1.0)
        d.qpos[:], d.qvel[:] = q, v0 + dx[nv:]
        sim._turns, sim._last_phi = turns, last_phi
        return np.array(sim.read_state())

    # P: engine tangent space -> generalized, central differences of read_state.
    P = np.zeros((4, 2 * nv))
    for j in range(2 * nv):
        dx = np.zeros(2 * nv)
        dx[j] = eps
        P[:, j] = (generalized(dx) - generalized(-dx)) / (2 * eps)
    sim.set_state(x0)
    d.ctrl[sim.actuator] = torque
    sim.update_contact_geometry()
    mujoco.mj_forward(m, d)
    n = 2 * nv + m.na
    A_step, B_step = np.zeros((n, n)), np.zeros((n, m.nu))
    mujoco.mjd_transitionFD(m, d, eps, True, A_step, B_step, None, None)
    h = float(m.opt.timestep)
    return _slow_dynamics(A_step[: 2 * nv, : 2 * nv], B_step[: 2 * nv, sim.actuator], P, h)


def _slow_dynamics(A_step: Array, B_step: Array, P: Array, h: float) -> tuple[Array, Array]:
    """The continuous (A, B) of the rolling motion: the step restricted to its slow invariant
    subspace seen by ``P`` (module docstring)."""
    values, right = np.linalg.eig(A_step)
    left = np.linalg.inv(right)  # rows: left eigenvectors, left @ right = I
    # The four modes the generalized coordinates see most, among the slow ones: the contact's
    # stiff modes decay within a few steps; modes P cannot see (the ball's spin about the axis
    # through its two contacts) have no image.
    seen = np.linalg.norm(P @ right, axis=0) / np.linalg.norm(right, axis=0)
    slow = np.abs(values - 1.0) < 0.05
    order = np.argsort(np.where(slow, -seen, np.inf))[:4]
    basis = P @ right[:, order]  # generalized image of the slow modes, (4, 4)
    A_d = np.real(basis @ np.diag(values[order]) @ np.linalg.inv(basis))
    B_d = np.real(basis @ (left[order] @ B_step))
    A = np.zeros((4, 4))
    A[0, 2] = A[1, 3] = 1.0
    A[2:, :2] = A_d[2:, :2] / h
    A[2:, 2:] = (A_d[2:, 2:] - np.eye(2)) / h
    return A, np.concatenate([[0.0, 0.0], B_d[2:] / h])
