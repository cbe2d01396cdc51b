"""The closed loop in MuJoCo's viewer, as ``butterfly-mj view`` runs it.

The planned orbit is drawn as the ball centre's path in the world (one period of
Pi(theta*(phi)) rho(phi)).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from butterfly_mj.control import fresh
from butterfly_mj.errors import UserInputError
from butterfly_mj.io import Report
from butterfly_mj.model.params import RobotParams
from butterfly_mj.mujoco import contact
from butterfly_mj.mujoco.runtime import ButterflyMujoco
from butterfly_mj.planning.orbit import PeriodicOrbit, start_state

__all__ = ["orbit_path", "view_report"]


def orbit_path(sim: ButterflyMujoco, orbit: PeriodicOrbit, n: int = 240) -> NDArray[np.float64]:
    """(n, 3) world positions [m] of the ball centre along one period of ``orbit``."""
    phi = orbit.phi0 + np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    pose = contact.ball_pose_from_state(sim.geometry, sim.radius, orbit.state(phi))
    return np.column_stack([pose["x"], pose["y"], np.zeros(n)])


def view_report(
    params: RobotParams,
    orbit: PeriodicOrbit,
    controller: Callable[[NDArray[np.float64]], float] | None,
    *,
    start: str = "orbit",
    control_rate: float = 1000.0,
    duration: float | None = None,
    timestep: float | None = None,
    name: str | None = None,
) -> Report:
    """Open the viewer on the closed loop (``controller`` None: the motor gives no torque)
    and report what ran (:func:`butterfly_mj.mujoco.viewer.run_viewer`); ``name``: the
    controller's, for the summary (default lqr, or none without one)."""
    from butterfly_mj.mujoco.viewer import display_problem, run_viewer

    why = display_problem()
    if why:
        raise UserInputError(f"display: {why}")
    sim = ButterflyMujoco.from_params(params, timestep=timestep)
    x0 = start_state(orbit, start)
    law = fresh(controller) if controller is not None else (lambda x: 0.0)
    summary: dict[str, Any] = run_viewer(
        sim, law, x0, control_rate=control_rate, path=orbit_path(sim, orbit),
        duration=duration,
    )  # fmt: skip
    summary.update(
        controller=name or ("lqr" if controller is not None else "none"),
        start=start,
        engine_contact=sim.engine_contact,
        realtime_factor=summary["simulated_s"] / max(summary["wall_s"], 1e-9),
        params=params.to_dict(),
    )
    return Report("view", summary)
