"""The ``butterfly-mj`` command line.

Every command prints a human-readable summary on stdout, writes machine-readable results with
``--json PATH`` (atomically), and reports bad input on stderr with exit code 2. Parameters come
from Table 2.1, optionally a TOML file (``--params FILE``) and per-field overrides
(``--param name=value``, repeatable).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from butterfly_mj import __version__
from butterfly_mj.errors import UserInputError
from butterfly_mj.io import save_figure, write_json
from butterfly_mj.model.params import (
    SETTABLE_NAMES,
    RobotParams,
    load_params,
    parse_param_overrides,
)

__all__ = ["main", "build_parser"]

RENDERS = Path("renders")


def _params_from_args(args: argparse.Namespace) -> RobotParams:
    overrides = parse_param_overrides(args.param or [])
    return load_params(args.params, overrides)


def _common_parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    group = common.add_argument_group("parameters")
    group.add_argument(
        "--params", metavar="FILE", help="TOML file of parameters (top level or a [params] table)"
    )
    group.add_argument(
        "--param",
        metavar="NAME=VALUE",
        action="append",
        help=f"override one parameter (repeatable); names: {', '.join(SETTABLE_NAMES)}."
        " effective_radius overrides the derived sqrt(R_b^2 - (d/2)^2)",
    )
    return common


def _print_summary(title: str, summary: dict[str, Any]) -> None:
    print(title)
    width = max(len(k) for k in summary)
    for key, value in summary.items():
        if key == "params":  # in the JSON; too long for the terminal
            continue
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        print(f"  {key:<{width}}  {text}")


def _emit(args: argparse.Namespace, title: str, summary: dict[str, Any]) -> None:
    _print_summary(title, summary)
    if getattr(args, "json", None):
        write_json(args.json, summary)
        print(f"  wrote {args.json}")


# --------------------------------------------------------------------------- verify
def _cmd_verify(args: argparse.Namespace) -> int:
    from butterfly_mj.studies import verify

    params = _params_from_args(args)
    if not args.duration > 0:
        raise UserInputError(f"--duration: must be positive, got {args.duration}")
    scenario = {"fixed-ball": verify.fixed_ball, "fixed-plates": verify.fixed_plates}[args.scenario]
    try:
        summary, run = scenario(params, duration=args.duration)
    except ValueError as exc:
        raise UserInputError(str(exc)) from None
    summary = {"scenario": args.scenario, **summary, "params": params.to_dict()}
    _emit(args, f"verify {args.scenario}", summary)
    if args.plot:
        fig = verify.plot_run(run, f"{args.scenario}: excessive-coordinate model")
        save_figure(fig, args.plot, dpi=120)
        print(f"  wrote {args.plot}")
    return 0


# --------------------------------------------------------------------------- plan / design
def _orbit_from_args(args: argparse.Namespace, params: RobotParams):
    """(reduced dynamics, phi0, phidot0, description) for --vhc and its overrides."""
    from butterfly_mj.model.geometry import RimGeometry
    from butterfly_mj.planning.orbit import ReducedDynamics
    from butterfly_mj.planning.vhc import PRESETS, make_vhc

    if args.vhc == "family":
        if args.a is None or args.phidot0 is None:
            raise UserInputError("--vhc family: needs --a A (and --b B) and --phidot0 V")
        family, a, b, phi0, phidot0 = "report", args.a, args.b or 0.0, 0.0, args.phidot0
    else:
        preset = PRESETS[args.vhc]
        family, a, b, phi0, phidot0 = preset.family, preset.a, preset.b, preset.phi0, preset.phidot0
        a = preset.a if args.a is None else args.a
        b = preset.b if args.b is None else args.b
        phidot0 = preset.phidot0 if args.phidot0 is None else args.phidot0
    if args.phi0 is not None:
        phi0 = args.phi0
    for name, value in (("--a", a), ("--b", b), ("--phi0", phi0), ("--phidot0", phidot0)):
        if not np.isfinite(value):
            raise UserInputError(f"{name}: must be finite, got {value}")
    geometry = RimGeometry.from_params(params)
    vhc = make_vhc(family, a, b, geometry)
    reduced = ReducedDynamics(params, vhc, geometry)
    return reduced, float(phi0), float(phidot0), {"name": args.vhc, **vhc.describe()}


def _add_vhc_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--vhc",
        choices=["report", "surov2015", "designed", "family"],
        default="designed",
        help="VHC preset (default designed); 'family' is theta = phi + a sin2phi + b sin4phi"
        " with --a, --b, --phidot0",
    )
    p.add_argument("--a", type=float, help="family parameter a (overrides the preset's)")
    p.add_argument("--b", type=float, help="family parameter b (report family only)")
    p.add_argument("--phi0", type=float, help="initial ball angle [rad] (default 0)")
    p.add_argument("--phidot0", type=float, help="initial ball angular velocity [rad/s]")


def _cmd_plan(args: argparse.Namespace) -> int:
    from butterfly_mj.planning.orbit import FeasibilityError, orbit_feasibility, plan_orbit

    params = _params_from_args(args)
    reduced, phi0, phidot0, vhc_desc = _orbit_from_args(args, params)
    base = {"vhc": {**vhc_desc, "phi0": phi0, "phidot0": phidot0}, "params": params.to_dict()}
    zeros = reduced.alpha_zeros()
    if zeros and args.json:
        write_json(args.json, {**base, "alpha_sign_definite": False, "alpha_zeros": zeros})
    try:
        orbit = plan_orbit(reduced, phi0, phidot0)
    except FeasibilityError as exc:
        raise UserInputError(str(exc)) from None
    feas = orbit_feasibility(orbit)
    mg = params.m * params.g
    summary = {
        **base,
        "period_s": orbit.period,
        "period_time_integration_s": orbit.period_time_integration,
        "phidot_max": orbit.phidot_max,
        "phidot_min": orbit.phidot_min,
        "phidot_two_methods_max_diff": orbit.phidot_mismatch,
        "separatrix_margin": orbit.separatrix_margin,
        "Fn_min_N": feas["Fn_min_N"],
        "Fn_min_over_mg": feas["Fn_min_N"] / mg,
        "friction_ratio_max": feas["friction_ratio_max"],
        "u_peak_Nm": feas["u_peak_Nm"],
        "equilibria": [{"phi": e["phi"], "type": e["type"]} for e in reduced.equilibria()],
        "alpha_sign_definite": True,
    }
    _emit(args, f"plan --vhc {args.vhc}", summary)
    if args.plot:
        from butterfly_mj.planning.orbit import plots as pp

        out = Path(args.plot)
        mark = (
            (vhc_desc.get("a", 0.0), vhc_desc.get("b", 0.0))
            if vhc_desc["family"] == "report"
            else None
        )
        figures = {
            "phase_portrait.png": pp.plot_phase_portrait(orbit),
            "feasibility.png": pp.plot_feasibility(orbit, feas, mg),
            "alpha_scan.png": pp.plot_alpha_scan(params, mark=mark),
        }
        for name, fig in figures.items():
            save_figure(fig, out / name, dpi=120)
        print(f"  wrote {', '.join(str(out / n) for n in figures)}")
    return 0


def _cmd_design(args: argparse.Namespace) -> int:
    from butterfly_mj.planning.design import DesignSettings, design_orbit

    params = _params_from_args(args)
    try:
        settings = DesignSettings(
            min_margin=args.min_margin,
            phidot_floor=args.phidot_floor,
            fn_min_over_mg=args.fn_min,
            friction_max=args.friction_max,
            families=tuple(args.families.split(",")),
        )
    except ValueError as exc:
        raise UserInputError(f"--{exc}") from None
    best, table = design_orbit(params, settings, progress=not args.no_progress)
    print(
        f"{'family':<10} {'a':>9} {'b':>7} {'phidot0':>8} {'T [s]':>7} {'max':>7} {'min':>6}"
        f" {'Fn/mg':>6} {'|Fs|/Fn':>7}  verdict"
    )
    mg = params.m * params.g
    for c in [best] + table[: args.top]:
        verdict = "ok" if c.feasible else c.reason
        print(
            f"{c.family:<10} {c.a:9.5f} {c.b:7.4f} {c.phidot0:8.4f} {c.period_s:7.3f}"
            f" {c.phidot_max:7.4f} {c.phidot_min:6.3f} {c.Fn_min_N / mg:6.3f}"
            f" {c.friction_ratio_max:7.3f}  {verdict}"
        )
    summary = {
        "best": best.row(),
        "settings": dataclasses.asdict(settings),
        "params": params.to_dict(),
        "candidates": [c.row() for c in table[: args.top]],
        "n_candidates": len(table),
        "n_feasible": sum(c.feasible for c in table),
    }
    if args.json:
        write_json(args.json, summary)
        print(f"wrote {args.json}")
    return 0


# --------------------------------------------------------------------------- stabilize / simulate
def _parse_q(text: str) -> np.ndarray:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise UserInputError(f"--Q {text!r}: expected three numbers q1,q2,q3") from None
    if len(values) != 3 or not all(np.isfinite(v) and v > 0 for v in values):
        raise UserInputError(f"--Q {text!r}: expected three positive numbers q1,q2,q3")
    return np.diag(values)


def _add_control_options(p: argparse.ArgumentParser, *, q_default: str = "1,1,1") -> None:
    p.add_argument(
        "--solver",
        choices=["reference", "lmi", "lyapunov"],
        default="reference",
        help="gain synthesis: accurate periodic Riccati (default), the report's convex"
        " Fourier LMI, or the Appendix A periodic Lyapunov synthesis",
    )
    p.add_argument(
        "--Q", default=q_default, help=f"diagonal LQR state weight q1,q2,q3 (default {q_default})"
    )
    p.add_argument("--gamma", type=float, default=1.0, help="LQR input weight (default 1)")
    p.add_argument("--fourier", type=int, default=40, help="LMI: Fourier harmonics M (default 40)")
    p.add_argument("--samples", type=int, default=1000, help="LMI: sample times N (default 1000)")
    p.add_argument("--torque-limit", type=float, help="saturate the plate torque [N m]")


def _stabilization_from_args(args: argparse.Namespace, params: RobotParams):
    from butterfly_mj.planning.orbit import FeasibilityError, plan_orbit
    from controllers.synthesis import StabilizationError, stabilize

    reduced, phi0, phidot0, vhc_desc = _orbit_from_args(args, params)
    try:
        orbit = plan_orbit(reduced, phi0, phidot0)
    except FeasibilityError as exc:
        raise UserInputError(str(exc)) from None
    if args.fourier < 1 or args.samples < 2 * args.fourier + 1:
        raise UserInputError(
            f"--fourier/--samples: need M >= 1 and N >= 2M + 1, got M = {args.fourier},"
            f" N = {args.samples}"
        )
    if args.torque_limit is not None and not args.torque_limit > 0:
        raise UserInputError(f"--torque-limit: must be positive, got {args.torque_limit}")
    if not (np.isfinite(args.gamma) and args.gamma > 0):
        raise UserInputError(f"--gamma: must be positive, got {args.gamma}")
    try:
        result = stabilize(
            orbit,
            solver=args.solver,
            Q=_parse_q(args.Q),
            gamma=args.gamma,
            fourier=args.fourier,
            samples=args.samples,
            torque_limit=args.torque_limit,
        )
    except StabilizationError as exc:
        print(f"butterfly-mj: stabilisation failed: {exc}", file=sys.stderr)
        raise SystemExit(1) from None
    return orbit, result, vhc_desc


def _cmd_stabilize(args: argparse.Namespace) -> int:
    params = _params_from_args(args)
    orbit, result, vhc_desc = _stabilization_from_args(args, params)
    summary = {
        "vhc": {**vhc_desc, "phi0": orbit.phi0, "phidot0": orbit.phidot0},
        **result.summary(),
        "period_s": orbit.period,
    }
    _emit(args, f"stabilize --solver {args.solver}", summary)
    if args.plot:
        from controllers.plots import plot_gains

        path = Path(args.plot) / f"gains_{args.solver}.png"
        fig = plot_gains(
            orbit.phi_of_time(result.t),
            result.K,
            result.X,
            f"{args.solver} gains, orbit {vhc_desc['name']}",
        )
        save_figure(fig, path, dpi=120)
        print(f"  wrote {path}")
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from butterfly_mj.model.analytic_sim import simulate_excessive
    from butterfly_mj.model.dynamics import ExcessiveModel

    params = _params_from_args(args)
    if not (np.isfinite(args.duration) and args.duration > 0):
        raise UserInputError(f"--duration: must be positive, got {args.duration}")
    orbit, result, vhc_desc = _stabilization_from_args(args, params)
    ctrl = result.controller
    x0 = orbit.state(np.array(orbit.phi0)) if args.start == "orbit" else np.zeros(4)
    run = simulate_excessive(
        ExcessiveModel(params),
        x0,
        args.duration,
        torque=lambda t, x: ctrl(x),
        rtol=1e-10,
        atol=1e-12,
        sample_rate=200.0,
    )
    x_perp = ctrl.transverse(run.states)
    norm = np.linalg.norm(x_perp, axis=1)
    last = run.t >= run.t[-1] - min(orbit.period, run.t[-1] / 2)
    Fn = run.forces[:, 0]
    summary = {
        "model": "analytic",
        "start": args.start,
        "vhc": {**vhc_desc, "phi0": orbit.phi0, "phidot0": orbit.phidot0},
        "duration_s": float(run.t[-1]),
        "converged": bool(np.max(norm[last]) <= args.tol),
        "transverse_norm_final": float(norm[-1]),
        "transverse_norm_max": float(np.max(norm)),
        "transverse_norm_last_period": float(np.max(norm[last])),
        "Fn_min_N": float(np.min(Fn)),
        "lost_contact": bool(np.any(Fn <= 0)),
        "torque_peak_Nm": float(np.max(np.abs(run.torque))),
        "phidot_min": float(np.min(run.states[:, 3])),
        "controller": ctrl.describe(),
    }
    _emit(args, f"simulate --model analytic --start {args.start}", summary)
    if args.plot:
        from controllers.plots import plot_closed_loop

        fig = plot_closed_loop(
            run.t, run.states, x_perp, Fn, run.torque, f"analytic closed loop from {args.start}"
        )
        save_figure(fig, args.plot, dpi=120)
        print(f"  wrote {args.plot}")
    return 0


# --------------------------------------------------------------------------- MuJoCo model
def _cmd_mjcf(args: argparse.Namespace) -> int:
    from butterfly_mj.mujoco import mjcf
    from butterfly_mj.mujoco.runtime import load_model

    params = _params_from_args(args)
    out = Path(args.out) if args.out else mjcf.DEFAULT_MODEL_DIR
    if args.torque_limit is not None and not args.torque_limit > 0:
        raise UserInputError(f"--torque-limit: must be positive, got {args.torque_limit}")
    mjcf.write_model(params, out, torque_limit=args.torque_limit)
    model = load_model(params, model_dir=out)  # MuJoCo must accept what was written
    print(
        f"wrote {out} (scene.xml, butterfly_robot.xml, assets/, README.md):"
        f" {model.nbody} bodies, {model.ngeom} geoms, {model.nv} dofs"
    )
    return 0


def _cmd_validate_mujoco(args: argparse.Namespace) -> int:
    from butterfly_mj.studies.validate_mujoco import validate
    from controllers.lqr import orbit_from_preset

    params = _params_from_args(args)
    try:
        orbit = orbit_from_preset(params, "designed")
    except UserInputError:
        orbit = orbit_from_preset(params, "surov2015")
    summary, rec = validate(params, orbit)
    _emit(args, "validate-mujoco", {k: v for k, v in summary.items() if k != "details"})
    if args.json:  # the full summary, with the per-scenario details
        write_json(args.json, summary)
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        mg = params.m * params.g
        fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, constrained_layout=True)
        ax1.plot(rec["t"], rec["states"][:, 1], label="MuJoCo")
        ax1.plot(rec["t"], rec["phi_analytic"], "--", label="analytic")
        ax1.set(ylabel="phi [rad]", title="free rolling on locked plates from phi = 0.25 rad")
        ax1.legend()
        ax2.plot(rec["t"], rec["forces"][:, 0] / mg, label="MuJoCo (raw)")
        ax2.plot(rec["t"], rec["Fn_analytic"] / mg, "--", label="Lagrange multiplier")
        ax2.set(xlabel="t [s]", ylabel="F_n / m g")
        ax2.legend()
        path = Path(args.plot) / "validate_rolling.png"
        save_figure(fig, path, dpi=120)
        print(f"  wrote {path}")
    return 0


# --------------------------------------------------------------------------- MuJoCo episodes
MUJOCO_Q = "1,1,10"
MUJOCO_Q_HELP = (
    " The LQR weight defaults to Q = 1,1,10 here: a heavier weight on z, the orbit's energy level,"
    " which MuJoCo's first-order integration otherwise offsets by about 1 % (Q = 1,1,1 settles"
    " at a transverse norm of 0.012 on the designed orbit, Q = 1,1,10 at 0.006)."
)


def _add_episode_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--control-rate",
        type=float,
        default=1000.0,
        help="controller calls per second [Hz] (default 1000, the real robot's loop)",
    )
    p.add_argument(
        "--slip-threshold",
        type=float,
        default=0.01,
        help="end the episode when the slip speed exceeds this [m/s] (default 0.01)",
    )
    p.add_argument("--seed", type=int, default=0, help="recorded in the log (default 0)")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def _episode_setup(args: argparse.Namespace):
    from butterfly_mj.mujoco.episode import EpisodeConfig
    from butterfly_mj.mujoco.runtime import ButterflyMujoco

    params = _params_from_args(args)
    orbit, result, vhc_desc = _stabilization_from_args(args, params)
    sim = ButterflyMujoco.from_params(params)
    config = EpisodeConfig(
        duration=getattr(args, "duration", None) or 20.0,
        control_rate=args.control_rate,
        torque_limit=args.torque_limit,
        slip_threshold=args.slip_threshold,
        seed=args.seed,
    )
    meta = {
        "orbit": {
            **vhc_desc,
            "phi0": orbit.phi0,
            "phidot0": orbit.phidot0,
            "period_s": orbit.period,
        },
        "gains_source": result.controller.source,
    }
    return params, orbit, result.controller, sim, config, meta


def _parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise UserInputError(
            f"--camera-size {text!r}: expected WIDTHxHEIGHT, e.g. 640x480"
        ) from None
    if not (16 <= w <= 1280 and 16 <= h <= 960):
        raise UserInputError(f"--camera-size {text!r}: between 16x16 and 1280x960 px")
    return w, h


def _cmd_episode(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from butterfly_mj.mujoco.episode import run_episode

    if not (np.isfinite(args.duration) and args.duration > 0):
        raise UserInputError(f"--duration: must be positive, got {args.duration}")
    params, orbit, ctrl, sim, config, meta = _episode_setup(args)
    x0 = orbit.state(np.array(orbit.phi0)) if args.start == "orbit" else np.zeros(4)
    total = int(round(config.duration * config.control_rate))
    bar = tqdm(total=total, desc="episode", unit="step", disable=args.no_progress)
    video = None
    if args.video:
        from butterfly_mj.mujoco.video import EpisodeVideo

        phi = np.linspace(0, 2 * np.pi, 400)
        video = EpisodeVideo(
            sim.model,
            args.video,
            fps=args.fps,
            width=args.width,
            height=args.height,
            camera=args.camera,
            orbit_phi=phi,
            orbit_phidot=orbit.phidot(phi),
        )
    sensor = ctrl
    if args.sensor == "camera":
        from butterfly_mj.model.dynamics import GeneralizedModel
        from butterfly_mj.mujoco.camera import BallCamera, CameraInTheLoop

        width, height = _parse_size(args.camera_size)
        model = GeneralizedModel(params)
        sensor = CameraInTheLoop(
            ctrl,
            BallCamera(sim.model, width=width, height=height),
            sim.data,
            rate_hz=args.camera_rate,
            delay_s=args.camera_delay,
            control_dt=1.0 / config.control_rate,
            predictor=lambda x, u: float(model.accelerations(x, u)[1]),
        )
    try:
        log = run_episode(
            sim,
            sensor,
            x0,
            config,
            progress=bar.update,
            frame_callback=video.frame if video else None,
            frame_interval_s=1.0 / args.fps,
            metadata=meta,
            period_s=orbit.period,
        )
    except BaseException:
        if video:
            video.__exit__(RuntimeError, None, None)
        raise
    finally:
        bar.close()
    if video:
        video.close()
    summary = {**log.summary(), "start": args.start, "orbit": meta["orbit"], "sensor": args.sensor}
    if args.sensor == "camera":
        err = np.array(sensor.errors)
        late = err[:, 0] >= min(1.0, err[-1, 0] / 2)
        summary.update(
            camera_frames=sensor.frames,
            camera_misses=sensor.misses,
            phi_estimate_err_rms_rad=float(np.sqrt(np.mean(err[late, 1] ** 2))),
            phidot_estimate_err_rms=float(np.sqrt(np.mean(err[late, 2] ** 2))),
        )
    if video:
        summary.update(
            video=str(args.video),
            video_frames=video.frames,
            realtime_factor_note="with video rendering",
        )
    _emit(args, f"episode --start {args.start}", summary)
    if args.log:
        npz, js = log.save(args.log)
        print(f"  wrote {npz} and {js}")
    if args.video:
        print(f"  wrote {args.video} ({video.frames} frames)")
    return 0


def _cmd_crossval(args: argparse.Namespace) -> int:
    from butterfly_mj.studies.crossval import cross_validate, plot_crossval

    params, orbit, ctrl, sim, config, meta = _episode_setup(args)
    if not args.periods >= 5 and not args.allow_short:
        raise UserInputError(
            f"--periods: at least 5 periods are compared, got {args.periods}"
            " (--allow-short to override)"
        )
    summary, log, series = cross_validate(sim, ctrl, orbit, periods=args.periods, config=config)
    summary = {**summary, "orbit": meta["orbit"], "gains_source": meta["gains_source"]}
    _emit(args, "crossval", summary)
    if args.plot:
        path = Path(args.plot) / "crossval_forces.png"
        save_figure(plot_crossval(series, params.m * params.g), path, dpi=120)
        print(f"  wrote {path}")
    return 0


def _cmd_roa(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from butterfly_mj.io import save_npz
    from butterfly_mj.mujoco.batch import BatchRunner
    from butterfly_mj.mujoco.runtime import load_model
    from butterfly_mj.studies.roa import plot_roa, report_grid, sweep

    if not (np.isfinite(args.duration) and args.duration > 1.0):
        raise UserInputError(
            f"--duration: must exceed 1 s (the last second is judged), got {args.duration}"
        )
    if not args.tol > 0:
        raise UserInputError(f"--tol: must be positive, got {args.tol}")
    params = _params_from_args(args)
    orbit, result, vhc_desc = _stabilization_from_args(args, params)
    states = report_grid(args.points)
    model = load_model(params)
    total = int(states.shape[0] * round(args.duration * 1000))
    with tqdm(
        total=total, desc="roa", unit="step", unit_scale=True, disable=args.no_progress
    ) as bar:
        res = sweep(
            lambda n: BatchRunner(params, model, n),
            result.controller,
            states,
            duration=args.duration,
            tol=args.tol,
            progress=bar.update,
        )
    summary = {
        **res.summary(),
        "duration_s": args.duration,
        "tol": args.tol,
        "grid": {"points": args.points, "phi0": sorted(set(states[:, 1].round(6)))},
        "orbit": {**vhc_desc, "phi0": orbit.phi0, "phidot0": orbit.phidot0},
        "gains_source": result.controller.source,
    }
    _emit(args, "roa", summary)
    if args.log:
        save_npz(
            args.log,
            states=res.states,
            attracted=res.attracted,
            lost_contact=res.lost_contact,
            diverged=res.diverged,
            final_transverse_norm=res.final_transverse_norm,
        )
        print(f"  wrote {args.log}")
    if args.plot:
        path = Path(args.plot) / "roa.png"
        save_figure(plot_roa(res), path, dpi=110)
        print(f"  wrote {path}")
    return 0


# --------------------------------------------------------------------------- demo
def _cmd_demo(args: argparse.Namespace) -> int:
    print(
        "demo: a closed-loop MuJoCo episode on the designed orbit (20 s, from the orbit), with"
        " an offscreen video; outputs in renders/"
    )
    parser = build_parser()
    argv = [
        "episode",
        "--start",
        "orbit",
        "--duration",
        "20",
        "--video",
        str(RENDERS / "demo.mp4"),
        "--json",
        str(RENDERS / "demo.json"),
        "--log",
        str(RENDERS / "demo_log.npz"),
    ]
    if args.params:
        argv += ["--params", args.params]
    for item in args.param or []:
        argv += ["--param", item]
    return _cmd_episode(parser.parse_args(argv))


# --------------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``butterfly-mj`` (all subcommands)."""
    parser = argparse.ArgumentParser(
        prog="butterfly-mj",
        description="Model, plan, stabilise and simulate the Butterfly Robot; validate in MuJoCo.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    common = _common_parser()

    p = sub.add_parser(
        "verify",
        parents=[common],
        help="the report's model verification scenarios (Sec. 2.5)",
        description="Simulate the constrained excessive-coordinate model from the report's state"
        " (2.28) with the ball glued to the plates (a physical pendulum, compared with its"
        " elliptic-integral period) or with the plates held (the ball rolling under gravity).",
    )
    p.add_argument("scenario", choices=["fixed-ball", "fixed-plates"])
    p.add_argument("--duration", type=float, default=10.0, help="simulated time [s] (default 10)")
    p.add_argument("--json", metavar="PATH", help="write the summary as JSON")
    p.add_argument("--plot", metavar="PATH", help="write a figure (PNG/PDF/SVG by suffix)")
    p.set_defaults(func=_cmd_verify)

    p = sub.add_parser(
        "plan",
        parents=[common],
        help="plan a periodic orbit of the second kind on a VHC (report ch. 3)",
        description="Reduced dynamics, condition 3.7, equilibria, the periodic orbit by two"
        " methods, and contact forces and torque along it. Exit code 2 when the VHC or the"
        " initial velocity admits no rotation (the message says where and why).",
    )
    _add_vhc_options(p)
    p.add_argument("--json", metavar="PATH", help="write the summary as JSON")
    p.add_argument("--plot", metavar="DIR", help="write figures (phase portrait, forces, scan)")
    p.set_defaults(func=_cmd_plan)

    p = sub.add_parser(
        "design",
        parents=[common],
        help="search the VHC families for the slowest feasible orbit",
        description="Grid search plus Nelder-Mead over the report's family and eq. 3.10's for"
        " the lowest max phi' subject to condition 3.7, F_n >= FN_MIN m g, |F_s|/F_n <="
        " FRICTION_MAX, a separatrix margin and a speed floor. Takes about 2 minutes.",
    )
    p.add_argument(
        "--min-margin",
        type=float,
        default=0.25,
        help="separatrix margin (H - H_sep)/(H_sep - min J) (default 0.25)",
    )
    p.add_argument(
        "--phidot-floor",
        type=float,
        default=0.5,
        help="smallest allowed phi' on the orbit [rad/s] (default 0.5)",
    )
    p.add_argument("--fn-min", type=float, default=0.5, help="F_n bound in m g (default 0.5)")
    p.add_argument(
        "--friction-max", type=float, default=0.3, help="bound on |F_s|/F_n (default 0.3)"
    )
    p.add_argument(
        "--families",
        default="report,surov2015",
        help="comma-separated families to search (default report,surov2015)",
    )
    p.add_argument("--top", type=int, default=10, help="candidates to print and save")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.add_argument("--json", metavar="PATH", help="write the best orbit and the table as JSON")
    p.set_defaults(func=_cmd_design)

    p = sub.add_parser(
        "stabilize",
        parents=[common],
        help="periodic transverse-LQR gains for an orbit, with Floquet analysis (report ch. 4)",
        description="Transverse linearisation along the orbit, periodic gains (reference Riccati,"
        " the report's convex Fourier LMI, or the Appendix A Lyapunov synthesis), the LTV"
        " controllability Gramian and the closed loop's Floquet multipliers. Defaults: --solver"
        " reference, --Q 1,1,1, --gamma 1, --fourier 40, --samples 1000. Exit 1 if no"
        " stabilising gain is found.",
    )
    _add_vhc_options(p)
    _add_control_options(p)
    p.add_argument("--json", metavar="PATH", help="write the summary as JSON")
    p.add_argument("--plot", metavar="DIR", help="write the gains/eigenvalue figure (Fig. 4.3)")
    p.set_defaults(func=_cmd_stabilize)

    p = sub.add_parser(
        "simulate",
        parents=[common],
        help="closed-loop simulation of the analytic (excessive-coordinate) model",
        description="Simulate the constrained model under the transverse controller, starting on"
        " the orbit or at rest (q = 0, all velocities zero).",
    )
    p.add_argument(
        "--model",
        choices=["analytic"],
        default="analytic",
        help="which model to simulate (MuJoCo episodes: `butterfly-mj episode`)",
    )
    p.add_argument("--start", choices=["orbit", "rest"], default="orbit")
    p.add_argument("--duration", type=float, default=10.0, help="simulated time [s] (default 10)")
    p.add_argument(
        "--tol",
        type=float,
        default=1e-3,
        help="converged when |x_perp| stays below this over the last period",
    )
    _add_vhc_options(p)
    _add_control_options(p)
    p.add_argument("--json", metavar="PATH", help="write the summary as JSON")
    p.add_argument("--plot", metavar="PATH", help="write a figure of the run")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser(
        "mjcf",
        parents=[common],
        help="regenerate the MuJoCo model folder from the parameters",
        description="Write scene.xml, butterfly_robot.xml, assets/plate.stl (trimesh) and"
        " README.md in the MuJoCo Menagerie layout, then compile it with MuJoCo.",
    )
    p.add_argument(
        "--out", metavar="DIR", help="output folder (default: the package's models/butterfly_robot)"
    )
    p.add_argument("--torque-limit", type=float, help="motor torque limit [N m] (ctrlrange)")
    p.set_defaults(func=_cmd_mjcf)

    p = sub.add_parser(
        "validate-mujoco",
        parents=[common],
        help="fidelity of the MuJoCo model against the analytic model",
        description="Static load, free rolling (energy, phi, slip, normal force), glued-ball"
        " pendulum period, open-loop driven plates, warnings, centring and step rate.",
    )
    p.add_argument("--json", metavar="PATH", help="write the summary (with details) as JSON")
    p.add_argument("--plot", metavar="DIR", help="write the rolling comparison figure")
    p.set_defaults(func=_cmd_validate_mujoco)

    p = sub.add_parser(
        "episode",
        parents=[common],
        help="a closed-loop MuJoCo episode (the package's main job)",
        description="Run the MuJoCo model headless under the transverse-LQR controller, acting"
        " only through the plate motor, from the orbit or from rest; log, summarise and"
        " optionally render an mp4." + MUJOCO_Q_HELP,
    )
    p.add_argument("--start", choices=["orbit", "rest"], default="orbit")
    p.add_argument("--duration", type=float, default=20.0, help="simulated time [s] (default 20)")
    p.add_argument("--video", metavar="PATH", help="render an mp4 (offscreen, MUJOCO_GL=egl)")
    p.add_argument("--fps", type=float, default=30.0, help="video frame rate (default 30)")
    p.add_argument("--width", type=int, default=640, help="video width [px] (default 640)")
    p.add_argument("--height", type=int, default=480, help="video height [px] (default 480)")
    p.add_argument("--camera", default="vision", help="scene camera (vision, oblique)")
    p.add_argument("--json", metavar="PATH", help="write the summary as JSON")
    p.add_argument("--log", metavar="PATH", help="write the per-step log (.npz plus .json)")
    p.add_argument(
        "--sensor",
        choices=["state", "camera"],
        default="state",
        help="what the controller sees: MuJoCo's state (default), or (experimental) the"
        " encoder plus the simulated camera read with OpenCV (slow: one render per frame)",
    )
    p.add_argument("--camera-rate", type=float, default=60.0, help="camera frames/s (default 60)")
    p.add_argument(
        "--camera-delay",
        type=float,
        default=0.008,
        help="camera latency [s], compensated (default 0.008, the real robot's)",
    )
    p.add_argument("--camera-size", default="640x480", help="camera image WxH (default 640x480)")
    _add_vhc_options(p)
    _add_control_options(p, q_default=MUJOCO_Q)
    _add_episode_options(p)
    p.set_defaults(func=_cmd_episode)

    p = sub.add_parser(
        "crossval",
        parents=[common],
        help="MuJoCo's contact forces against the Lagrange multipliers, in closed loop",
        description="Over several periods on the orbit: MuJoCo's F_n and F_s against the"
        " constrained model's multipliers on the same states and torques (20 ms moving means),"
        " and the analytic and MuJoCo closed loops from the same state over one period."
        + MUJOCO_Q_HELP,
    )
    p.add_argument(
        "--periods",
        type=float,
        default=5.2,
        help="orbit periods to simulate (default 5.2, at least 5)",
    )
    p.add_argument("--allow-short", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--json", metavar="PATH", help="write the summary as JSON")
    p.add_argument("--plot", metavar="DIR", help="write the force comparison figure")
    _add_vhc_options(p)
    _add_control_options(p, q_default=MUJOCO_Q)
    _add_episode_options(p)
    p.set_defaults(func=_cmd_crossval)

    p = sub.add_parser(
        "roa",
        parents=[common],
        help="region of attraction in MuJoCo on the report's grid (Sec. 5.2), batched",
        description="Simulate every initial state of the report's grid (phi0 in 5 values;"
        " POINTS values each of theta0 in [-pi, pi], phi0' and theta0' in [-10, 10]) in MuJoCo"
        " under the controller, in batches (mujoco.batch); a state is attracted when contact is"
        " never lost for 20 ms and |x_perp| stays below TOL over the last second." + MUJOCO_Q_HELP,
    )
    p.add_argument("--points", type=int, default=11, help="grid points per range (default 11)")
    p.add_argument("--duration", type=float, default=10.0, help="simulated time [s] (default 10)")
    p.add_argument(
        "--tol",
        type=float,
        default=0.05,
        help="transverse-norm bound over the last second (default 0.05)",
    )
    p.add_argument("--json", metavar="PATH", help="write the summary as JSON")
    p.add_argument("--log", metavar="PATH", help="write the per-state outcome (.npz)")
    p.add_argument("--plot", metavar="DIR", help="write the Figure 5.2-style plot")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    _add_vhc_options(p)
    _add_control_options(p, q_default=MUJOCO_Q)
    p.set_defaults(func=_cmd_roa)

    p = sub.add_parser(
        "demo",
        parents=[common],
        help="the package's main job (what `make demo` runs)",
        description="Run the main job and write its outputs to renders/.",
    )
    p.set_defaults(func=_cmd_demo)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the process exit code (2 for bad input)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except BrokenPipeError:  # stdout closed early (e.g. piped into `head`)
        sys.stderr.close()
        return 0
    except UserInputError as exc:
        print(f"butterfly-mj {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
