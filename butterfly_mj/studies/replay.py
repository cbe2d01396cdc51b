"""Replay a robot log: predict the ball from the measured plate motion, window by window.

As the literature replays the lab's logs: a window starts every ``stride`` (0.1 s) and is kept
when the ball moves (phi's path over the horizon exceeds 0.05 rad: its advance on a rolling
run) and the camera sees it throughout (no gap between camera samples over 30 ms); its start
state (phi, phi') is a local cubic fit of the camera samples around t0 (the log's
Savitzky-Golay filter over 51 ms), the samples dated by the camera delay;
the plates follow the measured (smoothed) theta(t); the ball is predicted over the horizon by
the analytic ball equation (all windows in one ``solve_ivp`` call, side by side in the state
vector) or by MuJoCo with its hinge driven along theta(t)
(:func:`butterfly_mj.mujoco.drive.run_driven`). The error is |phi predicted - phi camera| at
the horizon (the camera samples interpolated linearly); the baseline extrapolates the start
state at constant velocity. A model that knows the robot predicts much better than the
baseline; a wrong rim or inertia barely beats it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from butterfly_mj.errors import UserInputError
from butterfly_mj.fields import setting
from butterfly_mj.io import Progress, Report
from butterfly_mj.model.dynamics import GeneralizedModel
from butterfly_mj.model.params import RobotParams
from butterfly_mj.mujoco.settings import ContactSettings
from butterfly_mj.sensing.robot_log import RobotLog

__all__ = ["ENGINES", "replay", "replay_report", "predict_analytic", "predict_pooled",
           "window_starts", "Windows", "windows", "camera_phi", "STRIDE_S",
           "ReplaySettings"]  # fmt: skip

Array = NDArray[np.float64]
ENGINES = ("analytic", "mujoco")
#: The literature's replay: a window every 0.1 s, kept when phi advances more than 0.05 rad and
#: the camera has no gap over 30 ms.
STRIDE_S, MIN_ADVANCE_RAD, MAX_CAMERA_GAP_S = 0.1, 0.05, 0.03


@dataclasses.dataclass(frozen=True)
class ReplaySettings:
    """How ``replay`` predicts (the command line's options, ranges declared)."""

    engine: str = setting("analytic", "the ball's model", choices=ENGINES)
    stride: float = setting(STRIDE_S, "time between window starts [s] (the literature's 0.1)",
                            lo=0, hi=10, open_lo=True)  # fmt: skip


@dataclasses.dataclass
class Windows:
    """The kept windows of one log: start ``t0`` (n,) [s], start state ``phi0``, ``dphi0``
    [rad, rad/s], the largest camera gap [s], phi's advance [rad] and the peak |theta''|
    [rad/s^2] over each."""

    t0: Array
    phi0: Array
    dphi0: Array
    camera_gap_s: Array
    advance_rad: Array
    ddtheta_peak: Array


def camera_phi(log: RobotLog, t: ArrayLike) -> Array:
    """The camera's phi at times ``t`` [rad]: its samples, interpolated linearly."""
    return np.interp(t, log.camera_t, log.phi)


def window_count(logs: Sequence[RobotLog], horizon: float, stride: float = STRIDE_S) -> int:
    """The windows :func:`replay` predicts over ``logs`` (its progress total)."""
    return sum(windows(log, horizon, stride).t0.size for log in logs)


def windows(log: RobotLog, horizon: float, stride: float = STRIDE_S) -> Windows:
    """The windows of ``log`` the literature keeps (see the module docstring)."""
    starts = window_starts(log, horizon, stride)
    ct, phi = log.camera_t, log.phi
    lo = np.searchsorted(ct, starts, side="right") - 1
    hi = np.searchsorted(ct, starts + horizon, side="left")
    gaps = np.diff(ct)
    gap = np.array(
        [gaps[max(a, 0) : max(b, a + 1)].max(initial=0.0) for a, b in zip(lo, hi, strict=True)]
    )
    # How far the ball moves over the window: the path of phi (its net advance on a rolling
    # run, where the literature states the rule; a rocking ball's path counts both ways).
    steps = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(phi)))])
    advance = np.interp(starts + horizon, ct, steps) - np.interp(starts, ct, steps)
    keep = (gap <= MAX_CAMERA_GAP_S) & (advance > MIN_ADVANCE_RAD)
    starts, gap, advance = starts[keep], gap[keep], advance[keep]
    if starts.size == 0:
        raise UserInputError(
            f"log {log.source}: no window where the ball moves more than {MIN_ADVANCE_RAD} rad"
            " and the camera sees it throughout"
        )
    phi0, dphi0 = log.ball(starts)  # the local (Savitzky-Golay) fit of the camera samples
    taus = np.linspace(0.0, horizon, 26)
    ddtheta = np.abs(log.plate_motion(starts[:, None] + taus)[2]).max(axis=1)
    return Windows(starts, phi0, dphi0, gap, advance, ddtheta)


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
    params: RobotParams,
    log: RobotLog,
    starts: Array,
    taus: Array,
    *,
    geometry=None,
    start: tuple[Array, Array] | None = None,
) -> Array:
    """phi at ``starts[:, None] + taus`` [rad], shape (windows, len(taus)), by the analytic ball
    equation under the log's plate motion from ``start`` = (phi0, phi0') (default: the
    smoothed ball state at ``starts``; ``geometry``: the rim geometry of ``params``, built when
    not given)."""
    phi0, dphi0 = log.ball(starts) if start is None else start
    return predict_pooled(params, [log], [(starts, phi0, dphi0)], taus, geometry=geometry)[0]


