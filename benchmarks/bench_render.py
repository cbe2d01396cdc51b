"""Offscreen frames (640 x 480, CPU): MuJoCo's default quality against the scene's and the
machine-vision camera's, with the pixels that differ from the default picture."""

from __future__ import annotations

import time

import numpy as np

from butterfly_mj.model.params import RobotParams
from butterfly_mj.mujoco.camera import BallCamera
from butterfly_mj.mujoco.render import make_renderer
from butterfly_mj.mujoco.runtime import ButterflyMujoco

FRAMES = 20


def _frame(model, data, camera: str, *, shadowsize: int, samples: int, shadows: bool = True):
    """(CPU seconds per frame, the last frame) for a renderer of these settings."""
    kept = int(model.vis.quality.shadowsize)
    model.vis.quality.shadowsize = shadowsize
    try:
        r = make_renderer(model, 640, 480, samples=samples, shadows=shadows)
    finally:
        model.vis.quality.shadowsize = kept
    r.update_scene(data, camera=camera)
    image = r.render()
    start = time.process_time()
    for _ in range(FRAMES):
        r.update_scene(data, camera=camera)
        image = r.render()
    cpu = (time.process_time() - start) / FRAMES
    r.close()
    return cpu, image


def run() -> list[tuple[str, str]]:
    sim = ButterflyMujoco.from_params(RobotParams())
    sim.set_state([0.3, 0.8, 0.0, 0.0])
    sim.forward()
    model, data = sim.model, sim.data
    scene_map = int(model.vis.quality.shadowsize)
    rows = []
    for camera in ("vision", "oblique"):
        t_ref, ref = _frame(model, data, camera, shadowsize=4096, samples=4)
        for label, size, samples in (
            (f"scene ({scene_map} map, no multisampling)", scene_map, 0),
            (f"--antialias ({scene_map} map, 4x)", scene_map, 4),
        ):
            t, image = _frame(model, data, camera, shadowsize=size, samples=samples)
            differ = np.abs(image.astype(int) - ref.astype(int)).max(axis=-1) > 8
            rows.append(
                (
                    f"video frame, {camera} camera: MuJoCo default (4096 map, 4x) / {label}",
                    f"{t_ref * 1e3:.1f} ms / {t * 1e3:.1f} ms CPU ({t_ref / t:.1f}x);"
                    f" pixels differing by > 8 levels: {np.mean(differ):.2%}",
                )
            )
    cam = BallCamera(model, width=640, height=480)
    cam.image(data)
    start = time.process_time()
    for _ in range(FRAMES):
        cam.image(data)
    t_cam = (time.process_time() - start) / FRAMES
    start = time.process_time()
    for _ in range(FRAMES):
        cam.locate(cam.image(data))
    t_measure = (time.process_time() - start) / FRAMES
    cam.close()
    rows.append(
        (
            "vision-sensor frame (no shadows, no multisampling) / with the ball detection",
            f"{t_cam * 1e3:.1f} ms / {t_measure * 1e3:.1f} ms CPU",
        )
    )
    rows.append(_sensor_loops())
    return rows


def _sensor_loops() -> tuple[str, str]:
    """CPU per simulated second of a 10 s episode from rest, per sensor, side by side."""
    from butterfly_mj.mujoco.episode import EpisodeConfig
    from butterfly_mj.planning.presets import orbit_from_preset
    from butterfly_mj.runs.episode import SensorSettings, run_mujoco_episode
    from controllers import EPISODE_Q, stabilize

    params = RobotParams()
    orbit = orbit_from_preset(params, "designed")
    ctrl = stabilize(orbit, Q=EPISODE_Q).controller
    cpu = {}
    for sensor in ("state", "camera-model", "camera"):
        config, chosen = EpisodeConfig(duration=10.0), SensorSettings(sensor=sensor)
        summary, _ = run_mujoco_episode(params, orbit, ctrl, config, start="rest", sensor=chosen)
        cpu[sensor] = summary["cpu_s_per_sim_s"]
    return (
        "closed loop from rest, CPU s per simulated s: state / camera model (EKF) / rendered"
        " camera 640 x 480 at 60 Hz (EKF)",
        " / ".join(f"{cpu[k]:.3f}" for k in ("state", "camera-model", "camera")),
    )
