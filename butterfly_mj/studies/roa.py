"""Region of attraction of the closed loop in MuJoCo (the report's Sec. 5.2), batched.

The report's grid: phi0 in {-pi/2, -pi/4, 0, pi/4, pi/2} and 11 values each of theta0 in
[-pi, pi], phi0' in [-10, 10] and theta0' in [-10, 10] rad/s (6655 initial states, 10 s each). Every
initial state is simulated in MuJoCo under the controller (in batches of ``mujoco.batch``); it
counts as *attracted* when the ball never lost contact for more than 20 ms, the motion stayed
finite, and the transverse coordinates over the last second stayed below ``tol``.

The initial states are generalized states with the ball in contact and rolling
(:meth:`butterfly_mj.mujoco.batch.BatchRunner.set_states`); a state whose ball must leave the plates at
once simply fails.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from butterfly_mj.errors import UserInputError
from butterfly_mj.mujoco.batch import BatchRunner

__all__ = ["ROAResult", "report_grid", "sweep", "plot_roa"]

Array = NDArray[np.float64]
REPORT_PHI0 = (-np.pi / 2, -np.pi / 4, 0.0, np.pi / 4, np.pi / 2)


def report_grid(
    points: int = 11,
    phi0: tuple[float, ...] = REPORT_PHI0,
    theta_range: float = np.pi,
    rate_range: float = 10.0,
) -> Array:
    """Initial states (n, 4) on the report's grid (eq. 5.2), ordered phi0-major."""
    if points < 1:
        raise UserInputError(f"--points: must be at least 1, got {points}")
    th = np.linspace(-theta_range, theta_range, points)
    rates = np.linspace(-rate_range, rate_range, points)
    grid = np.array(np.meshgrid(phi0, th, rates, rates, indexing="ij")).reshape(4, -1).T
    # columns of the grid: phi0, theta0, phidot0, thetadot0 -> state order (theta, phi, ...)
    return grid[:, [1, 0, 3, 2]]


@dataclasses.dataclass
class ROAResult:
    """Outcome per initial state (arrays of length n)."""

    states: Array
    attracted: NDArray[np.bool_]
    lost_contact: NDArray[np.bool_]
    diverged: NDArray[np.bool_]
    final_transverse_norm: Array

    def summary(self) -> dict:
        phi0 = np.round(self.states[:, 1], 9)
        per_phi0 = {f"{p:.4f}": float(np.mean(self.attracted[phi0 == p])) for p in np.unique(phi0)}
        rest = np.all(np.abs(self.states) < 1e-12, axis=1)
        return {
            "n_initial": int(self.states.shape[0]),
            "n_attracted": int(self.attracted.sum()),
            "attracted_fraction": float(self.attracted.mean()),
            "attracted_fraction_per_phi0": per_phi0,
            "rest_attracted": bool(self.attracted[rest].all()) if rest.any() else None,
            "n_lost_contact": int(self.lost_contact.sum()),
            "n_diverged": int(self.diverged.sum()),
        }


def sweep(
    runner_factory: Callable[[int], BatchRunner],
    controller,
    states: Array,
    *,
    duration: float = 10.0,
    tol: float = 0.05,
    batch_size: int = 1024,
    lost_contact_s: float = 0.02,
    settle_s: float = 0.005,
    progress: Callable[[int], None] | None = None,
) -> ROAResult:
    """Simulate every initial state; ``runner_factory(n)`` builds a BatchRunner of n sims.

    ``controller`` must accept (n, 4) states and have ``transverse`` (e.g. TransverseLQR).
    """
    states = np.asarray(states, dtype=float)
    n_all = states.shape[0]
    attracted = np.zeros(n_all, bool)
    lost = np.zeros(n_all, bool)
    diverged = np.zeros(n_all, bool)
    final = np.full(n_all, np.nan)
    for start in range(0, n_all, batch_size):
        chunk = states[start : start + batch_size]
        n = chunk.shape[0]
        runner = runner_factory(n)
        runner.set_states(chunk)
        dt = float(runner.model.opt.timestep)
        steps = int(round(duration / dt))
        last = steps - int(round(1.0 / dt))
        settle = int(round(settle_s / dt))
        without = np.zeros(n, int)
        alive = np.ones(n, bool)
        worst = np.zeros(n)
        ncon = runner.batch.bind("ncon")
        for k in range(steps):
            x = runner.get_states()
            bad = ~np.all(np.isfinite(x), axis=1)
            if bad.any():
                diverged[start : start + n] |= bad & alive
                alive &= ~bad
                x[bad] = 0.0
            if not alive.any():
                break
            u = np.where(alive, controller(x), 0.0)
            # finished simulations are no longer stepped (they may be far from any contact)
            runner.step(np.nan_to_num(u), ids=None if alive.all() else np.flatnonzero(alive))
            if k >= settle:
                without = np.where(ncon == 0, without + 1, 0)
                gone = alive & (without > int(round(lost_contact_s / dt)))
                lost[start : start + n] |= gone
                alive &= ~gone
            if k >= last:
                worst = np.maximum(worst, np.linalg.norm(controller.transverse(x), axis=1))
            if progress is not None and k % 100 == 99:
                progress(100 * n)
        final[start : start + n] = worst
        attracted[start : start + n] = alive & (worst <= tol)
    return ROAResult(states, attracted, lost, diverged, final)


def plot_roa(result: ROAResult):
    """Figure 5.2: attracted (filled) and other (hollow) initial states, one 3D panel per phi0."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    phi0 = np.round(result.states[:, 1], 9)
    values = np.unique(phi0)
    fig = plt.figure(figsize=(4 * len(values), 4.2), constrained_layout=True)
    for i, p in enumerate(values):
        ax = fig.add_subplot(1, len(values), i + 1, projection="3d")
        sel = phi0 == p
        x = result.states[sel]
        ok = result.attracted[sel]
        ax.scatter(x[~ok, 0], x[~ok, 3], x[~ok, 2], s=3, c="0.8", alpha=0.3)
        ax.scatter(x[ok, 0], x[ok, 3], x[ok, 2], s=12, c="k")
        ax.set(
            xlabel="theta0",
            ylabel="phi0'",
            zlabel="theta0'",
            title=f"phi0 = {p:.3f}: {ok.mean():.1%} attracted",
        )
    return fig
