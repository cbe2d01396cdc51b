"""Output feedback as on the real robot: the encoder for the plates, delayed frames for the ball.

:class:`EstimatedFeedback` wraps a state-feedback controller. At every control step it reads theta
and theta' (the encoder: exact here), advances the :class:`~butterfly_mj.sensing.ekf.BallEKF`
over the last period with the encoder readings at both of its ends and the torque it held, asks
the frame source whether a frame is exposed now, fuses the frames whose latency has elapsed at
their exposure time, and applies the controller to (theta, phi_hat, theta', phi'_hat). The true
ball state it is handed goes only to the frame source (which is the camera: a rendered image or
the :class:`~butterfly_mj.sensing.camera_model.ModelledCamera`) and to the error log.

A frame source has ``exposes(step) -> bool``, ``measure(...)`` (see :class:`FrameSource`) and
``delay_steps``.
"""

from __future__ import annotations

import collections
import math
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from butterfly_mj.control import as_controller
from butterfly_mj.errors import UserInputError
from butterfly_mj.sensing.ekf import BallEKF

__all__ = ["FrameSource", "EstimatedFeedback"]

Array = NDArray[np.float64]


class FrameSource(Protocol):
    delay_steps: int

    def exposes(self, step: int) -> bool: ...

    def measure_state(self, state: Array, phi_near: float) -> float | None:
        """phi [rad] seen in a frame of the true ``state`` (unwrapped near ``phi_near``), or
        None when the ball is not found."""


