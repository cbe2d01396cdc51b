"""Many MuJoCo episodes stepped together (``mujoco.batch.Batch``), for sweeps and speed.

Each simulation needs its tangent contact boxes moved before every step; ``Batch.expand`` gives
every simulation its own ``body_pos``/``body_quat``, and one vectorised Newton solve serves all of
them. One vectorised controller call (e.g. ``TransverseLQR`` on an (n, 4) array) then serves every
episode between steps, so the Python cost per episode-step shrinks with the batch size while
MuJoCo steps natively on its thread pool.

Example
-------
>>> runner = BatchRunner(params, model, nsim=256)                          # doctest: +SKIP
>>> runner.set_states(states); runner.step(controller(runner.get_states()))  # doctest: +SKIP
"""

from __future__ import annotations

import mujoco
import mujoco.batch
import numpy as np
from numpy.typing import ArrayLike, NDArray

from butterfly_mj.model.geometry import RimGeometry
from butterfly_mj.model.params import RobotParams
from butterfly_mj.mujoco.runtime import ball_pose_from_state

__all__ = ["BatchRunner"]

Array = NDArray[np.float64]
TWO_PI = 2 * np.pi


class BatchRunner:
    """``nsim`` simulations of the robot model in one ``mujoco.batch.Batch``.

    Parameters
    ----------
    params : RobotParams
    model : mujoco.MjModel
        The tangent-box model (:func:`butterfly_mj.mujoco.runtime.load_model`).
    nsim : int
    nthread : int
        MuJoCo threads (0: all CPUs).
    """

    def __init__(
        self, params: RobotParams, model: mujoco.MjModel, nsim: int, nthread: int = 0
    ) -> None:
        if nsim < 1:
            raise ValueError(f"nsim: must be at least 1, got {nsim}")
        self.params, self.model, self.nsim = params, model, nsim
        self.batch = mujoco.batch.Batch(model, nsim, nthread)
        self.geometry = RimGeometry.from_params(params)
        self.qpos = self.batch.bind("qpos")
        self.qvel = self.batch.bind("qvel")
        self.ctrl = self.batch.bind("ctrl")
        self.body_pos = self.batch.expand("body_pos")
        self.body_quat = self.batch.expand("body_quat")
        m = model
        self._hq = int(m.jnt_qposadr[m.joint("hinge").id])
        self._hv = int(m.jnt_dofadr[m.joint("hinge").id])
        self._bq = int(m.jnt_qposadr[m.joint("ball").id])
        self._bv = int(m.jnt_dofadr[m.joint("ball").id])
        self._boxes = [m.body("contact_front").id, m.body("contact_back").id]
        self._depth = float(m.geom_size[m.geom("edge_front").id, 1])
        self._d0, self._d2 = params.rim_delta0, params.rim_delta2
        self._R = params.effective_radius
        self._vartheta = np.zeros(nsim)
        self._turns = np.zeros(nsim)
        self._last_phi = np.zeros(nsim)

    # ------------------------------------------------------------------ state
    def set_states(self, states: ArrayLike) -> None:
        """Set every simulation from generalized states (nsim, 4), rolling, in contact."""
        x = np.asarray(states, dtype=float).reshape(self.nsim, 4)
        pose = ball_pose_from_state(self.geometry, self._R, x)
        self.batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE.value)
        q, v = self.qpos, self.qvel
        q[:, self._hq] = x[:, 0]
        v[:, self._hv] = x[:, 2]
        b, j = self._bq, self._bv
        q[:, b], q[:, b + 1], q[:, b + 2] = pose["x"], pose["y"], 0.0
        q[:, b + 3 : b + 7] = [1.0, 0.0, 0.0, 0.0]
        v[:, j], v[:, j + 1] = pose["vx"], pose["vy"]
        v[:, j + 2 : j + 5] = 0.0
        v[:, j + 5] = pose["spin"]
        self._vartheta = pose["vartheta"].copy()
        self._turns = pose["turns"]
        self._last_phi = x[:, 1].copy()
        self.update_contact_geometry()
        self.batch.forward()

    def _plate_frame(self) -> tuple[Array, Array, Array, Array]:
        q, v = self.qpos, self.qvel
        th, dth = q[:, self._hq], v[:, self._hv]
        px, py = q[:, self._bq], q[:, self._bq + 1]
        rvx, rvy = v[:, self._bv] + dth * py, v[:, self._bv + 1] - dth * px
        c, s = np.cos(th), np.sin(th)
        return c * px + s * py, -s * px + c * py, c * rvx + s * rvy, -s * rvx + c * rvy

    def get_states(self) -> Array:
        """(nsim, 4) generalized states, phi unwrapped per simulation."""
        cx, cy, vx, vy = self._plate_frame()
        raw = np.arctan2(cx, cy)
        jump = raw + self._turns - self._last_phi
        self._turns -= TWO_PI * np.round(jump / TWO_PI)
        phi = raw + self._turns
        self._last_phi = phi
        dphi = (vx * cy - vy * cx) / (cx * cx + cy * cy)
        return np.column_stack([self.qpos[:, self._hq], phi, self.qvel[:, self._hv], dphi])

    # ------------------------------------------------------------------ stepping
    def update_contact_geometry(self) -> None:
        """Vectorised closest-rim-point Newton solve and tangent-box poses for all simulations."""
        cx, cy, _, _ = self._plate_frame()
        d0, d2 = self._d0, self._d2
        vt = self._vartheta
        for _ in range(4):  # warm-started: converges to rounding in 2-3 steps at 1 kHz
            s, c = np.sin(vt), np.cos(vt)
            c2, s2 = c * c - s * s, 2 * s * c
            de, d1, dd = d0 - d2 * c2, 2 * d2 * s2, 4 * d2 * c2
            ex, ey = de * s - cx, de * c - cy
            r1x, r1y = d1 * s + de * c, d1 * c - de * s
            r2x, r2y = (dd - de) * s + 2 * d1 * c, (dd - de) * c - 2 * d1 * s
            vt = vt - (ex * r1x + ey * r1y) / (r1x * r1x + r1y * r1y + ex * r2x + ey * r2y)
        self._vartheta = vt
        s, c = np.sin(vt), np.cos(vt)
        de = d0 - d2 * (c * c - s * s)
        d1 = 4 * d2 * s * c
        tx, ty = d1 * s + de * c, d1 * c - de * s
        norm = np.hypot(tx, ty)
        tx, ty = tx / norm, ty / norm
        half = 0.5 * np.arctan2(ty, tx)
        for body in self._boxes:
            self.body_pos[:, body, 0] = de * s + self._depth * ty
            self.body_pos[:, body, 1] = de * c - self._depth * tx
            self.body_quat[:, body, 0] = np.cos(half)
            self.body_quat[:, body, 3] = np.sin(half)

    def step(self, torques: ArrayLike | None = None, ids: ArrayLike | None = None) -> None:
        """Apply plate torques (nsim,), move the boxes, advance the simulations ``ids``
        (default all) one step."""
        if torques is not None:
            self.ctrl[:, 0] = torques
        self.update_contact_geometry()
        self.batch.step(ids)
