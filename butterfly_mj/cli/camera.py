"""The camera commands: ``camera calibrate`` and ``camera budget``."""

from __future__ import annotations

import argparse

from butterfly_mj.cli.engine import _engine_options, _setup
from butterfly_mj.cli.options import add_outputs, bar, command, deliver
from butterfly_mj.fields import add_option, size

__all__ = ["register"]


def cmd_calibrate(args: argparse.Namespace) -> int:
    """Measure the rendered detector's phi errors along the orbit.

    One period on the orbit under full state feedback; every frame of the vision camera at
    --camera-rate and --camera-size, the ball detected, its phi compared with MuJoCo's. The
    JSON's camera_model entry is what --camera-calibration reads."""
    from butterfly_mj.studies.camera import calibrate_report

    params, config, orbit, ctrl = _setup(args)
    duration = args.periods * orbit.period
    with bar(args, duration * config.control_rate, "calibrate") as progress:
        report = calibrate_report(params, orbit, ctrl, rate_hz=args.camera_rate,
                                  size=args.camera_size, duration=duration,
                                  progress=progress.update)  # fmt: skip
    return deliver(args, report)


def cmd_budget(args: argparse.Namespace) -> int:
    """The sensing budget: which camera the closed loop needs.

    Closed-loop MuJoCo episodes from rest through the delay-aware estimator with the camera model:
    rate (15-240 Hz) x noise (0-2 mrad) at 8 ms, latency 0-30 ms compensated and not, and a
    constant bias (transverse norm per mrad); with --rendered, three rendered runs at 640x480
    (30, 60, 120 Hz) beside camera-model runs with the calibrated detector's noise."""
    from butterfly_mj.studies.camera import budget_report
    from controllers.sensitivity import bias_sensitivity

    params, config, orbit, ctrl = _setup(args)
    with bar(args, 1, "budget", unit="run") as progress:
        report = budget_report(params, orbit, ctrl, config, rendered=args.rendered,
                               workers=args.workers, bar=progress)  # fmt: skip
    report.summary["bias_per_mrad_linear"] = bias_sensitivity(orbit, ctrl)["per_mrad"]
    return deliver(args, report)


def register(sub: argparse._SubParsersAction) -> None:
    group = sub.add_parser("camera", help="the camera sensor: calibrate the detector, the budget")
    camera = group.add_subparsers(dest="camera_command", required=True, metavar="SUBCOMMAND")
    p = command(camera, "calibrate", cmd_calibrate)
    add_option(p, "--camera-rate", 60.0, "frames per second [Hz]", lo=1, hi=1000)
    add_option(p, "--camera-size", (640, 480), "image WIDTHxHEIGHT [px]", kind=size)
    add_option(p, "--periods", 1.0, "orbit periods to film", lo=0.1, hi=100)
    _engine_options(p, "control_rate", "seed")
    add_outputs(p, plot=False)
    p = command(camera, "budget", cmd_budget)
    p.add_argument("--rendered", action="store_true", help="check against three rendered runs")
    add_option(p, "--workers", 2, "parallel processes", lo=1, hi=64, kind=int)
    _engine_options(p, "duration", "control_rate", "seed", duration=30.0)
    add_outputs(p)
