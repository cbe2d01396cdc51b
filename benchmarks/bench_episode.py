"""Closed-loop MuJoCo episodes: real-time factor and the controller's cost over bare stepping."""

from __future__ import annotations

import time

import numpy as np

from butterfly_mj.model.params import RobotParams
from butterfly_mj.mujoco.batch import BatchRunner
from butterfly_mj.mujoco.episode import EpisodeConfig, run_episode
from butterfly_mj.mujoco.files import load_model
from butterfly_mj.mujoco.runtime import ButterflyMujoco
from butterfly_mj.planning.presets import orbit_from_preset
from controllers.synthesis import stabilize


def _per_episode_step(runner: BatchRunner, x0: np.ndarray, body, steps: int = 400) -> float:
    """Wall time of ``body()`` per simulation and step [s], from ``x0`` in every simulation."""
    runner.set_states(np.tile(x0, (runner.nsim, 1)))
    start = time.perf_counter()
    for _ in range(steps):
        body()
    return (time.perf_counter() - start) / steps / runner.nsim


def run() -> list[tuple[str, str]]:
    params = RobotParams()
    orbit = orbit_from_preset(params, "designed")
    ctrl = stabilize(orbit, Q=np.diag([1.0, 1.0, 10.0])).controller
    rows = []
    sim = ButterflyMujoco.from_params(params)
    log = run_episode(sim, ctrl, np.zeros(4), EpisodeConfig(duration=30.0))
    s = log.summary()
    rows.append(
        (
            "single episode, 30 s from rest, 1 kHz control, logging, no video",
            f"{s['realtime_factor']:.1f}x real time ({s['steps_per_second']:,.0f} steps/s)",
        )
    )
    model = load_model(params)
    x0 = orbit.state(np.array(0.0))
    for n in (64, 256, 1024):
        runner = BatchRunner(params, model, n)
        raw = _per_episode_step(runner, x0, runner.batch.step)
        bare = _per_episode_step(runner, x0, runner.step)
        closed = _per_episode_step(runner, x0, lambda r=runner: r.step(ctrl(r.get_states())))
        rows.append(
            (
                f"batch of {n}: per episode-step, mj_step + box update / + controller",
                f"{bare * 1e6:.2f} µs / {closed * 1e6:.2f} µs: controller +{closed / bare - 1:.0%}"
                f" (batch.step alone, boxes not moved: {raw * 1e6:.2f} µs)",
            )
        )
    return rows
