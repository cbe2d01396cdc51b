"""Benchmarks behind ``make bench``; prints a Markdown table to paste into BENCHMARKS.md.

Each benchmark reports the median of several repeats (``timeit``), with the machine described by
``platform`` and the thread count by ``os.cpu_count``.
"""

from __future__ import annotations

import os
import platform
import timeit

import numpy as np

from butterfly_mj.dynamics import ExcessiveModel, GeneralizedModel
from butterfly_mj.geometry import RimGeometry
from butterfly_mj.params import RobotParams


def _median_seconds(stmt, number: int, repeat: int = 7) -> float:
    return float(np.median(timeit.repeat(stmt, number=number, repeat=repeat)) / number)


def main() -> None:
    params = RobotParams()
    t_build = _median_seconds(lambda: RimGeometry(params), number=1, repeat=3)
    geom = RimGeometry.from_params(params)
    gen, exc = GeneralizedModel(params, geom), ExcessiveModel(params, geom)
    phi1 = np.array([0.3])
    phi_many = np.linspace(0, 2 * np.pi, 10_000)
    x1 = np.array([0.1, 0.3, 0.2, 1.0])
    xs = np.column_stack([np.zeros(10_000), phi_many, np.zeros(10_000), np.ones(10_000)])
    rows = [
        ("geometry build (16384-point grid)", t_build, "s"),
        ("geometry.evaluate, 1 point", _median_seconds(lambda: geom.evaluate(phi1), 2000), "s"),
        (
            "geometry.evaluate, 10k points",
            _median_seconds(lambda: geom.evaluate(phi_many), 20),
            "s",
        ),
        (
            "generalized accelerations, 1 state",
            _median_seconds(lambda: gen.accelerations(x1), 2000),
            "s",
        ),
        (
            "generalized accelerations, 10k states",
            _median_seconds(lambda: gen.accelerations(xs), 20),
            "s",
        ),
        (
            "excessive KKT solve, 10k states",
            _median_seconds(lambda: exc.solve(*exc.from_generalized(xs)), 5),
            "s",
        ),
    ]
    print(
        f"machine: {platform.platform()}, {platform.processor() or platform.machine()},"
        f" {os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}"
    )
    print()
    print("| benchmark | median time |")
    print("| --- | --- |")
    for name, seconds, _ in rows:
        print(f"| {name} | {seconds * 1e6:.1f} µs |")


if __name__ == "__main__":
    main()
