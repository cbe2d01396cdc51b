"""One MuJoCo simulation of the robot: the contact's impedance, state and contact read-out.

:class:`ButterflyMujoco` owns an ``mjModel``/``mjData`` pair of the generated model and provides

* :meth:`~ButterflyMujoco.step` - set the plate torque, set the contact impedance for the state
  (and, on the tangent-box path only, move the boxes to the rim point closest to the ball,
  :mod:`butterfly_mj.mujoco.contact`), ``mj_step``. With the engine's rim contact
  (:mod:`butterfly_mj.mujoco.rim_contact`) MuJoCo computes the contact itself;
* :meth:`~ButterflyMujoco.get_state` / :meth:`~ButterflyMujoco.set_state` - (theta, phi, theta',
  phi') through the named joints, and the inverse consistent with rolling without slip;
* :meth:`~ButterflyMujoco.contact_forces` - MuJoCo's contact forces summed per plate and
  expressed in the Frenet frame at the ball as (F_n, F_s).

The per-step work runs on Python floats read once per step from cached views of ``qpos`` and
``qvel`` (numpy's per-call overhead would cost more than the arithmetic); the formulas are those
the batch runs on arrays.

Example
-------
>>> from butterfly_mj.model.params import RobotParams
>>> sim = ButterflyMujoco.from_params(RobotParams())
>>> sim.set_state([0.0, 0.2, 0.0, 0.0])
>>> sim.step(0.0)
>>> [round(float(v), 3) for v in sim.get_state()[:2]]   # the ball starts rolling down
[-0.0, 0.2]
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from butterfly_mj.errors import UserInputError
from butterfly_mj.model.dynamics import ROLLING_SIGN_SCALE
from butterfly_mj.model.geometry import RimGeometry
from butterfly_mj.model.params import RobotParams
from butterfly_mj.model.xp import SCALAR
from butterfly_mj.mujoco import contact, rim_contact
from butterfly_mj.mujoco.files import load_model
from butterfly_mj.mujoco.joints import FreeJoint

__all__ = ["ButterflyMujoco"]

Array = NDArray[np.float64]


class ButterflyMujoco:
    """One MuJoCo simulation of the robot (see the module docstring).

    Parameters
    ----------
    params : RobotParams
    model : mujoco.MjModel
        A compiled scene from :func:`~butterfly_mj.mujoco.files.load_model`.
    """

    def __init__(self, params: RobotParams, model: mujoco.MjModel) -> None:
        """Bind ``params`` and a compiled ``model`` of them; measures the ball's static
        contact depth once (400 steps, a few milliseconds) and leaves the data reset."""
        self.params = params
        self.model = model
        self.data = mujoco.MjData(model)
        self.geometry = RimGeometry.from_params(params)
        self.rim = params.rim
        self.radius = params.effective_radius
        m, d = model, self.data
        names = {m.joint(j).name for j in range(m.njnt)}
        # Without a hinge (plates locked) theta and theta' are zero.
        self.has_hinge = "hinge" in names
        self.hinge_qpos = int(m.joint("hinge").qposadr[0]) if self.has_hinge else -1
        self.hinge_dof = int(m.joint("hinge").dofadr[0]) if self.has_hinge else -1
        self.actuator = m.actuator("plate_torque").id if self.has_hinge else -1
        #: the ball's free joint (named addresses in qpos and qvel)
        self.ball = FreeJoint.of(m, "ball")
        self.ball_qpos, self.ball_dof = self.ball.qpos, self.ball.dof
        self.ball_body = m.body("ball").id
        self.plates_body = m.body("plates").id
        self.ball_geom = m.geom("ball").id
        self.glue = m.equality("glue").id
        bodies = {m.body(b).name for b in range(m.nbody)}
        self.tangent_boxes = "contact_front" in bodies
        # MuJoCo's narrow phase computes the rim contact itself (rim_contact): the boxes stay
        # put; else they are re-posed tangent to the rim before every step.
        self.engine_contact = self.tangent_boxes and rim_contact.engine_contact(m)
        # Newton iterations of a pose. Tangent-box path, every physics step: with one, the box
        # stays a few 1e-9 m off the exact closest point and the closed loop drifts 1e-5 rad
        # from the exact contact in 10 s (surov2015); with two, 1e-11 rad. Engine contact: the
        # pose (for the impedance and the force projection) is taken once per control period.
        self.pose_iterations = 3 if self.engine_contact else 2
        self._box_pos: list[Array] = []
        self._box_quat: list[Array] = []
        self.box_bodies: tuple[int, ...] = ()
        self.box_geoms: tuple[int, ...] = ()
        self.box_depth = 0.0
        if self.tangent_boxes:
            self.box_bodies = (m.body("contact_front").id, m.body("contact_back").id)
            self.box_geoms = (m.geom("edge_front").id, m.geom("edge_back").id)
            self.box_depth = float(m.geom("edge_front").size[1])
            # Live row views of the model's body poses: written in place every step.
            self._box_pos = [m.body_pos[b] for b in self.box_bodies]
            self._box_quat = [m.body_quat[b] for b in self.box_bodies]
        # The step's contact impedance (the model's butterfly_impedance numeric; see
        # contact.impedance): solimp dmin of each ball-box pair, rewritten every step.
        self._impedance_rule = contact.impedance_rule(m, params.g)
        # theta'' of the plates under the motor alone per unit of ctrl (gear / I_hinge): the
        # impedance needs the plate's own acceleration (contact.impedance)
        self.plate_accel_gain = 0.0
        if self.has_hinge:
            inertia = m.body_inertia[self.plates_body][2] + m.dof_armature[self.hinge_dof]
            self.plate_accel_gain = float(m.actuator_gear[self.actuator, 0] / inertia)
        self._penetration = 0.0
        self._solimp = [m.pair_solimp[i] for i in range(m.npair)]
        # Live views of the state: read as floats once per step.
        self._qpos, self._qvel = d.qpos, d.qvel
        self._ctrl = d.ctrl
        self._warnings = d.warning.number
        # z of each geom in its plate (front plate at z > 0), for the per-plate force split
        self._geom_front = (m.geom_pos[:, 2] + m.body_pos[m.geom_bodyid, 2] >= 0).tolist()
        self._vartheta = 0.0  # warm start of the closest-rim-point search
        self._turns = 0.0  # unwrapping of phi
        self._last_phi = 0.0
        self._tangent = (1.0, 0.0)  # unit rim tangent at the posed contact, plate frame
        self._posed_theta = 0.0  # plate angle of the state the boxes were posed for
        # Rolling resistance: a torque applied before every step (see _resist_rolling).
        self.rolling_resistance = params.rolling_resistance
        self._penetration = self._settled_penetration()
        mujoco.mj_resetData(m, d)

    @property
    def static_penetration(self) -> float:
        """The ball's static contact depth per unit of the normal gravity share [m]
        (measured once, see :meth:`_settled_penetration`)."""
        return self._penetration

    def _settled_penetration(self) -> float:
        """The in-plane depth [m] per unit of the normal gravity share at which this model's
        soft contact holds the ball at rest (see :func:`contact.ball_pose_from_state`).

        Measured, not computed from solref/solimp: set exactly touching at the top waist
        (phi = 0, gravity along the normal), the ball settles for 400 steps (hundreds of contact
        time constants); the depth is how far it sank. MuJoCo's steady state couples the two
        faces and their friction rows through the constraint's diagonal approximation, and
        the single-contact closed form r = (1 - d) a0 / (k d^2) is 30 % off.
        Zero for a model without contact pairs."""
        if not self.model.npair:
            return 0.0
        self.set_state([0.0, 0.0, 0.0, 0.0])
        cx, cy = self._plate_frame()[2:4]
        for _ in range(400):
            self.step(0.0)
        sx, sy = self._plate_frame()[2:4]
        depth = math.hypot(cx, cy) - math.hypot(sx, sy)
        geo = self.geometry.evaluate(np.array([0.0]))
        rho, n = geo.rho[0], geo.n[0]
        return float(depth * np.dot(rho, n) / (n[1] * np.hypot(*rho)))

    @classmethod
    def from_params(cls, params: RobotParams, **variant) -> ButterflyMujoco:
        """Load the model of ``params`` (``variant``: options of
        :func:`~butterfly_mj.mujoco.files.load_model`)."""
        return cls(params, load_model(params, **variant))

    # ------------------------------------------------------------------ floats of the state
    def _floats(self) -> tuple[float, float, float, float, float, float]:
        """(theta, theta', x, y, vx, vy) of the plates and the ball centre (world), as floats."""
        q, v = self._qpos.tolist(), self._qvel.tolist()
        b = self.ball
        if self.has_hinge:
            th, dth = q[self.hinge_qpos], v[self.hinge_dof]
        else:
            th = dth = 0.0
        return th, dth, q[b.x], q[b.y], v[b.vx], v[b.vy]

    def _plate_frame(self) -> tuple[float, float, float, float, float, float]:
        """(theta, theta', cx, cy, vx, vy): ball centre and velocity in the plate frame."""
        th, dth, px, py, vx, vy = self._floats()
        return th, dth, *contact.plate_frame(th, dth, px, py, vx, vy, SCALAR)

    # ------------------------------------------------------------------ contact geometry
    def update_contact_geometry(self, impedance: bool = True) -> None:
        """Move both tangent boxes to the rim point closest to the ball (plate frame) and, with
        ``impedance``, set the contact impedance for the state (:func:`contact.impedance`; an
        episode sets it once per control period). With the engine's rim contact there is no box
        to move: without ``impedance`` (and rolling resistance) this does nothing."""
        if self.engine_contact and not impedance and not self.rolling_resistance:
            return
        self._pose_boxes(*self._plate_frame(), impedance)

    def _pose_boxes(
        self,
        theta: float,
        dtheta: float,
        cx: float,
        cy: float,
        vx: float,
        vy: float,
        impedance: bool = True,
    ) -> None:
        """Pose the boxes for the plate-frame ball state (see :func:`contact.plate_frame`) at
        plate angle ``theta``; the tangent and angle are kept for projecting the forces MuJoCo
        solves at this state."""
        if self.rolling_resistance > 0:  # the forces of the last step, at its pose
            self._resist_rolling(self.contact_forces()[0], dtheta)
        v, x, y, qw, qz, tx, ty, kappa = contact.tangent_pose(
            self.rim, cx, cy, self._vartheta, self.box_depth, SCALAR, self.pose_iterations
        )
        self._vartheta = v
        self._tangent = (tx, ty)
        self._posed_theta = theta
        if not self.engine_contact:
            for pos, quat in zip(self._box_pos, self._box_quat, strict=True):
                pos[0] = x
                pos[1] = y
                quat[0] = qw
                quat[3] = qz
        if impedance and self._impedance_rule is not None:
            ddtheta = self._ctrl[self.actuator] * self.plate_accel_gain if self.has_hinge else 0.0
            d = contact.impedance(
                theta, dtheta, float(ddtheta), cx, cy, vx, vy, tx, ty, kappa, self.radius,
                self._impedance_rule, SCALAR,
            )  # fmt: skip
            for row in self._solimp:
                row[0] = d

    def _resist_rolling(self, normal: float, dtheta: float) -> None:
        """Apply the rolling resistance for the next step: the torque -mu F_n tanh(psi' / eps)
        about the hinge axis on the ball and its reaction on the plates, with psi' the ball's
        spin relative to the plates, F_n the in-plane normal force the last step solved (one
        step old) and eps :data:`ROLLING_SIGN_SCALE`, as in the analytic model.

        The in-plane F_n, not the contacts' own normal forces: the ball is wedged between two
        plate edges, and how MuJoCo splits the wedge's load between their normal and
        out-of-plane friction forces changes as the ball rolls (their sum over F_n was measured
        1.72 at rest and 2.36 rolling), which the rolling model does not describe. Applied, not
        MuJoCo's condim-6 rolling friction: with this model's soft contacts, a rolling friction
        that stays saturated while the ball rolls drifts the ball off the contact boxes (the
        contact dropped within 0.2 s at mu = 1e-4 m, with or without noslip iterations)."""
        d = self.data
        spin = self.ball_spin() - dtheta
        torque = -self.rolling_resistance * normal * math.tanh(spin / ROLLING_SIGN_SCALE)
        d.xfrc_applied[self.ball_body, 5] = torque
        if self.has_hinge:
            d.qfrc_applied[self.hinge_dof] = -torque

    # ------------------------------------------------------------------ stepping
    def step(self, torque: float = 0.0) -> None:
        """Apply the plate torque [N m], update the contact boxes, advance one time step."""
        if self.has_hinge:
            self._ctrl[self.actuator] = torque
        self.update_contact_geometry()
        mujoco.mj_step(self.model, self.data)

    def forward(self) -> None:
        """Recompute derived quantities (contacts, forces) for the current state."""
        self.update_contact_geometry()
        mujoco.mj_forward(self.model, self.data)

    # ------------------------------------------------------------------ state
    def get_state(self) -> Array:
        """(theta, phi, theta', phi') of the current MuJoCo state; phi is unwrapped."""
        return np.array(self.read_state())

    def read_state(self) -> tuple[float, float, float, float]:
        """:meth:`get_state` as a tuple of floats (the hot path's form)."""
        th, dth, cx, cy, vx, vy = self._plate_frame()
        phi, dphi, self._turns = contact.ball_angle(
            cx, cy, vx, vy, self._turns, self._last_phi, SCALAR
        )
        self._last_phi = phi
        return th, phi, dth, dphi

    def ball_spin(self) -> float:
        """Ball angular velocity about the hinge axis, world frame [rad/s].

        From qvel (the free joint's angular velocity is in the body frame) rather than cvel,
        which after mj_step still holds the velocity of the step's start."""
        q, v = self._qpos.tolist(), self._qvel.tolist()
        return contact.ball_spin(*q[self.ball.quat], *v[self.ball.omega])

    def ball_z(self) -> float:
        """Out-of-plane position of the ball centre [m] (0: centred between the plates)."""
        return float(self._qpos[self.ball.z])

    def ball_height(self) -> float:
        """World height of the ball centre [m]."""
        return float(self._qpos[self.ball.y])

    def set_state(self, state: ArrayLike) -> None:
        """Set MuJoCo's state from (theta, phi, theta', phi'), rolling without slip, in contact."""
        x = np.asarray(state, dtype=float)
        if x.shape != (4,) or not np.all(np.isfinite(x)):
            raise UserInputError(f"state: expected 4 finite numbers, got {state!r}")
        theta, phi, dtheta, _ = x.tolist()
        pose = {
            k: float(v[0])
            for k, v in contact.ball_pose_from_state(
                self.geometry, self.radius, x[None], self._penetration
            ).items()
        }
        d = self.data
        mujoco.mj_resetData(self.model, d)
        if self.has_hinge:
            d.qpos[self.hinge_qpos] = theta
            d.qvel[self.hinge_dof] = dtheta
        elif theta != 0.0 or dtheta != 0.0:
            raise UserInputError("state: the plates are locked at theta = 0 in this model")
        d.qpos[self.ball.pose] = [pose["x"], pose["y"], 0.0, 1.0, 0.0, 0.0, 0.0]
        # Free-joint angular velocity is in the body frame (identity orientation here).
        d.qvel[self.ball.velocity] = [pose["vx"], pose["vy"], 0.0, 0.0, 0.0, pose["spin"]]
        self._vartheta = pose["vartheta"]
        self._turns = pose["turns"]
        self._last_phi = phi
        self.forward()

    # ------------------------------------------------------------------ forces
    def contact_forces_per_plate(self) -> tuple[float, float, float, float, int]:
        """(F_n front, F_n back, F_s front, F_s back, number of contacts) [N].

        MuJoCo's force on the ball from each plate's contacts, projected on the outward normal
        n_out and the tangent tau at the ball; F_n > 0 in compression. This is what
        ``mj_contactForce`` returns (the force of geom1 on geom2 in the contact frame, whose
        rows are the normal and two tangents; with elliptic cones the efc forces are exactly
        these components), read from ``efc_force`` in one pass over the contacts, and sign-flipped
        where the ball is geom1. The forces are those the last mj_step solved, i.e. of the state
        before that step, so they are projected with the plate angle and rim tangent of that
        state (the ones the boxes were posed with). A contact MuJoCo excluded from the solver
        (``efc_address`` -1, e.g. at distance exactly 0) carries no force.
        """
        d = self.data
        n = d.ncon
        if n == 0:
            return 0.0, 0.0, 0.0, 0.0, 0
        con = d.contact
        efc = d.efc_force.tolist()
        th = self._posed_theta
        c, s = math.cos(th), math.sin(th)
        tx, ty = self._tangent
        wtx, wty = c * tx - s * ty, s * tx + c * ty  # world tangent
        fn = [0.0, 0.0]
        fs = [0.0, 0.0]
        count = 0
        ball, front = self.ball_geom, self._geom_front
        for (g1, g2), adr, fr in zip(
            con.geom.tolist(), con.efc_address.tolist(), con.frame.tolist(), strict=True
        ):
            if g1 == ball:
                other, sign = g2, -1.0
            elif g2 == ball:
                other, sign = g1, 1.0
            else:
                continue
            count += 1
            if adr < 0:
                continue
            f0, f1, f2 = efc[adr : adr + 3]
            # world force = frame^T f (rows of frame: normal, t1, t2); in-plane part only
            fx = sign * (fr[0] * f0 + fr[3] * f1 + fr[6] * f2)
            fy = sign * (fr[1] * f0 + fr[4] * f1 + fr[7] * f2)
            side = 0 if front[other] else 1
            fs[side] += fx * wtx + fy * wty
            fn[side] += -fx * wty + fy * wtx  # n_out = k x tau
        return fn[0], fn[1], fs[0], fs[1], count

    def contact_forces(self) -> tuple[float, float, int]:
        """(F_n, F_s, number of ball-plate contacts), summed over both plates [N]."""
        fn0, fn1, fs0, fs1, count = self.contact_forces_per_plate()
        return fn0 + fn1, fs0 + fs1, count

    def slip_speed(self) -> float:
        """Tangential speed of the ball's contact point relative to the plates [m/s], along the
        rim tangent at the point closest to the ball now."""
        _, dth, cx, cy, vx, vy = self._plate_frame()
        tx, ty = contact.tangent_pose(self.rim, cx, cy, self._vartheta, 0.0, SCALAR, 3)[5:7]
        return contact.slip_speed(vx, vy, tx, ty, self.ball_spin(), dth, self.radius)

    def energy(self) -> float:
        """Kinetic plus potential energy of plates and ball [J], MuJoCo's own accounting of the
        current state (all six ball velocities, not the rolling model's)."""
        mujoco.mj_energyPos(self.model, self.data)
        mujoco.mj_energyVel(self.model, self.data)
        return float(self.data.energy[0] + self.data.energy[1])

    def warnings(self) -> int:
        """Total number of MuJoCo warnings raised so far."""
        return int(sum(self._warnings.tolist()))
