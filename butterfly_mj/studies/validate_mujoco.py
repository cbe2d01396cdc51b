"""Fidelity of the MuJoCo model against the analytic model (same parameters).

Scenarios (each returns its numbers; :func:`validate` gathers the JSON of
``butterfly-mj validate-mujoco``):

``static``
    Plates locked, the ball at rest on the top waist: the mean in-plane F_n from
    ``mj_contactForce`` over m g (must be 1 within 1 %).
``rolling``
    Plates locked, the ball released from rest at phi = 0.25 rad for 2 s: energy loss per second
    relative to the energy available above rest at the waist (MuJoCo's own energy accounting),
    |phi_MuJoCo - phi_analytic|, slip speed, and the raw normal force against the Lagrange
    multiplier evaluated on the same MuJoCo states (rms and max over m g).
``glued``
    The ball welded to the plates (equality ``glue``), swinging from (0, pi/2, 0, 0): the period
    against the elliptic-integral period of the analytic pendulum.
``driven``
    From a state on the planned orbit, the orbit's invariance torque applied open loop to both
    models for 0.5 s: the largest phi difference.
``fast`` (given a fast orbit and its controller)
    The closed loop on surov2015 for 60 s from the orbit and from rest (contact drops counted
    at every physics step, MuJoCo's F_n against the multiplier), and the plates driven along the
    orbit's theta(t) in both models in 0.1 s windows; locked plates also from phi0 = 0.55.

Everything counts MuJoCo warnings and the ball's out-of-plane excursion |z|.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from butterfly_mj.errors import UserInputError
from butterfly_mj.io import Progress, Report
from butterfly_mj.model.analytic_sim import simulate_generalized, simulate_prescribed
from butterfly_mj.model.dynamics import ExcessiveModel, GeneralizedModel, contact_forces
from butterfly_mj.model.params import RobotParams
from butterfly_mj.mujoco.drive import run_driven
from butterfly_mj.mujoco.episode import EpisodeConfig, run_episode
from butterfly_mj.mujoco.runtime import ButterflyMujoco
from butterfly_mj.mujoco.settings import ContactSettings
from butterfly_mj.planning.feasibility import invariance_torque
from butterfly_mj.planning.orbit import PeriodicOrbit
from butterfly_mj.planning.presets import orbit_from_preset
from butterfly_mj.studies.validate_bars import BARS, bar_values, check_bars
from butterfly_mj.studies.verify import (
    INITIAL_STATE,
    VerifySettings,
    fixed_ball,
    pendulum_period_closed_form,
)

__all__ = [
    "static_rest",
    "free_rolling",
    "glued_pendulum",
    "driven_plates",
    "step_rate",
    "default_orbit",
    "validate",
    "plot_rolling",
    "validate_report",
]

Array = NDArray[np.float64]


def _sim(params: RobotParams, timestep: float | None, **variant: Any) -> ButterflyMujoco:
    """The simulation of a scenario at ``timestep`` [s] (None: the model's own)."""
    return ButterflyMujoco.from_params(params, timestep=timestep, **variant)


def _drops(counts: Array) -> int:
    """Physics steps that ended with fewer than the two ball-plate contacts."""
    return int(np.sum(np.asarray(counts) < 2))


def _run(sim: ButterflyMujoco, n_steps: int, torque=None) -> dict[str, Array]:
    """Step ``n_steps`` times; record the state before each step with the forces of that step."""
    states = np.empty((n_steps, 4))
    forces = np.empty((n_steps, 3))
    slip = np.empty(n_steps)
    energy = np.empty(n_steps + 1)
    z = np.empty(n_steps)
    energy[0] = sim.energy()
    for k in range(n_steps):
        states[k] = sim.get_state()
        slip[k] = sim.slip_speed()
        z[k] = sim.ball_z()
        sim.step(0.0 if torque is None else torque(k, states[k]))
        forces[k] = sim.contact_forces()  # solved at the start of this step: pairs with states[k]
        energy[k + 1] = sim.energy()
    return {"states": states, "forces": forces, "slip": slip, "energy": energy, "z": z}


def static_rest(
    params: RobotParams, *, duration: float = 1.0, timestep: float | None = None
) -> dict[str, Any]:
    """Ball at rest on the top waist of locked plates."""
    sim = _sim(params, timestep, plates_locked=True)
    sim.set_state([0.0, 0.0, 0.0, 0.0])
    n = int(round(duration / sim.model.opt.timestep))
    rec = _run(sim, n)
    settled = rec["forces"][n // 2 :, 0]
    mg = params.m * params.g
    return {
        "static_Fn_over_mg": float(np.mean(settled) / mg),
        "static_Fn_std_over_mg": float(np.std(settled) / mg),
        "contact_drops": _drops(rec["forces"][:, 2]),
        "warnings": sim.warnings(),
        "ball_z_max_m": float(np.max(np.abs(rec["z"]))),
    }


def free_rolling(
    params: RobotParams,
    *,
    phi0: float = 0.25,
    duration: float = 2.0,
    timestep: float | None = None,
    model_kwargs=None,
) -> tuple[dict[str, Any], dict[str, Array]]:
    """Ball released from rest at ``phi0`` on locked plates (see the module docstring)."""
    sim = _sim(params, timestep, plates_locked=True, **(model_kwargs or {}))
    dt = sim.model.opt.timestep
    n = int(round(duration / dt))
    sim.set_state([0.0, 0.0, 0.0, 0.0])
    e_rest = sim.energy()
    sim.set_state([0.0, phi0, 0.0, 0.0])
    rec = _run(sim, n)
    t = np.arange(n) * dt
    ref = simulate_generalized(
        GeneralizedModel(params), [0.0, phi0, 0.0, 0.0], duration, lock="theta", t_eval=t
    )
    Fn_analytic, _ = contact_forces(ExcessiveModel(params), rec["states"], lock="theta")
    mg = params.m * params.g
    err = (rec["forces"][:, 0] - Fn_analytic) / mg
    available = rec["energy"][0] - e_rest
    summary = {
        "energy_loss_per_s": float((rec["energy"][0] - rec["energy"][-1]) / available / duration),
        "phi_err_max_rad": float(np.max(np.abs(rec["states"][:, 1] - ref.states[:, 1]))),
        "slip_speed_max": float(np.max(rec["slip"])),
        "Fn_err_rms_over_mg": float(np.sqrt(np.mean(err**2))),
        "Fn_err_max_over_mg": float(np.max(np.abs(err))),
        "contacts_min": int(np.min(rec["forces"][:, 2])),
        "contact_drops": _drops(rec["forces"][:, 2]),
        "warnings": sim.warnings(),
        "ball_z_max_m": float(np.max(np.abs(rec["z"]))),
    }
    rec.update(t=t, Fn_analytic=Fn_analytic, phi_analytic=ref.states[:, 1])
    return summary, rec


def glued_pendulum(
    params: RobotParams, *, duration: float = 10.0, timestep: float | None = None
) -> dict[str, Any]:
    """Ball welded to the plates; period against the analytic pendulum."""
    sim = _sim(params, timestep)
    m, d = sim.model, sim.data
    sim.set_state(INITIAL_STATE)
    # Weld at the current relative pose: eq_data[3:6] and [6:10] are the ball's position and
    # orientation in the plates' frame.
    q_inv = np.zeros(4)
    mujoco.mju_negQuat(q_inv, d.xquat[sim.plates_body])
    rel = np.zeros(3)
    mujoco.mju_rotVecQuat(rel, d.xpos[sim.ball_body] - d.xpos[sim.plates_body], q_inv)
    rel_q = np.zeros(4)
    mujoco.mju_mulQuat(rel_q, q_inv, d.xquat[sim.ball_body])
    m.eq_data[sim.glue, 3:6] = rel
    m.eq_data[sim.glue, 6:10] = rel_q
    d.eq_active[sim.glue] = 1
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT  # glued: no rolling contact
    n = int(round(duration / m.opt.timestep))
    theta = np.empty(n + 1)
    theta[0] = d.qpos[sim.hinge_qpos]
    for k in range(n):
        mujoco.mj_step(m, d)
        theta[k + 1] = d.qpos[sim.hinge_qpos]
    t = np.arange(n + 1) * m.opt.timestep
    i = np.flatnonzero((theta[1:-1] > theta[:-2]) & (theta[1:-1] >= theta[2:])) + 1
    y0, y1, y2 = theta[i - 1], theta[i], theta[i + 1]
    peaks = t[i] + 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2) * m.opt.timestep
    period = float(np.mean(np.diff(np.concatenate([[0.0], peaks]))))
    analytic, _ = fixed_ball(params, VerifySettings(duration=duration))
    excessive = ExcessiveModel(params)
    return {
        "pendulum_period_mujoco_s": period,
        "pendulum_period_analytic_s": analytic["pendulum_period_s"],
        "pendulum_period_closed_form_s": pendulum_period_closed_form(
            params, excessive, INITIAL_STATE
        ),
        "pendulum_period_rel_err": abs(period - analytic["pendulum_period_s"])
        / analytic["pendulum_period_s"],
        "warnings": sim.warnings(),
    }


def driven_plates(
    params: RobotParams,
    orbit: PeriodicOrbit,
    *,
    duration: float = 0.5,
    timestep: float | None = None,
) -> dict[str, Any]:
    """The orbit's invariance torque applied open loop to both models from the orbit's start:
    phi against the analytic model, contact drops, F_n against the multiplier."""
    sim = _sim(params, timestep)
    dt = sim.model.opt.timestep
    n = int(round(duration / dt))
    x0 = orbit.state(np.array(orbit.phi0))
    gen = GeneralizedModel(params)
    t = np.arange(n) * dt
    u = invariance_torque(gen, orbit, orbit.phi_of_time(t))  # torque history, held per step
    sim.set_state(x0)
    rec = _run(sim, n, torque=lambda k, _x: float(u[k]))

    def held(tt: float, _x: Array) -> float:
        return float(u[min(int(tt / dt + 1e-9), n - 1)])

    ref = simulate_generalized(
        gen, x0, duration - dt, torque=held, t_eval=t, rtol=1e-10, atol=1e-12
    )
    multiplier, _ = contact_forces(ExcessiveModel(params), rec["states"], u)
    err = (rec["forces"][:, 0] - multiplier) / (params.m * params.g)
    return {
        "driven_phi_err_max_rad": float(np.max(np.abs(rec["states"][:, 1] - ref.states[:, 1]))),
        "driven_Fn_min_N": float(np.min(rec["forces"][:, 0])),
        "contact_drops": _drops(rec["forces"][:, 2]),
        "Fn_err_rms_over_mg": float(np.sqrt(np.mean(err**2))),
        "Fn_err_max_over_mg": float(np.max(np.abs(err))),
        "warnings": sim.warnings(),
        "ball_z_max_m": float(np.max(np.abs(rec["z"]))),
    }


def fast_closed_loop(
    params: RobotParams,
    orbit: PeriodicOrbit,
    controller,
    *,
    duration: float = 60.0,
    timestep: float | None = None,
) -> dict[str, Any]:
    """Closed loop on a fast orbit (surov2015) from the orbit and from rest: contact drops
    counted at every physics step, MuJoCo's F_n against the multiplier, transverse norms."""
    sim = _sim(params, timestep)
    mg = params.m * params.g
    drops, errors, norms = 0, [], {}
    for start, x0 in (("orbit", orbit.state(np.array(orbit.phi0))), ("rest", np.zeros(4))):
        log = run_episode(
            sim, controller, x0, EpisodeConfig(duration=duration), period_s=orbit.period
        )
        summary = log.summary()
        drops += log.contact_drops
        settled = log.t >= log.termination.settle_s + 0.05
        errors.append((log.Fn.sum(axis=1) - log.Fn_analytic)[settled] / mg)
        norms[start] = summary["transverse_norm_last_period"]
        if summary["terminated_reason"]:
            norms[f"{start}_terminated"] = summary["terminated_reason"]
    err = np.concatenate(errors)
    return {
        "contact_drops_fast": int(drops),
        "Fn_err_rms_over_mg_fast": float(np.sqrt(np.mean(err**2))),
        "Fn_err_max_over_mg_fast": float(np.max(np.abs(err))),
        "transverse_norm_last_period_fast": norms,
        "phidot_max_fast": orbit.phidot_max,
        "warnings": sim.warnings(),
    }


def driven_fast(
    params: RobotParams,
    orbit: PeriodicOrbit,
    *,
    window: float = 0.1,
    windows: int = 12,
    timestep: float | None = None,
) -> dict[str, Any]:
    """Plates driven along the orbit's theta(t) in both models from the orbit's state, in short
    windows spread over one period (the ball is unstable under prescribed plates, so errors are
    compared over ``window`` seconds, re-anchored at each start); contact drops at every step,
    MuJoCo's F_n against the multiplier of the same states and torques."""
    sim = _sim(params, timestep)
    model = GeneralizedModel(params)
    excessive = ExcessiveModel(params)
    worst, track, drops, errors = 0.0, 0.0, 0, []
    for t0 in np.linspace(0.0, orbit.period, windows, endpoint=False):
        x0 = orbit.state(orbit.phi_of_time(t0))
        rec = run_driven(sim, orbit.plate_motion, x0, window, t0=t0)
        ref = simulate_prescribed(model, orbit.plate_motion, x0[1], x0[3], rec["t"])
        worst = max(worst, float(np.max(np.abs(rec["state"][:, 1] - ref[:, 1]))))
        track = max(track, float(np.max(np.abs(rec["theta_error"]))))
        drops += _drops(rec["contacts"])
        multiplier, _ = contact_forces(excessive, rec["state"], rec["torque"])
        errors.append((rec["Fn"] - multiplier) / (params.m * params.g))
    err = np.concatenate(errors)
    return {"driven_fast_phi_err_max_rad": worst, "driven_fast_theta_track_max_rad": track,
            "contact_drops": drops, "Fn_err_rms_over_mg": float(np.sqrt(np.mean(err**2))),
            "Fn_err_max_over_mg": float(np.max(np.abs(err))),
            "warnings": sim.warnings()}  # fmt: skip


def step_rate(
    params: RobotParams, *, steps: int = 20000, timestep: float | None = None
) -> dict[str, float]:
    """Steps per second on one thread at the model's dt, the ball rocking on locked plates.

    ``steps_per_second`` counts mj_step alone (timed around each call, so the contacts stay
    those of the validated model); ``steps_per_second_with_box_update`` includes the tangent-box
    update that every step of this model needs; ``contact_fraction`` is the share of steps that
    ended in contact (from phi = 0.25 rad the ball rocks in contact throughout; from 1 rad, the
    start once used here, it left the plates after 767 steps and the rate was a falling ball's).
    """
    sim = _sim(params, timestep, plates_locked=True)
    sim.set_state([0.0, 0.25, 0.0, 0.0])
    m, d = sim.model, sim.data
    in_step, in_contact = 0.0, 0
    start = time.perf_counter()
    for _ in range(steps):
        sim.update_contact_geometry()
        t0 = time.perf_counter()
        mujoco.mj_step(m, d)
        in_step += time.perf_counter() - t0
        in_contact += d.ncon > 0
    total = time.perf_counter() - start
    return {
        "steps_per_second": steps / in_step,
        "steps_per_second_with_box_update": steps / total,
        "contact_fraction": in_contact / steps,
    }


def default_orbit(params: RobotParams) -> PeriodicOrbit:
    """The orbit the driven scenario follows: the designed preset, or Surov's where the designed
    one does not exist for ``params``."""
    try:
        return orbit_from_preset(params, "designed")
    except UserInputError:
        return orbit_from_preset(params, "surov2015")


def validate(
    params: RobotParams,
    orbit: PeriodicOrbit | None = None,
    *,
    fast: tuple[PeriodicOrbit, Any] | None = None,
    timestep: float | None = None,
    progress: Progress | None = None,
) -> tuple[dict[str, Any], dict]:
    """All scenarios at ``timestep`` [s] (None: the model's own, 0.25 ms); returns the JSON
    summary and the rolling run (for plots). ``fast`` is a fast orbit (surov2015) with its
    controller, for the closed loop at speed. ``progress`` is called with 1 after each of the
    :func:`scenario_count` scenarios."""
    orbit = orbit or default_orbit(params)
    dt = {"timestep": timestep}
    settings = ContactSettings() if timestep is None else ContactSettings.for_timestep(timestep)
    done = progress or (lambda n: None)

    def scenario(result):
        done(1)
        return result

    static = scenario(static_rest(params, **dt))
    rolling, rec = scenario(free_rolling(params, **dt))
    rolling_fast, _ = scenario(free_rolling(params, phi0=0.55, **dt))
    glued = scenario(glued_pendulum(params, **dt))
    driven = scenario(driven_plates(params, orbit, **dt))
    rate = scenario(step_rate(params, **dt))
    parts = [static, rolling, rolling_fast, glued, driven]
    details = {"static": static, "rolling": rolling, "rolling_0.55": rolling_fast,
               "glued": glued, "driven": driven}  # fmt: skip
    summary = {
        "static_Fn_over_mg": static["static_Fn_over_mg"],
        "energy_loss_per_s": rolling["energy_loss_per_s"],
        "phi_err_max_rad": rolling["phi_err_max_rad"],
        "slip_speed_max": rolling["slip_speed_max"],
        "Fn_err_rms_over_mg": rolling["Fn_err_rms_over_mg"],
        "Fn_err_max_over_mg": rolling["Fn_err_max_over_mg"],
        "pendulum_period_rel_err": glued["pendulum_period_rel_err"],
        "driven_phi_err_max_rad": driven["driven_phi_err_max_rad"],
        "locked_fast_phi_err_max_rad": max(
            rolling["phi_err_max_rad"], rolling_fast["phi_err_max_rad"]
        ),
        "contact_drops_locked": static["contact_drops"]
        + rolling["contact_drops"]
        + rolling_fast["contact_drops"],
        "contact_drops_driven": driven["contact_drops"],
        "driven_Fn_err_rms_over_mg": driven["Fn_err_rms_over_mg"],
        "driven_Fn_err_max_over_mg": driven["Fn_err_max_over_mg"],
    }
    if fast is not None:
        fast_orbit, fast_controller = fast
        closed = scenario(fast_closed_loop(params, fast_orbit, fast_controller, **dt))
        drive = scenario(driven_fast(params, fast_orbit, **dt))
        parts += [closed, drive]
        details.update(fast_closed_loop=closed, driven_fast=drive)
        summary.update(
            {
                k: closed[k]
                for k in (
                    "contact_drops_fast",
                    "Fn_err_rms_over_mg_fast",
                    "Fn_err_max_over_mg_fast",
                    "transverse_norm_last_period_fast",
                )
            }
        )
        summary["driven_fast_phi_err_max_rad"] = drive["driven_fast_phi_err_max_rad"]
        summary["contact_drops_driven"] += drive["contact_drops"]
        summary["driven_fast_Fn_err_rms_over_mg"] = drive["Fn_err_rms_over_mg"]
        summary["driven_fast_Fn_err_max_over_mg"] = drive["Fn_err_max_over_mg"]
        summary["fast_orbit_phidot_max"] = fast_orbit.phidot_max
    summary.update(
        warnings=int(sum(p["warnings"] for p in parts)),
        ball_z_max_m=float(max(p.get("ball_z_max_m", 0.0) for p in parts)),
        steps_per_second=rate["steps_per_second"],
        steps_per_second_with_box_update=rate["steps_per_second_with_box_update"],
        step_rate_contact_fraction=rate["contact_fraction"],
        details=details,
        timestep_s=settings.timestep,
        contact=dataclasses.asdict(settings),
        # MuJoCo's soft contact cannot hold the ball where the multiplier is below the
        # impedance floor times m g: a lost contact there is no physical verdict.
        contact_trust_floor_over_mg=settings.impedance_floor,
        mujoco_version=mujoco.__version__,
        params=params.to_dict(),
    )
    return summary, rec


def plot_rolling(rec: dict, mg: float):
    """phi and the raw normal force of the free-rolling scenario against the analytic model."""
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, constrained_layout=True)
    ax1.plot(rec["t"], rec["states"][:, 1], label="MuJoCo")
    ax1.plot(rec["t"], rec["phi_analytic"], "--", label="analytic")
    ax1.set(ylabel="phi [rad]", title="free rolling on locked plates")
    ax1.legend()
    ax2.plot(rec["t"], rec["forces"][:, 0] / mg, label="MuJoCo (raw)")
    ax2.plot(rec["t"], rec["Fn_analytic"] / mg, "--", label="Lagrange multiplier")
    ax2.set(xlabel="t [s]", ylabel="F_n / m g")
    ax2.legend()
    return fig


def scenario_count(fast: bool) -> int:
    """The scenarios :func:`validate` runs (its progress total)."""
    return 8 if fast else 6


def validate_report(
    params: RobotParams,
    orbit: PeriodicOrbit | None = None,
    *,
    fast: tuple | None = None,
    timestep: float | None = None,
    progress: Progress | None = None,
) -> Report:
    """The ``butterfly-mj validate-mujoco`` report (``orbit``, ``fast``, ``timestep``,
    ``progress``: see :func:`validate`)."""
    summary, rec = validate(params, orbit, fast=fast, timestep=timestep, progress=progress)
    values = bar_values(summary)
    summary["bars"] = {name: {"value": values[name], "bar": BARS[name], "ok": ok}
                       for name, ok in check_bars(values).items()}  # fmt: skip
    summary["bars_ok"] = all(b["ok"] for b in summary["bars"].values())
    figure = lambda: plot_rolling(rec, params.m * params.g)  # noqa: E731
    return Report("validate-mujoco", summary, {"validate_rolling.png": figure})
