"""Replay a robot log: predict the ball from the measured plate motion, window by window.

Every window starts at a time t0 of the log with the measured (smoothed) ball state (phi,
phi'); the plates follow the measured (smoothed) theta(t); the ball is predicted over the
horizon by the analytic ball equation (all windows in one ``solve_ivp`` call, the windows side
by side in the state vector) or by MuJoCo with its hinge driven along theta(t)
(:func:`butterfly_mj.mujoco.drive.run_driven`). The error is |phi predicted - phi measured| at
the horizon; the baseline extrapolates phi at constant velocity. A model that knows the robot
predicts much better than the baseline; a wrong rim or inertia barely beats it.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from butterfly_mj.errors import UserInputError
from butterfly_mj.io import Report
from butterfly_mj.model.dynamics import GeneralizedModel
from butterfly_mj.model.params import RobotParams
from butterfly_mj.mujoco.settings import ContactSettings
from butterfly_mj.sensing.robot_log import RobotLog

__all__ = ["ENGINES", "replay", "replay_report", "predict_analytic", "window_starts"]

Array = NDArray[np.float64]
ENGINES = ("analytic", "mujoco")


def window_starts(log: RobotLog, horizon: float, stride: float) -> Array:
    lo, hi = log.span
    edge = max(log.plate_window_s, log.ball_window_s)  # the smoothing's end effects
    starts = np.arange(lo + edge, hi - horizon - edge, stride)
    if starts.size == 0:
        raise UserInputError(
            f"--horizon {horizon:g}: longer than the log's usable span ({hi - lo:.3g} s)"
        )
    return starts


def predict_analytic(
    params: RobotParams, log: RobotLog, starts: Array, taus: Array, *, geometry=None
) -> Array:
    """phi at ``starts[:, None] + taus`` [rad], shape (windows, len(taus)), by the analytic ball
    equation under the log's plate motion (``geometry``: the rim geometry of ``params``, built
    when not given)."""
    from scipy.integrate import solve_ivp

    model = GeneralizedModel(params, geometry)
    n = starts.size
    phi0, dphi0 = log.ball(starts)

    def rhs(tau: float, y: Array) -> Array:
        th, dth, ddth = log.plate_motion(starts + tau)
        state = np.column_stack([th, y[:n], dth, y[n:]])
        return np.concatenate([y[n:], model.ball_acceleration(state, ddth)])

    # RK45 at 1e-7: theta'' is interpolated linearly between the smoothing grid's points, a kink
    # every millisecond that makes a high-order method crawl (DOP853 at 1e-9: 20 s for a 30 s
    # log, the same errors to 3 digits; this: about 1 s).
    sol = solve_ivp(rhs, (0.0, taus[-1]), np.concatenate([phi0, dphi0]), method="RK45",
                    rtol=1e-7, atol=1e-9, t_eval=taus)  # fmt: skip
    if not sol.success:
        raise RuntimeError(f"replay: integration failed: {sol.message}")
    return sol.y[:n]


def _predict_mujoco(params: RobotParams, log: RobotLog, starts: Array, taus: Array) -> Array:
    from butterfly_mj.mujoco.drive import run_driven
    from butterfly_mj.mujoco.runtime import ButterflyMujoco

    sim = ButterflyMujoco.from_params(params)
    phi0, dphi0 = log.ball(starts)
    out = np.empty((starts.size, taus.size))
    for i, t0 in enumerate(starts):
        run = run_driven(sim, log.plate_motion, [0.0, phi0[i], 0.0, dphi0[i]], taus[-1], t0=t0)
        out[i] = np.interp(t0 + taus, run["t"], run["state"][:, 1])
    return out


def replay(
    params: RobotParams,
    log: RobotLog | Sequence[RobotLog],
    *,
    horizon: float = 0.5,
    engine: str = "analytic",
    stride: float | None = None,
) -> dict[str, Any]:
    """Replay one log, or several pooled (see the module docstring).

    Parameters
    ----------
    log : RobotLog or sequence of RobotLog
        The runs; their windows are pooled.
    horizon : float
        Prediction horizon [s].
    engine : {"analytic", "mujoco"}
    stride : float, optional
        Time between window starts [s] (default: half the horizon).

    Returns
    -------
    dict
        The JSON summary: ``windows``, ``horizon_s``, ``engine``, ``phi_err_median_rad``,
        ``phi_err_p90_rad``, ``baseline_const_velocity_median_rad`` (pooled over every window
        of every log), ``logs`` (the same per log: ``name``, ``segment``, ``windows``,
        ``median_rad``, ``p90_rad``, ``baseline_median_rad``), the error against the horizon
        (``error_vs_horizon``) and one window's trace of the first log (``trace``).
    """
    if engine not in ENGINES:
        raise UserInputError(f"--engine: expected one of {', '.join(ENGINES)}, got {engine!r}")
    if not 0.0 < horizon <= 10.0:
        raise UserInputError(f"--horizon: must lie in (0, 10] s, got {horizon}")
    logs = [log] if isinstance(log, RobotLog) else list(log)
    taus = np.linspace(0.0, horizon, 26)
    predict = predict_analytic if engine == "analytic" else _predict_mujoco
    parts = []
    for one in logs:
        starts = window_starts(one, horizon, stride or horizon / 2)
        predicted = predict(params, one, starts, taus)
        measured = one.ball(starts[:, None] + taus)[0]
        phi0, dphi0 = one.ball(starts)
        base = np.abs(phi0[:, None] + dphi0[:, None] * taus - measured)
        parts.append((one, starts, predicted, measured, np.abs(predicted - measured), base))
    err = np.concatenate([p[4] for p in parts])
    base = np.concatenate([p[5] for p in parts])
    first, starts, predicted, measured = parts[0][:4]
    middle = starts.size // 2
    return {
        "windows": int(err.shape[0]),
        "horizon_s": float(horizon),
        "engine": engine,
        "phi_err_median_rad": float(np.median(err[:, -1])),
        "phi_err_p90_rad": float(np.percentile(err[:, -1], 90)),
        "baseline_const_velocity_median_rad": float(np.median(base[:, -1])),
        "logs": [
            {
                "name": Path(one.source).stem,
                "segment": one.capture.get("segment", 0),
                "windows": int(e.shape[0]),
                "median_rad": float(np.median(e[:, -1])),
                "p90_rad": float(np.percentile(e[:, -1], 90)),
                "baseline_median_rad": float(np.median(b[:, -1])),
            }
            for one, _, _, _, e, b in parts
        ],  # fmt: skip
        "error_vs_horizon": {
            "tau_s": taus.tolist(),
            "median_rad": np.median(err, axis=0).tolist(),
            "p90_rad": np.percentile(err, 90, axis=0).tolist(),
            "baseline_median_rad": np.median(base, axis=0).tolist(),
        },
        "trace": {
            "t0_s": float(starts[middle]),
            "predicted_rad": predicted[middle].tolist(),
            "measured_rad": measured[middle].tolist(),
        },
        "log": first.describe(),
        "params": params.to_dict(),
        # MuJoCo follows the log's plates at the model's own step (no orbit to choose one by)
        "timestep_s": ContactSettings().timestep if engine == "mujoco" else None,
    }


def replay_report(params: RobotParams, log: RobotLog | Sequence[RobotLog], **kwargs: Any) -> Report:
    """The ``butterfly-mj replay`` report: the summary and its two figures."""
    summary = replay(params, log, **kwargs)
    return Report(
        f"replay {summary['log']['source']} ({summary['engine']})",
        summary,
        {"replay_error.png": lambda: plot_error(summary),
         "replay_trace.png": lambda: plot_trace(summary)},
    )  # fmt: skip


def plot_error(summary: dict[str, Any]):
    """The median and 90th percentile of |phi error| against the horizon, with the baseline."""
    from matplotlib.figure import Figure

    e = summary["error_vs_horizon"]
    fig = Figure(figsize=(6, 4), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(e["tau_s"], e["median_rad"], label=f"{summary['engine']}: median")
    ax.plot(e["tau_s"], e["p90_rad"], "--", label=f"{summary['engine']}: 90th percentile")
    ax.plot(e["tau_s"], e["baseline_median_rad"], ":", label="constant velocity: median")
    ax.set(xlabel="horizon [s]", ylabel="|phi error| [rad]", yscale="log",
           title=f"{summary['windows']} windows")  # fmt: skip
    ax.legend()
    return fig


def plot_trace(summary: dict[str, Any]):
    """One window: phi predicted and measured."""
    from matplotlib.figure import Figure

    tr, tau = summary["trace"], summary["error_vs_horizon"]["tau_s"]
    fig = Figure(figsize=(6, 4), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(tau, tr["measured_rad"], "k", label="measured")
    ax.plot(tau, tr["predicted_rad"], "--", label=f"predicted ({summary['engine']})")
    ax.set(xlabel=f"time after t0 = {tr['t0_s']:.2f} s [s]", ylabel="phi [rad]")
    ax.legend()
    return fig
