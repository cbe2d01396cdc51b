"""The MuJoCo time step an orbit needs: ``--timestep auto``.

The rule reads the orbit, not its name. The errors that grow with the step (the closed loop's
residual transverse norm above all; phi against the analytic model, F_n against the multiplier)
are those of following the contact as it turns: the contact normal turns in the world at
Omega = |theta' + kappa s'| (kappa the curvature of the ball centre's path in the plate frame,
s' its speed along it). On the fidelity table (model README, "Time step") the residual left by
the semi-implicit step grew as about 0.25 Omega_max^2 dt (0.27 designed, 0.25 surov2015, 0.22 at
4 rad/s; 0.15 on the NTNU robot). The auto step is the largest of :data:`CANDIDATES` (halvings of
the 1 ms control period, so that a period is a whole number of steps) with
Omega_max^2 dt <= :data:`TURN_BOUND`; every validate-mujoco bar then held at the chosen step and
at half and a quarter of it.
"""

from __future__ import annotations

import numpy as np

from butterfly_mj.model.geometry import RimGeometry
from butterfly_mj.planning.orbit import PeriodicOrbit

__all__ = ["CANDIDATES", "TURN_BOUND", "contact_turn_rate", "auto_timestep", "resolve"]

CANDIDATES = (0.001, 0.0005, 0.00025, 0.000125)  # [s]
TURN_BOUND = 0.05  # [rad/s]: Omega_max^2 dt


def contact_turn_rate(orbit: PeriodicOrbit, n: int = 2000) -> float:
    """Omega_max = max over one period of |theta' + kappa s'| [rad/s]: how fast the contact
    normal turns in the world along the orbit."""
    phi = orbit.phi0 + np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    x = orbit.state(phi)
    geo = RimGeometry.from_params(orbit.reduced.params).evaluate(phi)
    return float(np.max(np.abs(x[:, 2] + geo.curvature * geo.ds * x[:, 3])))


def auto_timestep(orbit: PeriodicOrbit) -> float:
    """The largest step of :data:`CANDIDATES` with Omega_max^2 dt <= :data:`TURN_BOUND` (the
    smallest candidate if none)."""
    omega = contact_turn_rate(orbit)
    for dt in CANDIDATES:
        if omega * omega * dt <= TURN_BOUND:
            return dt
    return CANDIDATES[-1]


def resolve(value: str | float, orbit: PeriodicOrbit | None) -> float:
    """The time step [s] of ``--timestep value`` for ``orbit``: ``"auto"`` is
    :func:`auto_timestep`, a number is taken as it is. Without an orbit (balancing at rest) the
    contact does not turn (Omega = 0): auto is the largest candidate."""
    if value != "auto":
        return float(value)
    return auto_timestep(orbit) if orbit is not None else CANDIDATES[0]
