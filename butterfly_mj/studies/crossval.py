"""Cross-validation of MuJoCo's contact forces against the Lagrange model, in closed loop.

:func:`cross_validate` runs a MuJoCo episode on the orbit for several periods and compares, as
20 ms moving means, MuJoCo's normal and friction forces (from its contact solver, summed over the
plates and expressed in the Frenet frame at the ball) with the multipliers (F_n, F_s) of the
constrained excessive-coordinate model evaluated on the same MuJoCo states and torques. It also
runs the analytic closed loop (the constrained model under the same controller) from the same
state for one period and compares phi.

The controller is any callable of :mod:`butterfly_mj.mujoco.episode`'s protocol; this module
does not import :mod:`controllers`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import uniform_filter1d

from butterfly_mj.control import as_controller
from butterfly_mj.io import Progress, Report
from butterfly_mj.model.analytic_sim import simulate_excessive
from butterfly_mj.model.dynamics import ExcessiveModel
from butterfly_mj.mujoco.episode import EpisodeConfig, run_episode
from butterfly_mj.mujoco.log import EpisodeLog
from butterfly_mj.mujoco.runtime import ButterflyMujoco
from butterfly_mj.planning.orbit import PeriodicOrbit

__all__ = ["cross_validate", "moving_mean", "plot_crossval", "crossval_report"]

Array = NDArray[np.float64]


def moving_mean(x: Array, window_s: float, dt: float) -> Array:
    """Centred moving mean over ``window_s`` seconds of samples spaced ``dt``."""
    n = max(1, int(round(window_s / dt)))
    return uniform_filter1d(np.asarray(x, dtype=float), size=n, mode="nearest")


def cross_validate(
    sim: ButterflyMujoco,
    controller,
    orbit: PeriodicOrbit,
    *,
    periods: float = 5.2,
    window_s: float = 0.02,
    config: EpisodeConfig | None = None,
    progress: Progress | None = None,
) -> tuple[dict[str, Any], EpisodeLog, dict[str, Array]]:
    """MuJoCo against the analytic model on the orbit (see the module docstring); ``progress``
    gets the MuJoCo episode's control periods (``periods * orbit.period * control_rate``).

    Returns
    -------
    summary : dict
        ``periods``, ``Fn_rel_rms_err``, ``Fs_rms_err_N``, ``Fs_rel_rms_err``, ``Fn_min_mujoco_N``,
        ``Fn_min_analytic_N``, ``phi_err_one_period_rad`` and details.
    log : EpisodeLog
    series : dict of arrays
        The smoothed forces and the one-period phi comparison, for plots.
    """
    x0 = orbit.state(np.array(orbit.phi0))
    base = config or EpisodeConfig()
    cfg = EpisodeConfig(**{**base.__dict__, "duration": periods * orbit.period})
    log = run_episode(sim, controller, x0, cfg, period_s=orbit.period, progress=progress)
    dt = float(log.t[1] - log.t[0])
    settled = log.t >= cfg.settle_s
    fn_mj = moving_mean(log.Fn.sum(axis=1), window_s, dt)[settled]
    fn_an = moving_mean(log.Fn_analytic, window_s, dt)[settled]
    fs_mj = moving_mean(log.Fs.sum(axis=1), window_s, dt)[settled]
    fs_an = moving_mean(log.Fs_analytic, window_s, dt)[settled]
    # The analytic closed loop from the same state for one period, sampled at the same times.
    one = log.t <= orbit.period
    analytic = simulate_excessive(
        ExcessiveModel(sim.params, sim.geometry),
        x0,
        float(log.t[one][-1]) + dt,
        torque=lambda t, x: controller(x),
        rtol=1e-10,
        atol=1e-12,
        t_eval=log.t[one],
    )
    phi_err = np.abs(log.state[one, 1] - analytic.states[:, 1])
    laps = (log.state[-1, 1] - log.state[0, 1]) / (2 * np.pi)
    summary = {
        "periods": float(log.t[-1] / orbit.period),
        "laps_completed": float(laps),
        "Fn_rel_rms_err": float(
            np.sqrt(np.mean((fn_mj - fn_an) ** 2)) / np.sqrt(np.mean(fn_an**2))
        ),
        "Fs_rms_err_N": float(np.sqrt(np.mean((fs_mj - fs_an) ** 2))),
        "Fs_rms_N": float(np.sqrt(np.mean(fs_an**2))),
        "Fs_rel_rms_err": float(
            np.sqrt(np.mean((fs_mj - fs_an) ** 2)) / np.sqrt(np.mean(fs_an**2))
        ),
        "Fn_min_mujoco_N": float(np.min(fn_mj)),
        "Fn_min_analytic_N": float(np.min(fn_an)),
        "Fn_min_mujoco_raw_N": float(np.min(log.Fn.sum(axis=1)[settled])),
        "phi_err_one_period_rad": float(np.max(phi_err)),
        "moving_mean_window_s": window_s,
        "terminated_reason": log.terminated_reason,
    }
    series = {
        "t": log.t[settled],
        "Fn_mujoco": fn_mj,
        "Fn_analytic": fn_an,
        "Fs_mujoco": fs_mj,
        "Fs_analytic": fs_an,
        "t_one": log.t[one],
        "phi_mujoco": log.state[one, 1],
        "phi_analytic": analytic.states[:, 1],
    }
    return summary, log, series


def plot_crossval(series: dict[str, Array], mg: float):
    """Both forces and their difference, and the one-period phi comparison."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(10, 9), sharex=False, constrained_layout=True)
    t = series["t"]
    ax = axes[0]
    ax.plot(t, series["Fn_mujoco"] / mg, label="F_n MuJoCo")
    ax.plot(t, series["Fn_analytic"] / mg, "--", label="F_n Lagrange")
    ax.plot(t, series["Fs_mujoco"] / mg, label="F_s MuJoCo")
    ax.plot(t, series["Fs_analytic"] / mg, "--", label="F_s Lagrange")
    ax.set(ylabel="force / m g", title="contact forces on the orbit (20 ms moving means)")
    ax.legend(ncol=2, fontsize=8)
    ax = axes[1]
    ax.plot(t, (series["Fn_mujoco"] - series["Fn_analytic"]) / mg, label="F_n")
    ax.plot(t, (series["Fs_mujoco"] - series["Fs_analytic"]) / mg, label="F_s")
    ax.set(xlabel="t [s]", ylabel="(MuJoCo - Lagrange) / m g", title="difference")
    ax.legend()
    ax = axes[2]
    ax.plot(series["t_one"], series["phi_mujoco"] - series["phi_analytic"])
    ax.set(
        xlabel="t [s]",
        ylabel="phi MuJoCo - analytic [rad]",
        title="closed loops from the same state, one period",
    )
    return fig


def crossval_report(
    sim: ButterflyMujoco, controller, orbit: PeriodicOrbit, **kwargs: Any
) -> Report:
    """The ``butterfly-mj crossval`` report (``kwargs`` of :func:`cross_validate`)."""
    summary, _, series = cross_validate(sim, controller, orbit, **kwargs)
    source = as_controller(controller).source
    summary = {**summary, "orbit": orbit.describe(), "gains_source": source,
               "timestep_s": float(sim.model.opt.timestep)}  # fmt: skip
    figure = lambda: plot_crossval(series, sim.params.m * sim.params.g)  # noqa: E731
    return Report("crossval", summary, {"crossval_forces.png": figure})
