"""The MuJoCo model at run time: loading, tangent contact boxes, state and contact read-out.

:class:`ButterflyMujoco` owns an ``mjModel``/``mjData`` pair of the generated model and provides

* :meth:`~ButterflyMujoco.update_contact_geometry` — before every step, the rim point closest to
  the ball (in the plate frame) by Newton's method warm-started from the last one, and the pose of
  each tangent box's body so that the box face is tangent to the exact rim there;
* :meth:`~ButterflyMujoco.step` — set the plate torque, update the boxes, ``mj_step``;
* :meth:`~ButterflyMujoco.get_state` / :meth:`~ButterflyMujoco.set_state` — (theta, phi, theta',
  phi') through named joints and bodies, and the inverse consistent with rolling without slip;
* :meth:`~ButterflyMujoco.contact_forces` — MuJoCo's contact forces (``mj_contactForce``) summed per
  plate and expressed in the Frenet frame at the ball as (F_n, F_s).

Example
-------
>>> from butterfly_mj.model.params import RobotParams
>>> sim = ButterflyMujoco.from_params(RobotParams())               # doctest: +SKIP
>>> sim.set_state([0.0, 0.0, 0.0, 0.0]); sim.step(0.0)             # doctest: +SKIP
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from butterfly_mj.errors import UserInputError
from butterfly_mj.model.geometry import RimGeometry
from butterfly_mj.model.params import RobotParams
from butterfly_mj.mujoco import mjcf

__all__ = ["ButterflyMujoco", "MujocoModelError", "load_model", "ball_pose_from_state"]

Array = NDArray[np.float64]
TWO_PI = 2.0 * math.pi


def ball_pose_from_state(geometry: RimGeometry, radius: float, states: ArrayLike) -> dict:
    """Ball position, velocity and spin in the world for generalized states (n, 4), in contact
    and rolling without slip; also the rim angle and the branch of phi (for unwrapping).

    Returns arrays of shape (n,): ``x, y, vx, vy, spin, vartheta, turns``.
    """
    x = np.atleast_2d(np.asarray(states, dtype=float))
    theta, phi, dtheta, dphi = x.T
    geo = geometry.evaluate(phi)
    c, s = np.cos(theta), np.sin(theta)
    rho, tau = geo.rho, geo.tau
    # Plate-frame velocity of the ball centre: theta' k x rho + s' phi' tau.
    vpx = -dtheta * rho[:, 1] + geo.ds * dphi * tau[:, 0]
    vpy = dtheta * rho[:, 0] + geo.ds * dphi * tau[:, 1]
    return {
        "x": c * rho[:, 0] - s * rho[:, 1],
        "y": s * rho[:, 0] + c * rho[:, 1],
        "vx": c * vpx - s * vpy,
        "vy": s * vpx + c * vpy,
        "spin": dtheta - geo.ds * dphi / radius,
        "vartheta": geo.vartheta,
        "turns": phi - np.arctan2(rho[:, 0], rho[:, 1]),
    }


class MujocoModelError(UserInputError):
    """MuJoCo rejected a generated model; the message carries MuJoCo's text and the parameters."""


def load_model(
    params: RobotParams,
    *,
    model_dir: str | Path | None = None,
    torque_limit: float | None = None,
    plates_locked: bool = False,
    collision: str = "tangent",
    polygon_pieces: int = 360,
) -> mujoco.MjModel:
    """Compile the scene of ``params``: the checked-in model for the defaults, else a fresh one
    (written to a temporary folder; ``plates_locked`` builds the variant without the hinge)."""
    default = torque_limit is None and not plates_locked and collision == "tangent"
    if model_dir is None and params == RobotParams() and default:
        model_dir = mjcf.DEFAULT_MODEL_DIR
    if model_dir is not None and (Path(model_dir) / "scene.xml").exists():
        return _compile(Path(model_dir) / "scene.xml", params)
    with tempfile.TemporaryDirectory(prefix="butterfly_mj_model_") as tmp:
        folder = mjcf.write_model(
            params,
            Path(tmp) / "butterfly_robot",
            torque_limit=torque_limit,
            plates_locked=plates_locked,
            collision=collision,
            polygon_pieces=polygon_pieces,
        )
        return _compile(folder / "scene.xml", params)


def _compile(path: Path, params: RobotParams) -> mujoco.MjModel:
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        raise MujocoModelError(
            f"MuJoCo rejected the model generated from parameters {params.to_dict()}: {exc}"
        ) from None


