"""What an orbit demands of the robot: the invariance torque and the contact forces along it."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from butterfly_mj.model.dynamics import ExcessiveModel, GeneralizedModel, contact_forces
from butterfly_mj.planning.orbit import PeriodicOrbit

__all__ = ["invariance_torque", "orbit_feasibility", "orbit_summary"]

Array = NDArray[np.float64]
TWO_PI = 2.0 * np.pi


def invariance_torque(model: GeneralizedModel, orbit: PeriodicOrbit, phi: ArrayLike) -> Array:
    """Torque that keeps the VHC invariant on the orbit (eq. 3.8, from the first row) [N m]."""
    phi = np.asarray(phi, dtype=float)
    x = orbit.state(phi)
    _, d1, d2 = orbit.vhc.evaluate(phi)
    v = x[..., 3]
    phidd = orbit.phiddot(phi)
    qdd = np.stack([d2 * v * v + d1 * phidd, phidd], axis=-1)
    geo = model.geometry.evaluate(phi)
    M = model.mass_matrix(phi, geo)
    first = np.einsum("...j,...j->...", M[..., 0, :], qdd)
    bias = model.coriolis(phi, x[..., 2], v, geo) + model.gravity(x[..., 0], phi, geo)
    return first + bias[..., 0]


def orbit_feasibility(orbit: PeriodicOrbit, *, n: int = 2001) -> dict[str, Any]:
    """Contact forces and torque along the orbit (constrained model, invariance torque).

    Returns
    -------
    dict with arrays ``phi``, ``Fn``, ``Fs``, ``u`` (shape (n,)) and the scalars ``Fn_min_N``,
    ``friction_ratio_max`` (max |F_s|/F_n; inf where F_n <= 0), ``u_peak_Nm``.
    """
    params = orbit.reduced.params
    geometry = orbit.reduced.geometry
    phi = np.linspace(orbit.phi0, orbit.phi0 + TWO_PI, n)
    u = invariance_torque(GeneralizedModel(params, geometry), orbit, phi)
    Fn, Fs = contact_forces(ExcessiveModel(params, geometry), orbit.state(phi), u)
    ratio = np.where(Fn > 0, np.abs(Fs) / np.where(Fn > 0, Fn, 1.0), np.inf)
    return {
        "phi": phi,
        "Fn": Fn,
        "Fs": Fs,
        "u": u,
        "Fn_min_N": float(np.min(Fn)),
        "friction_ratio_max": float(np.max(ratio)),
        "u_peak_Nm": float(np.max(np.abs(u))),
    }


def orbit_summary(orbit: PeriodicOrbit) -> dict[str, Any]:
    """The numbers ``butterfly-mj plan`` reports for an orbit (JSON-ready)."""
    params = orbit.reduced.params
    feas = orbit_feasibility(orbit)
    mg = params.m * params.g
    return {
        "period_s": orbit.period,
        "period_time_integration_s": orbit.period_time_integration,
        "phidot_max": orbit.phidot_max,
        "phidot_min": orbit.phidot_min,
        "phidot_two_methods_max_diff": orbit.phidot_mismatch,
        "separatrix_margin": orbit.separatrix_margin,
        "Fn_min_N": feas["Fn_min_N"],
        "Fn_min_over_mg": feas["Fn_min_N"] / mg,
        "friction_ratio_max": feas["friction_ratio_max"],
        "u_peak_Nm": feas["u_peak_Nm"],
        "equilibria": [{"phi": e["phi"], "type": e["type"]} for e in orbit.reduced.equilibria()],
        "alpha_sign_definite": True,
    }
