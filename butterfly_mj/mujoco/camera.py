"""A simulated camera in the loop: the ball seen by the vision camera, as on the real robot.

The real robot measures the plates with an encoder and the ball with a camera. Here
:class:`BallCamera` renders the scene's ``vision`` camera offscreen (MuJoCo's renderer; the package
selects EGL when headless), thresholds the ball's colour in HSV with OpenCV, fits the smallest
enclosing circle to the largest blob's outline (the plates hide part of the ball; a centroid would
be biased away from them) and maps its centre to the plane of the ball centre with the pinhole
model of the camera (it looks along -z from height Z, vertical field of view ``fovy``):
``x = (u - W/2) Z / f``, ``y = -(v - H/2) Z / f``, ``f = (H/2) / tan(fovy/2)``.

:class:`CameraInTheLoop` wraps any controller: it reads theta and theta' from the encoder (the
hinge joint) and estimates phi and phi' from the camera frames with an alpha-beta tracker that
runs at the control rate, predicts between frames, and compensates a camera delay (8 ms on the
real robot) by predicting the delayed measurement forward. The true state it is handed is used
only for theta, theta' (and logged for comparison), never for the ball.
"""

from __future__ import annotations

import collections
import math
from collections.abc import Callable

import cv2
import mujoco
import numpy as np
from numpy.typing import NDArray

from butterfly_mj.errors import UserInputError
from butterfly_mj.mujoco.render import make_renderer

__all__ = ["BallCamera", "CameraInTheLoop"]

Array = NDArray[np.float64]
TWO_PI = 2 * math.pi


class BallCamera:
    """Render the vision camera and locate the ball centre in the world plane z = 0.

    Parameters
    ----------
    model : mujoco.MjModel
    width, height : int
        Image size [px].
    camera : str
        A camera looking along -z (the scene's ``vision`` camera).
    """

    # HSV window of the red ball, wide enough for the part seen through the tinted front plate.
    LOWER = ((0, 60, 60), (160, 60, 60))
    UPPER = ((12, 255, 255), (180, 255, 255))

    def __init__(
        self, model: mujoco.MjModel, *, width: int = 320, height: int = 240, camera: str = "vision"
    ) -> None:
        cam = model.camera(camera)
        if not np.allclose(model.cam_quat[cam.id], [1, 0, 0, 0]) or model.cam_pos[cam.id][2] <= 0:
            raise UserInputError(f"camera {camera!r}: must look along -z from above the plates")
        self.width, self.height, self.camera = width, height, camera
        # A machine-vision frame needs neither shadows nor anti-aliasing (the ball fit does not
        # use them) and renders 8 times faster without.
        self._renderer = make_renderer(model, width, height, samples=0, shadows=False)
        self._z = float(model.cam_pos[cam.id][2])
        self._center = np.asarray(model.cam_pos[cam.id][:2], dtype=float)
        self._f = (height / 2) / math.tan(math.radians(float(model.cam_fovy[cam.id])) / 2)

    def image(self, data: mujoco.MjData) -> NDArray[np.uint8]:
        """The RGB frame of the current state."""
        self._renderer.update_scene(data, camera=self.camera)
        return self._renderer.render()

    def locate(self, rgb: NDArray[np.uint8]) -> tuple[float, float] | None:
        """World (x, y) of the ball centre in an RGB frame, or None if no ball is seen [m]."""
        hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
        mask = cv2.inRange(hsv, self.LOWER[0], self.UPPER[0]) | cv2.inRange(
            hsv, self.LOWER[1], self.UPPER[1]
        )
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        if not contours:
            return None
        blob = max(contours, key=cv2.contourArea)
        if cv2.contourArea(blob) < 4:
            return None
        # The plates hide part of the ball (less than half): the smallest circle enclosing the
        # visible outline is the ball's, where a centroid would be pulled away from the plates.
        (u, v), _ = cv2.minEnclosingCircle(blob)
        scale = self._z / self._f
        x = (u + 0.5 - self.width / 2) * scale + self._center[0]
        y = -(v + 0.5 - self.height / 2) * scale + self._center[1]
        return float(x), float(y)

    def measure(self, data: mujoco.MjData) -> tuple[float, float] | None:
        """Render and locate: the ball centre seen now [m]."""
        return self.locate(self.image(data))

    def close(self) -> None:
        self._renderer.close()