class ButterflyMujoco:
    """One MuJoCo simulation of the robot (see the module docstring).

    Parameters
    ----------
    params : RobotParams
    model : mujoco.MjModel
        A compiled scene from :func:`load_model`.
    """

    def __init__(self, params: RobotParams, model: mujoco.MjModel) -> None:
        self.params = params
        self.model = model
        self.data = mujoco.MjData(model)
        self.geometry = RimGeometry.from_params(params)
        self._d0, self._d2 = params.rim_delta0, params.rim_delta2
        self.radius = params.effective_radius
        m = model
        # Without a hinge (plates locked) theta and theta' read from two constant zero slots.
        self.has_hinge = any(m.joint(j).name == "hinge" for j in range(m.njnt))
        if self.has_hinge:
            self.hinge_qpos = int(m.jnt_qposadr[m.joint("hinge").id])
            self.hinge_dof = int(m.jnt_dofadr[m.joint("hinge").id])
            self.actuator = m.actuator("plate_torque").id
        else:
            self.hinge_qpos = self.hinge_dof = self.actuator = -1
        ball_joint = m.joint("ball").id
        self.ball_qpos = int(m.jnt_qposadr[ball_joint])
        self.ball_dof = int(m.jnt_dofadr[ball_joint])
        self.ball_body = m.body("ball").id
        self.plates_body = m.body("plates").id
        body_names = {m.body(b).name for b in range(m.nbody)}
        self.tangent_boxes = "contact_front" in body_names
        if self.tangent_boxes:
            self.box_bodies = (m.body("contact_front").id, m.body("contact_back").id)
            self.box_geoms = (m.geom("edge_front").id, m.geom("edge_back").id)
            self._box_depth = float(m.geom_size[self.box_geoms[0], 1])
            self._box_z = (
                float(m.body_pos[self.box_bodies[0], 2]),
                float(m.body_pos[self.box_bodies[1], 2]),
            )
        self.ball_geom = m.geom("ball").id
        self.glue = m.equality("glue").id
        self._vartheta = 0.0  # warm start of the closest-rim-point search
        self._phi_turns = 0.0  # unwrapping of phi
        self._last_phi = 0.0
        # z of each geom in its plate (front plate at z > 0), for the per-plate force split
        self._geom_side_z = (m.geom_pos[:, 2] + m.body_pos[m.geom_bodyid, 2]).tolist()

    def _theta(self) -> float:
        return float(self.data.qpos[self.hinge_qpos]) if self.has_hinge else 0.0

    def _dtheta(self) -> float:
        return float(self.data.qvel[self.hinge_dof]) if self.has_hinge else 0.0

    @classmethod
    def from_params(cls, params: RobotParams, **kwargs) -> ButterflyMujoco:
        return cls(params, load_model(params, **kwargs))

    # ------------------------------------------------------------------ contact geometry
    def _closest_rim_angle(self, cx: float, cy: float) -> float:
        """Rim angle of the rim point closest to (cx, cy) in the plate frame (Newton on
        (r - c) . r' = 0). Hand-written scalar code: this runs before every step, where numpy's
        per-call overhead would dominate."""
        d0, d2 = self._d0, self._d2
        vt = self._vartheta
        for _ in range(8):
            s, c = math.sin(vt), math.cos(vt)
            s2, c2 = 2 * s * c, c * c - s * s
            de = d0 - d2 * c2
            d1 = 2 * d2 * s2
            dd = 4 * d2 * c2
            rx, ry = de * s, de * c
            r1x, r1y = d1 * s + de * c, d1 * c - de * s
            r2x, r2y = (dd - de) * s + 2 * d1 * c, (dd - de) * c - 2 * d1 * s
            ex, ey = rx - cx, ry - cy
            f = ex * r1x + ey * r1y
            df = r1x * r1x + r1y * r1y + ex * r2x + ey * r2y
            step = f / df
            vt -= step
            if abs(step) < 1e-13:
                break
        self._vartheta = vt
        return vt

    def _rim_point_tangent(self, vt: float) -> tuple[float, float, float, float]:
        """Rim point (x, y) and unit tangent (tx, ty) at rim angle ``vt``, plate frame."""
        sv, cv = math.sin(vt), math.cos(vt)
        de = self._d0 - self._d2 * (cv * cv - sv * sv)
        d1 = 4 * self._d2 * sv * cv
        tx, ty = d1 * sv + de * cv, d1 * cv - de * sv
        norm = math.hypot(tx, ty)
        return de * sv, de * cv, tx / norm, ty / norm

    def update_contact_geometry(self) -> None:
        """Find the rim point closest to the ball (plate frame) and move both tangent boxes there
        (only the closest point is updated for a static polygonal decomposition)."""
        m, d = self.model, self.data
        th = self._theta()
        bx, by = d.qpos[self.ball_qpos], d.qpos[self.ball_qpos + 1]
        c, s = math.cos(th), math.sin(th)
        cx, cy = c * bx + s * by, -s * bx + c * by  # ball centre in the plate frame
        vt = self._closest_rim_angle(cx, cy)
        if not self.tangent_boxes:
            return
        rx, ry, tx, ty = self._rim_point_tangent(vt)
        # box centre one half-depth inside the rim, along -n_out = (ty, -tx)
        px, py = rx + self._box_depth * ty, ry - self._box_depth * tx
        half = 0.5 * math.atan2(ty, tx)
        qw, qz = math.cos(half), math.sin(half)
        for body, z in zip(self.box_bodies, self._box_z, strict=True):
            m.body_pos[body, 0] = px
            m.body_pos[body, 1] = py
            m.body_pos[body, 2] = z
            m.body_quat[body, 0] = qw
            m.body_quat[body, 3] = qz

    # ------------------------------------------------------------------ stepping
    def step(self, torque: float = 0.0) -> None:
        """Apply the plate torque [N m], update the contact boxes, advance one time step."""
        if self.has_hinge:
            self.data.ctrl[self.actuator] = torque
        self.update_contact_geometry()
        mujoco.mj_step(self.model, self.data)

    def forward(self) -> None:
        """Recompute derived quantities (contacts, forces) for the current state."""
        self.update_contact_geometry()
        mujoco.mj_forward(self.model, self.data)

    # ------------------------------------------------------------------ state
    def _plate_frame_floats(self) -> tuple[float, float, float, float]:
        """(cx, cy, vx, vy): ball centre and its velocity relative to the plates, in the plate
        frame, as Python floats (hot path: no numpy temporaries)."""
        d = self.data
        th, dth = self._theta(), self._dtheta()
        i, j = self.ball_qpos, self.ball_dof
        px, py = d.qpos[i], d.qpos[i + 1]
        rvx, rvy = d.qvel[j] + dth * py, d.qvel[j + 1] - dth * px  # v - theta' k x p
        c, s = math.cos(th), math.sin(th)
        return c * px + s * py, -s * px + c * py, c * rvx + s * rvy, -s * rvx + c * rvy

    def get_state(self) -> Array:
        """(theta, phi, theta', phi') of the current MuJoCo state; phi is unwrapped."""
        cx, cy, vx, vy = self._plate_frame_floats()
        raw = math.atan2(cx, cy)
        # Unwrap against the last reading so phi grows continuously past 2 pi.
        jump = raw + self._phi_turns - self._last_phi
        self._phi_turns -= TWO_PI * round(jump / TWO_PI)
        phi = raw + self._phi_turns
        self._last_phi = phi
        dphi = (vx * cy - vy * cx) / (cx * cx + cy * cy)
        return np.array([self._theta(), phi, self._dtheta(), dphi])

    def ball_spin(self) -> float:
        """Ball angular velocity about the hinge axis, world frame [rad/s].

        From qvel (the free joint's angular velocity is in the body frame) rather than cvel,
        which after mj_step still holds the velocity of the step's start: the z row of the
        body's rotation matrix times the body-frame angular velocity."""
        d = self.data
        w, x, y, z = d.qpos[self.ball_qpos + 3 : self.ball_qpos + 7]
        j = self.ball_dof + 3
        return float(
            2 * (x * z - w * y) * d.qvel[j]
            + 2 * (y * z + w * x) * d.qvel[j + 1]
            + (1 - 2 * (x * x + y * y)) * d.qvel[j + 2]
        )

    def ball_z(self) -> float:
        """Out-of-plane position of the ball centre [m] (0: centred between the plates)."""
        return float(self.data.qpos[self.ball_qpos + 2])

    def set_state(self, state: ArrayLike) -> None:
        """Set MuJoCo's state from (theta, phi, theta', phi'), rolling without slip, in contact."""
        theta, phi, dtheta, dphi = (float(v) for v in np.asarray(state, dtype=float))
        pose = {
            k: float(v[0])
            for k, v in ball_pose_from_state(self.geometry, self.radius, [state]).items()
        }
        d = self.data
        mujoco.mj_resetData(self.model, d)
        if self.has_hinge:
            d.qpos[self.hinge_qpos] = theta
            d.qvel[self.hinge_dof] = dtheta
        elif theta != 0.0 or dtheta != 0.0:
            raise ValueError("state: the plates are locked at theta = 0 in this model")
        d.qpos[self.ball_qpos : self.ball_qpos + 3] = [pose["x"], pose["y"], 0.0]
        d.qpos[self.ball_qpos + 3 : self.ball_qpos + 7] = [1.0, 0.0, 0.0, 0.0]
        d.qvel[self.ball_dof : self.ball_dof + 3] = [pose["vx"], pose["vy"], 0.0]
        # Free-joint angular velocity is in the body frame (identity orientation here).
        d.qvel[self.ball_dof + 3 : self.ball_dof + 6] = [0.0, 0.0, pose["spin"]]
        self._vartheta = pose["vartheta"]
        self._phi_turns = pose["turns"]
        self._last_phi = phi
        self.forward()

    # ------------------------------------------------------------------ forces
    def _frenet_world(self) -> tuple[float, float]:
        """World-frame unit tangent at the current closest rim point."""
        th = self._theta()
        c, s = math.cos(th), math.sin(th)
        _, _, tx, ty = self._rim_point_tangent(self._vartheta)
        return c * tx - s * ty, s * tx + c * ty

    def contact_forces_per_plate(self) -> tuple[float, float, float, float, int]:
        """(F_n front, F_n back, F_s front, F_s back, number of contacts) [N].

        MuJoCo's force on the ball from each plate's contacts, projected on the outward normal
        n_out and the tangent tau at the ball; F_n > 0 in compression. This is what
        ``mj_contactForce`` returns (the force of geom1 on geom2 in the contact frame, whose
        rows are the normal and two tangents; with elliptic cones the efc forces are exactly
        these components), read from ``efc_force`` in one pass over the contacts, and sign-flipped
        where the ball is geom1. The forces are those the last mj_step solved, i.e. of the state
        before that step.
        """
        d = self.data
        n = d.ncon
        if n == 0:
            return 0.0, 0.0, 0.0, 0.0, 0
        con = d.contact
        geoms = con.geom[:n].tolist()
        addresses = con.efc_address[:n].tolist()
        frames = con.frame[:n].tolist()
        efc = d.efc_force
        wtx, wty = self._frenet_world()
        fn = [0.0, 0.0]
        fs = [0.0, 0.0]
        count = 0
        ball = self.ball_geom
        for (g1, g2), adr, fr in zip(geoms, addresses, frames, strict=True):
            if g1 == ball:
                other, sign = g2, -1.0
            elif g2 == ball:
                other, sign = g1, 1.0
            else:
                continue
            f0, f1, f2 = efc[adr], efc[adr + 1], efc[adr + 2]
            # world force = frame^T f (rows of frame: normal, t1, t2); in-plane part only
            fx = sign * (fr[0] * f0 + fr[3] * f1 + fr[6] * f2)
            fy = sign * (fr[1] * f0 + fr[4] * f1 + fr[7] * f2)
            side = 0 if self._geom_side_z[other] >= 0 else 1
            fs[side] += fx * wtx + fy * wty
            fn[side] += -fx * wty + fy * wtx  # n_out = k x tau
            count += 1
        return fn[0], fn[1], fs[0], fs[1], count

    def contact_forces(self) -> tuple[float, float, int]:
        """(F_n, F_s, number of ball-plate contacts), summed over both plates [N]."""
        fn0, fn1, fs0, fs1, count = self.contact_forces_per_plate()
        return fn0 + fn1, fs0 + fs1, count

    def slip_speed(self) -> float:
        """Tangential speed of the ball's contact point relative to the plates [m/s]."""
        _, _, vx, vy = self._plate_frame_floats()
        _, _, tx, ty = self._rim_point_tangent(self._vartheta)
        s_dot = vx * tx + vy * ty
        return abs(s_dot + self.radius * (self.ball_spin() - self._dtheta()))

    def energy(self) -> float:
        """Kinetic plus potential energy of plates and ball [J], MuJoCo's own accounting of the
        current state (all six ball velocities, not the rolling model's)."""
        mujoco.mj_energyPos(self.model, self.data)
        mujoco.mj_energyVel(self.model, self.data)
        return float(self.data.energy[0] + self.data.energy[1])

    def warnings(self) -> int:
        """Total number of MuJoCo warnings raised so far."""
        return int(sum(w.number for w in self.data.warning))
