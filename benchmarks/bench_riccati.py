"""Periodic Riccati solvers on the transverse linearisation (Q = I, Gamma = 1)."""

from __future__ import annotations

import time

import numpy as np

from butterfly_mj.model.params import RobotParams
from butterfly_mj.planning.presets import orbit_from_preset
from controllers.implemented import implemented_multipliers
from controllers.lqr import TransverseLQR
from controllers.riccati_lmi import solve_lmi
from controllers.riccati_reference import solve_periodic_riccati
from controllers.synthesis import stabilize
from controllers.transverse import TransverseModel


def run() -> list[tuple[str, str]]:
    params = RobotParams()
    rows: list[tuple[str, str]] = []
    for name in ("designed", "surov2015"):
        orbit = orbit_from_preset(params, name)
        t, A, B = TransverseModel(orbit).linearization_in_time(4000)
        start = time.perf_counter()
        ref = solve_periodic_riccati(t, A, B, np.eye(3), 1.0, orbit.period)
        rows.append(
            (
                f"{name}: reference solver (4000 samples of A, B)",
                f"{time.perf_counter() - start:.2f} s, residual {ref.residual:.1e},"
                f" {ref.periods} periods",
            )
        )
        for M in (10, 20, 40):
            sol = solve_lmi(t, A, B, np.eye(3), 1.0, orbit.period, fourier=M, samples=1000)
            X = sol.X(ref.t)
            gap = np.max(
                np.linalg.norm(ref.X - X, axis=(1, 2)) / np.linalg.norm(ref.X, axis=(1, 2))
            )
            rows.append(
                (
                    f"{name}: convex LMI, M = {M}, N = 1000",
                    f"{sol.solve_time_s:.2f} s (Clarabel {sol.solver_time_s:.2f} s),"
                    f" gap to reference {gap:.2%}, {sol.status}",
                )
            )
    orbit = orbit_from_preset(params, "designed")
    ctrl: TransverseLQR = stabilize(orbit).controller
    one = orbit.state(np.array(0.3))
    many = orbit.state(np.linspace(0, 2 * np.pi, 10_000))
    n = 2000
    start = time.perf_counter()
    for _ in range(n):
        ctrl(one)
    rows.append(
        ("TransverseLQR call, 1 state", f"{(time.perf_counter() - start) / n * 1e6:.1f} µs")
    )
    start = time.perf_counter()
    for _ in range(20):
        ctrl(many)
    rows.append(
        ("TransverseLQR call, 10k states", f"{(time.perf_counter() - start) / 20 * 1e3:.2f} ms")
    )
    # What stabilize adds for the loop that runs (one batched hold of 8 N states, N = T / h).
    for hold in (1e-3, 1e-2):
        start = time.perf_counter()
        implemented_multipliers(orbit, ctrl, hold)
        rows.append(
            (
                f"designed: implemented multipliers, {hold * 1e3:g} ms holds"
                f" ({round(orbit.period / hold)} holds)",
                f"{time.perf_counter() - start:.2f} s",
            )
        )
    return rows
