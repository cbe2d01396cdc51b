"""The MuJoCo time step an orbit needs: ``--timestep auto``.

The rule reads the orbit, not its name. The errors that grow with the step (the ball's phi
against the analytic model, the closed loop's residual transverse norm, F_n against the
multiplier) are those of following the contact point as it turns: per physics step the contact
normal turns in the world by (theta' + kappa s') dt, where kappa is the curvature of the ball
centre's path in the plate frame and s' its speed along it. The auto step is the largest of
:data:`CANDIDATES` (halvings of the 1 ms control period, so that a period is a whole number of
steps) at which the orbit's largest turn per step, Omega_max dt, is at most
:data:`TURN_PER_STEP`. The bound was set on the measured fidelity table (model README, "Time
step"): every validate-mujoco bar then holds at the chosen step and at half and a quarter of it.
"""

from __future__ import annotations

import numpy as np

from butterfly_mj.model.geometry import RimGeometry
from butterfly_mj.planning.orbit import PeriodicOrbit

__all__ = ["CANDIDATES", "TURN_PER_STEP", "contact_turn_rate", "auto_timestep", "resolve"]

CANDIDATES = (0.001, 0.0005, 0.00025, 0.000125)  # [s]
TURN_PER_STEP = 6e-3  # [rad]


def contact_turn_rate(orbit: PeriodicOrbit, n: int = 2000) -> float:
    """Omega_max = max over one period of |theta' + kappa s'| [rad/s]: how fast the contact
    normal turns in the world along the orbit."""
    phi = orbit.phi0 + np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    x = orbit.state(phi)
    geo = RimGeometry.from_params(orbit.reduced.params).evaluate(phi)
    return float(np.max(np.abs(x[:, 2] + geo.curvature * geo.ds * x[:, 3])))


def auto_timestep(orbit: PeriodicOrbit) -> float:
    """The largest step of :data:`CANDIDATES` with Omega_max dt <= :data:`TURN_PER_STEP` (the
    smallest candidate if none)."""
    omega = contact_turn_rate(orbit)
    for dt in CANDIDATES:
        if omega * dt <= TURN_PER_STEP:
            return dt
    return CANDIDATES[-1]


def resolve(value: str | float, orbit: PeriodicOrbit) -> float:
    """The time step [s] of ``--timestep value`` for ``orbit``: ``"auto"`` is
    :func:`auto_timestep`, a number is taken as it is."""
    return auto_timestep(orbit) if value == "auto" else float(value)