def predict_pooled(
    params: RobotParams,
    logs: Sequence[RobotLog],
    parts: Sequence[tuple[Array, Array, Array]],
    taus: Array,
    *,
    geometry=None,
) -> list[Array]:
    """phi at each part's ``t0[:, None] + taus`` [rad] for parts (t0, phi0, phi0') of the
    logs, every window of every log in one ``solve_ivp`` (side by side in the state vector)."""
    from scipy.integrate import solve_ivp

    model = GeneralizedModel(params, geometry)
    t0 = np.concatenate([p[0] for p in parts])
    n = t0.size
    edges = np.cumsum([0, *(p[0].size for p in parts)])
    y0 = np.concatenate([np.concatenate([p[1] for p in parts]),
                         np.concatenate([p[2] for p in parts])])  # fmt: skip

    def rhs(tau: float, y: Array) -> Array:
        th, dth, ddth = (np.empty(n) for _ in range(3))
        for log, a, b in zip(logs, edges[:-1], edges[1:], strict=True):  # per log, not window
            th[a:b], dth[a:b], ddth[a:b] = log.plate_motion(t0[a:b] + tau)
        state = np.column_stack([th, y[:n], dth, y[n:]])
        return np.concatenate([y[n:], model.ball_acceleration(state, ddth)])

    # RK45 at 1e-7: theta'' is interpolated linearly between the smoothing grid's points, a kink
    # every millisecond that makes a high-order method crawl (DOP853 at 1e-9: 20 s for a 30 s
    # log, the same errors to 3 digits; this: about 1 s).
    sol = solve_ivp(rhs, (0.0, taus[-1]), y0, method="RK45", rtol=1e-7, atol=1e-9, t_eval=taus)
    if not sol.success:
        raise RuntimeError(f"replay: integration failed: {sol.message}")
    return [sol.y[a:b] for a, b in zip(edges[:-1], edges[1:], strict=True)]


def _predict_mujoco(params: RobotParams, log: RobotLog, starts: Array, taus: Array, *,
                    start: tuple[Array, Array], progress: Progress | None = None,
                    ) -> Array:  # fmt: skip
    from butterfly_mj.mujoco.drive import run_driven
    from butterfly_mj.mujoco.runtime import ButterflyMujoco

    sim = ButterflyMujoco.from_params(params)
    phi0, dphi0 = start
    out = np.empty((starts.size, taus.size))
    for i, t0 in enumerate(starts):
        run = run_driven(sim, log.plate_motion, [0.0, phi0[i], 0.0, dphi0[i]], taus[-1], t0=t0)
        out[i] = np.interp(t0 + taus, run["t"], run["state"][:, 1])
        if progress is not None:
            progress(1)
    return out


