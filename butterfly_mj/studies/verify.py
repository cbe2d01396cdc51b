"""The report's model-verification scenarios (Sec. 2.5), with independent reference numbers.

``fixed_ball``
    The ball glued to the plates, which swing as a physical pendulum from the initial state (2.28),
    (theta, phi, theta', phi') = (0, pi/2, 0, 0). Simulated with the constrained excessive model
    (an extra constraint holds s); the period is compared with the closed-form period of the
    equivalent physical pendulum, ``4 sqrt(I / (m g l)) K(sin^2(A/2))`` with
    ``I = J_p + J_b + m |rho|^2``, ``l = |rho|`` and amplitude A: an elliptic integral, computed
    without the simulator.

``fixed_plates``
    The plates held, the ball rolling under gravity from the same state. Also the ball at rest on
    the top waist, whose normal force must be m g (at rest only: erratum 11).

Both start at rest from (theta, phi) = (``tilt``, ``phi0``), by default the report's (0, pi/2);
from a small phi0 the fixed-plates ball rocks about the top waist, as in the lab robot's
fixed-plate experiments, and the summary gives its oscillation period (between successive maxima
of phi), whether F_n stayed positive (the ball never left the rims) and, for a ball with
dissipation (``ball_damping``, ``rolling_resistance``), the energy it loses per swing (the real
ball loses about 30 %).

Energy drift is measured relative to the largest kinetic energy of the run (the energy that is
exchanged), since the total energy itself is zero at the start (the ball at hinge height).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray
from scipy.special import ellipk

from butterfly_mj.errors import UserInputError
from butterfly_mj.fields import check, setting
from butterfly_mj.io import Report
from butterfly_mj.model.analytic_sim import ExcessiveRun, simulate_excessive
from butterfly_mj.model.dynamics import ExcessiveModel
from butterfly_mj.model.params import RobotParams

__all__ = [
    "INITIAL_STATE",
    "VerifySettings",
    "SCENARIOS",
    "fixed_ball",
    "fixed_plates",
    "energy_loss_per_swing",
    "pendulum_period_closed_form",
    "plot_run",
    "verify_report",
]

Array = NDArray[np.float64]

#: The report's initial condition (2.28): ball at the side tip, everything at rest.
INITIAL_STATE = np.array([0.0, np.pi / 2, 0.0, 0.0])


@dataclasses.dataclass(frozen=True)
class VerifySettings:
    """How long, and from where (at rest) a verification scenario runs."""

    duration: float = setting(10.0, "simulated time [s]", lo=0.1, hi=600)
    phi0: float = setting(float(np.pi / 2), "start ball angle [rad]", lo=-7, hi=7)
    tilt: float = setting(0.0, "plate angle theta, held or at the start [rad]", lo=-7, hi=7)

    def __post_init__(self) -> None:
        check(self)

    @property
    def start(self) -> Array:
        return np.array([self.tilt, self.phi0, 0.0, 0.0])


def _energy_drift(model: ExcessiveModel, run: ExcessiveRun) -> float:
    """max |E - E(0)| over the largest kinetic energy of the run."""
    zero = np.zeros_like(run.dq)
    potential = model.energy(run.q, zero)
    kinetic_max = float(np.max(run.energy - potential))
    return float(np.max(np.abs(run.energy - run.energy[0])) / kinetic_max)


def _maxima_times(t: Array, y: Array) -> Array:
    """Times of the maxima of a sampled smooth signal (parabola through each peak sample)."""
    i = np.flatnonzero((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:])) + 1
    y0, y1, y2 = y[i - 1], y[i], y[i + 1]
    denom = y0 - 2 * y1 + y2
    offset = np.where(denom != 0, 0.5 * (y0 - y2) / np.where(denom == 0, 1, denom), 0.0)
    return t[i] + offset * (t[1] - t[0])


def energy_loss_per_swing(model: ExcessiveModel, run: ExcessiveRun) -> float | None:
    """Mean fraction of the swing energy lost from one turning point of phi to the next (a
    swing: half an oscillation), or None with fewer than two turning points.

    The swing energy at a turning point (the ball at rest) is its potential energy above the
    lowest potential of the plates' held angle over the run's range of phi."""
    phi = run.states[:, 1]
    turns = np.flatnonzero(np.diff(np.sign(run.states[:, 3])) != 0) + 1
    turns = turns[turns < phi.size]
    if turns.size < 2:
        return None
    theta = float(run.states[0, 0])
    grid = np.linspace(phi.min(), phi.max(), 2001)
    geo = model.geometry.evaluate(grid)
    height = np.sin(theta) * geo.rho[:, 0] + np.cos(theta) * geo.rho[:, 1]
    geo_turns = model.geometry.evaluate(phi[turns])
    above = np.sin(theta) * geo_turns.rho[:, 0] + np.cos(theta) * geo_turns.rho[:, 1]
    swing = above - height.min()
    return float(np.mean(1.0 - swing[1:] / swing[:-1]))


def pendulum_period_closed_form(params: RobotParams, model: ExcessiveModel, state: Array) -> float:
    """Period [s] of the plates with the ball glued at ``state`` (started at rest)."""
    geo = model.geometry.evaluate(state[1])
    rho = geo.rho
    length = float(np.linalg.norm(rho))
    inertia = params.J_p + params.J_b + params.m * length**2
    c, s = np.cos(state[0]), np.sin(state[0])
    world = np.array([c * rho[0] - s * rho[1], s * rho[0] + c * rho[1]])
    amplitude = float(np.arccos(np.clip(-world[1] / length, -1.0, 1.0)))  # from straight down
    omega0 = np.sqrt(params.m * params.g * length / inertia)
    return float(4.0 / omega0 * ellipk(np.sin(amplitude / 2) ** 2))


def fixed_ball(
    params: RobotParams, settings: VerifySettings | None = None, *, rtol: float = 1e-11,
    atol: float = 1e-12,
) -> tuple[dict[str, float], ExcessiveRun]:  # fmt: skip
    """Run the fixed-ball scenario; returns the JSON summary and the run."""
    settings = settings or VerifySettings()
    model, start, duration = ExcessiveModel(params), settings.start, settings.duration
    run = simulate_excessive(model, start, duration, lock="ball", rtol=rtol, atol=atol)
    peaks = _maxima_times(run.t, run.states[:, 0])
    if peaks.size < 2:
        raise UserInputError(
            f"--duration: {duration} s is too short to see two swings of the pendulum"
        )
    # theta starts at a turning point (at rest), so t = 0 is a maximum as well.
    periods = np.diff(np.concatenate([[0.0], peaks]))
    summary = {
        "energy_drift_rel": _energy_drift(model, run),
        "constraint_residual_max": float(np.max(np.abs(run.constraint_error))),
        "Fn_min_N": float(np.min(run.forces[:, 0])),
        "Fn_max_N": float(np.max(run.forces[:, 0])),
        "pendulum_period_s": float(np.mean(periods)),
        "pendulum_period_closed_form_s": pendulum_period_closed_form(params, model, start),
    }
    return summary, run


def fixed_plates(
    params: RobotParams, settings: VerifySettings | None = None, *, rtol: float = 1e-11,
    atol: float = 1e-12,
) -> tuple[dict[str, float], ExcessiveRun]:  # fmt: skip
    """Run the fixed-plates scenario; returns the JSON summary and the run."""
    settings = settings or VerifySettings()
    model = ExcessiveModel(params)
    run = simulate_excessive(model, settings.start, settings.duration, lock="theta", rtol=rtol,
                             atol=atol)  # fmt: skip
    rest = simulate_excessive(model, np.zeros(4), 1.0, lock="theta", sample_rate=100.0)
    peaks = _maxima_times(run.t, run.states[:, 1])
    summary = {
        "energy_drift_rel": _energy_drift(model, run),
        "constraint_residual_max": float(np.max(np.abs(run.constraint_error))),
        "Fn_min_N": float(np.min(run.forces[:, 0])),
        "Fn_max_N": float(np.max(run.forces[:, 0])),
        "Fn_positive": bool(np.min(run.forces[:, 0]) > 0),
        # phi starts at a turning point (at rest); None when the ball does not swing back twice
        "oscillation_period_s": float(np.mean(np.diff(peaks))) if peaks.size >= 2 else None,
        # with dissipation (ball_damping, rolling_resistance); about 0 without
        "energy_loss_per_swing": energy_loss_per_swing(model, run),
        "Fn_at_rest_top_over_mg": float(np.mean(rest.forces[:, 0]) / (params.m * params.g)),
    }
    return summary, run


def plot_run(run: ExcessiveRun, title: str):  # -> matplotlib Figure
    """Four panels in the spirit of the report's Figures 2.6 and 2.7."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7), constrained_layout=True)
    ax = axes[0, 0]
    ax.plot(run.t, run.states[:, 0], label=r"$\theta$")
    ax.plot(run.t, run.states[:, 1], label=r"$\varphi$")
    ax.set(xlabel="t [s]", ylabel="[rad]", title="generalized coordinates")
    ax.legend()
    ax = axes[0, 1]
    for i, name in enumerate([r"$\theta$ [rad]", "s [m]", "w [m]", r"$\psi$ [rad]"]):
        ax.plot(run.t, run.q[:, i], label=name)
    ax.set(xlabel="t [s]", title="excessive coordinates")
    ax.legend()
    ax = axes[1, 0]
    ax.plot(run.t, run.forces[:, 0], label="$F_n$")
    ax.plot(run.t, run.forces[:, 1], label="$F_s$")
    ax.axhline(0, color="k", lw=0.5)
    ax.set(xlabel="t [s]", ylabel="[N]", title="constraint forces (F_n > 0: compression)")
    ax.legend()
    ax = axes[1, 1]
    labels = ["w", r"$s + R\psi$", "lock"]
    for i in range(run.constraint_error.shape[1]):
        ax.plot(run.t, run.constraint_error[:, i], label=labels[i])
    ax.set(xlabel="t [s]", ylabel="[m or rad]", title="constraint violation")
    ax.legend()
    fig.suptitle(title)
    return fig


SCENARIOS = {"fixed-ball": fixed_ball, "fixed-plates": fixed_plates}


def verify_report(
    params: RobotParams, scenario: str, settings: VerifySettings | None = None
) -> Report:
    """The ``butterfly-mj verify`` report of one scenario (:data:`SCENARIOS`)."""
    settings = settings or VerifySettings()
    summary, run = SCENARIOS[scenario](params, settings)
    figure = {f"{scenario}.png": lambda: plot_run(run, f"{scenario}: excessive-coordinate model")}
    start = {"phi0": settings.phi0, "tilt": settings.tilt}
    summary = {"scenario": scenario, **start, **summary, "params": params.to_dict()}
    return Report(f"verify {scenario}", summary, figure)
