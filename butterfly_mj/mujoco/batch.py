"""Many MuJoCo simulations of the robot stepped together (``mujoco.batch.Batch``).

With the engine's rim contact (:mod:`butterfly_mj.mujoco.rim_contact`) MuJoCo computes every
simulation's contact itself; only the contact impedance is set per simulation (``Batch.expand``
of ``pair_solimp``) once per control period. On the tangent-box path (no C extension) each
simulation needs its contact boxes moved before every step; ``Batch.expand`` gives every
simulation its own ``body_pos``/``body_quat``, and the contact core
(:mod:`butterfly_mj.mujoco.contact`, the same formulas the single simulation runs on floats)
serves all of them in one vectorised call. One vectorised controller call then serves every
episode between steps, so the Python cost per episode-step shrinks with the batch size while
MuJoCo steps natively on its thread pool. Every method takes ``ids``, the simulations to work on
(default all), so that a sweep can process only the live ones.

Example
-------
>>> from butterfly_mj.model.params import RobotParams
>>> from butterfly_mj.mujoco.files import load_model
>>> params = RobotParams()
>>> runner = BatchRunner(params, load_model(params), nsim=2)
>>> runner.set_states([[0.0, 0.2, 0.0, 0.0], [0.0, -0.2, 0.0, 0.0]])
>>> runner.step([0.0, 0.0])
>>> runner.get_states()[:, 1].round(3).tolist()    # the balls start rolling down
[0.2, -0.2]
"""

from __future__ import annotations

import mujoco
import mujoco.batch
import numpy as np
from numpy.typing import ArrayLike, NDArray

from butterfly_mj.errors import UserInputError
from butterfly_mj.model.geometry import RimGeometry
from butterfly_mj.model.params import RobotParams
from butterfly_mj.model.xp import VECTOR
from butterfly_mj.mujoco import contact
from butterfly_mj.mujoco.joints import FreeJoint
from butterfly_mj.mujoco.native import batch_poses
from butterfly_mj.mujoco.runtime import ButterflyMujoco

__all__ = ["BatchRunner"]

Array = NDArray[np.float64]
Ids = NDArray[np.intp] | None


