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
    return rows
