"""The campaign runner per live episode-step beside a bare batched loop, and its throughput.

Both on one MuJoCo thread, the same 256 episodes started on the designed orbit (all stay live
for the whole 1 s): the runner (``run_chunk``: ``run_sweep`` with the controller, the end rule,
the metrics and the state noise of a spec) against the bare loop of the same batch that only
poses the contact boxes and calls ``mujoco.batch`` step, with the torque held. Interleaved, the
least CPU time of three. Then one chunk of the shipped ``robustness`` spec, for its rate.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from butterfly_mj.mujoco.batch import BatchRunner
from butterfly_mj.mujoco.episode import control_substeps
from butterfly_mj.mujoco.files import load_model
from butterfly_mj.planning.presets import orbit_from_preset
from butterfly_mj.studies.campaign import _spec_from_text, shipped_spec
from butterfly_mj.studies.campaign_run import run_chunk
from controllers import EPISODE_Q, stabilize

N = 256
DURATION = 1.0
SPEC = f"""
[campaign]
chunk_size = {N}
[base]
duration = {DURATION}
judge_window_s = 0.5
[[axes]]
kind = "random"
n = {N}
orbit_phi = [0.0, 6.283185307179586]
"noise.phi" = [0.0, 0.002]
"""


def _bare(spec, orbit, model, params) -> float:
    runner = BatchRunner(params, model, N, nthread=1)
    runner.set_states(spec.start_states(orbit, np.arange(N)))
    per_control = control_substeps(model.opt.timestep, 1000.0)
    start = time.process_time()
    for _ in range(int(round(DURATION * 1000))):
        for sub in range(per_control):
            runner.update_contact_geometry(impedance=sub == 0)
            runner.advance(None)
    return time.process_time() - start


def run() -> tuple[list[tuple[str, str]], dict[str, Any]]:
    spec = _spec_from_text(SPEC, "bench")
    params = spec.nominal()
    orbit = orbit_from_preset(params, "designed")
    ctrl = stabilize(orbit, Q=EPISODE_Q).controller
    model = load_model(params)
    chunk = spec.chunks()[0]
    steps = N * DURATION / model.opt.timestep
    runner_cpu, bare_cpu = [], []
    for _ in range(3):
        start = time.process_time()
        columns = run_chunk(spec, chunk, ctrl)
        runner_cpu.append(time.process_time() - start)
        bare_cpu.append(_bare(spec, orbit, model, params))
    assert np.all(columns["end_time_s"] == DURATION)  # every episode stayed live
    runner_us, bare_us = min(runner_cpu) / steps * 1e6, min(bare_cpu) / steps * 1e6
    robustness = shipped_spec("robustness")
    first = robustness.chunks()[0]
    start, wall = time.process_time(), time.perf_counter()
    run_chunk(robustness, first, ctrl)
    cpu, wall = time.process_time() - start, time.perf_counter() - wall
    rate = first.index.size / cpu
    data = {"runner_us_per_live_step": runner_us, "bare_us_per_live_step": bare_us,
            "robustness_episodes_per_cpu_s": rate, "robustness_chunk_wall_s": wall}  # fmt: skip
    rows = [
        (
            f"campaign runner, {N} live episodes on one thread, per episode-step",
            f"{runner_us:.2f} µs CPU; bare batched loop (boxes + mujoco.batch step) {bare_us:.2f}"
            f" µs: {runner_us / bare_us:.2f}x",
        ),
        (
            f"robustness spec, one chunk of {first.index.size} episodes of"
            f" {robustness.config().duration:g} s",
            f"{rate:.1f} episodes per CPU s ({cpu:.1f} s CPU); 10^6 episodes: "
            f"{1e6 / rate / 3600 / 2:.1f} h on 2 cores, {1e6 / rate / 3600 / 64:.2f} h on 64",
        ),
    ]
    return rows, data


if __name__ == "__main__":
    for name, value in run()[0]:
        print(f"| {name} | {value} |")
