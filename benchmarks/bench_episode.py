"""The single closed-loop episode beside its floor and beside the v0.1 loop, in one run.

Every path runs the same scenario (designed orbit, Q = 1,1,10, sampled-data gains, 1 kHz
control, from rest, full logging, no video), interleaved A B C ... A B C ... so that a drift of
the shared machine's speed hits all alike; each figure is the least CPU time of the repeats.
The floor is bare ``mj_step`` on the same closed loop, in contact, timed around each call (the
box poses and the torque computed outside the timed region).
"""

from __future__ import annotations

import time
from typing import Any

import mujoco
import numpy as np

from benchmarks.baseline import BASELINE_COMMIT, baseline_episode
from butterfly_mj.model.params import RobotParams
from butterfly_mj.mujoco import native
from butterfly_mj.mujoco.batch import BatchRunner
from butterfly_mj.mujoco.episode import EpisodeConfig, control_substeps, run_episode
from butterfly_mj.mujoco.files import load_model
from butterfly_mj.mujoco.runtime import ButterflyMujoco
from butterfly_mj.mujoco.settings import ContactSettings
from butterfly_mj.planning.presets import orbit_from_preset
from controllers import EPISODE_Q
from controllers.synthesis import stabilize

DURATION = 10.0  # simulated seconds per episode
REPEAT = 3
# The v0.1 physics (dt 1 ms, solref 0.002, fixed impedance): the loop compared on equal steps.
V01_PHYSICS = ContactSettings(timestep=0.001, solref=(0.002, 1.0), adaptive=False)


def _episode_cpu(sim: ButterflyMujoco, ctrl, use_native: bool) -> float:
    start = time.process_time()
    run_episode(sim, ctrl, np.zeros(4), EpisodeConfig(duration=DURATION), native=use_native)
    return time.process_time() - start


def _bare_step_cpu(sim: ButterflyMujoco, ctrl, duration: float = DURATION) -> float:
    """Seconds in mj_step alone over the episode's steps, on the same closed loop."""
    per_control = control_substeps(sim.model.opt.timestep, 1000.0)
    sim.set_state(np.zeros(4))
    m, d = sim.model, sim.data
    inside = 0.0
    for _ in range(int(round(duration * 1000.0))):
        sim.data.ctrl[sim.actuator] = ctrl(sim.get_state())
        for sub in range(per_control):
            sim.update_contact_geometry(impedance=sub == 0)
            t0 = time.perf_counter()
            mujoco.mj_step(m, d)
            inside += time.perf_counter() - t0
    return inside


def single_episode() -> tuple[list[tuple[str, str]], dict[str, Any]]:
    params = RobotParams()
    orbit = orbit_from_preset(params, "designed")
    ctrl = stabilize(orbit, Q=EPISODE_Q).controller
    sims = {
        "default": ButterflyMujoco.from_params(params),
        "v01": ButterflyMujoco.from_params(params, contact=V01_PHYSICS),
    }
    paths = {
        "native, default physics": lambda: _episode_cpu(sims["default"], ctrl, True),
        "Python, default physics": lambda: _episode_cpu(sims["default"], ctrl, False),
        "bare mj_step, default physics": lambda: _bare_step_cpu(sims["default"], ctrl),
        "native, v0.1 physics": lambda: _episode_cpu(sims["v01"], ctrl, True),
        "Python, v0.1 physics": lambda: _episode_cpu(sims["v01"], ctrl, False),
        "bare mj_step, v0.1 physics": lambda: _bare_step_cpu(sims["v01"], ctrl),
    }
    best = {name: float("inf") for name in paths}
    old_runs: list[float] = []
    for _ in range(REPEAT):
        for name, run in paths.items():
            best[name] = min(best[name], run())
        old = baseline_episode(DURATION, 1)
        if old is not None:
            old_runs += old["cpu_s"]
    steps = {
        name: DURATION / (sims["v01" if "v0.1" in name else "default"].model.opt.timestep)
        for name in paths
    }
    per_step = {name: best[name] / steps[name] for name in paths}
    per_sim_s = {name: best[name] / DURATION for name in paths}
    data: dict[str, Any] = {
        "duration_s": DURATION,
        "repeat": REPEAT,
        "native_available": native.available(),
        "us_per_step": {k: v * 1e6 for k, v in per_step.items()},
        "cpu_s_per_sim_s": per_sim_s,
    }
    rows = []
    if old_runs:
        old_step = min(old_runs) / DURATION * 1e-3  # v0.1: dt = 1 ms
        data["us_per_step"]["v0.1 loop"] = old_step * 1e6
        data["cpu_s_per_sim_s"]["v0.1 loop"] = old_step * 1000.0
        rows.append(
            (
                f"v0.1 loop (git {BASELINE_COMMIT[:7]}, dt 1 ms, its own tree)",
                f"{old_step * 1e6:.1f} µs/step ({1 / old_step:,.0f} steps/s),"
                f" {old_step * 1000:.3f} s CPU per simulated s",
            )
        )
    else:
        old_step = float("nan")
        rows.append(("v0.1 loop", "not measured: no git history in this checkout"))
    for name in paths:
        floor = per_step["bare mj_step, " + name.split(", ")[1]]
        text = (
            f"{per_step[name] * 1e6:.1f} µs/step ({1 / per_step[name]:,.0f} steps/s),"
            f" {per_sim_s[name]:.3f} s CPU per simulated s"
        )
        if not name.startswith("bare"):
            text += f"; {per_step[name] / floor:.2f}x the bare mj_step floor"
            if np.isfinite(old_step):
                text += (
                    f"; steps/s {old_step / per_step[name]:.2f}x the v0.1 loop's,"
                    f" CPU per simulated s {per_sim_s[name] / (old_step * 1000):.2f}x"
                )
        rows.append((f"today's loop, {name}", text))
    return rows, data


def batches() -> list[tuple[str, str]]:
    """Batched episodes (mujoco.batch, 2 threads): one control period per simulation."""
    params = RobotParams()
    orbit = orbit_from_preset(params, "designed")
    ctrl = stabilize(orbit, Q=EPISODE_Q).controller
    model = load_model(params)
    per_control = control_substeps(model.opt.timestep, 1000.0)
    x0 = orbit.state(np.array(0.0))
    rows = []
    for n in (64, 256, 1024):
        runner = BatchRunner(params, model, n)
        runner.set_states(np.tile(x0, (n, 1)))
        periods = 100
        start = time.perf_counter()
        for _ in range(periods):
            u = ctrl(runner.get_states())
            for sub in range(per_control):
                runner.update_contact_geometry(impedance=sub == 0)
                runner.advance(u if sub == 0 else None)
        per = (time.perf_counter() - start) / periods / n / per_control
        rows.append(
            (
                f"batch of {n}: per simulation and physics step, boxes + controller + step",
                f"{per * 1e6:.2f} µs (wall, 2 threads)",
            )
        )
    return rows


def run() -> tuple[list[tuple[str, str]], dict[str, Any]]:
    rows, data = single_episode()
    return rows + batches(), data