class CameraInTheLoop:
    """Wrap a controller so that it sees the ball through the camera (see the module docstring).

    Parameters
    ----------
    controller : callable
        ``controller(state) -> torque``.
    camera : BallCamera
    data : mujoco.MjData
        The simulation's data (rendered at the frame times).
    rate_hz : float
        Camera frame rate [Hz].
    delay_s : float
        Latency from exposure to measurement [s].
    alpha, beta : float
        Gains of the alpha-beta tracker on phi.
    control_dt : float
        Period of the controller calls [s].
    predictor : callable, optional
        ``predictor(state, u) -> phi''`` used between frames (e.g. the generalized model's);
        without it the tracker predicts at constant phi'.
    """

    def __init__(
        self,
        controller,
        camera: BallCamera,
        data: mujoco.MjData,
        *,
        rate_hz: float = 60.0,
        delay_s: float = 0.008,
        alpha: float = 0.3,
        beta: float = 0.05,
        control_dt: float = 1e-3,
        predictor: Callable[[Array, float], float] | None = None,
    ) -> None:
        if not (rate_hz > 0 and delay_s >= 0 and 0 < alpha <= 1 and 0 < beta < 2):
            raise UserInputError("camera: need rate > 0, delay >= 0, 0 < alpha <= 1, 0 < beta < 2")
        self.controller, self.camera, self.data = controller, camera, data
        self.rate_hz, self.delay_s = rate_hz, delay_s
        self.alpha, self.beta, self.dt = alpha, beta, control_dt
        self.predictor = predictor
        self._u = 0.0
        self._pending: collections.deque = collections.deque()
        self._next_frame = 0.0
        self._phi = self._phidot = None
        self._last_update = 0.0
        self.frames = self.misses = 0
        self.errors: list[tuple[float, float, float]] = []  # (t, phi error, phi' error)
        self.transverse = getattr(controller, "transverse", None)
        self.describe = lambda: {
            "sensor": "camera",
            "rate_hz": rate_hz,
            "delay_s": delay_s,
            "alpha": alpha,
            "beta": beta,
            "image": [camera.width, camera.height],
            "controller": getattr(controller, "describe", lambda: None)(),
        }

    def _phi_of(self, theta: float, xy: tuple[float, float], near: float) -> float:
        c, s = math.cos(theta), math.sin(theta)
        px, py = c * xy[0] + s * xy[1], -s * xy[0] + c * xy[1]  # plate frame
        raw = math.atan2(px, py)
        return raw + TWO_PI * round((near - raw) / TWO_PI)

    def __call__(self, state: Array) -> float:
        theta, phi_true, dtheta, phidot_true = (float(v) for v in state)
        t = float(self.data.time)
        if self._phi is None:  # initialise from the first frame, at rest as far as it knows
            xy = self.camera.measure(self.data)
            if xy is None:
                raise UserInputError("camera: the ball is not visible in the first frame")
            self._phi, self._phidot = self._phi_of(theta, xy, phi_true), 0.0
            self._next_frame = t + 1.0 / self.rate_hz
            self.frames += 1
        else:  # predict: with the model's phi'' if given, else at constant phi'
            if self.predictor is not None:
                est = np.array([theta, self._phi, dtheta, self._phidot])
                self._phidot += self.predictor(est, self._u) * self.dt
            self._phi += self._phidot * self.dt
        if t >= self._next_frame - 1e-12:
            self._pending.append((t + self.delay_s, theta, self.camera.measure(self.data)))
            self._next_frame += 1.0 / self.rate_hz
            self.frames += 1
        while self._pending and self._pending[0][0] <= t + 1e-12:
            _, theta_then, xy = self._pending.popleft()
            if xy is None:
                self.misses += 1
                continue
            predicted_then = self._phi - self._phidot * self.delay_s
            measured = self._phi_of(theta_then, xy, predicted_then)
            residual = measured - predicted_then
            elapsed = max(t - self._last_update, 1.0 / self.rate_hz)
            self._phi += self.alpha * residual
            self._phidot += self.beta * residual / elapsed
            self._last_update = t
        self.errors.append((t, self._phi - phi_true, self._phidot - phidot_true))
        self._u = float(self.controller(np.array([theta, self._phi, dtheta, self._phidot])))
        return self._u
