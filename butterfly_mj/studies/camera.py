"""What the camera loop needs: the detector's measured errors and the sensing budget.

:func:`calibrate` runs the closed loop on the orbit with full state feedback, renders the vision
camera at the frame rate, detects the ball in every frame and compares the phi it reads with
MuJoCo's: bias, noise (the standard deviation about the bias), rms, largest error and lost
frames. The result carries a ``camera_model`` entry that ``--camera-calibration`` (and
:meth:`~butterfly_mj.sensing.camera_model.CameraModel.from_file`) reads, so that fast runs with
``--sensor camera-model`` stand on measured numbers.

:func:`budget` sweeps the camera model - frame rate, latency (compensated or not), noise, a
constant bias - in closed-loop MuJoCo episodes through the delay-aware estimator, in parallel
processes, and optionally checks the table against rendered runs: the answer to "what camera
does this robot need". Each run is one :func:`~butterfly_mj.runs.episode.run_mujoco_episode`.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import math
import multiprocessing
import os
from typing import Any

import numpy as np

from butterfly_mj.io import Progress, Report
from butterfly_mj.mujoco.episode import EpisodeConfig
from butterfly_mj.runs.episode import SensorSettings, run_mujoco_episode
from butterfly_mj.sensing.camera_model import CameraModel

__all__ = ["calibrate", "calibrate_report", "budget_runs", "budget", "budget_report"]


def calibrate(params, orbit, controller, *, rate_hz: float = 60.0, size=(640, 480),
              duration: float | None = None, progress=None) -> dict[str, Any]:  # fmt: skip
    """Detector error statistics along the orbit (see the module docstring); ``progress`` gets
    the episode's control periods."""
    from butterfly_mj.mujoco.camera import BallCamera, phi_in_plate_frame
    from butterfly_mj.mujoco.episode import run_episode
    from butterfly_mj.mujoco.runtime import ButterflyMujoco
    from butterfly_mj.planning.orbit import start_state

    sim = ButterflyMujoco.from_params(params)
    cam = BallCamera(sim.model, width=size[0], height=size[1])
    errors: list[float] = []
    lost = [0]

    def frame(sim, t, state):
        found = cam.locate(cam.image(sim.data))
        if found is None:
            lost[0] += 1
            return
        phi = phi_in_plate_frame(float(state[0]), found.x, found.y, float(state[1]))
        errors.append(phi - float(state[1]))

    config = EpisodeConfig(duration=duration or orbit.period)
    run_episode(sim, controller, start_state(orbit, "orbit"), config, progress=progress,
                frame_callback=frame, frame_interval_s=1.0 / rate_hz)  # fmt: skip
    cam.close()
    e = np.array(errors)
    frames = len(e) + lost[0]
    bias, noise = float(np.mean(e)), float(np.std(e))
    return {
        "image": list(size),
        "frames": frames,
        "detection_bias_rad": bias,
        "detection_noise_rad": noise,
        "detection_rms_rad": float(math.sqrt(np.mean(e**2))),
        "detection_max_abs_rad": float(np.max(np.abs(e))),
        "frames_lost": lost[0],
        "camera_model": {
            "rate_hz": rate_hz,
            "noise_rad": noise,
            "bias_rad": bias,
            "dropout": lost[0] / max(frames, 1),
        },  # fmt: skip
    }


def calibrate_report(params, orbit, controller, **kwargs: Any) -> Report:
    summary = calibrate(params, orbit, controller, **kwargs)
    return Report("camera calibrate", summary)


def budget_runs(*, rates=(15, 30, 60, 120, 240), noises=(0.0, 0.5e-3, 1e-3, 2e-3),
                delays=(0.0, 0.008, 0.015, 0.030), biases=(1e-3,),
                noise_for_delays: float = 0.5e-3) -> list[CameraModel]:  # fmt: skip
    """The camera models of the budget: rate x noise at 8 ms (compensated); latency
    compensated and not at 60 Hz; constant biases without noise."""
    runs = [CameraModel(rate_hz=r, delay_s=0.008, noise_rad=s) for r in rates for s in noises]
    runs += [CameraModel(rate_hz=60, delay_s=d, noise_rad=noise_for_delays, uncompensated=u)
             for d in delays for u in (False, True)]  # fmt: skip
    runs += [CameraModel(rate_hz=60, delay_s=0.008, bias_rad=b) for b in biases]
    return runs


def _episode(job) -> dict[str, Any]:
    params, orbit, controller, config, camera, sensor = job
    summary, _ = run_mujoco_episode(params, orbit, controller, config, start="rest",
                                    sensor=sensor, camera=camera)  # fmt: skip
    keys = ("verdict", "terminated_reason", "transverse_norm_last_period",
            "transverse_norm_mean_second_half", "phi_est_rms_rad",
            "phidot_est_rms_rad_s", "detection_rms_rad", "cpu_s_per_sim_s")  # fmt: skip
    return {**dataclasses.asdict(camera), "sensor": sensor.sensor,
            "image": list(sensor.camera_size), **{k: summary.get(k) for k in keys}}  # fmt: skip


