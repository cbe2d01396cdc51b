"""``make bench``: run every benchmark and write BENCHMARKS.md (atomically).

Timings are wall-clock on one thread (numpy's BLAS may use both cores for the LMI solve).
"""

from __future__ import annotations

import datetime
import os
import platform
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks import bench_episode, bench_model, bench_mujoco, bench_riccati  # noqa: E402
from butterfly_mj.io import atomic_path  # noqa: E402

SECTIONS = [
    ("Analytic model", bench_model.run),
    ("Periodic Riccati solvers and the controller", bench_riccati.run),
    ("MuJoCo model (settings: dt = 1 ms, implicitfast, elliptic cone, condim 3)", bench_mujoco.run),
    (
        "Closed-loop episodes (designed orbit, Q = 1,1,10; mujoco.batch with 2 threads)",
        bench_episode.run,
    ),
]


def main() -> None:
    lines = [
        "# Benchmarks",
        "",
        "Written by `make bench` (benchmarks/run_all.py). Machine: "
        f"{platform.platform()}, {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}, numpy {np.__version__};"
        f" run {datetime.date.today().isoformat()}.",
        "",
    ]
    for title, func in SECTIONS:
        print(f"running: {title}", flush=True)
        lines += [f"## {title}", "", "| benchmark | result |", "| --- | --- |"]
        lines += [f"| {name} | {value} |" for name, value in func()]
        lines.append("")
    text = "\n".join(lines)
    print(text)
    with atomic_path(Path(__file__).resolve().parent.parent / "BENCHMARKS.md") as tmp:
        tmp.write_text(text)


if __name__ == "__main__":
    main()