class BatchRunner:
    """``nsim`` simulations of the robot model in one ``mujoco.batch.Batch``.

    Parameters
    ----------
    params : RobotParams
    model : mujoco.MjModel
        The tangent-box model (:func:`butterfly_mj.mujoco.files.load_model`).
    nsim : int
    nthread : int
        MuJoCo threads (0: all CPUs).
    native : bool
        Pose the contact boxes in C when the extension is built
        (:class:`~butterfly_mj.mujoco.native.BatchPoses`); the poses agree with the numpy
        path's to rounding.
    """

    def __init__(
        self,
        params: RobotParams,
        model: mujoco.MjModel,
        nsim: int,
        nthread: int = 0,
        *,
        native: bool = True,
    ) -> None:
        if nsim < 1:
            raise UserInputError(f"nsim: must be at least 1, got {nsim}")
        if params.rolling_resistance > 0:
            raise UserInputError(
                "rolling_resistance: batched runs do not apply the rolling resistance (a torque"
                " the single simulation applies before each step); set it to 0 or run episodes"
                " one at a time"
            )
        self.params, self.model, self.nsim = params, model, nsim
        self.batch = mujoco.batch.Batch(model, nsim, nthread)
        self.geometry = RimGeometry.from_params(params)
        self.rim = params.rim
        self.radius = params.effective_radius
        self.qpos = self.batch.bind("qpos")
        self.qvel = self.batch.bind("qvel")
        self.ctrl = self.batch.bind("ctrl")
        self.ncon = self.batch.bind("ncon")
        one = ButterflyMujoco(params, model)
        # With the engine's rim contact the boxes stay put: only the impedance is per simulation.
        self.engine_contact, self._iterations = one.engine_contact, one.pose_iterations
        self._accel_gain = one.plate_accel_gain
        self.body_pos = self.body_quat = None
        if not self.engine_contact:
            self.body_pos = self.batch.expand("body_pos")
            self.body_quat = self.batch.expand("body_quat")
        m = model
        self._hq = int(m.joint("hinge").qposadr[0])
        self._hv = int(m.joint("hinge").dofadr[0])
        self.ball = FreeJoint.of(m, "ball")  # named addresses in qpos and qvel
        self._boxes = [m.body("contact_front").id, m.body("contact_back").id]
        self._depth = float(m.geom("edge_front").size[1])
        self._vartheta = np.zeros(nsim)
        self.qacc = self.batch.bind("qacc")
        self._rollout_out: dict[tuple[int, int], dict[str, np.ndarray]] = {}
        #: consecutive physics steps without contact of each simulation (the end rule's count)
        self.without = np.zeros(nsim, dtype=int)
        self._turns = np.zeros(nsim)
        self._last_phi = np.zeros(nsim)
        self._tangent = (np.ones(nsim), np.zeros(nsim))
        self._posed_theta = np.zeros(nsim)
        self._impedance_rule = contact.impedance_rule(model, params.g)
        self._penetration = one.static_penetration
        self.pair_solimp = None
        if self._impedance_rule is not None:
            self.pair_solimp = self.batch.expand("pair_solimp")
        # The poses in C when the extension is built (BUTTERFLY_MJ_NATIVE=0: numpy).
        self._all = np.arange(nsim, dtype=np.int64)  # ids[...] checks and wraps like numpy
        self._native = None if not native else batch_poses(one, {
            "qpos": self.qpos, "qvel": self.qvel, "ctrl": self.ctrl, "body_pos": self.body_pos,
            "body_quat": self.body_quat, "pair_solimp": self.pair_solimp,
            "vartheta": self._vartheta, "tx": self._tangent[0], "ty": self._tangent[1],
            "posed_theta": self._posed_theta})  # fmt: skip
        self._reads = self._native is not None and self._native.reads

    def _ids(self, ids: ArrayLike | None) -> NDArray[np.intp] | slice:
        return slice(None) if ids is None else np.asarray(ids, dtype=np.intp)

    # ------------------------------------------------------------------ state
    def set_states(self, states: ArrayLike, ids: ArrayLike | None = None) -> None:
        """Set the simulations ``ids`` (default all) from generalized states (n, 4), rolling,
        in contact; the others are untouched."""
        sel = self._all if ids is None else self._all[np.asarray(ids, dtype=np.intp)]
        x = np.asarray(states, dtype=float).reshape(sel.size, 4)
        if not np.all(np.isfinite(x)):
            raise UserInputError("states: must be finite")
        pose = contact.ball_pose_from_state(self.geometry, self.radius, x, self._penetration)
        self.batch.reset(None if ids is None else sel, stage=mujoco.mjtStage.mjSTAGE_NONE.value)
        q, v = self.qpos, self.qvel
        q[sel, self._hq] = x[:, 0]
        v[sel, self._hv] = x[:, 2]
        b = self.ball
        for column, value in ((b.x, pose["x"]), (b.y, pose["y"]), (b.z, 0.0)):
            q[sel, column] = value
        q[np.ix_(sel, np.arange(b.quat.start, b.quat.stop))] = [1.0, 0.0, 0.0, 0.0]
        for column, value in ((b.vx, pose["vx"]), (b.vy, pose["vy"]), (b.vz, 0.0)):
            v[sel, column] = value
        v[np.ix_(sel, np.arange(b.omega.start, b.omega.stop))] = 0.0
        v[sel, b.omega.stop - 1] = pose["spin"]  # about the world z (identity orientation)
        self._vartheta[sel] = pose["vartheta"]  # in place: the native poses point into it
        self._turns[sel] = pose["turns"]
        self._last_phi[sel] = x[:, 1]
        self.without[sel] = 0
        self.update_contact_geometry(None if ids is None else sel)
        self.batch.forward(None if ids is None else sel)

    def _plate_frame(self, sel) -> tuple[Array, Array, Array, Array, Array, Array]:
        q, v = self.qpos[sel], self.qvel[sel]
        th, dth = q[:, self._hq], v[:, self._hv]
        b = self.ball
        return (
            th,
            dth,
            *contact.plate_frame(th, dth, q[:, b.x], q[:, b.y], v[:, b.vx], v[:, b.vy], VECTOR),
        )

    def get_states(self, ids: ArrayLike | None = None) -> Array:
        """(n, 4) generalized states of the simulations ``ids`` (default all), phi unwrapped."""
        if self._reads:  # in C: the per-call cost of numpy on a few states is the most of it
            return self._native.states(self._all if ids is None else self._all[ids],
                                       self._turns, self._last_phi)  # fmt: skip
        sel = self._ids(ids)
        th, dth, cx, cy, vx, vy = self._plate_frame(sel)
        phi, dphi, turns = contact.ball_angle(
            cx, cy, vx, vy, self._turns[sel], self._last_phi[sel], VECTOR
        )
        self._turns[sel] = turns
        self._last_phi[sel] = phi
        return np.column_stack([th, phi, dth, dphi])

    def slip_speeds(self, ids: ArrayLike | None = None) -> Array:
        """(n,) slip speeds [m/s] along the tangent the boxes were last posed with."""
        if self._reads:
            return self._native.slips(self._all if ids is None else self._all[ids])
        sel = self._ids(ids)
        _, dth, _, _, vx, vy = self._plate_frame(sel)
        q, v = self.qpos[sel], self.qvel[sel]
        spin = contact.ball_spin(*q[:, self.ball.quat].T, *v[:, self.ball.omega].T)
        tx, ty = self._tangent[0][sel], self._tangent[1][sel]
        return contact.slip_speed(vx, vy, tx, ty, spin, dth, self.radius)

    def ball_heights(self, ids: ArrayLike | None = None) -> Array:
        """(n,) world heights of the ball centres [m]."""
        return self.qpos[self._ids(ids), self.ball.y]

    def warnings(self, ids: ArrayLike | None = None) -> NDArray[np.int64]:
        """(n,) total MuJoCo warnings of each simulation so far."""
        return self.batch.warning[self._ids(ids), :, 1].sum(axis=1)

    # ------------------------------------------------------------------ stepping
    def update_contact_geometry(self, ids: ArrayLike | None = None, impedance: bool = True) -> None:
        """Pose the tangent boxes of the simulations ``ids`` for their current state and, with
        ``impedance``, set their contact impedance (:func:`contact.impedance`; it reads the
        plate torque in ``ctrl``: set it first)."""
        if self.engine_contact and not (impedance and self._impedance_rule is not None):
            return  # nothing to pose, nothing to set
        if self._native is not None:
            self._native.pose(self._all if ids is None else self._all[ids], impedance)
            return
        sel = self._ids(ids)
        th, dth, cx, cy, vx, vy = self._plate_frame(sel)
        v, x, y, qw, qz, tx, ty, kappa = contact.tangent_pose(
            self.rim, cx, cy, self._vartheta[sel], self._depth, VECTOR, self._iterations
        )
        self._vartheta[sel] = v
        self._tangent[0][sel], self._tangent[1][sel] = tx, ty
        self._posed_theta[sel] = th
        for body in () if self.engine_contact else self._boxes:
            self.body_pos[sel, body, 0] = x
            self.body_pos[sel, body, 1] = y
            self.body_quat[sel, body, 0] = qw
            self.body_quat[sel, body, 3] = qz
        if impedance and self._impedance_rule is not None:
            ddth = self.ctrl[sel, 0] * self._accel_gain
            d = contact.impedance(
                th, dth, ddth, cx, cy, vx, vy, tx, ty, kappa, self.radius, self._impedance_rule,
                VECTOR,
            )  # fmt: skip
            self.pair_solimp[sel, :, 0] = d[:, None]

    def world_tangents(self, ids: ArrayLike | None = None) -> tuple[Array, Array]:
        """World-frame unit rim tangents at the contacts the boxes were last posed for."""
        sel = self._ids(ids)
        th = self._posed_theta[sel]
        tx, ty = self._tangent[0][sel], self._tangent[1][sel]
        c, s = np.cos(th), np.sin(th)
        return c * tx - s * ty, s * tx + c * ty

    def advance(self, torques: ArrayLike | None = None, ids: ArrayLike | None = None) -> None:
        """Apply plate torques (one per simulation of ``ids``) and advance the simulations
        ``ids`` (default all) one physics step with the boxes as they are posed."""
        sel = self._ids(ids)
        if torques is not None:
            self.ctrl[sel, 0] = torques
        self.batch.step(None if ids is None else sel)

    def control_period(
        self, torques: Array, ids: NDArray[np.intp], rule, step: int, per_control: int,
        kicks=None,
    ) -> tuple[Array, Array, NDArray[np.int_]]:  # fmt: skip
        """One control period of the simulations ``ids`` (the structure of a single episode's,
        :class:`~butterfly_mj.mujoco.loop.ControlLoop`): hold ``torques`` (n,) [N m], set the
        contact impedance, then ``per_control`` physics steps from physics step ``step``, under
        the end ``rule``. ``kicks`` (a sweep's impulses) act over the first step.

        Returns
        -------
        fn : (n,) contact normal force on the ball [N], solved at the period's first step
        slip : (n,) slip speed at the period's start [m/s]
        code : (n,) end codes (:data:`~butterfly_mj.outcome.REASONS` indices, 0: go on)
        """
        # All simulations: a slice (and None for MuJoCo), no fancy indexing or id checks.
        everyone = None if ids.size == self.nsim else ids
        sel = slice(None) if everyone is None else ids
        self.ctrl[sel, 0] = torques  # the impedance reads the plate's acceleration under it
        self.update_contact_geometry(everyone, impedance=True)
        slip = self.slip_speeds(everyone)
        if self.engine_contact and kicks is None:
            fn, longest = self._rollout_period(ids, everyone, sel, rule, step, per_control)
        else:
            fn, longest = self._stepped_period(ids, everyone, sel, rule, step, per_control, kicks)
        code = rule.reason_code(
            step=step,
            finite=True,
            warned=self.warnings(everyone) > 0,
            slip=slip,
            without=longest,
            ball_y=self.ball_heights(everyone),
            xp=VECTOR,
        )
        return fn, slip, code

    def _normal_force(self, everyone, sel, qacc: Array) -> Array:
        """The summed contact force on the ball along the outward normal n_out = k x tau of the
        posed tangent (world) [N], from the ball's in-plane accelerations ``qacc`` (n, nv) of
        the state before a step (the force MuJoCo solved there)."""
        tx, ty = self.world_tangents(everyone)
        ax, ay = qacc[:, self.ball.vx], qacc[:, self.ball.vy]
        return self.params.m * (-ax * ty + (ay + self.params.g) * tx)

    def _rollout_period(self, ids, everyone, sel, rule, step, per_control):
        """(F_n, longest run without contact) of a period stepped by one ``Batch.rollout``
        recording the contact count and the accelerations after each substep (the engine's
        rim contact needs nothing done between substeps; one call instead of one per substep,
        with the same steps)."""
        buffers = self._rollout_out.get((ids.size, per_control)) if everyone is None else None
        out = self.batch.rollout(per_control, record=["ncon", "qacc"], ids=everyone, out=buffers)
        if everyone is None:  # reused next period (the records are read before then)
            self._rollout_out[(ids.size, per_control)] = out
        ncon = out["ncon"].reshape(ids.size, per_control)
        fn = self._normal_force(everyone, sel, out["qacc"][:, 0])
        if (ncon > 0).all():  # in contact at every substep: every count resets to 0
            self.without[sel] = 0
            return fn, np.zeros(ids.size, dtype=int)
        without, longest = self.without[sel], np.zeros(ids.size, dtype=int)
        for sub in range(per_control):
            without = rule.count_without_contact(without, ncon[:, sub], step + sub)
            longest = np.maximum(longest, without)
        self.without[sel] = without
        return fn, longest

    def _stepped_period(self, ids, everyone, sel, rule, step, per_control, kicks):
        """(F_n, longest run without contact) of a period stepped one substep at a time (the
        tangent-box path re-poses the boxes before each; impulses act over the first)."""
        longest = np.zeros(ids.size, dtype=int)
        bx, by = self.ball.vx, self.ball.vy  # the ball's in-plane dofs
        for sub in range(per_control):
            if sub:
                self.update_contact_geometry(everyone, impedance=False)
            self.advance(None, everyone)
            if sub == 0:
                # at each period's first step, as a single episode reads its forces (less an
                # impulse's force acting in that step)
                fn = self._normal_force(everyone, sel, self.qacc[sel])
                if kicks is not None and kicks.active.size:
                    tx, ty = self.world_tangents(everyone)
                    fn -= -kicks.qfrc[ids, bx] * ty + kicks.qfrc[ids, by] * tx
                if kicks is not None:
                    kicks.stop()
            without = rule.count_without_contact(self.without[sel], self.ncon[sel], step + sub)
            self.without[sel] = without
            longest = np.maximum(longest, without)
        return fn, longest

    def step(self, torques: ArrayLike | None = None, ids: ArrayLike | None = None) -> None:
        """Pose the boxes, apply plate torques and advance the simulations ``ids`` one step."""
        self.update_contact_geometry(ids)
        self.advance(torques, ids)
