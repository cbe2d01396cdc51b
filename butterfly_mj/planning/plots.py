"""Figures of the motion planning: the report's Figures 3.2 and 3.3, and feasibility."""

from __future__ import annotations

import numpy as np

from butterfly_mj.model.params import RobotParams
from butterfly_mj.planning.orbit import PeriodicOrbit
from butterfly_mj.planning.reduced import ReducedDynamics
from butterfly_mj.planning.vhc import ReportFamily

__all__ = [
    "alpha_scan",
    "plot_alpha_scan",
    "plot_phase_portrait",
    "plot_feasibility",
    "plan_figures",
]

TWO_PI = 2 * np.pi


def alpha_scan(
    params: RobotParams, a_values: np.ndarray, b_values: np.ndarray, *, n: int = 1000
) -> np.ndarray:
    """Condition 3.7 on a grid of the report's family: True where alpha is sign-definite.

    Returns
    -------
    ndarray of bool, shape (len(b_values), len(a_values))
    """
    ok = np.zeros((len(b_values), len(a_values)), dtype=bool)
    for i, b in enumerate(b_values):
        for j, a in enumerate(a_values):
            ok[i, j] = not ReducedDynamics(params, ReportFamily(a, b)).alpha_zeros(n)
    return ok


def plot_alpha_scan(params: RobotParams, *, mark: tuple[float, float] | None = None):
    """Figure 3.2: which (a, b) satisfy condition 3.7."""
    import matplotlib.pyplot as plt

    a_values = np.linspace(-1.0, 1.0, 41)
    b_values = np.linspace(-0.4, 0.4, 33)
    ok = alpha_scan(params, a_values, b_values)
    A, B = np.meshgrid(a_values, b_values)
    fig, ax = plt.subplots(figsize=(7, 5), constrained_layout=True)
    ax.scatter(A[ok], B[ok], s=14, c="k", label="condition 3.7 holds")
    ax.scatter(A[~ok], B[~ok], s=14, facecolors="none", edgecolors="0.6", label="alpha vanishes")
    ax.plot([0.585], [0.105], "r*", ms=12, label="report (a, b) = (0.585, 0.105)")
    if mark is not None:
        ax.plot([mark[0]], [mark[1]], "bD", ms=8, label=f"chosen ({mark[0]:.3g}, {mark[1]:.3g})")
    ax.set(
        xlabel="a",
        ylabel="b",
        title=f"theta = phi + a sin 2phi + b sin 4phi, R = {params.effective_radius * 1e3:.3f} mm",
    )
    ax.legend(loc="lower left", fontsize=8)
    return fig


def plot_phase_portrait(orbit: PeriodicOrbit, *, vmax: float | None = None):
    """Figure 3.3: the VHC and the phase portrait (level sets of H) with the orbit in red."""
    import matplotlib.pyplot as plt

    zero, reduced = orbit.zero, orbit.reduced
    vmax = vmax or 1.6 * orbit.phidot_max
    phi = np.linspace(0.0, TWO_PI, 400)
    v = np.linspace(-vmax, vmax, 300)
    P, V = np.meshgrid(phi, v)
    H = zero.integral_of_motion(P, V)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.8), constrained_layout=True)
    th, _, _ = reduced.vhc.evaluate(phi)
    ax1.plot(phi, th - phi)
    ax1.set(xlabel="phi [rad]", ylabel="Theta(phi) - phi [rad]", title=f"VHC {orbit.describe()}")
    levels = np.quantile(H, np.linspace(0.02, 0.98, 30))
    ax2.contour(P, V, H, levels=np.unique(levels), colors="0.7", linewidths=0.7)
    for eq in reduced.equilibria():
        if eq["type"] == "saddle":
            branch = zero.separatrix(phi, eq["phi"])
            ax2.plot(phi, branch, color="tab:blue", lw=1.2)
            ax2.plot(phi, -branch, color="tab:blue", lw=1.2)
        ax2.plot(eq["phi"], 0.0, "o" if eq["type"] == "center" else "x", color="k")
    ax2.plot(phi, orbit.phidot(phi), "r", lw=2, label="orbit")
    ax2.set(
        xlabel="phi [rad]",
        ylabel="phi' [rad/s]",
        title=f"zero dynamics: T = {orbit.period:.3f} s, blue: separatrices",
    )
    ax2.legend(loc="upper right")
    return fig


def plot_feasibility(orbit: PeriodicOrbit, feas: dict, mg: float):
    """Contact forces and the invariance torque along the orbit."""
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, constrained_layout=True)
    phi = feas["phi"]
    ax1.plot(phi, feas["Fn"] / mg, label="F_n / m g")
    ax1.plot(phi, feas["Fs"] / mg, label="F_s / m g")
    ax1.axhline(0, color="k", lw=0.5)
    ax1.set(ylabel="[-]", title="contact forces along the orbit (constrained model)")
    ax1.legend()
    ax2.plot(phi, feas["u"] * 1e3)
    ax2.set(xlabel="phi [rad]", ylabel="u [mN m]", title="torque keeping the VHC invariant")
    return fig


def plan_figures(orbit: PeriodicOrbit, vhc: dict) -> dict:
    """The figures of ``butterfly-mj plan --plot DIR``, by file name (each drawn on demand)."""
    from butterfly_mj.planning.feasibility import orbit_feasibility

    params = orbit.reduced.params
    mark = (vhc.get("a", 0.0), vhc.get("b", 0.0)) if vhc["family"] == "report" else None
    mg = params.m * params.g
    return {
        "phase_portrait.png": lambda: plot_phase_portrait(orbit),
        "feasibility.png": lambda: plot_feasibility(orbit, orbit_feasibility(orbit), mg),
        "alpha_scan.png": lambda: plot_alpha_scan(params, mark=mark),
    }
