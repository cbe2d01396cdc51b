"""The campaign runner per live episode-step beside a bare batched loop, and its throughput.

Both on one MuJoCo thread, the same 256 episodes started on the designed orbit (all stay live
for the whole 1 s): the runner (``run_chunk``: ``run_sweep`` with the controller, the end rule
and the metrics; and again with state noise) against its own bare steps, timed around each of its
calls that pose the contact boxes or step ``mujoco.batch`` (the same run: the same states and
torques). The least of three. Then one chunk of the shipped ``robustness`` spec, for its rate.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from butterfly_mj.mujoco.batch import BatchRunner
from butterfly_mj.mujoco.files import load_model
from butterfly_mj.planning.presets import orbit_from_preset
from butterfly_mj.runs.campaign import shipped_spec, spec_from_text
from butterfly_mj.runs.campaign_run import run_chunk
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
"""
NOISY = SPEC + '"noise.phi" = [0.0, 0.002]\n'


class _Floor:
    """Times the runner's own calls of the bare steps (box poses + ``mujoco.batch`` step) in
    the same run: the floor the rest of the runner is measured against."""

    def __init__(self) -> None:
        self.cpu = 0.0
        self._saved = (BatchRunner.advance, BatchRunner.update_contact_geometry)

    def __enter__(self) -> _Floor:
        advance, update = self._saved

        def timed(method):
            def call(*args, **kwargs):
                start = time.process_time()
                try:
                    return method(*args, **kwargs)
                finally:
                    self.cpu += time.process_time() - start

            return call

        BatchRunner.advance, BatchRunner.update_contact_geometry = timed(advance), timed(update)
        return self

    def __exit__(self, *exc) -> None:
        BatchRunner.advance, BatchRunner.update_contact_geometry = self._saved


def run() -> tuple[list[tuple[str, str]], dict[str, Any]]:
    spec, noisy = spec_from_text(SPEC, "bench"), spec_from_text(NOISY, "bench-noisy")
    params = spec.nominal()
    orbit = orbit_from_preset(params, "designed")
    ctrl = stabilize(orbit, Q=EPISODE_Q).controller
    model = load_model(params)
    steps = N * DURATION / model.opt.timestep
    cpu: dict[str, list[float]] = {"runner": [], "noisy": [], "floor": [], "floor_noisy": []}
    for _ in range(3):
        for name, which in (("runner", spec), ("noisy", noisy)):
            with _Floor() as floor:
                start = time.process_time()
                columns = run_chunk(which, which.chunks()[0], ctrl)
                cpu[name].append(time.process_time() - start)
            cpu["floor" if name == "runner" else "floor_noisy"].append(floor.cpu)
            assert np.all(columns["end_time_s"] == DURATION)  # every episode stayed live
    us = {name: min(values) / steps * 1e6 for name, values in cpu.items()}
    ratio = min(r / f for r, f in zip(cpu["runner"], cpu["floor"], strict=True))
    ratio_noisy = min(r / f for r, f in zip(cpu["noisy"], cpu["floor_noisy"], strict=True))
    robustness = shipped_spec("robustness")
    first = robustness.chunks()[0]
    start, wall = time.process_time(), time.perf_counter()
    run_chunk(robustness, first, ctrl)
    spent, wall = time.process_time() - start, time.perf_counter() - wall
    rate = first.index.size / spent
    data = {"us_per_live_step": us, "runner_over_floor": ratio, "noisy_over_floor": ratio_noisy,
            "robustness_episodes_per_cpu_s": rate,
            "robustness_chunk_wall_s": wall}  # fmt: skip
    rows = [
        (
            f"campaign runner, {N} live episodes on one thread, per episode-step",
            f"{us['runner']:.2f} µs CPU, {ratio:.2f}x its own bare steps in the same run (box"
            f" poses + mujoco.batch step: {us['floor']:.2f} µs); with state noise"
            f" {us['noisy']:.2f} µs ({ratio_noisy:.2f}x)",
        ),
        (
            f"robustness spec, one chunk of {first.index.size} episodes of"
            f" {robustness.config().duration:g} s",
            f"{rate:.1f} episodes per CPU s ({spent:.1f} s CPU); 10^6 episodes:"
            f" {1e6 / rate / 3600 / 2:.1f} h on 2 cores, {1e6 / rate / 3600 / 64:.2f} h on 64",
        ),
    ]
    return rows, data


if __name__ == "__main__":
    for name, value in run()[0]:
        print(f"| {name} | {value} |")
