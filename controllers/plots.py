"""Figures of the stabilisation: gains and Riccati eigenvalues along the orbit (Figure 4.3)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

__all__ = ["plot_gains", "plot_closed_loop"]


def plot_gains(phi: NDArray, K: NDArray, X: NDArray | None, title: str):
    """Gains against phi and, when given, the eigenvalues of X on a log axis."""
    rows = 2 if X is not None else 1
    fig, axes = plt.subplots(
        rows, 1, figsize=(8, 3.2 * rows), sharex=True, constrained_layout=True, squeeze=False
    )
    phi = np.mod(phi, 2 * np.pi)
    order = np.argsort(phi)
    ax = axes[0, 0]
    for i, name in enumerate(["$k_y$", r"$k_{\dot y}$", "$k_z$"]):
        ax.plot(phi[order], K[order, i], label=name)
    ax.set(ylabel="gain", title=title)
    ax.legend()
    if X is not None:
        ax = axes[1, 0]
        eig = np.linalg.eigvalsh(X)
        ax.semilogy(phi[order], eig[order])
        ax.set(ylabel="eigenvalues of X", title="X(phi) > 0 along the orbit")
    axes[-1, 0].set_xlabel("phi [rad]")
    return fig


def plot_closed_loop(
    t: NDArray, states: NDArray, x_perp: NDArray, Fn: NDArray, u: NDArray, title: str
):
    """Transverse coordinates, normal force, torque and the phase plane of a closed-loop run."""
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), constrained_layout=True)
    ax = axes[0, 0]
    for i, name in enumerate(["y", "y'", "z"]):
        ax.plot(t, x_perp[:, i], label=name)
    ax.set(xlabel="t [s]", title="transverse coordinates")
    ax.legend()
    ax = axes[0, 1]
    ax.plot(t, Fn * 1e3)
    ax.axhline(0, color="k", lw=0.5)
    ax.set(xlabel="t [s]", ylabel="F_n [mN]", title="normal force (> 0: contact)")
    ax = axes[1, 0]
    ax.plot(t, u * 1e3)
    ax.set(xlabel="t [s]", ylabel="u [mN m]", title="plate torque")
    ax = axes[1, 1]
    ax.plot(np.mod(states[:, 1], 2 * np.pi), states[:, 3], ".", ms=1)
    ax.set(xlabel="phi mod 2pi [rad]", ylabel="phi' [rad/s]", title="phase plane")
    fig.suptitle(title)
    return fig
