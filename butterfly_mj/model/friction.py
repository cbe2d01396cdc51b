"""The friction the rim contact needs: the ball wedged on two edges.

The ball (radius R_b) rests on the edges of two plates a gap d apart, so it touches each rim at
a point d/2 off its centre plane: the two contact normals are tilted out of the plane by beta,
sin beta = d / (2 R_b) (0.755 on the report's robot, beta = 49 deg), and their out-of-plane parts
cancel. The in-plane normal force F_n of the planar model is the sum of their in-plane parts,
F_n = 2 N cos beta (N: each contact's normal force), while the force along the rim tangent,
F_s, is carried by both contacts' friction, each perpendicular to its own normal and at most
mu N (Coulomb's cone per contact, MuJoCo's elliptic cone). Rolling without slip therefore needs

    |F_s| <= 2 mu N = mu F_n / cos beta,   i.e.   mu >= mu_required = |F_s| cos beta / F_n,

not |F_s| <= mu F_n: the wedge gives 1 / cos beta = 1.53 times the in-plane friction on the
report's robot. The bound is conservative: with mu tan beta > 1 (1.15 at mu = 1 here) the
wedge can lock itself (the tangential friction of the tilted contacts then raises their normal
forces), so a real ball may hold more.

MuJoCo agrees on where real slip starts (measured on the surov2015 family, report robot,
``tests/mujoco/test_wedge_slip.py``): below the bound its "slip" is the soft contact's creep,
which halves with each halving of the time step (17 -> 8 mm/s from 0.125 to 0.0625 ms at
mu_required 0.87, in-plane |F_s|/F_n 1.34) and, well inside the cone, does not depend on mu
(8.0 mm/s at 0.125 ms for mu = 1, 2 and 4 alike at mu_required 0.65), while past it the ball
slips at any step (mu_required 1.27: 129, 100, 83 mm/s at 0.125, 0.0625, 0.03125 ms).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from butterfly_mj.model.params import RobotParams

__all__ = ["wedge_cos", "contact_tilt_deg", "in_plane_ratio", "friction_required"]

Array = NDArray[np.float64]


def wedge_cos(params: RobotParams) -> float:
    """cos beta of the contact normals' tilt, sqrt(1 - (d / 2 R_b)^2), from the ball radius and
    the plate gap (not from an ``effective_radius`` override, which is no geometry).

    Parameters
    ----------
    params : RobotParams

    Returns
    -------
    float
        In (0, 1].
    """
    s = params.d / (2.0 * params.R_b)
    return math.sqrt(max(0.0, 1.0 - s * s))


def contact_tilt_deg(params: RobotParams) -> float:
    """beta, the tilt of the contact normals out of the plane [deg] (49 on the report's robot)."""
    return math.degrees(math.acos(wedge_cos(params)))


def in_plane_ratio(fn: ArrayLike, fs: ArrayLike) -> Array:
    """|F_s| / F_n of the planar model's forces (any shape); inf where F_n <= 0."""
    fn, fs = np.asarray(fn, dtype=float), np.asarray(fs, dtype=float)
    return np.where(fn > 0, np.abs(fs) / np.where(fn > 0, fn, 1.0), np.inf)


def friction_required(params: RobotParams, fn: ArrayLike, fs: ArrayLike) -> Array:
    """The friction coefficient each of the two contacts needs, |F_s| cos beta / F_n.

    Parameters
    ----------
    params : RobotParams
    fn, fs : array_like
        In-plane normal and tangential contact forces of the planar model [N] (the excessive
        model's multipliers), any shape.

    Returns
    -------
    ndarray
        The shape of ``fn``; inf where F_n <= 0 (no contact can hold the ball there).
    """
    return in_plane_ratio(fn, fs) * wedge_cos(params)
