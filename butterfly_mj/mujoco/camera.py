"""The ball seen by the vision camera, as on the real robot: rendering and detection.

:class:`BallCamera` renders the scene's ``vision`` camera offscreen (MuJoCo's renderer; the
package selects EGL when headless; no shadows or multisampling, which a machine-vision frame
does not need) after bringing the kinematics up to the current state (after ``mj_step`` the
renderer would draw the step's start: 0.5-3 mrad of lag). :meth:`BallCamera.locate` is a
pipeline that would run on a real image:

1. threshold the ball's colour in HSV and take the largest blob (OpenCV), its enclosing circle
   a first guess;
2. keep the pairs of 4-neighbour pixels across the blob's edge whose outer pixel is the dark
   background - the front plate hides part of the ball and tints it, so the outline there is
   not the ball's;
3. the circle that separates those inner from those outer pixel centres with the largest margin:
   a frame without multisampling is a hard raster (a pixel is the ball's when its centre is), so
   the centre lies where every pair is on the right side, and the middle of that region is the
   estimate. A linear programme in the centre, radius and margin (``scipy.optimize.linprog``,
   HiGHS), the distances linearised about an algebraic (Kasa) circle through the pairs' midpoints;
4. back-project the centre through the pinhole model of the camera (it looks along -z from
   height Z, vertical field of view ``fovy``): ``x = (u + 1/2 - W/2) Z / f``,
   ``y = -(v + 1/2 - H/2) Z / f``, ``f = (H/2) / tan(fovy/2)``.

Measured on 300 random states against MuJoCo's ball centre, the error in phi is 0.37 mrad rms
(bias -0.02 mrad) at 640 x 480 and 0.19 mrad at 1280 x 960, and along the designed orbit 0.37
and 0.19 mrad with no correlation from frame to frame; a least-squares circle through the
outline (the detector before) gave 0.48 and 0.16 on random states, 0.58 and 0.24 along the
orbit (frame-to-frame correlation 0.3), the smallest enclosing circle 1.03 and 0.93.

:class:`RenderedCamera` is the frame source of
:class:`~butterfly_mj.sensing.feedback.EstimatedFeedback`: it renders and detects at the
exposures of a schedule (a :class:`~butterfly_mj.sensing.camera_model.ModelledCamera`, whose
timing it borrows) and turns the centre into phi with the encoder's theta at the exposure.
"""

from __future__ import annotations

import dataclasses
import math

import cv2
import mujoco
import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linprog

from butterfly_mj.errors import UserInputError
from butterfly_mj.mujoco.render import make_renderer

__all__ = ["BallCamera", "Detection", "RenderedCamera", "phi_in_plate_frame"]

Array = NDArray[np.float64]
TWO_PI = 2 * math.pi


def phi_in_plate_frame(theta: float, x: float, y: float, near: float) -> float:
    """The ball angle of a world point (x, y) with the plates at ``theta``, unwrapped to the
    turn nearest ``near`` [rad] (clockwise from the plate's up axis, as in the models)."""
    c, s = math.cos(theta), math.sin(theta)
    raw = math.atan2(c * x + s * y, -s * x + c * y)
    return raw + TWO_PI * round((near - raw) / TWO_PI)


@dataclasses.dataclass(frozen=True)
class Detection:
    """A ball found in a frame: world centre (x, y) [m] in the plane z = 0, image centre (u, v)
    and radius [px], and the outline points the circle was fitted to (shape (n, 2) [px])."""

    x: float
    y: float
    u: float
    v: float
    radius_px: float
    points: Array


def _algebraic_circle(points: Array) -> tuple[float, float, float]:
    """Kasa's linear least-squares circle through ``points`` (n, 2) [px]: u^2 + v^2 = 2 a u +
    2 b v + c; a first guess within a small fraction of a pixel on a clean arc."""
    u, v = points[:, 0], points[:, 1]
    a, b, c = np.linalg.lstsq(np.column_stack([2 * u, 2 * v, np.ones_like(u)]), u * u + v * v,
                              rcond=None)[0]  # fmt: skip
    return float(a), float(b), float(np.sqrt(max(c + a * a + b * b, 0.0)))


