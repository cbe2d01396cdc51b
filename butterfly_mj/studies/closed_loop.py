"""The analytic closed loop: the constrained (excessive-coordinate) model under a controller.

:func:`simulate_closed_loop` integrates the constrained model with the controller's torque from
the orbit or from rest and summarises it as ``butterfly-mj simulate`` reports it: the transverse
norm (final, largest, over the last period), its verdict by :mod:`butterfly_mj.outcome`'s rule
judged over the last period with ``tol`` (``converged`` is its alias), the normal-force
multiplier F_n, the friction the two tilted rim contacts need (a ``slip`` verdict where it
exceeds the friction coefficient ``mu``, :mod:`butterfly_mj.model.friction`) and the torque.
The controller is any callable ``controller(state) -> torque`` with ``transverse(states)`` and
``describe()``; this module does not import :mod:`controllers`.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from numpy.typing import NDArray

from butterfly_mj.control import as_controller
from butterfly_mj.errors import UserInputError
from butterfly_mj.io import Progress, Report
from butterfly_mj.model.analytic_sim import simulate_excessive
from butterfly_mj.model.dynamics import ExcessiveModel, GeneralizedModel, contact_forces
from butterfly_mj.model.friction import friction_required, in_plane_ratio
from butterfly_mj.model.params import RobotParams
from butterfly_mj.model.sampled_sim import simulate_sampled
from butterfly_mj.outcome import OutcomeRecorder, reason_code
from butterfly_mj.planning.orbit import PeriodicOrbit, start_state

__all__ = [
    "simulate_closed_loop",
    "simulate_report",
    "plot_closed_loop",
]

Array = NDArray[np.float64]


@dataclasses.dataclass
class ClosedLoopRun:
    """Samples of an analytic closed loop: t (n,), states (n, 4), torque (n,), Fn (n,)."""

    t: Array
    states: Array
    torque: Array
    Fn: Array
    lost_contact: bool


def _continuous(params, controller, x0, duration, sample_rate) -> ClosedLoopRun:
    if getattr(controller, "stateful", False):  # its memory steps once per control period
        raise UserInputError(
            "--controller smc-twisting: its memory advances once per control period, so it runs"
            " as a digital loop only (--gains sampled, the default)"
        )
    run = simulate_excessive(
        ExcessiveModel(params), x0, duration, torque=lambda t, x: controller(x), rtol=1e-10,
        atol=1e-12, sample_rate=sample_rate, stop_at_lift_off=True,
    )  # fmt: skip
    return ClosedLoopRun(run.t, run.states, run.torque, run.forces[:, 0], run.lifted_off)


def _sampled(params, controller, x0, duration, progress=None) -> ClosedLoopRun:
    run = simulate_sampled(
        GeneralizedModel(params), controller, [x0], duration,
        control_period=controller.hold_period, unilateral=True, progress=progress,
    )  # fmt: skip
    n = int(np.sum(np.isfinite(run.torque[0])))
    return ClosedLoopRun(
        run.t[:n], run.states[0, :n], run.torque[0, :n], run.Fn[0, :n], bool(run.lost_contact[0])
    )


def simulate_closed_loop(
    params: RobotParams,
    orbit: PeriodicOrbit,
    controller,
    *,
    start: str = "orbit",
    duration: float = 10.0,
    tol: float = 1e-3,
    sample_rate: float = 200.0,
    mu: float = 1.0,
    progress: Progress | None = None,
) -> tuple[dict[str, Any], ClosedLoopRun, Array]:
    """Run the analytic closed loop; returns the summary, the run and x_perp (n, 3).

    A controller with a ``hold_period`` (sampled-data gains) runs as a digital loop: its torque
    held for each period (:func:`~butterfly_mj.model.sampled_sim.simulate_sampled`); otherwise
    the torque acts continuously on the constrained model. Either way the contact is judged
    unilateral: the run ends with ``lost_contact`` where the normal-force multiplier F_n falls
    below zero (the real ball leaves the rim there), and then it has not converged; the run
    ``slip`` s where the friction coefficient its two rim contacts need, |F_s| cos(beta)/F_n of
    the multipliers, exceeds ``mu`` (the planar model itself cannot slip, so this is the
    verdict a real ball would meet). ``progress`` gets the control periods done (digital
    loops).
    """
    if not (np.isfinite(duration) and duration > 0):
        raise UserInputError(f"--duration: must be positive, got {duration}")
    if not (np.isfinite(tol) and tol > 0):
        raise UserInputError(f"--tol: must be positive, got {tol}")
    if not (np.isfinite(mu) and mu > 0):
        raise UserInputError(f"--friction-max: must be positive, got {mu}")
    x0 = start_state(orbit, start)
    controller = as_controller(controller)
    if controller.hold_period:
        run = _sampled(params, controller, x0, duration, progress)
    else:
        run = _continuous(params, controller, x0, duration, sample_rate)
    x_perp = controller.transverse(run.states)
    norm = np.linalg.norm(x_perp, axis=1)
    window = min(orbit.period, run.t[-1] / 2)
    last = run.t >= run.t[-1] - window
    hold = controller.hold_period
    # The verdict by the one rule, judged over the last period (or half the run).
    recorder = OutcomeRecorder(1, converge_tol=tol, judge_window_s=window, end_s=run.t[-1],
                               control_period=hold or 1.0 / sample_rate)  # fmt: skip
    recorder.record([0], run.t, norm[None], fn=run.Fn[None], torque=run.torque[None])
    # the tangential multiplier along the run, for the friction the wedge must give
    _, fs = contact_forces(ExcessiveModel(params), run.states, run.torque)
    mu_needed = friction_required(params, run.Fn, fs)
    slipped = not run.lost_contact and bool(np.any(mu_needed > mu))
    ended = "lost_contact" if run.lost_contact else "slip" if slipped else None
    reason = reason_code(ended)
    outcome = recorder.finish([reason], [run.t[-1]]).row()
    summary = {
        "model": "analytic",
        "loop": "sampled" if hold else "continuous",
        "start": start,
        "duration_s": float(run.t[-1]),
        "verdict": outcome["verdict"],
        "converged": outcome["verdict"] == "attracted",  # the verdict's alias, for one release
        "terminated_reason": ended,
        "transverse_norm_final": float(norm[-1]),
        "transverse_norm_max": float(np.max(norm)),
        "transverse_norm_last_period": float(np.max(norm[last])),
        "Fn_min_N": float(np.min(run.Fn)),
        "mu_required_max": float(np.max(mu_needed)),
        "friction_ratio": float(np.max(mu_needed)) / mu,
        "friction_ratio_max": float(np.max(in_plane_ratio(run.Fn, fs))),
        "lost_contact": run.lost_contact,
        "torque_peak_Nm": float(np.max(np.abs(run.torque))),
        "phidot_min": float(np.min(run.states[:, 3])),
        "controller": controller.describe(),
    }
    return summary, run, x_perp


def plot_closed_loop(run: ClosedLoopRun, x_perp: Array, title: str):
    """Transverse coordinates, normal force, torque and the phase plane of a closed-loop run."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7), constrained_layout=True)
    ax = axes[0, 0]
    for i, name in enumerate(["y", "y'", "z"]):
        ax.plot(run.t, x_perp[:, i], label=name)
    ax.set(xlabel="t [s]", title="transverse coordinates")
    ax.legend()
    ax = axes[0, 1]
    ax.plot(run.t, run.Fn * 1e3)
    ax.axhline(0, color="k", lw=0.5)
    ax.set(xlabel="t [s]", ylabel="F_n [mN]", title="normal force multiplier (> 0: contact)")
    ax = axes[1, 0]
    ax.plot(run.t, run.torque * 1e3)
    ax.set(xlabel="t [s]", ylabel="u [mN m]", title="plate torque")
    ax = axes[1, 1]
    ax.plot(np.mod(run.states[:, 1], 2 * np.pi), run.states[:, 3], ".", ms=1)
    ax.set(xlabel="phi mod 2pi [rad]", ylabel="phi' [rad/s]", title="phase plane")
    fig.suptitle(title)
    return fig


def simulate_report(
    params: RobotParams, orbit: PeriodicOrbit, controller, vhc: dict, **kwargs: Any
) -> Report:
    """The ``butterfly-mj simulate`` report (``kwargs`` of :func:`simulate_closed_loop`)."""
    summary, run, x_perp = simulate_closed_loop(params, orbit, controller, **kwargs)
    start = summary["start"]
    figure = lambda: plot_closed_loop(run, x_perp, f"analytic closed loop from {start}")  # noqa: E731
    return Report(
        f"simulate --model analytic --start {start}",
        {**summary, "vhc": vhc},
        {f"simulate_{start}.png": figure},
    )
