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
from pathlib import Path
from typing import Any

import numpy as np

from butterfly_mj.control import fresh
from butterfly_mj.errors import UserInputError
from butterfly_mj.fields import check, setting
from butterfly_mj.io import Progress, Report
from butterfly_mj.model.params import RobotParams
from butterfly_mj.mujoco.episode import EpisodeConfig, run_episode
from butterfly_mj.mujoco.log import EpisodeLog
from butterfly_mj.mujoco.runtime import ButterflyMujoco
from butterfly_mj.planning.orbit import PeriodicOrbit, start_state
from butterfly_mj.sensing.camera_model import CameraModel, ModelledCamera, with_calibration

__all__ = [
    "SENSORS",
    "VideoSettings",
    "SensorSettings",
    "run_mujoco_episode",
    "episode_report",
    "orbit_metadata",
    "TASKS",
]

SENSORS = ("state", "camera", "camera-model")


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
    """What the controller sees: ``state`` (MuJoCo's state), ``camera`` (the encoder for the
    plates, the rendered vision camera read with OpenCV for the ball, through the delay-aware
    estimator) or ``camera-model`` (the same loop with phi sampled from MuJoCo's state by the
    camera model, no rendering). The frame timing and noise are a
    :class:`~butterfly_mj.sensing.camera_model.CameraModel`."""

    sensor: str = setting("state", "what the controller sees", choices=SENSORS)
    camera_size: tuple[int, int] = (640, 480)
    camera_calibration: Path | None = setting(
        None, "camera-model numbers from `butterfly-mj camera calibrate` (JSON)",
        kind=Path, optional=True,
    )  # fmt: skip
    estimator_accel_psd: float = setting(
        0.005, "estimator: white phi'' disturbance [(rad/s^2)^2 s]", lo=0, hi=100,
        flag="--estimator-psd",
    )  # fmt: skip

    def __post_init__(self) -> None:
        check(self)


#: phi noise per frame of the rendered detector at 640 x 480 [rad] (random states: 0.37 mrad,
#: along the designed orbit 0.37; it scales with the pixel size).
DETECTOR_SIGMA_640 = 0.37e-3


def sensing_controller(params, sim, controller, sensor: SensorSettings, camera: CameraModel,
                       config: EpisodeConfig):  # fmt: skip
    """``controller`` behind the chosen sensor: (wrapped controller, rendered camera or None);
    a law with memory gets its own, cleared (:func:`~butterfly_mj.control.fresh`)."""
    controller = fresh(controller)
    if sensor.sensor == "state":
        return controller, None
    from butterfly_mj.sensing.ekf import BallEKF
    from butterfly_mj.sensing.feedback import EstimatedFeedback

    dt = 1.0 / config.control_rate
    schedule = ModelledCamera(camera, control_dt=dt)
    rendered = None
    if sensor.sensor == "camera":
        from butterfly_mj.mujoco.camera import BallCamera, RenderedCamera

        width, height = sensor.camera_size
        rendered = RenderedCamera(BallCamera(sim.model, width=width, height=height), sim.data,
                                  schedule)  # fmt: skip
        sigma = camera.noise_rad or DETECTOR_SIGMA_640 * 480 / height
    else:
        sigma = camera.noise_rad
    ekf = BallEKF(params, dt=dt, sigma_phi=max(sigma, 1e-5), geometry=sim.geometry,
                  accel_psd=sensor.estimator_accel_psd,
                  history=max(64, 2 * schedule.delay_steps + 8))  # fmt: skip
    describe = {**schedule.describe(), "sensor": sensor.sensor, "sigma_phi_filter": sigma}
    if rendered is not None:
        describe["image"] = list(sensor.camera_size)
    wrapped = EstimatedFeedback(controller, ekf, rendered or schedule, describe=describe,
                                compensate=not camera.uncompensated,
                                torque_limit=config.torque_limit,
                                velocity_lag_s=0.5 * float(sim.model.opt.timestep))  # fmt: skip
    return wrapped, rendered


def _camera_changed(camera: CameraModel) -> bool:
    """Whether any setting of ``camera`` but its seed differs from the default camera's."""
    default = CameraModel(seed=camera.seed)
    return any(v != getattr(default, k) for k, v in vars(camera).items())


def orbit_metadata(orbit: PeriodicOrbit, name: str | None = None) -> dict[str, Any]:
    """The orbit's description for summaries and logs."""
    return {
        **({"name": name} if name else {}),
        **orbit.describe(),
        "period_s": orbit.period,
    }


