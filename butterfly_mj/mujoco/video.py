"""Offscreen video of an episode: MuJoCo's renderer, an OpenCV overlay, an mp4 file.

Frames come from ``mujoco.Renderer`` on a scene camera (headless: the package sets
``MUJOCO_GL=egl`` when it is unset and there is no display, so Mesa renders on the CPU). Each frame
carries the time, phi and F_n, and a small phase portrait (phi mod 2 pi, phi') with the planned
orbit in grey and the motion so far in colour. Frames are written with ``cv2.VideoWriter`` and the
``mp4v`` codec, which needs no system ffmpeg (browsers may not play it; re-encode to H.264 with
imageio-ffmpeg if needed). A video that is interrupted is deleted; write it through
:class:`butterfly_mj.io.Outputs` to publish it only with the other results.

Example
-------
>>> import tempfile
>>> from pathlib import Path
>>> from butterfly_mj.model.params import RobotParams
>>> from butterfly_mj.mujoco.episode import EpisodeConfig, run_episode
>>> from butterfly_mj.mujoco.runtime import ButterflyMujoco
>>> sim = ButterflyMujoco.from_params(RobotParams())
>>> path = Path(tempfile.mkdtemp()) / "rest.mp4"
>>> with EpisodeVideo(sim.model, path, fps=10, width=160, height=120) as video:
...     log = run_episode(sim, lambda x: 0.0, [0.0, 0.3, 0.0, 0.0], EpisodeConfig(duration=0.5),
...                       frame_callback=video.frame, frame_interval_s=0.1)
>>> video.frames
5
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import mujoco
import numpy as np
from numpy.typing import NDArray

from butterfly_mj.errors import UserInputError
from butterfly_mj.mujoco.render import make_renderer

__all__ = ["EpisodeVideo"]

Array = NDArray[np.float64]
TWO_PI = 2 * math.pi


class EpisodeVideo:
    """Render frames of a running episode into an mp4 file.

    Parameters
    ----------
    model : mujoco.MjModel
    path : str or Path
        Output file (.mp4).
    fps : float
        Frames per second of simulated time.
    width, height : int
        Frame size [px] (at most the model's offscreen buffer, 1280 x 960).
    camera : str
        Scene camera name (``vision`` looks along the hinge axis; ``oblique``).
    orbit_phi, orbit_phidot : ndarray, optional
        The planned orbit for the phase-portrait inset.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        path: str | Path,
        *,
        fps: float = 30.0,
        width: int = 640,
        height: int = 480,
        camera: str = "vision",
        antialias: bool = False,
        orbit_phi: Array | None = None,
        orbit_phidot: Array | None = None,
    ) -> None:
        if not (fps > 0 and math.isfinite(fps)):
            raise UserInputError(f"--fps: must be positive, got {fps}")
        max_w, max_h = int(model.vis.global_.offwidth), int(model.vis.global_.offheight)
        if not (16 <= width <= max_w and 16 <= height <= max_h):
            raise UserInputError(
                f"--width/--height: frame size must be between 16 and {max_w} x {max_h} px,"
                f" got {width} x {height}"
            )
        names = [model.camera(i).name for i in range(model.ncam)]
        if camera not in names:
            raise UserInputError(f"--camera: {camera!r} is not a scene camera ({names})")
        self.path = Path(path)
        self.fps, self.width, self.height, self.camera = fps, width, height, camera
        # The renderer (the slow part) first, then the writer: a signal during either leaves
        # no file behind (a writer never released would write it again when collected).
        self._renderer = make_renderer(model, width, height, samples=4 if antialias else 0)
        try:
            self._writer = cv2.VideoWriter(
                str(self.path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (width, height)
            )
            if not self._writer.isOpened():
                raise UserInputError(f"--video {path}: OpenCV cannot write an mp4 file there")
        except BaseException:
            if getattr(self, "_writer", None) is not None:
                self._writer.release()
            self._renderer.close()
            self.path.unlink(missing_ok=True)
            raise
        self.frames = 0
        #: Optional ``annotate(bgr_image, camera_name)`` drawing into each frame (the camera
        #: sensor's detection).
        self.annotate = None
        self._trail: list[list[tuple[int, int]]] = []
        self._inset = self._make_inset(orbit_phi, orbit_phidot)

    # ------------------------------------------------------------------ inset
    def _make_inset(self, phi: Array | None, phidot: Array | None):
        w, h = max(80, self.width // 3), max(60, self.height // 4)
        vmax = 1.5 * float(np.max(phidot)) if phidot is not None else 3.0
        vmin = -0.25 * vmax

        def to_px(p: float, v: float) -> tuple[int, int]:
            x = int(6 + (p % TWO_PI) / TWO_PI * (w - 12))
            y = int(h - 6 - (v - vmin) / (vmax - vmin) * (h - 12))
            return x, min(max(y, 0), h - 1)

        base = np.full((h, w, 3), 245, dtype=np.uint8)
        zero = to_px(0.0, 0.0)[1]
        cv2.line(base, (0, zero), (w - 1, zero), (180, 180, 180), 1)
        if phi is not None and phidot is not None:
            pts = np.array([to_px(p, v) for p, v in zip(phi, phidot, strict=True)], np.int32)
            # one polyline per lap of the inset: cut where phi wraps (x jumps across the inset),
            # so no line runs back across it
            cuts = np.flatnonzero(np.abs(np.diff(pts[:, 0])) > w // 2) + 1
            pieces = [piece for piece in np.split(pts, cuts) if len(piece) > 1]
            cv2.polylines(base, pieces, False, (150, 150, 150), 1, cv2.LINE_AA)
        cv2.putText(
            base,
            "phi' vs phi",
            (6, 14),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.4,
            (60, 60, 60),
            1,
            cv2.LINE_AA,
        )
        cv2.rectangle(base, (0, 0), (w - 1, h - 1), (120, 120, 120), 1)
        return base, to_px

    # ------------------------------------------------------------------ frames
    def frame(self, sim, t: float, state: Array) -> None:
        """Render the current state of ``sim`` (a ButterflyMujoco) with the overlay."""
        self._renderer.update_scene(sim.data, camera=self.camera)
        rgb = self._renderer.render()
        img = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
        if self.annotate is not None:
            self.annotate(img, self.camera)
        fn0, fn1, _, _, _ = sim.contact_forces_per_plate()
        phi, phidot = float(state[1]), float(state[3])
        lines = [f"t = {t:6.2f} s", f"phi = {phi:7.3f} rad", f"F_n = {1e3 * (fn0 + fn1):6.2f} mN"]
        for i, text in enumerate(lines):
            org = (10, 24 + 22 * i)
            cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 3, cv2.LINE_AA)
            cv2.putText(
                img, text, org, cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 1, cv2.LINE_AA
            )
        base, to_px = self._inset
        inset = base.copy()
        point = to_px(phi, phidot)
        # a new segment where phi wraps past 2 pi (either way), so the trail does not cross the
        # inset
        if not self._trail or abs(point[0] - self._trail[-1][-1][0]) > inset.shape[1] // 2:
            self._trail.append([])
        self._trail[-1].append(point)
        self._trail = self._trail[-3:]
        for segment in self._trail:
            if len(segment) > 1:
                cv2.polylines(
                    inset, [np.array(segment, np.int32)], False, (200, 120, 30), 1, cv2.LINE_AA
                )
        cv2.circle(inset, point, 3, (30, 30, 220), -1, cv2.LINE_AA)
        h, w = inset.shape[:2]
        img[-h - 8 : -8, -w - 8 : -8] = inset
        self._writer.write(img)
        self.frames += 1

    def close(self) -> None:
        """Finish the file."""
        self._writer.release()
        self._renderer.close()

    def __enter__(self) -> EpisodeVideo:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()
        if exc_type is not None:
            self.path.unlink(missing_ok=True)  # a partial video is no result