def _max_margin_circle(
    inner: Array, outer: Array, guess: tuple[float, float, float], iterations: int = 1
) -> tuple[float, float, float] | None:
    """The circle (u, v, r) [px] with every ``inner`` pixel centre inside and every ``outer`` one
    outside by the largest margin, or None if the programme fails.

    Written here because no library fits a circle to a hard raster this way (OpenCV's fits are
    least squares or enclosing); the programme itself is scipy's. With the distances linearised
    about (u, v, r), |p - c - d| ~ |p - c| - n.d, the unknowns (du, dv, dr, t) satisfy
    |p - c| - n.d - r - dr <= -t inside and >= t outside; maximise t.
    """
    u, v, r = guess
    for _ in range(iterations):
        rows, bounds = [], []
        for points, side in ((inner, 1.0), (outer, -1.0)):
            d = points - (u, v)
            dist = np.hypot(d[:, 0], d[:, 1])
            n = d / np.maximum(dist, 1e-9)[:, None]
            ones = np.ones(len(points))
            rows.append(np.column_stack([-side * n[:, 0], -side * n[:, 1], -side * ones, ones]))
            bounds.append(side * (r - dist))
        res = linprog(
            (0.0, 0.0, 0.0, -1.0), A_ub=np.concatenate(rows), b_ub=np.concatenate(bounds),
            bounds=[(-3, 3), (-3, 3), (-3, 3), (None, None)], method="highs",
        )  # fmt: skip
        if not res.success:
            return None
        u, v, r = u + res.x[0], v + res.x[1], r + res.x[2]
    return float(u), float(v), float(r)


class BallCamera:
    """Render the vision camera and locate the ball centre (see the module docstring).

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
    #: Brightest value (0-255) of the background beside an outline point that is kept.
    DARK = 40
    #: Outline points needed for a fit.
    MIN_POINTS = 12

    def __init__(
        self, model: mujoco.MjModel, *, width: int = 640, height: int = 480, camera: str = "vision"
    ) -> None:
        cam = model.camera(camera)
        if not np.allclose(model.cam_quat[cam.id], [1, 0, 0, 0]) or model.cam_pos[cam.id][2] <= 0:
            raise UserInputError(f"camera {camera!r}: must look along -z from above the plates")
        self.model = model
        self.width, self.height, self.camera = width, height, camera
        self._renderer = make_renderer(model, width, height, samples=0, shadows=False)
        self._z = float(model.cam_pos[cam.id][2])
        self._center = np.asarray(model.cam_pos[cam.id][:2], dtype=float)
        self._f = (height / 2) / math.tan(math.radians(float(model.cam_fovy[cam.id])) / 2)

    def image(self, data: mujoco.MjData) -> NDArray[np.uint8]:
        """The RGB frame of the current state (kinematics recomputed first)."""
        mujoco.mj_kinematics(self.model, data)
        self._renderer.update_scene(data, camera=self.camera)
        return self._renderer.render()

    def locate(self, rgb: NDArray[np.uint8]) -> Detection | None:
        """The ball in an RGB frame, or None if it is not seen."""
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
        (u0, v0), r0 = cv2.minEnclosingCircle(blob)
        inner, outer = self._edge_pairs(mask, rgb, (u0, v0), r0)
        edge, fit = 0.5 * (inner + outer), None  # the pairs' midpoints: on the edge to half a px
        if len(inner) >= self.MIN_POINTS:
            fit = _max_margin_circle(inner, outer, _algebraic_circle(edge))
        if fit is not None:
            u, v, r = fit
        else:  # too little background-facing outline: the enclosing circle
            u, v, r, edge = u0, v0, r0, np.zeros((0, 2))
        scale = self._z / self._f
        x = (u + 0.5 - self.width / 2) * scale + self._center[0]
        y = -(v + 0.5 - self.height / 2) * scale + self._center[1]
        return Detection(float(x), float(y), u, v, r, edge)

    def _edge_pairs(
        self, mask: NDArray[np.uint8], rgb: NDArray[np.uint8], centre: tuple[float, float],
        radius: float,
    ) -> tuple[Array, Array]:  # fmt: skip
        """(inner, outer): pixel coordinates, shape (n, 2), of the 4-neighbour pairs across the
        blob's edge near the guessed circle whose outer pixel is the dark background."""
        reach = int(radius) + 3
        u0, v0 = int(round(centre[0])), int(round(centre[1]))
        lo = (max(u0 - reach, 1), max(v0 - reach, 1))
        hi = (min(u0 + reach, self.width - 2), min(v0 + reach, self.height - 2))
        if hi[0] < lo[0] or hi[1] < lo[1]:
            return np.zeros((0, 2)), np.zeros((0, 2))
        # a window one pixel wider than the searched one, so that every neighbour is in it
        window = (slice(lo[1] - 1, hi[1] + 2), slice(lo[0] - 1, hi[0] + 2))
        ball = mask[window] > 0
        crop = rgb[window]
        dark = np.maximum(np.maximum(crop[..., 0], crop[..., 1]), crop[..., 2]) < self.DARK
        vs, us = np.mgrid[1 : hi[1] - lo[1] + 2, 1 : hi[0] - lo[0] + 2]
        inner, outer = [], []
        for du, dv in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            ou, ov = us + du, vs + dv
            keep = ball[vs, us] & ~ball[ov, ou] & dark[ov, ou]
            inner.append(np.column_stack([us[keep], vs[keep]]))
            outer.append(np.column_stack([ou[keep], ov[keep]]))
        offset = np.array([lo[0] - 1, lo[1] - 1], dtype=float)
        return np.concatenate(inner) + offset, np.concatenate(outer) + offset

    def close(self) -> None:
        self._renderer.close()


