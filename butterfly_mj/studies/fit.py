"""Identify robot parameters from logs: least squares over replay windows.

The windows are replay's (:mod:`butterfly_mj.studies.replay`: the literature's rule, the start
from the camera samples, the error against the camera); the residuals are the analytic
replay's phi errors at ten points of the horizon in every training window, every window of
every log integrated in one ``solve_ivp`` per evaluation. ``scipy.optimize.least_squares``
with a robust loss (soft L1 with a scale of 10 mrad, so a window the model cannot follow - a
slip, a bad camera frame - does not drag the fit) moves the chosen parameters within bounds
from the physics (masses, inertias and dissipation not negative, the ball wider than the plate
gap). Held out: the last ``holdout`` of each log's time, or whole logs (``holdout_logs``: the
honest split for a robot, another run rather than another half of the same one).

The robust cost and the reported statistic (the median error at the horizon) can disagree: a
fit that lowers the cost but raises the training median is reported (``improved: false``) and
its start kept. The fitted values carry standard errors from the Jacobian at the solution.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from butterfly_mj.errors import UserInputError
from butterfly_mj.fields import setting
from butterfly_mj.io import Progress
from butterfly_mj.model.geometry import RimGeometry
from butterfly_mj.model.params import DISSIPATION, ParameterError, RobotParams, is_settable
from butterfly_mj.sensing.robot_log import RobotLog
from butterfly_mj.studies.replay import Windows, camera_phi, predict_pooled, windows

__all__ = ["fit", "fit_report", "expand_free", "ALIASES", "FitSettings"]

Array = NDArray[np.float64]
#: Parameters that move the rim's offset curve (the geometry is rebuilt when one is free).
_GEOMETRIC = ("R_b", "d", "effective_radius")
#: Short names ``--free`` takes besides the parameters' own (``rim``: every nonzero rim term).
ALIASES = {"damping": ("ball_damping",), "rolling": ("rolling_resistance",)}
#: The size of a parameter that starts at zero (the fit moves it in units of this).
_TYPICAL = {"ball_damping": 1e-7, "rolling_resistance": 1e-4}


@dataclasses.dataclass(frozen=True)
class FitSettings:
    """What ``fit`` fits and on which windows (the command line's options, ranges declared)."""

    free: str = setting("R_b,J_b", "parameters to fit, NAME,NAME,...", kind=str)
    holdout: float = setting(0.25, "held-out end of each log", lo=0, hi=0.9, open_lo=True)
    holdout_logs: str | None = setting(
        None, "hold these logs out whole instead: NAME,NAME (no .ext)", kind=str, optional=True
    )
    max_windows: int | None = setting(
        None, "fit on at most this many windows", lo=4, hi=10**6, kind=int, optional=True
    )

    def options(self) -> dict[str, Any]:
        """The keyword arguments of :func:`fit` (``free`` among them)."""
        held = [n for n in (self.holdout_logs or "").split(",") if n]
        return {"free": self.free.split(","), "holdout": self.holdout, "holdout_logs": held,
                "max_windows": self.max_windows}  # fmt: skip


def expand_free(base: RobotParams, names: Sequence[str]) -> list[str]:
    """The parameter names of ``names``: each a settable name, ``damping`` (ball_damping),
    ``rolling`` (rolling_resistance) or ``rim`` (rim_c0 and each nonzero cosine and sine term
    of ``base``'s rim), in order, without repeats."""
    out: list[str] = []
    for name in names:
        if name == "rim":
            rim = base.rim
            terms = [f"rim_cos{k}" for k, a in enumerate(rim.cos, 1) if a]
            expanded: Sequence[str] = ["rim_c0", *terms] + [
                f"rim_sin{k}" for k, b in enumerate(rim.sin, 1) if b
            ]
        else:
            expanded = ALIASES.get(name, (name,))
        for item in expanded:
            if not is_settable(item):
                known = ", ".join(["rim", *ALIASES])
                raise UserInputError(
                    f"--free: {item!r} is not a parameter (see --param; or {known})"
                )
            if item not in out:
                out.append(item)
    return out


def _take(w: Windows, keep: Array) -> Windows:
    return Windows(*(getattr(w, f)[keep] for f in ("t0", "phi0", "dphi0", "camera_gap_s",
                                                    "advance_rad", "ddtheta_peak")))  # fmt: skip


def _split(log: RobotLog, horizon: float, holdout: float, whole: bool) -> tuple[Windows, Windows]:
    """(training, held-out) windows of one log: the last ``holdout`` of its time held out, or
    the whole log (``whole``)."""
    w = windows(log, horizon)
    none = np.zeros(w.t0.size, dtype=bool)
    if whole:
        return _take(w, none), w
    lo, hi = log.span
    cut = lo + (1.0 - holdout) * (hi - lo)
    return _take(w, w.t0 + horizon <= cut), _take(w, w.t0 >= cut)


def _thin(w: Windows, at_most: int | None) -> Windows:
    """At most ``at_most`` windows, evenly spread (deterministic)."""
    if at_most is None or w.t0.size <= at_most:
        return w
    return _take(w, np.unique(np.linspace(0, w.t0.size - 1, at_most).round().astype(int)))


def _lower_bound(base: RobotParams, name: str) -> float:
    """The physics' lower bound of a free parameter: masses, inertias and dissipation not
    negative, the ball wider than the plate gap (R_b > d / 2)."""
    if name in DISSIPATION or name in ("m", "J_b", "J_p"):
        return 0.0
    if name == "R_b":
        return 0.5 * base.d * (1.0 + 1e-6)
    return -np.inf


def fit(
    base: RobotParams,
    logs: Sequence[RobotLog],
    free: Sequence[str],
    *,
    horizon: float = 0.5,
    holdout: float = 0.25,
    holdout_logs: Sequence[str] = (),
    max_windows: int | None = None,
    max_evaluations: int = 60,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Fit the parameters ``free`` (names as for ``--param``) of ``base`` to ``logs``.

    ``holdout_logs``: names (file names without extension) of logs held out whole, instead of
    the last ``holdout`` of each; ``max_windows``: at most this many training windows (evenly
    spread); ``progress``: called with 1 per evaluation of the model.

    Returns
    -------
    dict
        ``params`` (the fitted :class:`RobotParams`), ``fitted`` (name -> value),
        ``standard_error`` (name -> value), ``start``, ``improved``, ``train_median_rad`` /
        ``holdout_median_rad`` before and after (|phi error| at the horizon, pooled),
        ``holdout`` (per held-out log: name, windows, before, after), ``windows_train``,
        ``windows_holdout``, ``evaluations``, ``cost``.
    """
    free = expand_free(base, free)
    if not free:
        raise UserInputError("--free: name at least one parameter")
    if not 0.0 < holdout < 0.9:
        raise UserInputError(f"--holdout: must lie in (0, 0.9), got {holdout}")
    names = [Path(log.source).stem for log in logs]
    unknown = sorted(set(holdout_logs) - set(names))
    if unknown:
        raise UserInputError(f"--holdout-logs: {', '.join(unknown)} not among the logs"
                             f" ({', '.join(names)})")  # fmt: skip
    if holdout_logs and set(names) <= set(holdout_logs):
        raise UserInputError("--holdout-logs: every log held out, none left to fit on")
    splits = [_split(log, horizon, holdout, name in holdout_logs)
              for log, name in zip(logs, names, strict=True)]  # fmt: skip
    train_parts = [_thin(tr, None) for tr, _ in splits]
    if max_windows is not None:  # spread the budget over the logs by their share
        total = sum(w.t0.size for w in train_parts) or 1
        train_parts = [_thin(w, max(1, int(max_windows * w.t0.size / total)))
                       for w in train_parts]  # fmt: skip
    test_parts = [te for _, te in splits]
    if sum(w.t0.size for w in train_parts) < 4 or sum(w.t0.size for w in test_parts) < 1:
        raise UserInputError("logs: too short for training and held-out windows at this horizon")
    taus = np.linspace(0.0, horizon, 11)
    measured = [[camera_phi(log, w.t0[:, None] + taus) for log, w in zip(logs, parts, strict=True)]
                for parts in (train_parts, test_parts)]  # fmt: skip
    rebuild = any(name in _GEOMETRIC or name.startswith("rim_") for name in free)
    base_geometry = RimGeometry.from_params(base)

    x0 = np.array([base.value_of(name) for name in free])
    # The fit moves z = x / scale: a start of zero (no dissipation) gets the parameter's typical
    # size, so that least_squares' relative steps suit it, and starts there: from the bound at
    # zero the trust region's first step is of the order of the strictly-feasible nudge (1e-10)
    # and the fit stops at once.
    scale = np.array(
        [abs(v) if v else _TYPICAL.get(n, 1e-3) for n, v in zip(free, x0, strict=True)]
    )
    lower = np.array([_lower_bound(base, n) for n in free])

    def params_at(z: Array) -> RobotParams:
        x = np.asarray(z) * scale
        return base.replace(**{name: float(v) for name, v in zip(free, x, strict=True)})

    def errors(params: RobotParams, which: int) -> list[Array]:
        # A coarser grid than the cached one: it is rebuilt for every trial point.
        geometry = RimGeometry(params, n_grid=4096) if rebuild else base_geometry
        parts = (train_parts, test_parts)[which]
        live = [i for i, w in enumerate(parts) if w.t0.size]
        windows_of = [(parts[i].t0, parts[i].phi0, parts[i].dphi0) for i in live]
        pred = predict_pooled(params, [logs[i] for i in live], windows_of, taus,
                              geometry=geometry)  # fmt: skip
        return [p - measured[which][i] for p, i in zip(pred, live, strict=True)]

    def residuals(x: Array) -> Array:
        if progress is not None:
            progress(1)
        try:
            params = params_at(x)
        except ParameterError:  # a trial point outside the admissible parameters
            return np.full(sum(m[:, 1:].size for m in measured[0]), 1.0)
        return np.concatenate([e[:, 1:].ravel() for e in errors(params, 0)])

    def median_at_horizon(params: RobotParams, which: int) -> float:
        return float(np.median(np.abs(np.concatenate([e[:, -1] for e in errors(params, which)]))))

    def per_log(params: RobotParams) -> list[float]:
        return [float(np.median(np.abs(e[:, -1]))) for e in errors(params, 1)]

    from scipy.optimize import least_squares

    z0 = np.where(x0 == 0, 1.0, x0 / scale)
    sol = least_squares(residuals, z0, bounds=(lower / scale, np.inf), loss="soft_l1",
                        f_scale=0.01, diff_step=1e-3, max_nfev=max_evaluations)  # fmt: skip
    fitted = params_at(sol.x)
    train = {"before": median_at_horizon(base, 0), "after": median_at_horizon(fitted, 0)}
    improved = train["after"] <= train["before"]
    if not improved:  # the robust cost fell, the reported median rose: keep the start
        fitted, train["after"] = base, train["before"]
    m, k = sol.fun.size, len(free)
    # Standard errors: the Gauss-Newton covariance of the scaled parameters at the solution.
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac) * (2.0 * sol.cost / max(m - k, 1))
        stderr = np.sqrt(np.clip(np.diag(cov), 0.0, None)) * scale
    except np.linalg.LinAlgError:
        stderr = np.full(k, np.nan)
    held_names = [n for n, w in zip(names, test_parts, strict=True) if w.t0.size]
    before, after = per_log(base), per_log(fitted)
    return {
        "params": fitted,
        "fitted": {name: fitted.value_of(name) for name in free},
        "standard_error": {n: float(e) if improved else None
                           for n, e in zip(free, stderr, strict=True)},  # fmt: skip
        "start": dict(zip(free, map(float, x0), strict=True)),
        "improved": bool(improved),
        "train_median_rad": train,
        "holdout_median_rad": {"before": median_at_horizon(base, 1),
                               "after": median_at_horizon(fitted, 1)},
        "holdout": [{"name": n, "before": b, "after": a}
                    for n, b, a in zip(held_names, before, after, strict=True)],  # fmt: skip
        "windows_train": int(sum(w.t0.size for w in train_parts)),
        "windows_holdout": int(sum(w.t0.size for w in test_parts)),
        "horizon_s": float(horizon),
        "evaluations": int(sol.nfev),
        "cost": float(sol.cost),
        "status": sol.message,
    }  # fmt: skip


def free_oscillation(params: RobotParams, log: RobotLog) -> dict[str, Any] | None:
    """For a log of the ball rocking on held plates (theta moves less than 0.01 rad): its
    oscillation period and energy lost per swing, measured on the log and simulated by
    ``verify fixed-plates`` from the log's first turning point with ``params``; None for a log
    whose plates move."""
    from types import SimpleNamespace

    from butterfly_mj.model.dynamics import ExcessiveModel
    from butterfly_mj.studies.verify import (
        VerifySettings,
        _maxima_times,
        energy_loss_per_swing,
        fixed_plates,
    )

    if np.ptp(log.theta) > 0.01:
        return None
    lo, hi = log.span
    t = np.arange(lo + log.ball_window_s, hi - log.ball_window_s, 1e-3)
    phi, dphi = log.ball(t)
    theta = float(np.mean(log.theta))
    turns = np.flatnonzero(np.diff(np.sign(dphi)) != 0) + 1
    if turns.size < 3:
        return None
    model = ExcessiveModel(params)
    seen = SimpleNamespace(states=np.column_stack([np.full_like(t, theta), phi, 0 * t, dphi]))
    peaks = _maxima_times(t, phi)
    start = turns[0]
    settings = VerifySettings(duration=min(600.0, float(t[-1] - t[start])),
                              phi0=float(phi[start]), tilt=theta)  # fmt: skip
    simulated, _ = fixed_plates(params, settings, rtol=1e-9, atol=1e-11)
    return {
        "period_s": {"log": float(np.mean(np.diff(peaks))) if peaks.size >= 2 else None,
                     "fitted_model": simulated["oscillation_period_s"]},
        "energy_loss_per_swing": {"log": energy_loss_per_swing(model, seen),
                                  "fitted_model": simulated["energy_loss_per_swing"]},
    }  # fmt: skip


def fit_report(base: RobotParams, logs: Sequence[RobotLog], free: Sequence[str] = ("R_b", "J_b"),
               **kwargs: Any):  # fmt: skip
    """The ``butterfly-mj fit`` report; its ``log`` writer saves the fitted parameters as TOML
    (``STEM.toml``, loadable with ``--params``)."""
    from butterfly_mj.io import Report

    result = fit(base, logs, free, **kwargs)
    fitted: RobotParams = result.pop("params")
    summary = {**result, "params": fitted.to_dict(), "logs": [log.describe() for log in logs]}
    rocking = [free_oscillation(fitted, log) for log in logs]
    if any(r is not None for r in rocking):  # the plates held: compare with verify fixed-plates
        summary["free_oscillation"] = rocking
    note = f"butterfly-mj fit of {', '.join(free)} on {len(logs)} log(s)"

    def write(outputs, stem) -> None:
        outputs.stage(stem.with_suffix(".toml"), lambda tmp: tmp.write_text(fitted.to_toml(note)))

    return Report(f"fit {', '.join(free)}", summary, {"fit_error.png": lambda: plot_fit(summary)},
                  write)  # fmt: skip


def plot_fit(summary: dict[str, Any]):
    """The median phi error at the horizon before and after the fit: the training windows and
    each held-out log (``fit --plot DIR`` writes it as ``fit_error.png``)."""
    from matplotlib.figure import Figure

    rows = [("training windows", summary["train_median_rad"])]
    rows += [(f"held out: {h['name']}", h) for h in summary["holdout"]]
    fig = Figure(figsize=(6.4, 0.6 + 0.5 * len(rows)), layout="constrained")
    ax = fig.add_subplot()
    y = np.arange(len(rows))
    for shift, key, label in ((-0.2, "before", "start"), (0.2, "after", "fitted")):
        ax.barh(y + shift, [r[key] * 1e3 for _, r in rows], height=0.4, label=label)
    ax.set(yticks=y, yticklabels=[name for name, _ in rows],
           xlabel=f"median |phi error| at {summary['horizon_s']:g} s [mrad]",
           title=f"fit of {', '.join(summary['fitted'])}")  # fmt: skip
    ax.invert_yaxis()
    ax.legend(fontsize=8)
    return fig