class EstimatedFeedback:
    """A controller seeing the ball through delayed frames (see the module docstring).

    Parameters
    ----------
    controller : callable
        ``controller(state) -> torque`` on (theta, phi, theta', phi').
    estimator : BallEKF
    source : FrameSource
    compensate : bool
        Fuse each frame at its exposure time (True) or as if it were current.
    torque_limit : float, optional
        The plant's torque limit [N m], so that the estimator propagates with the torque applied.
    velocity_lag_s : float
        Half the plant's physics step [s] when its phi' is a semi-implicit Euler velocity, as in
        MuJoCo (the estimate is shifted onto it: :meth:`_position_lead`); 0 for a plant whose
        positions and velocities are one smooth trajectory.
    first_frame_steps : int
        Until a frame finds the ball (the first can be dropped) the motor holds zero torque; if
        none has after this many control steps, the camera cannot see it: an error.
    """

    def __init__(
        self,
        controller,
        estimator: BallEKF,
        source: FrameSource,
        *,
        compensate: bool = True,
        torque_limit: float | None = None,
        velocity_lag_s: float = 0.0,
        describe: dict[str, Any] | None = None,
        first_frame_steps: int = 1000,
    ) -> None:
        law = as_controller(controller)
        self.controller, self.estimator, self.frames_from = controller, estimator, source
        # The Controller members of the wrapped law (the estimate feeds it, the runners see it).
        self.hold_period, self.source, self.orbit = law.hold_period, law.source, law.orbit
        self.compensate, self.torque_limit = compensate, torque_limit
        self.velocity_lag_s = velocity_lag_s
        #: control steps the loop waits for a first frame that finds the ball (then an error)
        self.first_frame_steps = first_frame_steps
        self._pending: collections.deque = collections.deque()
        self._step = 0
        self._enc: tuple[float, float] | None = None
        self._u = 0.0
        self.frames = self.misses = 0
        self.errors: list[tuple[float, float, float]] = []  # (step, phi err, phi' err)
        self.detections: list[tuple[int, float, float]] = []  # (step exposed, phi seen, phi true)
        self.transverse = law.transverse
        self._describe = {
            **(describe or {}),
            "compensate": compensate,
            "controller": law.describe(),
        }

    def describe(self) -> dict[str, Any]:
        return self._describe

    def _frame(self, state: Array) -> None:
        phi = self.frames_from.measure_state(state, self.estimator.phi)
        self.frames += 1
        if phi is None:
            self.misses += 1
            return
        self.detections.append((self._step, phi, float(state[1])))
        self._pending.append((self._step + self.frames_from.delay_steps, self._step, phi))

    def __call__(self, state: Array) -> float:
        theta, phi_true, dtheta, dphi_true = (float(v) for v in state)
        enc = (theta, dtheta)
        ekf = self.estimator
        if self._enc is None:  # the first frame that finds the ball initialises it, at rest
            exposed = self.frames_from.exposes(self._step)
            phi0 = self.frames_from.measure_state(state, phi_true) if exposed else None
            self.frames += exposed
            if phi0 is None:  # not found yet (a dropped frame): the motor waits, torque 0
                self.misses += exposed
                if self._step >= self.first_frame_steps:
                    raise UserInputError(
                        f"camera: no frame found the ball in the first {self._step} control"
                        " steps (is it in view?)"
                    )
                self._step += 1
                return 0.0
            ekf.reset(phi0, 0.0)
        else:
            ekf.predict(self._enc, enc, self._u)
            if self.frames_from.exposes(self._step):
                self._frame(state)
        while self._pending and self._pending[0][0] <= self._step:
            _, exposed, phi = self._pending.popleft()
            ekf.update(phi, steps_ago=self._step - exposed if self.compensate else 0)
        dphi = ekf.dphi
        if self.velocity_lag_s:
            dphi -= self.velocity_lag_s * self._position_lead(theta, ekf.phi, dtheta, dphi)
        self.errors.append((self._step, ekf.phi - phi_true, dphi - dphi_true))
        u = float(self.controller(np.array([theta, ekf.phi, dtheta, dphi])))
        if self.torque_limit is not None:
            u = min(max(u, -self.torque_limit), self.torque_limit)
        self._enc, self._u = enc, u
        self._step += 1
        return u

    def _position_lead(self, theta: float, phi: float, dtheta: float, dphi: float) -> float:
        """d/dt of phi' as seen by phi's positions under semi-implicit Euler [rad/s^2].

        The plant's positions advance with the step's new velocity, p_{k+1} = p_k + h v_{k+1}, so
        the derivative of the phi samples (what the estimator follows) leads the phi' that the
        state map projects from the velocity by h/2 times the rate of the velocity term, phi''
        minus the curvature of phi along a straight-line step in the plant's coordinates (ball
        centre in the world, plate angle). With the world polar rate phi' - theta' and the
        centre's radial rate r'/r = (d ln|rho|/d phi) phi', that curvature is
        -2 (r'/r)(phi' - theta'). Measured on a MuJoCo orbit (per physics step): the lead left
        after h/2 phi'' alone was 3.8e-5 rad/s rms, after this 1.9e-7."""
        ekf = self.estimator
        curvature = -2.0 * ekf.radius_slope(phi) * dphi * (dphi - dtheta)
        return ekf.acceleration(theta, phi, dtheta, dphi, self._u) - curvature

    def statistics(self, *, settle_steps: int = 0) -> dict[str, float | int]:
        """Estimate and detection errors after ``settle_steps`` control steps [rad, rad/s]."""
        err = np.array(self.errors, dtype=float).reshape(-1, 3)
        late = err[err[:, 0] >= settle_steps]
        det = np.array(self.detections, dtype=float).reshape(-1, 3)
        det_err = det[:, 1] - det[:, 2] if len(det) else np.zeros(0)
        rms = lambda v: float(math.sqrt(np.mean(v**2))) if len(v) else float("nan")  # noqa: E731
        return {
            "phi_est_rms_rad": rms(late[:, 1]),
            "phidot_est_rms_rad_s": rms(late[:, 2]),
            "detection_rms_rad": rms(det_err),
            "detection_bias_rad": float(np.mean(det_err)) if len(det_err) else float("nan"),
            "frames": self.frames,
            "frames_missed": self.misses,
        }
