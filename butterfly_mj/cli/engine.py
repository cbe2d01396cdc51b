"""Commands of the MuJoCo engine: mjcf, validate-mujoco, episode, balance, crossval, roa, view,
demo; the robot's logs: replay, fit."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from butterfly_mj.cli import options
from butterfly_mj.cli.analytic import add_control, synthesize_from
from butterfly_mj.cli.options import add_outputs, add_vhc, bar, command, deliver, params_from
from butterfly_mj.fields import add_option, add_options, from_args, out_dir, out_file, size
from butterfly_mj.io import Outputs, Report
from butterfly_mj.planning.presets import EPISODE_Q_DIAG

__all__ = ["register", "add_sensing", "sensing_from"]
_to_stderr = lambda text: print(text, file=sys.stderr)  # noqa: E731 (sys.stderr at call time)
MUJOCO_Q = ",".join(f"{q:g}" for q in EPISODE_Q_DIAG)  # controllers.EPISODE_Q


def cmd_mjcf(args: argparse.Namespace) -> int:
    """Regenerate the MuJoCo model folder from the parameters.

    Write scene.xml, butterfly_robot.xml, assets/plate.stl (trimesh) and README.md in the MuJoCo
    Menagerie layout, then compile it. An existing folder is replaced only if it is a model
    folder written by butterfly-mj, or with --force."""
    from butterfly_mj.mujoco import mjcf
    from butterfly_mj.mujoco.files import SOURCE_MODEL_DIR, compile_scene

    params = params_from(args)
    folder = args.out or SOURCE_MODEL_DIR
    mjcf.write_model(params, folder, force=args.force, torque_limit=args.torque_limit)
    m = compile_scene(folder / "scene.xml", params)  # MuJoCo must accept what was written
    summary = {"folder": str(folder), "bodies": m.nbody, "geoms": m.ngeom, "dofs": m.nv}
    return deliver(args, Report("mjcf", {**summary, "params": params.to_dict()}))


def cmd_validate(args: argparse.Namespace) -> int:
    """Fidelity of the MuJoCo model against the analytic model.

    Static load, free rolling (energy, phi, slip, normal force), glued-ball pendulum period,
    open-loop driven plates, warnings, centring and step rate; and the fast regime: the closed loop
    on surov2015 (--robot ntnu: its own VHC) for 60 s from the orbit and from rest, the plates
    driven along its theta(t), locked plates from phi0 = 0.55."""
    from butterfly_mj.model.robots import ROBOT_ORBITS
    from butterfly_mj.planning.presets import OrbitSpec
    from butterfly_mj.studies.validate_mujoco import scenario_count, validate_report
    from controllers import EPISODE_Q, stabilize

    params = params_from(args)
    slow_name, fast_name = ROBOT_ORBITS[args.robot]
    fast_spec = from_args(OrbitSpec, args, vhc=args.vhc or fast_name)
    orbit = fast_spec.plan(params)  # the closed-loop and driven orbit, and the auto step's
    fast = None if args.no_fast else (orbit, stabilize(orbit, Q=EPISODE_Q).controller)
    with bar(args, scenario_count(fast is not None), "validate", unit="scenario") as progress:
        report = validate_report(params, OrbitSpec(slow_name).plan(params), fast=fast,
                                 timestep=options.timestep_for(args, orbit),
                                 progress=progress.update)  # fmt: skip
    report.summary["fast_orbit"] = fast_spec.vhc
    return deliver(args, report)


def add_episode(p: argparse.ArgumentParser, *names: str, **defaults) -> None:
    from butterfly_mj.mujoco.episode import EpisodeConfig

    g = p.add_argument_group("episode")
    fields = names or ("duration", "control_rate", "slip_threshold", "log_every", "seed")
    add_options(g, EpisodeConfig, fields, **defaults)


def _setup(args: argparse.Namespace):
    """(params, episode config, orbit, controller) of an engine command."""
    from butterfly_mj.mujoco.episode import EpisodeConfig

    params = params_from(args)
    config = from_args(EpisodeConfig, args)
    orbit, result = synthesize_from(args, params)
    return params, config, orbit, result.controller


def cmd_episode(args: argparse.Namespace) -> int:
    """A closed-loop MuJoCo episode (the package's main job).

    Run the MuJoCo model headless under the transverse-LQR controller (Q = 1,1,10 here), acting
    only through the plate motor, from the orbit or from rest; log, summarise, optionally render
    an mp4. The transverse norm left on the orbit comes from the torque held over each control
    period and MuJoCo's 0.25 ms Euler step (about 0.0016 on designed, 0.005 on surov2015)."""
    from butterfly_mj.runs.episode import episode_report

    sensing_from(args)  # validated before the gains are designed
    params, config, orbit, ctrl = _setup(args)
    if args.task == "swingup":
        from controllers.swingup import swing_up

        ctrl = swing_up(ctrl)
    with Outputs() as out:
        with bar(args, config.duration * config.control_rate, "episode") as progress:
            report = episode_report(
                params, orbit, ctrl, config, start=args.start, task=args.task,
                progress=progress.update,
                metadata={"gains_source": ctrl.source}, timestep=options.timestep_for(args, orbit),
                **sensing_from(args, out),
            )  # fmt: skip
        report.summary.update({"video": str(args.video)} if args.video else {})
        return deliver(args, report, out=out)


def cmd_balance(args: argparse.Namespace) -> int:
    """Balance the ball at an unstable equilibrium (the rim level, the motor holding gravity).

    Linearisation against MuJoCo's (mjd_transitionFD), sampled-data LQR, region of attraction
    (a sampled Lyapunov estimate), an episode; balanced: within --tol at the end, no drop."""
    from butterfly_mj.mujoco.episode import EpisodeConfig
    from butterfly_mj.runs.balance import BalanceSettings, balance_report
    from controllers.balance import design_balance

    settings, config = from_args(BalanceSettings, args), from_args(EpisodeConfig, args)
    sensing_from(args)  # validated before the design
    law = design_balance(params_from(args), settings.equilibrium, control_rate=config.control_rate,
                         torque_limit=config.torque_limit)  # fmt: skip
    with Outputs() as out, bar(args, config.duration * config.control_rate, "balance") as done:
        run = dict(progress=done.update, timestep=options.timestep_for(args, None))
        report = balance_report(law, config, settings, **run, **sensing_from(args, out))
        return deliver(args, report, out=out)


def sensing_from(args: argparse.Namespace, out: Outputs | None = None) -> dict:
    """The sensor, camera model and video of an episode's options (``out``: reserve the video's
    path in it)."""
    from butterfly_mj.runs.episode import SensorSettings, VideoSettings
    from butterfly_mj.sensing.camera_model import CameraModel, with_calibration

    sensor = from_args(SensorSettings, args, camera_size=args.camera_size)
    path = out.reserve(args.video) if args.video and out is not None else None
    video = from_args(VideoSettings, args, path=path)
    camera = from_args(CameraModel, args, seed=args.seed)
    return {"sensor": sensor, "camera": with_calibration(camera, sensor.camera_calibration),
            "video": video if args.video else None}  # fmt: skip


def add_sensing(p: argparse.ArgumentParser) -> None:
    """An episode's video and sensor options (episode, balance)."""
    from butterfly_mj.runs.episode import SensorSettings, VideoSettings
    from butterfly_mj.sensing.camera_model import CameraModel

    g = p.add_argument_group("video")
    g.add_argument("--video", metavar="FILE", type=out_file(".mp4"), help="render an mp4")
    add_options(g, VideoSettings, ["fps", "width", "height", "camera", "antialias"])
    g = p.add_argument_group("sensor")
    add_options(g, SensorSettings, ["sensor", "camera_calibration", "estimator_accel_psd"])
    fields = ["rate_hz", "delay_s", "jitter_s", "noise_rad", "bias_rad", "dropout", "uncompensated"]
    add_options(g, CameraModel, fields)
    add_option(g, "--camera-size", (640, 480), "camera image WIDTHxHEIGHT [px]", kind=size)


def cmd_crossval(args: argparse.Namespace) -> int:
    """MuJoCo's contact forces against the Lagrange model, in closed loop.

    Over several periods on the orbit: MuJoCo's F_n and F_s against the model's multipliers on
    the same states and torques (20 ms means); the two closed loops from one state, one period."""
    from butterfly_mj.mujoco.runtime import ButterflyMujoco
    from butterfly_mj.studies.crossval import crossval_report

    params, config, orbit, ctrl = _setup(args)
    sim = ButterflyMujoco.from_params(params, timestep=options.timestep_for(args, orbit))
    with bar(args, args.periods * orbit.period * config.control_rate, "crossval") as progress:
        report = crossval_report(sim, ctrl, orbit, periods=args.periods, config=config,
                                 progress=progress.update)  # fmt: skip
    return deliver(args, report)


def cmd_roa(args: argparse.Namespace) -> int:
    """Region of attraction in MuJoCo on the report's grid (Sec. 5.2), batched.

    Simulate every initial state of the report's grid (phi0 in 5 values; POINTS values each of
    theta0 in [-pi, pi], phi0' and theta0' in [-10, 10]) in MuJoCo; a state is attracted when the
    episode rule never ends it and |x_perp| stays below TOL over the last second."""
    from butterfly_mj.mujoco.files import load_model
    from butterfly_mj.studies.roa import roa_report

    params, config, orbit, ctrl = _setup(args)
    model = load_model(params, timestep=options.timestep_for(args, orbit))
    steps = 5 * args.points**3 * config.duration / model.opt.timestep
    with bar(args, steps, "roa", unit="ep-step") as progress:
        report = roa_report(params, model, ctrl, orbit, points=args.points, config=config,
                            progress=progress.update, workers=args.workers)  # fmt: skip
    return deliver(args, report)


def cmd_demo(args: argparse.Namespace) -> int:
    """The package's main job (what `make demo` runs).

    A 20 s closed-loop episode on the designed orbit with video: OUT/demo.mp4, OUT/demo.json
    and OUT/demo_log.npz with its .meta.json (OUT: --out, default renders)."""
    from butterfly_mj.cli import build_parser

    print("demo: a 20 s closed-loop MuJoCo episode on the designed orbit with an offscreen video")
    out, made = args.out, not args.out.exists()
    out.mkdir(parents=True, exist_ok=True)  # the episode's --video needs the folder
    argv = ["episode", "--duration", "20", "--robot", args.robot, "--video", out / "demo.mp4",
            "--json", args.json or out / "demo.json", "--log", out / "demo_log"]  # fmt: skip
    argv += ["--params", args.params] * bool(args.params) + ["--param=" + p for p in args.param]
    argv += ["--timestep", args.timestep] + ["--no-progress"] * args.no_progress
    try:
        return cmd_episode(build_parser().parse_args(map(str, argv)))
    finally:
        if made and not any(out.iterdir()):
            out.rmdir()  # a failed demo leaves no trace


def cmd_view(args: argparse.Namespace) -> int:
    """The closed loop in MuJoCo's interactive viewer, in real time.

    Open the passive viewer (mujoco.viewer.launch_passive) on the robot under the chosen
    controller (--controller none: no torque), from the orbit or from rest; the planned orbit is
    drawn as the ball's path. Space pauses, backspace resets; close the window to end (or
    --duration). Needs a display: without one it says so and exits 2."""
    from butterfly_mj.studies.view import view_report

    params = params_from(args)
    orbit, result = synthesize_from(args, params)  # --controller none: the orbit's coordinates
    dt = options.timestep_for(args, orbit)
    report = view_report(params, orbit, result.controller, start=args.start, name=args.controller,
                         duration=args.duration, control_rate=args.control_rate,
                         timestep=dt)  # fmt: skip
    return deliver(args, report)


def cmd_replay(args: argparse.Namespace) -> int:
    """Predict the ball from logs' measured plate motion, window by window (the literature's).

    From each window's camera (phi, phi'), predict phi over --horizon under the measured theta(t)
    (analytic ball equation, or MuJoCo's hinge driven along it); error against the camera."""
    from butterfly_mj.studies.replay import ReplaySettings, replay_report, window_count

    kw, logs = dict(horizon=args.horizon, **vars(from_args(ReplaySettings, args))), _logs(args)
    with bar(args, window_count(logs, args.horizon, args.stride), "replay", "window") as done:
        report = replay_report(params_from(args), logs, progress=done.update, **kw)
    return deliver(args, report)


def cmd_fit(args: argparse.Namespace) -> int:
    """Identify robot parameters from logs: least squares over replay windows.

    Fit --free (--param's names, or damping, rolling, rim) to the analytic replay's phi errors on
    each log but its last --holdout; --log STEM writes the fitted parameters to STEM.toml."""
    from butterfly_mj.studies.fit import FitSettings, fit_report

    kw = dict(horizon=args.horizon, **from_args(FitSettings, args).options())
    with bar(args, 60, "fit", unit="eval") as progress:  # least_squares' evaluation budget
        report = fit_report(params_from(args), _logs(args), progress=progress.update, **kw)
    return deliver(args, report)


def _logs(args: argparse.Namespace) -> list:
    from butterfly_mj.sensing.robot_log import LogReading, read_many

    return read_many(args.logs, from_args(LogReading, args), say=_to_stderr)


def _engine_options(p: argparse.ArgumentParser, *episode: str, **defaults) -> None:
    add_vhc(p)
    add_control(p, q_default=MUJOCO_Q, rate=False)
    add_episode(p, *episode, **defaults)
    options.add_timestep(p)


def register(sub: argparse._SubParsersAction) -> None:
    from butterfly_mj.mujoco.episode import EpisodeConfig
    from butterfly_mj.planning.presets import OrbitSpec
    from butterfly_mj.runs.balance import BALANCE_TOL, BalanceSettings
    from butterfly_mj.runs.episode import TASKS
    from butterfly_mj.sensing.robot_log import LogReading
    from butterfly_mj.studies.fit import FitSettings
    from butterfly_mj.studies.replay import ReplaySettings

    p = command(sub, "mjcf", cmd_mjcf)
    help = "output folder (default: the source's models/butterfly_robot)"
    p.add_argument("--out", metavar="DIR", type=out_dir, help=help)
    add_option(p, "--torque-limit", None, "motor torque limit [N m]", lo=0, hi=10, open_lo=True)
    p.add_argument("--force", action="store_true", help="replace a folder that is not a model")
    add_outputs(p, plot=False)
    p = command(sub, "validate-mujoco", cmd_validate)
    p.add_argument("--no-fast", action="store_true", help="skip the fast regime (surov2015)")
    add_options(p.add_argument_group("fast-regime orbit (default: surov2015; ntnu's own VHC for"
                                     " --robot ntnu)"), OrbitSpec, vhc=None)  # fmt: skip
    options.add_timestep(p)
    add_outputs(p)
    p = command(sub, "episode", cmd_episode)
    p.add_argument("--task", choices=TASKS, default="orbit", help="orbit: hold it (default);"
                   " swingup: from rest, pump the orbit's integral, then the LQR")  # fmt: skip
    p.add_argument("--start", choices=["orbit", "rest"], help="default orbit; rest for swingup")
    add_sensing(p)
    _engine_options(p)
    add_outputs(p, plot=False, log="write the per-step log: STEM.npz and STEM.meta.json")
    p = command(sub, "balance", cmd_balance)
    add_options(p.add_argument_group("balance"), BalanceSettings)
    add_sensing(p)
    add_episode(p, "duration", "control_rate", "torque_limit", "converge_tol", "judge_window_s",
                "slip_threshold", "seed", duration=30.0, converge_tol=BALANCE_TOL)  # fmt: skip
    options.add_timestep(p)
    add_outputs(p, plot=False, log="write the per-step log: STEM.npz and STEM.meta.json")
    p = command(sub, "crossval", cmd_crossval)
    add_option(p, "--periods", 5.2, "orbit periods to simulate", lo=5, hi=100)
    _engine_options(p, "control_rate", "slip_threshold", "seed")
    add_outputs(p)
    p = command(sub, "roa", cmd_roa)
    add_option(p, "--points", 11, "grid points per range", lo=1, hi=41, kind=int)
    add_option(p, "--workers", None, "processes (default: the CPU count)", lo=1, hi=1024, kind=int)
    episode = ("duration", "converge_tol", "control_rate", "slip_threshold", "seed")
    _engine_options(p, *episode, duration=10.0)
    add_outputs(p, log="write the per-state outcome: STEM.npz")
    p = command(sub, "view", cmd_view)
    p.add_argument("--start", choices=["orbit", "rest"], default="orbit")
    add_option(p, "--duration", None, "stop after this simulated time [s] (default: when the"
               " window is closed)", lo=0, hi=1e6, open_lo=True)  # fmt: skip
    add_vhc(p)
    add_control(p, q_default=MUJOCO_Q, rate=False)
    add_options(p.add_argument_group("episode"), EpisodeConfig, ["control_rate"])
    options.add_timestep(p)
    add_outputs(p, plot=False)
    p = command(sub, "demo", cmd_demo)
    p.add_argument("--out", metavar="DIR", type=out_dir, default=Path("renders"),
                   help="output folder, made if missing (default renders)")  # fmt: skip
    options.add_timestep(p)
    add_outputs(p, plot=False)
    for name, func in (("replay", cmd_replay), ("fit", cmd_fit)):
        p = command(sub, name, func)
        p.add_argument("logs", metavar="LOG", type=Path, nargs="+", help="the log file(s)")
        add_options(p, LogReading)
        add_option(p, "--horizon", 0.5, "prediction horizon [s]", lo=0, hi=10, open_lo=True)
    add_options(p, FitSettings)
    add_outputs(p, log="write the fitted parameters: STEM.toml")
    p = sub.choices["replay"]
    add_options(p, ReplaySettings)
    add_outputs(p)
    windows = out_file(".parquet", ".csv")
    p.add_argument("--windows", dest="log", metavar="FILE", type=windows, help="a row per window")
