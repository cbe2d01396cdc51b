"""A closed-loop MuJoCo episode as ``butterfly-mj episode`` runs it: start state, sensor, video.

:func:`run_mujoco_episode` builds the simulation of ``params``, wraps the controller in the
chosen sensor (MuJoCo's state, or the encoder plus the simulated camera), optionally renders a
video, runs :func:`~butterfly_mj.mujoco.episode.run_episode` and returns the summary (the log's
summary plus the start, orbit, sensor and camera statistics) with the log.

Example
-------
>>> from butterfly_mj.model.params import RobotParams
>>> from butterfly_mj.planning.presets import orbit_from_preset
>>> from butterfly_mj.mujoco.episode import EpisodeConfig
>>> params = RobotParams()
>>> orbit = orbit_from_preset(params, "designed")
>>> summary, log = run_mujoco_episode(params, orbit, lambda x: 0.0, EpisodeConfig(duration=0.05))
>>> summary["sensor"], summary["start"]
('state', 'orbit')
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from butterfly_mj.fields import check, setting
from butterfly_mj.io import Report
from butterfly_mj.model.dynamics import GeneralizedModel
from butterfly_mj.model.params import RobotParams
from butterfly_mj.mujoco.episode import EpisodeConfig, run_episode
from butterfly_mj.mujoco.log import EpisodeLog
from butterfly_mj.mujoco.runtime import ButterflyMujoco
from butterfly_mj.planning.orbit import PeriodicOrbit
from butterfly_mj.studies.closed_loop import start_state

__all__ = [
    "SENSORS",
    "VideoSettings",
    "SensorSettings",
    "run_mujoco_episode",
    "episode_report",
    "orbit_metadata",
]

SENSORS = ("state", "camera")


@dataclasses.dataclass(frozen=True)
class VideoSettings:
    """An mp4 of the episode: where to write it (a path the caller publishes), frame rate,
    size and scene camera."""

    path: Path | None = None
    fps: float = setting(30.0, "video frames per second", lo=1, hi=240)
    width: int = setting(640, "video width [px]", lo=16, hi=1280, kind=int)
    height: int = setting(480, "video height [px]", lo=16, hi=960, kind=int)
    camera: str = setting("vision", "scene camera", choices=("vision", "oblique"))
    antialias: bool = setting(
        False, "4x multisampling: smoother edges, twice the rendering time", kind=bool
    )

    def __post_init__(self) -> None:
        check(self)


@dataclasses.dataclass(frozen=True)
class SensorSettings:
    """What the controller sees: ``state`` (MuJoCo's state) or ``camera`` (the encoder for the
    plates, the rendered vision camera read with OpenCV for the ball)."""

    sensor: str = setting("state", "what the controller sees", choices=SENSORS)
    camera_rate: float = setting(60.0, "camera frames per second [Hz]", lo=1, hi=1000)
    camera_delay: float = setting(0.008, "camera latency, compensated [s]", lo=0, hi=0.5)
    camera_size: tuple[int, int] = (640, 480)

    def __post_init__(self) -> None:
        check(self)


def orbit_metadata(orbit: PeriodicOrbit, name: str | None = None) -> dict[str, Any]:
    """The orbit's description for summaries and logs."""
    return {
        **({"name": name} if name else {}),
        **orbit.describe(),
        "period_s": orbit.period,
    }


def run_mujoco_episode(
    params: RobotParams,
    orbit: PeriodicOrbit,
    controller,
    config: EpisodeConfig,
    *,
    start: str = "orbit",
    sensor: SensorSettings | None = None,
    video: VideoSettings | None = None,
    progress: Callable[[int], None] | None = None,
    metadata: dict[str, Any] | None = None,
) -> tuple[dict[str, Any], EpisodeLog]:
    """Run one episode (see the module docstring)."""
    sensor = sensor or SensorSettings()
    sim = ButterflyMujoco.from_params(params)
    x0 = start_state(orbit, start)
    wrapped = controller
    if sensor.sensor == "camera":
        from butterfly_mj.mujoco.camera import BallCamera, CameraInTheLoop

        model = GeneralizedModel(params)
        width, height = sensor.camera_size
        wrapped = CameraInTheLoop(
            controller,
            BallCamera(sim.model, width=width, height=height),
            sim.data,
            rate_hz=sensor.camera_rate,
            delay_s=sensor.camera_delay,
            control_dt=1.0 / config.control_rate,
            predictor=lambda x, u: float(model.accelerations(x, u)[1]),
        )
    meta = {"orbit": orbit_metadata(orbit), **(metadata or {})}
    run = {"progress": progress, "metadata": meta, "period_s": orbit.period}
    if video is None:
        log = run_episode(sim, wrapped, x0, config, **run)
        frames = None
    else:
        from butterfly_mj.mujoco.video import EpisodeVideo

        phi = np.linspace(0, 2 * np.pi, 400)
        with EpisodeVideo(
            sim.model,
            video.path,
            fps=video.fps,
            width=video.width,
            height=video.height,
            camera=video.camera,
            antialias=video.antialias,
            orbit_phi=phi,
            orbit_phidot=orbit.phidot(phi),
        ) as writer:
            log = run_episode(
                sim, wrapped, x0, config, frame_callback=writer.frame,
                frame_interval_s=1.0 / video.fps, **run,
            )  # fmt: skip
        frames = writer.frames
    summary = {**log.summary(), "start": start, "orbit": meta["orbit"], "sensor": sensor.sensor}
    if sensor.sensor == "camera":
        err = np.array(wrapped.errors)
        late = err[:, 0] >= min(1.0, err[-1, 0] / 2)
        summary.update(
            camera_frames=wrapped.frames,
            camera_misses=wrapped.misses,
            phi_estimate_err_rms_rad=float(np.sqrt(np.mean(err[late, 1] ** 2))),
            phidot_estimate_err_rms=float(np.sqrt(np.mean(err[late, 2] ** 2))),
        )
    if frames is not None:
        summary.update(video_frames=frames, realtime_factor_note="with video rendering")
    return summary, log


def episode_report(params, orbit, controller, config: EpisodeConfig, **kwargs: Any) -> Report:
    """The ``butterfly-mj episode`` report (``kwargs`` of :func:`run_mujoco_episode`); its log
    writer saves the episode log."""
    summary, log = run_mujoco_episode(params, orbit, controller, config, **kwargs)
    return Report(f"episode --start {summary['start']}", summary, {}, log.save_to)
