"""Analytic model benchmarks: geometry and dynamics evaluation."""

from __future__ import annotations

import numpy as np

from benchmarks.common import median_seconds
from butterfly_mj.model.dynamics import ExcessiveModel, GeneralizedModel
from butterfly_mj.model.geometry import RimGeometry
from butterfly_mj.model.params import RobotParams


def run() -> list[tuple[str, str]]:
    params = RobotParams()
    t_build = median_seconds(lambda: RimGeometry(params), number=1, repeat=3)
    geom = RimGeometry.from_params(params)
    gen, exc = GeneralizedModel(params, geom), ExcessiveModel(params, geom)
    phi1 = np.array([0.3])
    phi_many = np.linspace(0, 2 * np.pi, 10_000)
    x1 = np.array([0.1, 0.3, 0.2, 1.0])
    xs = np.column_stack([np.zeros(10_000), phi_many, np.zeros(10_000), np.ones(10_000)])
    rows = [
        ("geometry build (16384-point grid)", t_build),
        ("geometry.evaluate, 1 point", median_seconds(lambda: geom.evaluate(phi1), 2000)),
        ("geometry.evaluate, 10k points", median_seconds(lambda: geom.evaluate(phi_many), 20)),
        ("generalized accelerations, 1 state", median_seconds(lambda: gen.accelerations(x1), 2000)),
        (
            "generalized accelerations, 10k states",
            median_seconds(lambda: gen.accelerations(xs), 20),
        ),
        (
            "excessive KKT solve, 10k states",
            median_seconds(lambda: exc.solve(*exc.from_generalized(xs)), 5),
        ),
    ]
    return [(name, f"{sec * 1e6:.1f} µs") for name, sec in rows]
