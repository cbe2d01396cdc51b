"""The tangent-box contact core: one implementation for one simulation or many.

Each plate collides through one box, the only geom of its own child body of the plates. Before
every physics step the rim point closest to the ball centre (in the plate frame) is found and the
box's body is moved there so that its face is tangent to the exact rim; the ball touches the box's
edge, the plate's inner edge corner (see the model README for why, and what was measured).

Everything here is written once against a math namespace (:mod:`butterfly_mj.model.xp`): the
single simulation calls it with Python floats and ``SCALAR`` (its per-step hot path), the batch
with arrays of shape (n,) and ``VECTOR``. The functions are:

* :func:`plate_frame` - ball centre and its velocity relative to the plates, in the plate frame;
* :func:`tangent_pose` - the rim point closest to the ball (Newton, warm-started) and the box
  body's position and orientation there;
* :func:`impedance` - the contact's impedance for the step (why: its docstring);
* :func:`ball_angle` - phi and phi' from the plate-frame state, unwrapped across laps;
* :func:`ball_spin` and :func:`slip_speed` - the rolling check;
* :func:`ball_pose_from_state` - the inverse map, generalized state -> MuJoCo state.

Example
-------
>>> from butterfly_mj.model.params import RobotParams
>>> from butterfly_mj.model.xp import SCALAR
>>> rim = RobotParams().rim
>>> v = tangent_pose(rim, 0.0, 0.2, 0.01, 0.01, SCALAR, iterations=4)[0]  # above the top waist
>>> abs(v) < 1e-12
True
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from butterfly_mj.model.geometry import RimGeometry
from butterfly_mj.model.rim import RimSeries

__all__ = [
    "plate_frame",
    "tangent_pose",
    "impedance",
    "impedance_rule",
    "ball_angle",
    "ball_spin",
    "slip_speed",
    "ball_pose_from_state",
]

Array = NDArray[np.float64]
TWO_PI = 2.0 * np.pi


def plate_frame(
    theta: Any, dtheta: Any, px: Any, py: Any, vx: Any, vy: Any, xp: SimpleNamespace
) -> tuple[Any, Any, Any, Any]:
    """(cx, cy, vx, vy): ball centre and its velocity relative to the plates, plate frame.

    ``px, py, vx, vy`` are the ball centre's world position [m] and velocity [m/s], ``theta``,
    ``dtheta`` the plate angle [rad] and rate [rad/s].
    """
    rvx, rvy = vx + dtheta * py, vy - dtheta * px  # v - theta' k x p
    c, s = xp.cos(theta), xp.sin(theta)
    return c * px + s * py, -s * px + c * py, c * rvx + s * rvy, -s * rvx + c * rvy


def tangent_pose(
    rim: RimSeries,
    cx: Any,
    cy: Any,
    guess: Any,
    depth: float,
    xp: SimpleNamespace,
    iterations: int = 1,
) -> tuple[Any, Any, Any, Any, Any, Any, Any, Any]:
    """The box pose tangent to the rim at the point closest to the ball centre (cx, cy).

    Newton's method on (r(v) - c) . r'(v) = 0 from ``guess`` (the last step's angle), then the
    box body: its centre ``depth`` (its half-depth) inside the rim along -n_out = (ty, -tx), its
    orientation the rotation about z by the tangent's angle (quaternion qw + qz k).

    Per physics step one or two iterations suffice: the ball moves the closest point by about
    1e-3 rad a millisecond, the iteration converges quadratically, and a tangent plane put a
    distance dv off the closest point is off the rim near the ball by only kappa (|r'| dv)^2 / 2
    (the runtime uses two: see ``ButterflyMujoco.pose_iterations``). The last
    iteration's step dv is applied to the rim point and tangent by Taylor's rule from the same
    rim evaluation (error O(dv^3), below 1e-10 m), so a step costs one rim evaluation.

    Returns
    -------
    (v, x, y, qw, qz, tx, ty, kappa)
        The rim angle, the box pose, the unit tangent (plate frame, for the force and slip
        projections) and the rim's signed curvature [1/m] (for :func:`impedance`).
    """
    v = guess
    for _ in range(iterations):
        rx, ry, r1x, r1y, r2x, r2y = rim.frame(v, xp=xp)
        ex, ey = rx - cx, ry - cy
        dv = -(ex * r1x + ey * r1y) / (r1x * r1x + r1y * r1y + ex * r2x + ey * r2y)
        v = v + dv
    rx, ry = rx + dv * (r1x + 0.5 * dv * r2x), ry + dv * (r1y + 0.5 * dv * r2y)
    r1x, r1y = r1x + dv * r2x, r1y + dv * r2y
    norm = xp.sqrt(r1x * r1x + r1y * r1y)
    tx, ty = r1x / norm, r1y / norm
    kappa = (r1y * r2x - r1x * r2y) / (norm * norm * norm)  # clockwise: convex arcs turn right
    half = 0.5 * xp.atan2(ty, tx)
    return v, rx + depth * ty, ry - depth * tx, xp.cos(half), xp.sin(half), tx, ty, kappa


def impedance_rule(model: Any, g: float) -> tuple[float, float, float, float] | None:
    """The ``rule`` of :func:`impedance` for a compiled model: (g, the pairs' solimp dmin,
    floor, safety) from its ``butterfly_impedance`` numeric, or None when adaptation is off."""
    names = [model.numeric(i).name for i in range(model.nnumeric)]
    if "butterfly_impedance" not in names or not model.npair:
        return None
    adaptive, safety, floor = model.numeric("butterfly_impedance").data.tolist()
    return (g, float(model.pair_solimp[0, 0]), floor, safety) if adaptive else None


def impedance(
    theta: Any,
    dtheta: Any,
    ddtheta: Any,
    cx: Any,
    cy: Any,
    vx: Any,
    vy: Any,
    tx: Any,
    ty: Any,
    kappa: Any,
    radius: float,
    rule: tuple[float, float, float, float],
    xp: SimpleNamespace,
) -> Any:
    """The contact impedance d for this step: stiff where the rim stays put, softer where the
    ball must accelerate away from the flat face to follow the rim.

    MuJoCo's soft contact blends the free and the reference acceleration, a = (1 - d) a0 +
    d a_ref; in contact its reference is never negative, so its normal force cannot fall below
    about d m a0 (a0 the free acceleration into the plate, here gravity's share). A flat face
    standing in for a rim that curves away and turns with the plates must let the ball move
    away from it at c = kappa_rho s'^2 + n . (theta'^2 c - 2 theta' k x v) (curvature of the
    ball-centre curve; centrifugal and Coriolis terms of the turning plates): the true normal
    force m (a0 - c) is below that floor, and the contact chatters, once c > (1 - d) a0. So
    d = clip(1 - safety c / a0, d_low, d_high): the stiff solimp where c is small (locked or
    slow plates keep their rolling fidelity), as soft as the kinematics demand at speed.

    The free acceleration a0 is MuJoCo's: the relative acceleration of the ball and the plate
    point without the contact force (J qacc_smooth). It holds gravity's share and the plate's
    own angular acceleration under the motor torque, ``ddtheta`` (theta'' without contact
    forces, gear u / I_hinge): the rim point accelerates by theta'' k x r, which presses into
    the ball or runs away from it (about 6 m/s^2 at 60 rad/s^2, the acceleration of a start
    from rest on a fast orbit). The terms quadratic in the velocities (curvature, centrifugal,
    Coriolis) are not in MuJoCo's constraint (no J' q'): they are ``c``.

    ``rule`` is (g [m/s^2], d_high, d_low, safety); the ball state is plate-frame (see
    :func:`plate_frame`), the tangent and curvature those of :func:`tangent_pose`.
    """
    g, d_high, d_low, safety = rule
    nx, ny = -ty, tx
    kappa_rho = kappa / (1.0 + radius * kappa)  # the ball-centre curve's curvature
    s_dot = vx * tx + vy * ty
    away = (
        nx * (dtheta * dtheta * cx + 2.0 * dtheta * vy)
        + ny * (dtheta * dtheta * cy - 2.0 * dtheta * vx)
        + kappa_rho * s_dot * s_dot
    )
    # gravity along -n_out (world frame), and the plate point's theta'' k x r along n_out
    # (n_out . k x c = n_out . k x r: c - r is along n_out)
    into = g * (xp.sin(theta) * nx + xp.cos(theta) * ny) + ddtheta * (ny * cx - nx * cy)
    ratio = xp.clip(away, 0.0, math.inf) / xp.clip(into, 1e-6, math.inf)
    return xp.clip(1.0 - safety * ratio, d_low, d_high)


def ball_angle(
    cx: Any, cy: Any, vx: Any, vy: Any, turns: Any, last_phi: Any, xp: SimpleNamespace
) -> tuple[Any, Any, Any]:
    """(phi, phi', turns) from the plate-frame ball state; phi is unwrapped against
    ``last_phi`` (the previous reading) so that it grows continuously past 2 pi."""
    raw = xp.atan2(cx, cy)
    turns = turns - TWO_PI * xp.round((raw + turns - last_phi) / TWO_PI)
    return raw + turns, (vx * cy - vy * cx) / (cx * cx + cy * cy), turns


def ball_spin(qw: Any, qx: Any, qy: Any, qz: Any, wx: Any, wy: Any, wz: Any) -> Any:
    """World z-component of the ball's angular velocity [rad/s] from its orientation
    quaternion and the free joint's body-frame angular velocity (the z row of the rotation
    matrix times omega_body)."""
    return (
        2 * (qx * qz - qw * qy) * wx
        + 2 * (qy * qz + qw * qx) * wy
        + (1 - 2 * (qx * qx + qy * qy)) * wz
    )


def slip_speed(vx: Any, vy: Any, tx: Any, ty: Any, spin: Any, dtheta: Any, radius: float) -> Any:
    """Speed of the ball's contact point relative to the plates along the rim [m/s]:
    |s' + R (omega_b - theta')| with s' the plate-frame speed along the tangent (tx, ty)."""
    return abs(vx * tx + vy * ty + radius * (spin - dtheta))


def ball_pose_from_state(
    geometry: RimGeometry, radius: float, states: ArrayLike, penetration: float = 0.0
) -> dict:
    """Ball position, velocity and spin in the world for generalized states (n, 4), in contact
    and rolling without slip; also the rim angle and the branch of phi (for unwrapping).

    ``penetration`` (``ButterflyMujoco.static_penetration``, measured on the model) sets the
    ball that much into the plates
    times the share of gravity pressing it on them, where the soft contact holds it at rest: it
    then starts in contact (exactly touching, MuJoCo excludes the contact from its first step,
    and the ball falls for a step and lands with a double force). The depth (about 0.2 um) is
    taken toward the hinge, so that phi and phi' read back exactly.

    Returns arrays of shape (n,): ``x, y, vx, vy, spin, vartheta, turns``.
    """
    x = np.atleast_2d(np.asarray(states, dtype=float))
    theta, phi, dtheta, dphi = x.T
    geo = geometry.evaluate(phi)
    c, s = np.cos(theta), np.sin(theta)
    rho, tau = geo.rho, geo.tau
    into = np.clip(s * geo.n[:, 0] + c * geo.n[:, 1], 0.0, None)  # gravity's share on the plate
    # The depth is taken along rho (toward the hinge), which keeps phi; the speed along the rim
    # shrinks with the radius so that phi' is kept too.
    length = np.hypot(rho[:, 0], rho[:, 1])
    depth = penetration * into * length / np.sum(rho * geo.n, axis=-1)
    scale = 1.0 - depth / length
    rho = scale[:, None] * rho
    speed = scale * geo.ds * dphi
    # Plate-frame velocity of the ball centre: theta' k x rho + s' phi' tau.
    vpx = -dtheta * rho[:, 1] + speed * tau[:, 0]
    vpy = dtheta * rho[:, 0] + speed * tau[:, 1]
    return {
        "x": c * rho[:, 0] - s * rho[:, 1],
        "y": s * rho[:, 0] + c * rho[:, 1],
        "vx": c * vpx - s * vpy,
        "vy": s * vpx + c * vpy,
        "spin": dtheta - speed / radius,
        "vartheta": geo.vartheta,
        "turns": phi - np.arctan2(rho[:, 0], rho[:, 1]),
    }