def run_mujoco_episode(
    params: RobotParams,
    orbit: PeriodicOrbit | None,
    controller,
    config: EpisodeConfig,
    *,
    start: str = "orbit",
    x0: np.ndarray | None = None,
    sensor: SensorSettings | None = None,
    camera: CameraModel | None = None,
    video: VideoSettings | None = None,
    progress: Progress | None = None,
    metadata: dict[str, Any] | None = None,
    timestep: float | None = None,
) -> tuple[dict[str, Any], EpisodeLog]:
    """Run one episode (see the module docstring) at MuJoCo time step ``timestep`` [s] (None:
    the model's own). ``x0`` (4,) starts it there instead of at ``start`` (which then only names
    the start in the summary); a law that stabilises no orbit (balancing) passes ``orbit=None``
    and ``x0``."""
    sensor = sensor or SensorSettings()
    sim = ButterflyMujoco.from_params(params, timestep=timestep)
    if x0 is None:
        x0 = start_state(orbit, start)
    if sensor.sensor == "state" and (
        sensor.camera_calibration is not None or (camera is not None and _camera_changed(camera))
    ):  # a camera setting that would do nothing: refused, naming both
        raise UserInputError(
            "--camera-*: the camera model's settings act only with --sensor camera-model or"
            " camera (the API: sensor=...); this episode reads the state (--sensor state)"
        )
    if camera is None:
        camera = with_calibration(CameraModel(seed=config.seed), sensor.camera_calibration)
    wrapped, rendered = sensing_controller(params, sim, controller, sensor, camera, config)
    meta = {"orbit": orbit_metadata(orbit) if orbit is not None else None, **(metadata or {})}
    run = {"progress": progress, "metadata": meta,
           "period_s": orbit.period if orbit is not None else None}  # fmt: skip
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
            orbit_phi=phi if orbit is not None else None,
            orbit_phidot=orbit.phidot(phi) if orbit is not None else None,
        ) as writer:
            writer.annotate = rendered.annotate if rendered is not None else None
            log = run_episode(
                sim, wrapped, x0, config, frame_callback=writer.frame,
                frame_interval_s=1.0 / video.fps, **run,
            )  # fmt: skip
        frames = writer.frames
    summary = {**log.summary(), "start": start, "orbit": meta["orbit"], "sensor": sensor.sensor,
               "timestep_s": float(sim.model.opt.timestep),
               # MuJoCo cannot hold the ball where the multiplier is below this share of m g:
               # a lost contact there is the soft contact's, not a physical verdict
               "contact_trust_floor_over_mg": float(sim.model.numeric("butterfly_impedance")
                                                    .data[2])}  # fmt: skip
    if sensor.sensor != "state":
        settle = int(min(1.0, config.duration / 2) * config.control_rate)
        summary.update(wrapped.statistics(settle_steps=settle))
        summary.update(camera_rate_hz=camera.rate_hz, latency_s=camera.delay_s,
                       camera=wrapped.describe())  # fmt: skip
    if frames is not None:
        summary.update(video_frames=frames, realtime_factor_note="with video rendering")
    return summary, log


#: The episode's tasks: hold the orbit (from it or from rest), or swing up from rest to it
#: (the caller passes the swing-up law, :class:`controllers.swingup.SwingUp`).
TASKS = ("orbit", "swingup")


def episode_report(params, orbit, controller, config: EpisodeConfig, *, task: str = "orbit",
                   start: str | None = None, **kwargs: Any) -> Report:  # fmt: skip
    """The ``butterfly-mj episode`` report (``kwargs`` of :func:`run_mujoco_episode`); its log
    writer saves the episode log. ``start`` defaults to ``orbit``, and to ``rest`` for the
    ``swingup`` task, whose summary adds ``capture_time_s`` (the switch to the LQR, by the law's
    own rule ``controller.captures`` on the logged states; None: never) and
    ``peak_torque_Nm``."""
    if task not in TASKS:
        raise UserInputError(f"--task: expected one of {', '.join(TASKS)}, got {task!r}")
    if task == "swingup" and start == "orbit":
        raise UserInputError("--task swingup: it starts at rest (--start rest), got --start orbit")
    start = start or ("rest" if task == "swingup" else "orbit")
    summary, log = run_mujoco_episode(params, orbit, controller, config, start=start, **kwargs)
    if task == "swingup":
        hit = np.flatnonzero(controller.captures(log.state))
        summary.update(task=task, capture_time_s=float(log.t[hit[0]]) if hit.size else None,
                       peak_torque_Nm=summary["torque_peak_Nm"])  # fmt: skip
    return Report(f"episode --start {summary['start']}", summary, {}, log.save_to)
