"""Whole commands as a user runs them: wall and CPU time of the process, cold and warm cache."""

from __future__ import annotations

import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

CLI = [sys.executable, "-m", "butterfly_mj.cli"]


def _timed(args: list[str], env: dict[str, str], cwd: str) -> tuple[float, float]:
    """(wall, CPU) seconds of one run of the command (its children included)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(args, env=env, cwd=cwd, check=True, capture_output=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def _episode_floor(env: dict[str, str], cwd: str) -> tuple[float, float]:
    """(imports, physics) seconds no `episode --duration 30` can go below: the interpreter with
    the libraries a cached episode needs (numpy, MuJoCo, scipy.interpolate), least of 5; and
    the episode's own physics steps as bare in-contact mj_step on the same closed loop."""
    from benchmarks.bench_episode import _bare_step_cpu
    from butterfly_mj.model.params import RobotParams
    from butterfly_mj.mujoco.runtime import ButterflyMujoco
    from butterfly_mj.planning.presets import orbit_from_preset
    from controllers.synthesis import stabilize

    imports = [sys.executable, "-c", "import numpy, mujoco, scipy.interpolate"]
    start = min(_timed(imports, env, cwd)[1] for _ in range(5))
    params = RobotParams()
    ctrl = stabilize(orbit_from_preset(params, "designed"), Q=np.diag([1.0, 1.0, 10.0]))
    sim = ButterflyMujoco.from_params(params)
    return start, _bare_step_cpu(sim, ctrl.controller, duration=30.0)


def run() -> list[tuple[str, str]]:
    rows = []
    with tempfile.TemporaryDirectory(prefix="butterfly-mj-bench-") as tmp:
        env = dict(os.environ, BUTTERFLY_MJ_CACHE=str(Path(tmp) / "cache"), MUJOCO_GL="egl")
        cases = [
            ("butterfly-mj --help", [*CLI, "--help"], 5),
            (
                "episode --duration 30 (designed, from rest, JSON)",
                [*CLI, "episode", "--duration", "30", "--no-progress", "--json",
                 str(Path(tmp) / "ep.json")],
                3,
            ),
            (
                "roa (the report's 6655-start grid, 10 s each, 2 worker processes)",
                [*CLI, "roa", "--no-progress", "--workers", "2"],
                1,
            ),
            (
                "demo (20 s episode, 600-frame video)",
                [*CLI, "demo"],  # writes renders/ in the temporary folder
                1,
            ),
        ]  # fmt: skip
        for name, args, repeat in cases:
            shutil.rmtree(Path(tmp) / "cache", ignore_errors=True)
            cold = _timed(args, env, tmp)
            warm = min((_timed(args, env, tmp) for _ in range(repeat)), key=lambda t: t[0])
            rows.append(
                (
                    name,
                    f"cold cache {cold[0]:.2f} s wall ({cold[1]:.2f} s CPU);"
                    f" warm {warm[0]:.2f} s wall ({warm[1]:.2f} s CPU)",
                )
            )
            if name.startswith("episode"):
                imports, physics = _episode_floor(env, tmp)
                rows.append((
                    "floor of episode --duration 30: interpreter + numpy, MuJoCo,"
                    " scipy.interpolate; its 120 000 physics steps as bare in-contact mj_step",
                    f"{imports:.2f} s + {physics:.2f} s CPU = {imports + physics:.2f} s; the"
                    f" warm command is {warm[1] / (imports + physics):.2f}x it",
                ))  # fmt: skip
    return rows
