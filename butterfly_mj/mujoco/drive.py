"""Plates driven along a prescribed motion theta(t) in MuJoCo, through the plate motor.

The hinge starts on the prescribed angle and rate; before every physics step the motor applies
the computed torque: the analytic model's inverse dynamics for the ball's current state and the
prescribed acceleration plus a stiff, critically damped correction of the angle and rate errors
(:data:`TRACK_KP`, :data:`TRACK_KD`), so that the plates follow theta(t) to a few microradians
without the state being overwritten (overwriting it teleported the rim edge by nanometres a
step, and the ball, riding about 0.15 um deep, hopped). The ball is free: its motion under the
moving plates is MuJoCo's. This is what a log of
the real robot's plate angle is replayed with, and how the MuJoCo model is compared with the
analytic ball equation under the same plate motion
(:func:`butterfly_mj.model.analytic_sim.simulate_prescribed`).

Example
-------
>>> import numpy as np
>>> from butterfly_mj.model.params import RobotParams
>>> from butterfly_mj.mujoco.runtime import ButterflyMujoco
>>> sim = ButterflyMujoco.from_params(RobotParams())
>>> still = lambda t: (0.0 * np.asarray(t), 0.0 * np.asarray(t), 0.0 * np.asarray(t))
>>> run = run_driven(sim, still, [0.0, 0.1, 0.0, 0.0], 0.05)
>>> float(np.max(np.abs(run["theta_error"]))) < 1e-6   # the plates stay where they were put
True
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from butterfly_mj.errors import UserInputError
from butterfly_mj.model.analytic_sim import PlateMotion
from butterfly_mj.model.dynamics import GeneralizedModel
from butterfly_mj.mujoco.runtime import ButterflyMujoco

__all__ = ["run_driven", "TRACK_KP", "TRACK_KD"]

#: Tracking gains of the plate drive [1/s^2, 1/s]: a critically damped 200 rad/s loop on
#: theta - theta(t) (omega dt <= 0.2 at the coarsest step, 1 ms).
TRACK_KP, TRACK_KD = 200.0**2, 2 * 200.0

Array = NDArray[np.float64]


def run_driven(
    sim: ButterflyMujoco, motion: PlateMotion, x0: ArrayLike, duration: float, *, t0: float = 0.0
) -> dict[str, Array]:
    """Drive the plates along ``motion`` from the state ``x0`` at time ``t0`` for ``duration``.

    Returns
    -------
    dict of arrays, one row per physics step: ``t`` [s], ``state`` (n, 4) before the step,
    ``torque`` [N m], ``Fn`` (n,) MuJoCo's summed normal force, ``theta_error`` [rad] (the
    hinge after the step against theta(t + dt)), ``contacts``.
    """
    if not sim.has_hinge:
        raise UserInputError("model: the plates are locked in this model; nothing to drive")
    model = GeneralizedModel(sim.params, sim.geometry)
    dt = float(sim.model.opt.timestep)
    n = int(round(duration / dt))
    t = t0 + np.arange(n + 1) * dt
    th, dth, ddth = (np.broadcast_to(np.asarray(a, float), t.shape) for a in motion(t))
    x0 = np.asarray(x0, dtype=float)
    sim.set_state([th[0], x0[1], dth[0], x0[3]])
    hq = sim.hinge_qpos
    qpos, ctrl = sim._qpos, sim._ctrl
    out = {k: np.empty(n) for k in ("torque", "Fn", "theta_error", "contacts")}
    states = np.empty((n, 4))
    for k in range(n):
        states[k] = x = sim.read_state()
        # Computed torque through the motor: the prescribed theta'' plus a stiff correction.
        # (Writing theta and theta' into the state every step instead teleported the rim by up
        # to 1e-7 m a step against a contact 1.5e-7 m deep, and the ball hopped.)
        accel = ddth[k] + TRACK_KP * (th[k] - x[0]) + TRACK_KD * (dth[k] - x[2])
        ctrl[sim.actuator] = u = float(model.inverse_torque(np.array(x), accel))
        sim.update_contact_geometry()
        mujoco.mj_step(sim.model, sim.data)
        fn, _, count = sim.contact_forces()
        out["torque"][k], out["Fn"][k], out["contacts"][k] = u, fn, count
        out["theta_error"][k] = qpos[hq] - th[k + 1]
    if sim.warnings():
        raise RuntimeError(f"run_driven: MuJoCo raised {sim.warnings()} warnings")
    return {"t": t[:-1], "state": states, **out}
