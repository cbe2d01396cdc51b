"""What an orbit demands of the robot: the invariance torque and the contact forces along it."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from butterfly_mj.fields import check, setting
from butterfly_mj.model.dynamics import ExcessiveModel, GeneralizedModel, contact_forces
from butterfly_mj.model.friction import contact_tilt_deg, friction_required, in_plane_ratio
from butterfly_mj.planning.orbit import PeriodicOrbit

__all__ = [
    "FeasibilityBounds",
    "invariance_torque",
    "orbit_feasibility",
    "orbit_verdict",
    "orbit_summary",
]

Array = NDArray[np.float64]
TWO_PI = 2.0 * np.pi


@dataclasses.dataclass(frozen=True)
class FeasibilityBounds:
    """What an orbit must meet to be run on the robot (``plan`` checks these; ``design`` has
    its own, stricter, design margins)."""

    # The default from the contact model: MuJoCo held an orbit whose multiplier grazes
    # 0.064 m g (tests/mujoco/test_grazing.py) and cannot hold the ball below the impedance
    # floor, 0.03 m g (the model's butterfly_impedance numeric); 0.1 keeps a margin over both.
    fn_min_over_mg: float = setting(
        0.1, "least normal force along the orbit [m g]: MuJoCo's contact held 0.064 m g on a"
        " grazing orbit and holds nothing below 0.03 m g (its impedance floor); the default"
        " keeps a margin over both", lo=0, hi=10, flag="--fn-min",
    )  # fmt: skip
    friction_max: float = setting(
        1.0, "friction coefficient mu of each of the ball's two rim contacts (the MuJoCo"
        " model's: 1); the orbit may need at most mu = |F_s| cos(beta)/F_n, the contact"
        " normals tilted by beta (sin beta = d / 2 R_b): on two edges the ball can take"
        " mu F_n / cos(beta) along the rim", lo=0, hi=10, open_lo=True,
    )  # fmt: skip
    min_margin: float = setting(
        0.0, "least separatrix margin (H - H_sep)/(H_sep - min J)", lo=0, hi=10
    )
    phidot_floor: float = setting(0.0, "least phi' on the orbit [rad/s]", lo=0, hi=20)

    def __post_init__(self) -> None:
        check(self)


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
    dict
        Arrays ``phi``, ``Fn``, ``Fs``, ``u`` (shape (n,)) and the scalars ``Fn_min_N``,
        ``friction_ratio_max`` (max of the in-plane |F_s|/F_n; inf where F_n <= 0),
        ``mu_required_max`` (max of the friction coefficient the two tilted contacts need,
        :func:`~butterfly_mj.model.friction.friction_required`), ``u_peak_Nm``.
    """
    params = orbit.reduced.params
    geometry = orbit.reduced.geometry
    phi = np.linspace(orbit.phi0, orbit.phi0 + TWO_PI, n)
    u = invariance_torque(GeneralizedModel(params, geometry), orbit, phi)
    Fn, Fs = contact_forces(ExcessiveModel(params, geometry), orbit.state(phi), u)
    ratio = in_plane_ratio(Fn, Fs)
    return {
        "phi": phi,
        "Fn": Fn,
        "Fs": Fs,
        "u": u,
        "Fn_min_N": float(np.min(Fn)),
        "friction_ratio_max": float(np.max(ratio)),
        "mu_required_max": float(np.max(friction_required(params, Fn, Fs))),
        "u_peak_Nm": float(np.max(np.abs(u))),
    }


def orbit_verdict(orbit: PeriodicOrbit, bounds, feas: dict | None = None) -> list[str]:
    """The bounds of ``bounds`` (fields of :class:`FeasibilityBounds`) the orbit breaks, each
    as a sentence naming the quantity, where and by how much; empty when it is feasible.
    (Condition 3.7 and the separatrix are checked by the planner itself.)"""
    feas = feas or orbit_feasibility(orbit)
    params = orbit.reduced.params
    mg = params.m * params.g
    reasons = []
    where = float(np.mod(feas["phi"][int(np.argmin(feas["Fn"]))], TWO_PI))
    if feas["Fn_min_N"] < bounds.fn_min_over_mg * mg:
        reasons.append(
            f"F_n falls to {feas['Fn_min_N'] / mg:.3g} m g at phi = {where:.3f} rad, below"
            f" {bounds.fn_min_over_mg:g} m g"
            + (" (negative: the ball would leave the rim)" if feas["Fn_min_N"] < 0 else "")
        )
    if feas["mu_required_max"] > bounds.friction_max:
        beta = contact_tilt_deg(params)
        reasons.append(
            f"|F_s|/F_n reaches {feas['friction_ratio_max']:.3g}: on its two rim edges (normals"
            f" tilted by {beta:.0f} deg) the ball needs mu = {feas['mu_required_max']:.3g},"
            f" above {bounds.friction_max:g} (the ball would slip)"
        )
    if orbit.separatrix_margin < bounds.min_margin:
        reasons.append(
            f"separatrix margin {orbit.separatrix_margin:.3g} below {bounds.min_margin:g}"
        )
    if orbit.phidot_min < bounds.phidot_floor:
        reasons.append(f"phi' falls to {orbit.phidot_min:.3g} rad/s, below {bounds.phidot_floor:g}")
    return reasons


def orbit_summary(orbit: PeriodicOrbit, bounds: FeasibilityBounds | None = None) -> dict[str, Any]:
    """The numbers ``butterfly-mj plan`` reports for an orbit (JSON-ready), with the verdict
    against ``bounds``: ``friction_ratio`` is the fraction of the available friction the orbit
    uses (``mu_required_max`` over ``bounds.friction_max``), ``friction_ratio_max`` the
    in-plane |F_s|/F_n."""
    params = orbit.reduced.params
    bounds = bounds or FeasibilityBounds()
    feas = orbit_feasibility(orbit)
    reasons = orbit_verdict(orbit, bounds, feas)
    mg = params.m * params.g
    return {
        "feasible": not reasons,
        "infeasible_reasons": reasons,
        "period_s": orbit.period,
        "period_time_integration_s": orbit.period_time_integration,
        "phidot_max": orbit.phidot_max,
        "phidot_min": orbit.phidot_min,
        "phidot_two_methods_max_diff": orbit.phidot_mismatch,
        "separatrix_margin": orbit.separatrix_margin,
        "Fn_min_N": feas["Fn_min_N"],
        "Fn_min_over_mg": feas["Fn_min_N"] / mg,
        "friction_ratio_max": feas["friction_ratio_max"],
        "mu_required_max": feas["mu_required_max"],
        "friction_ratio": feas["mu_required_max"] / bounds.friction_max,
        "contact_tilt_deg": contact_tilt_deg(params),
        "u_peak_Nm": feas["u_peak_Nm"],
        "equilibria": [{"phi": e["phi"], "type": e["type"]} for e in orbit.reduced.equilibria()],
        "alpha_sign_definite": True,
    }