class RenderedCamera:
    """Frames rendered and detected at the exposures of ``schedule`` (a frame source for
    :class:`~butterfly_mj.sensing.feedback.EstimatedFeedback`).

    Parameters
    ----------
    camera : BallCamera
    data : mujoco.MjData
        The simulation's data, rendered at each exposure.
    schedule
        Has ``exposes(step) -> bool`` and ``delay_steps`` (a ModelledCamera).
    """

    def __init__(self, camera: BallCamera, data: mujoco.MjData, schedule) -> None:
        self.camera, self.data, self.schedule = camera, data, schedule
        self.delay_steps = schedule.delay_steps
        self.last: Detection | None = None

    def exposes(self, step: int) -> bool:
        return self.schedule.exposes(step)

    def measure_state(self, state: Array, phi_near: float) -> float | None:
        """phi [rad] of the ball found in a frame rendered now; ``state`` gives only theta
        (the encoder)."""
        found = self.camera.locate(self.camera.image(self.data))
        self.last = found
        if found is None:
            return None
        return phi_in_plate_frame(float(state[0]), found.x, found.y, phi_near)

    def annotate(self, bgr: NDArray[np.uint8], camera: str) -> None:
        """Draw the last detection into a video frame of the scene camera ``camera`` (only the
        vision camera shares the detector's view; other cameras get none)."""
        found = self.last
        if found is None or camera != self.camera.camera:
            return
        k = bgr.shape[0] / self.camera.height
        centre = (int(round((found.u + 0.5) * k - 0.5)), int(round((found.v + 0.5) * k - 0.5)))
        cv2.circle(bgr, centre, int(round(found.radius_px * k)), (0, 255, 0), 1, cv2.LINE_AA)
        cv2.drawMarker(bgr, centre, (0, 255, 0), cv2.MARKER_CROSS, 8, 1)
        for u, v in found.points[:: max(1, len(found.points) // 40)]:
            cv2.circle(bgr, (int((u + 0.5) * k), int((v + 0.5) * k)), 1, (255, 255, 0), -1)
        # the legend, bottom left (the phase-portrait inset is bottom right)
        legend = "camera: detected ball (green circle, + centre), its edge pixels (cyan)"
        org = (10, bgr.shape[0] - 12)
        for colour, width in (((0, 0, 0), 3), ((255, 255, 255), 1)):
            cv2.putText(bgr, legend, org, cv2.FONT_HERSHEY_SIMPLEX, 0.4, colour, width, cv2.LINE_AA)
