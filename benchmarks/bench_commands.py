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

from controllers import EPISODE_Q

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
    ctrl = stabilize(orbit_from_preset(params, "designed"), Q=EPISODE_Q)
    sim = ButterflyMujoco.from_params(params)
    return start, _bare_step_cpu(sim, ctrl.controller, duration=30.0)


def _paired(a: list[str], b: list[str], env, cwd, pairs: int) -> list[tuple[float, float]]:
    """(wall A, wall B) of ``pairs`` runs in turn, A B A B (the ratio holds when the shared
    machine's speed drifts)."""
    return [(_timed(a, env, cwd)[0], _timed(b, env, cwd)[0]) for _ in range(pairs)]


def timestep_rows(env: dict[str, str], cwd: str) -> list[tuple[str, str]]:
    """episode --duration 30 (designed) and roa at the auto time step against 0.25 ms, in the
    same run, warm cache; and the episode's set-up (wall less its loop) against a bare import."""
    rows = []
    ep_json = str(Path(cwd) / "ep_ts.json")
    episode = [*CLI, "episode", "--duration", "30", "--no-progress", "--json", ep_json]
    fixed = ["--timestep", "0.00025"]
    _timed(episode, env, cwd)  # warm the cache (orbit, gains, model)
    pairs = _paired(episode, [*episode, *fixed], env, cwd, 3)
    ratio = np.median([b / a for a, b in pairs])
    rows.append((
        "episode --duration 30 (designed): --timestep auto (1 ms) against 0.00025, warm",
        f"median {np.median([a for a, _ in pairs]):.2f} s against"
        f" {np.median([b for _, b in pairs]):.2f} s wall: {ratio:.2f}x faster",
    ))  # fmt: skip
    imports = [sys.executable, "-c", "import numpy, mujoco, scipy.interpolate"]
    setup, bare = [], []
    for _ in range(5):
        wall, _ = _timed(episode, env, cwd)
        summary = __import__("json").loads(Path(ep_json).read_text())
        setup.append(wall - 30.0 / summary["realtime_factor"])  # less the episode's own loop
        bare.append(_timed(imports, env, cwd)[0])
    rows.append((
        "set-up of a warm episode (wall less its loop) against python -c 'import numpy,"
        " mujoco, scipy.interpolate', in turn",
        f"median {np.median(setup):.2f} s against {np.median(bare):.2f} s:"
        f" {np.median(np.array(setup) / np.array(bare)):.2f}x",
    ))  # fmt: skip
    roa = [*CLI, "roa", "--no-progress", "--workers", "2"]
    _timed(roa, env, cwd)
    pairs = _paired(roa, [*roa, *fixed], env, cwd, 1)
    rows.append((
        "roa (6655 starts, 10 s each, 2 workers): --timestep auto (1 ms) against 0.00025, warm",
        f"{pairs[0][0]:.1f} s against {pairs[0][1]:.1f} s wall:"
        f" {pairs[0][1] / pairs[0][0]:.2f}x faster",
    ))  # fmt: skip
    return rows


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
        rows += timestep_rows(env, tmp)
    return rows
