"""The bars of ``butterfly-mj validate-mujoco``: each at most 3x the largest value measured.

Measured with MuJoCo 4.2 on both robots (report, ntnu) at the auto time step (0.5 ms for both
validation orbits) and at a half and a quarter of it: six runs, the largest of each quantity is
``MEASURED``; a bar is 3x that, rounded down to two significant figures, so a regression of
more than 3x fails (the bars before sat 16-2400x above what the model does); the transverse
norm keeps its older, tighter bar of 0.01. Every quantity is a
deterministic property of the simulation, not of the machine's speed. One exception:
``ball_z_max_m`` is rounding noise (5e-19 m; the ball is exactly centred between the plates), so
its bar is 1e-15 m, rounding's scale, not 3x of noise.

>>> sorted(check_bars({name: 0.0 for name in BARS}).values()) == [True] * len(BARS)
True
"""

from __future__ import annotations

import math
from typing import Any

__all__ = ["MEASURED", "BARS", "bar_values", "check_bars"]

#: The largest of the six runs (report/ntnu x auto, auto/2, auto/4), per quantity.
MEASURED = {
    "static_Fn_err_over_mg": 1.38e-9,
    "energy_loss_per_s": 4.8e-4,
    "phi_err_max_rad": 1.12e-3,
    "slip_speed_max": 2.47e-5,
    "Fn_err_rms_over_mg": 4.32e-5,
    "Fn_err_max_over_mg": 9.23e-5,
    "pendulum_period_rel_err": 2.34e-5,
    "driven_phi_err_max_rad": 2.98e-4,
    "ball_z_max_m": 5.41e-19,
    "Fn_err_rms_over_mg_fast": 3.7e-4,
    "transverse_norm_last_period_fast": 9.38e-3,
    "driven_fast_phi_err_max_rad": 9.88e-5,
    "locked_fast_phi_err_max_rad": 4.09e-3,
    "driven_Fn_err_rms_over_mg": 3.76e-4,
    "driven_fast_Fn_err_rms_over_mg": 1.71e-3,
}


def _three_times(value: float) -> float:
    """3 x value rounded down to two significant figures (at most 3x, above the value)."""
    x = 3.0 * value
    scale = 10.0 ** (math.floor(math.log10(x)) - 1)
    return math.floor(x / scale + 1e-9) * scale


#: name -> bar (the quantity must be at most this).
BARS = {name: _three_times(v) for name, v in MEASURED.items()}
BARS["ball_z_max_m"] = 1e-15
BARS["transverse_norm_last_period_fast"] = 0.01


def bar_values(summary: dict[str, Any]) -> dict[str, float]:
    """The barred quantities of a ``validate-mujoco`` summary."""
    out = {name: summary[name] for name in BARS if name in summary}
    if "static_Fn_over_mg" in summary:
        out["static_Fn_err_over_mg"] = abs(summary["static_Fn_over_mg"] - 1.0)
    fast = summary.get("transverse_norm_last_period_fast")
    if isinstance(fast, dict):
        out["transverse_norm_last_period_fast"] = max(fast.values())
    return out


def check_bars(values: dict[str, float]) -> dict[str, bool]:
    """name -> whether the value is within its bar (values from :func:`bar_values`)."""
    return {name: bool(values[name] <= BARS[name]) for name in BARS if name in values}