def budget(params, orbit, controller, config: EpisodeConfig, runs: list[CameraModel], *,
           rendered: list[tuple[CameraModel, tuple[int, int]]] = (), workers: int | None = None,
           progress: Progress | None = None) -> dict[str, Any]:  # fmt: skip
    """Run every camera model (and the rendered checks) from rest; see the module docstring."""
    model_sensor = SensorSettings(sensor="camera-model")
    jobs = [(params, orbit, controller, config, c, model_sensor) for c in runs]
    for camera, size in rendered:  # the rendered run, and the camera model it is compared with
        jobs.append((params, orbit, controller, config, camera,
                     SensorSettings(sensor="camera", camera_size=size)))  # fmt: skip
    workers = workers or min(len(jobs), os.cpu_count() or 1)
    results: list[dict[str, Any]] = [{}] * len(jobs)
    # Spawned, not forked, workers: a forked child inherits the parent's EGL context (the
    # calibration renders in the parent) and hangs in its first render.
    spawn = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(workers, mp_context=spawn) as pool:
        futures = {pool.submit(_episode, job): i for i, job in enumerate(jobs)}
        for future in concurrent.futures.as_completed(futures):
            results[futures[future]] = future.result()
            if progress is not None:
                progress(1)
    table, checks = results[: len(runs)], results[len(runs) :]
    return {"runs": table, "rendered": checks, "bias_per_mrad_mujoco": _bias_slope(table)}


def _bias_slope(table: list[dict[str, Any]]) -> float | None:
    """Transverse norm per mrad of constant bias, from the noiseless biased runs."""
    zero = [r for r in table if r["noise_rad"] == 0 and r["bias_rad"] == 0 and r["rate_hz"] == 60]
    biased = [r for r in table if r["noise_rad"] == 0 and r["bias_rad"] != 0]
    if not zero or not biased:
        return None
    base = zero[0]["transverse_norm_last_period"]
    return float(np.mean([(r["transverse_norm_last_period"] - base) / (1e3 * abs(r["bias_rad"]))
                          for r in biased]))  # fmt: skip


#: The rendered checks of ``budget --rendered``: (rate [Hz], image size [px]).
RENDERED_CHECKS = ((30.0, (640, 480)), (60.0, (640, 480)), (120.0, (640, 480)))


def budget_report(params, orbit, controller, config: EpisodeConfig, *, rendered: bool = False,
                  workers: int | None = None, bar=None) -> Report:  # fmt: skip
    """The ``camera budget`` report: the table, the bias sensitivity, the rendered checks and
    the figure."""
    runs = budget_runs()
    checks: list[tuple[CameraModel, tuple[int, int]]] = []
    calibration = None
    if rendered:
        calibration = calibrate(params, orbit, controller)
        for rate, size in RENDERED_CHECKS:
            runs.append(CameraModel(rate_hz=rate, noise_rad=calibration["detection_noise_rad"],
                                    bias_rad=calibration["detection_bias_rad"]))  # fmt: skip
            checks.append((CameraModel(rate_hz=rate), size))
    if bar is not None:
        bar.total = len(runs) + len(checks)
    result = budget(params, orbit, controller, config, runs, rendered=checks, workers=workers,
                    progress=bar.update if bar is not None else None)  # fmt: skip
    summary: dict[str, Any] = {"duration_s": config.duration, "runs": len(runs) + len(checks),
                               "bias_per_mrad_mujoco": result["bias_per_mrad_mujoco"]}  # fmt: skip
    if rendered:
        modelled = result["runs"][-len(checks) :]
        summary["calibration"] = calibration
        summary["rendered_vs_model"] = [
            {"rate_hz": m["rate_hz"], "image": r["image"],
             "rendered": r["transverse_norm_last_period"],
             "camera_model": m["transverse_norm_last_period"],
             "ratio": r["transverse_norm_last_period"] / m["transverse_norm_last_period"],
             "rendered_mean": r["transverse_norm_mean_second_half"],
             "camera_model_mean": m["transverse_norm_mean_second_half"],
             "ratio_mean": r["transverse_norm_mean_second_half"]
             / m["transverse_norm_mean_second_half"]}
            for r, m in zip(result["rendered"], modelled, strict=True)
        ]  # fmt: skip
    summary["table"] = result["runs"]
    return Report("camera budget", summary, {"camera_budget.png": lambda: plot_budget(result)})


def plot_budget(result: dict[str, Any]):
    """Transverse norm against frame noise per rate, and against latency."""
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    table = [r for r in result["runs"] if r["bias_rad"] == 0]
    sweep = [r for r in table if r["delay_s"] == 0.008 and not r["uncompensated"]]
    for rate in sorted({r["rate_hz"] for r in sweep}):
        rows = sorted((r for r in sweep if r["rate_hz"] == rate), key=lambda r: r["noise_rad"])
        norm = [r["transverse_norm_last_period"] for r in rows]
        a.plot([1e3 * r["noise_rad"] for r in rows], norm, "o-", label=f"{rate:g} Hz")
    a.set(xlabel="phi noise per frame [mrad]", ylabel="transverse norm, last period",
          yscale="log", title="rate x noise, 8 ms compensated")  # fmt: skip
    a.legend()
    lat = [r for r in table if r["rate_hz"] == 60 and r["noise_rad"] == 0.5e-3]
    for unc, style in ((False, "o-"), (True, "s--")):
        rows = sorted((r for r in lat if r["uncompensated"] == unc), key=lambda r: r["delay_s"])
        b.plot([1e3 * r["delay_s"] for r in rows], [r["transverse_norm_last_period"] for r in rows],
               style, label="uncompensated" if unc else "compensated")  # fmt: skip
    b.set(xlabel="latency [ms]", ylabel="transverse norm, last period", yscale="log",
          title="60 Hz, 0.5 mrad")  # fmt: skip
    b.legend()
    fig.tight_layout()
    return fig
