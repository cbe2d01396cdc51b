"""``make bench``: run every benchmark and write ``benchmarks/latest.md`` and ``latest.json``.

The tracked BENCHMARKS.md is updated deliberately (copy ``latest.md`` over it when the run is
one to keep). CPU figures are process CPU time; the machine is shared, so the rows to read are
the ratios measured side by side in one run. One BLAS thread (the Makefile sets it).
"""

from __future__ import annotations

import datetime
import os
import platform
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering on the CPU, set before import

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks import (  # noqa: E402
    bench_campaign,
    bench_commands,
    bench_envs,
    bench_episode,
    bench_fit,
    bench_model,
    bench_mujoco,
    bench_render,
    bench_riccati,
)
from butterfly_mj.io import atomic_path, write_json  # noqa: E402
from butterfly_mj.mujoco.settings import ContactSettings  # noqa: E402

HERE = Path(__file__).resolve().parent
_C = ContactSettings()
SECTIONS = [
    ("Analytic model", bench_model.run),
    ("Periodic Riccati solvers and the controller", bench_riccati.run),
    (
        f"MuJoCo model (dt = {_C.timestep * 1e3:g} ms, {_C.integrator}, elliptic cone, condim 3,"
        f" solref {_C.solref[0]:g})",
        bench_mujoco.run,
    ),
    (
        "Closed-loop episodes (designed orbit, Q = 1,1,10, 1 kHz control, from rest, 10 s;"
        " least CPU of 3 interleaved runs)",
        bench_episode.run,
    ),
    (
        "Gymnasium environments (designed orbit, the LQR inside, 1 kHz; best wall time of 3"
        " interleaved runs)",
        bench_envs.run,
    ),
    ("Rendering (640 x 480, EGL/Mesa on the CPU)", bench_render.run),
    ("Campaigns (one MuJoCo thread per chunk)", bench_campaign.run),
    ("Whole commands (fresh cache folder, then warm)", bench_commands.run),
    ("Fitting the lab's captures (butterfly-mj fit)", bench_fit.run),
]


def main() -> None:
    lines = [
        "# Benchmarks",
        "",
        "Written by `make bench` (benchmarks/run_all.py). Machine: "
        f"{platform.platform()}, {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}, numpy {np.__version__}, MuJoCo {mujoco.__version__};"
        f" run {datetime.date.today().isoformat()}.",
        "",
    ]
    data = {}
    for title, func in SECTIONS:
        print(f"running: {title}", flush=True)
        result = func()
        rows, extra = result if isinstance(result, tuple) else (result, None)
        if extra is not None:
            data[title] = extra
        lines += [f"## {title}", "", "| benchmark | result |", "| --- | --- |"]
        lines += [f"| {name} | {value} |" for name, value in rows]
        lines.append("")
    text = "\n".join(lines)
    print(text)
    with atomic_path(HERE / "latest.md") as tmp:
        tmp.write_text(text)
    write_json(HERE / "latest.json", data)


if __name__ == "__main__":
    main()
