"""Figures of the stabilisation: gains and Riccati eigenvalues along the orbit (Figure 4.3)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["plot_gains"]


def plot_gains(phi: NDArray, K: NDArray, X: NDArray | None, title: str):
    """Gains against phi and, when given, the eigenvalues of X on a log axis."""
    import matplotlib.pyplot as plt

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