def replay(
    params: RobotParams,
    log: RobotLog | Sequence[RobotLog],
    *,
    horizon: float = 0.5,
    engine: str = "analytic",
    stride: float = STRIDE_S,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Replay one log, or several pooled (see the module docstring).

    Parameters
    ----------
    log : RobotLog or sequence of RobotLog
        The runs; their windows are pooled.
    horizon : float
        Prediction horizon [s].
    engine : {"analytic", "mujoco"}
    stride : float
        Time between window starts [s] (the literature's 0.1 s).
    progress : callable, optional
        Called with the windows predicted (:func:`window_count` in all; MuJoCo: one by one).

    Returns
    -------
    dict
        The JSON summary: ``windows``, ``horizon_s``, ``engine``, ``phi_err_median_rad``,
        ``phi_err_p90_rad``, ``baseline_const_velocity_median_rad`` (pooled over every window
        of every log), ``observer`` (the start states against the lab controller's own
        estimate, when a capture has it), ``logs`` (the same per log: ``name``, ``segment``,
        ``windows``,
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
    if not (np.isfinite(stride) and stride > 0):
        raise UserInputError(f"--stride: must be positive, got {stride}")
    rows = []
    for one in logs:
        w = windows(one, horizon, stride)
        starts = w.t0
        extra = {"progress": progress} if engine == "mujoco" else {}  # a window each
        predicted = predict(params, one, starts, taus, start=(w.phi0, w.dphi0), **extra)
        if progress is not None and engine != "mujoco":  # the analytic log at once
            progress(starts.size)
        measured = camera_phi(one, starts[:, None] + taus)
        base = np.abs(w.phi0[:, None] + w.dphi0[:, None] * taus - measured)
        parts.append((one, starts, predicted, measured, np.abs(predicted - measured), base))
        rows.append((one, w, np.abs(predicted - measured), base))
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
        "observer": _against_observer(rows),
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
        "stride_s": float(stride),
        "window_rule": {
            "min_path_rad": MIN_ADVANCE_RAD,
            "max_camera_gap_s": MAX_CAMERA_GAP_S,
            "start_fit_window_s": first.ball_window_s,
        },  # fmt: skip
        "_windows": _window_table(rows, taus),
        "params": params.to_dict(),
        # MuJoCo follows the log's plates at the model's own step (no orbit to choose one by)
        "timestep_s": ContactSettings().timestep if engine == "mujoco" else None,
    }


def _against_observer(rows) -> dict[str, Any] | None:
    """How the windows' start states compare with the lab controller's own estimate (the
    capture's observer channel, interpolated at each start): median |difference| of phi and
    phi'; None when no log has the channel."""
    d_phi, d_dphi = [], []
    for log, w, _, _ in rows:
        obs = log.capture.get("observer") if log.capture else None
        if obs is None or len(obs) < 2:
            continue
        inside = (w.t0 >= obs[0, 0]) & (w.t0 <= obs[-1, 0])
        d_phi.append(np.abs(w.phi0[inside] - np.interp(w.t0[inside], obs[:, 0], obs[:, 2])))
        d_dphi.append(np.abs(w.dphi0[inside] - np.interp(w.t0[inside], obs[:, 0], obs[:, 4])))
    if not d_phi or not sum(d.size for d in d_phi):
        return None
    phi, dphi = np.concatenate(d_phi), np.concatenate(d_dphi)
    return {"windows": int(phi.size), "phi_median_abs_diff_rad": float(np.median(phi)),
            "dphi_median_abs_diff_rad_s": float(np.median(dphi))}  # fmt: skip


def _window_table(rows, taus: Array) -> dict[str, list]:
    """One row per window: log, segment, t0, the start state, theta'' peak, camera gap, the
    error at each horizon sample and the baseline at the horizon."""
    table: dict[str, list] = {
        k: []
        for k in (
            "log",
            "segment",
            "t0_s",
            "phi0_rad",
            "dphi0_rad_s",
            "ddtheta_peak",
            "camera_gap_s",
        )
    }
    table.update({f"err_{tau:.3f}s": [] for tau in taus[1:]})
    table["baseline_rad"] = []
    for log, w, err, base in rows:
        n = w.t0.size
        table["log"] += [Path(log.source).stem] * n
        table["segment"] += [int(log.capture.get("segment", 0))] * n
        for key, values in (
            ("t0_s", w.t0),
            ("phi0_rad", w.phi0),
            ("dphi0_rad_s", w.dphi0),
            ("ddtheta_peak", w.ddtheta_peak),
            ("camera_gap_s", w.camera_gap_s),
        ):
            table[key] += values.tolist()
        for j, tau in enumerate(taus[1:], start=1):
            table[f"err_{tau:.3f}s"] += err[:, j].tolist()
        table["baseline_rad"] += base[:, -1].tolist()
    return table


def write_windows(path: str | Path, table: dict[str, list]) -> None:
    """Write the window table as Parquet (``.parquet``) or csv (``.csv``), atomically."""
    import csv

    from butterfly_mj.io import atomic_path

    path = Path(path)
    with atomic_path(path) as tmp:
        if path.suffix == ".parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq

            pq.write_table(pa.table(table), tmp)
        else:
            with open(tmp, "w", newline="") as f:
                out = csv.writer(f)
                out.writerow(table)
                out.writerows(zip(*table.values(), strict=True))


def replay_report(params: RobotParams, log: RobotLog | Sequence[RobotLog], **kwargs: Any) -> Report:
    """The ``butterfly-mj replay`` report: the summary and its two figures."""
    summary = replay(params, log, **kwargs)
    table = summary.pop("_windows")

    def write(outputs, path) -> None:  # the window table, published with the other outputs
        outputs.stage(path, lambda tmp: write_windows(tmp, table))

    return Report(
        f"replay {summary['log']['source']} ({summary['engine']})",
        summary,
        {"replay_error.png": lambda: plot_error(summary),
         "replay_trace.png": lambda: plot_trace(summary)},
        write,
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
