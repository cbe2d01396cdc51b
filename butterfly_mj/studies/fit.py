"""Identify robot parameters from logs: least squares over replay windows.

The residuals are the analytic replay's phi errors (:mod:`butterfly_mj.studies.replay`) at ten
points of the horizon in every training window; ``scipy.optimize.least_squares`` with a robust
loss (soft L1 with a scale of 10 mrad, so a window the model cannot follow - a slip, a bad
camera frame - does not drag the fit) moves the chosen parameters. The last ``holdout`` of each
log's time is never fitted on and gives the held-out error; windows overlap within a split but
not across it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from butterfly_mj.errors import UserInputError
from butterfly_mj.model.geometry import RimGeometry
from butterfly_mj.model.params import DISSIPATION, ParameterError, RobotParams, is_settable
from butterfly_mj.sensing.robot_log import RobotLog
from butterfly_mj.studies.replay import predict_analytic, window_starts

__all__ = ["fit", "fit_report", "expand_free", "ALIASES"]

Array = NDArray[np.float64]
#: Parameters that move the rim's offset curve (the geometry is rebuilt when one is free).
_GEOMETRIC = ("R_b", "d", "effective_radius")
#: Short names ``--free`` takes besides the parameters' own (``rim``: every nonzero rim term).
ALIASES = {"damping": ("ball_damping",), "rolling": ("rolling_resistance",)}
#: The size of a parameter that starts at zero (the fit moves it in units of this).
_TYPICAL = {"ball_damping": 1e-7, "rolling_resistance": 1e-4}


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


def _split(log: RobotLog, horizon: float, holdout: float) -> tuple[Array, Array]:
    starts = window_starts(log, horizon, horizon / 2)
    lo, hi = log.span
    cut = lo + (1.0 - holdout) * (hi - lo)
    return starts[starts + horizon <= cut], starts[starts >= cut]


def fit(
    base: RobotParams,
    logs: Sequence[RobotLog],
    free: Sequence[str],
    *,
    horizon: float = 0.5,
    holdout: float = 0.25,
    max_evaluations: int = 60,
) -> dict[str, Any]:
    """Fit the parameters ``free`` (names as for ``--param``) of ``base`` to ``logs``.

    Returns
    -------
    dict
        ``params`` (the fitted :class:`RobotParams`), ``fitted`` (name -> value), ``start``,
        ``train_median_rad`` / ``holdout_median_rad`` before and after (|phi error| at the
        horizon), ``windows_train``, ``windows_holdout``, ``evaluations``, ``cost``.
    """
    free = expand_free(base, free)
    if not free:
        raise UserInputError("--free: name at least one parameter")
    if not 0.0 < holdout < 0.9:
        raise UserInputError(f"--holdout: must lie in (0, 0.9), got {holdout}")
    splits = [_split(log, horizon, holdout) for log in logs]
    if sum(train.size for train, _ in splits) < 4 or sum(h.size for _, h in splits) < 1:
        raise UserInputError("logs: too short for training and held-out windows at this horizon")
    taus = np.linspace(0.0, horizon, 11)
    measured = [
        (log.ball(train[:, None] + taus)[0], log.ball(test[:, None] + taus)[0])
        for log, (train, test) in zip(logs, splits, strict=True)
    ]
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
    lower = np.array([0.0 if n in DISSIPATION else -np.inf for n in free])

    def params_at(z: Array) -> RobotParams:
        x = np.asarray(z) * scale
        return base.replace(**{name: float(v) for name, v in zip(free, x, strict=True)})

    def errors(params: RobotParams, which: int) -> list[Array]:
        # A coarser grid than the cached one: it is rebuilt for every trial point.
        geometry = RimGeometry(params, n_grid=4096) if rebuild else base_geometry
        out = []
        for log, split, meas in zip(logs, splits, measured, strict=True):
            if split[which].size:
                pred = predict_analytic(params, log, split[which], taus, geometry=geometry)
                out.append(pred - meas[which])
        return out

    def residuals(x: Array) -> Array:
        try:
            params = params_at(x)
        except ParameterError:  # a trial point outside the admissible parameters
            return np.full(sum(m[0][:, 1:].size for m in measured), 1.0)
        return np.concatenate([e[:, 1:].ravel() for e in errors(params, 0)])

    def median_at_horizon(params: RobotParams, which: int) -> float:
        return float(np.median(np.abs(np.concatenate([e[:, -1] for e in errors(params, which)]))))

    from scipy.optimize import least_squares

    z0 = np.where(x0 == 0, 1.0, x0 / scale)
    sol = least_squares(residuals, z0, bounds=(lower / scale, np.inf), loss="soft_l1",
                        f_scale=0.01, diff_step=1e-3, max_nfev=max_evaluations)  # fmt: skip
    fitted = params_at(sol.x)
    return {
        "params": fitted,
        "fitted": {name: fitted.value_of(name) for name in free},
        "start": dict(zip(free, map(float, x0), strict=True)),
        "train_median_rad": {"before": median_at_horizon(base, 0),
                             "after": median_at_horizon(fitted, 0)},
        "holdout_median_rad": {"before": median_at_horizon(base, 1),
                               "after": median_at_horizon(fitted, 1)},
        "windows_train": int(sum(train.size for train, _ in splits)),
        "windows_holdout": int(sum(test.size for _, test in splits)),
        "horizon_s": float(horizon),
        "evaluations": int(sol.nfev),
        "cost": float(sol.cost),
        "status": sol.message,
    }  # fmt: skip


def fit_report(base: RobotParams, logs: Sequence[RobotLog], free: Sequence[str], **kwargs: Any):
    """The ``butterfly-mj fit`` report; its ``log`` writer saves the fitted parameters as TOML
    (``STEM.toml``, loadable with ``--params``)."""
    from butterfly_mj.io import Report

    result = fit(base, logs, free, **kwargs)
    fitted: RobotParams = result.pop("params")
    summary = {**result, "params": fitted.to_dict(), "logs": [log.describe() for log in logs]}
    note = f"butterfly-mj fit of {', '.join(free)} on {len(logs)} log(s)"

    def write(outputs, stem) -> None:
        outputs.stage(stem.with_suffix(".toml"), lambda tmp: tmp.write_text(fitted.to_toml(note)))

    return Report(f"fit {', '.join(free)}", summary, {}, write)
