"""Shared options of the ``butterfly-mj`` commands: robot, cache, progress, outputs (``--json
FILE``, ``--plot DIR``, ``--log STEM``; paths checked before any work), the orbit's."""

from __future__ import annotations

import argparse
from collections.abc import Callable

from butterfly_mj.fields import add_options, from_args, log_stem, out_dir, out_file
from butterfly_mj.io import Outputs, Report

__all__ = ["command", "bar", "add_outputs", "add_vhc", "add_timestep", "timestep_for",
           "orbit_spec", "params_from", "deliver"]  # fmt: skip


def command(
    sub: argparse._SubParsersAction, name: str, func: Callable, *, robot: bool = True
) -> argparse.ArgumentParser:
    """A subcommand documented by ``func``'s docstring (first line: summary), with the cache
    options and (``robot``) the robot options."""
    from butterfly_mj.model.params import known_names
    from butterfly_mj.model.robots import ROBOTS

    summary, _, description = (func.__doc__ or "").partition("\n")
    p = sub.add_parser(name, help=summary.rstrip("."), description=" ".join(description.split()))
    if robot:
        g = p.add_argument_group("robot parameters")
        robots = "robot preset: report (Table 2.1, default) or ntnu (the NTNU lab robot)"
        g.add_argument("--robot", choices=sorted(ROBOTS), default="report", help=robots)
        g.add_argument("--params", metavar="FILE", help="TOML file of parameters on the preset")
        g.add_argument("--param", metavar="NAME=VALUE", action="append", default=[],
                       help=f"override one parameter (repeatable): {known_names()}")  # fmt: skip
    g = p.add_argument_group("set-up cache (geometry tables, orbits, gains, model folders)")
    g.add_argument("--cache", metavar="DIR", help="cache folder (default: the user cache folder)")
    g.add_argument("--no-cache", action="store_true", help="compute everything afresh")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.set_defaults(func=func)
    return p


def bar(args: argparse.Namespace, total: float | None, desc: str, unit: str = "step", **kw):
    """The progress bar on stderr (off with --no-progress and off a terminal; ``kw``: tqdm's)."""
    from tqdm import tqdm

    off = True if args.no_progress else None  # None: tqdm's own test for a terminal
    return tqdm(total=total and int(total), desc=desc, unit=unit, unit_scale=1, disable=off, **kw)


def params_from(args: argparse.Namespace):
    """--robot, then --params FILE, then each --param (errors name the flag)."""
    from butterfly_mj.model.params import params_from_options
    from butterfly_mj.model.robots import robot_params

    return params_from_options(robot_params(args.robot), args.params, args.param)


def add_outputs(p: argparse.ArgumentParser, *, plot: bool = True, log: str | None = None) -> None:
    """--json FILE, --plot DIR and, with ``log`` (its help), --log STEM."""
    g = p.add_argument_group("outputs (checked before any work; all written at the end)")
    g.add_argument("--json", metavar="FILE", type=out_file(".json"), help="write the summary")
    if plot:
        g.add_argument("--plot", metavar="DIR", type=out_dir, help="write figures into DIR")
    if log:
        g.add_argument("--log", metavar="STEM", type=log_stem, help=log)


def add_vhc(p: argparse.ArgumentParser) -> None:
    from butterfly_mj.planning.presets import OrbitSpec

    add_options(p.add_argument_group("orbit"), OrbitSpec)


def add_timestep(p: argparse.ArgumentParser) -> None:
    """--timestep auto|SECONDS: MuJoCo's physics step (butterfly_mj.runs.timestep)."""
    from butterfly_mj.fields import timestep

    p.add_argument("--timestep", type=timestep, default="auto", metavar="auto|SECONDS",
                   help="MuJoCo's time step [s]; auto (default): the largest of 1, 0.5, 0.25,"
                   " 0.125 ms the orbit allows (model README, 'Time step')")  # fmt: skip


def timestep_for(args: argparse.Namespace, orbit) -> float:
    from butterfly_mj.runs.timestep import resolve

    return resolve(args.timestep, orbit)


def orbit_spec(args: argparse.Namespace):
    from butterfly_mj.planning.presets import OrbitSpec

    return from_args(OrbitSpec, args)


def deliver(
    args: argparse.Namespace, report: Report, *, out: Outputs | None = None, quiet: bool = False
) -> int:
    """Print a study's report and publish its --json, --plot and --log outputs (in ``out`` when
    the caller already staged files there); the report's exit code."""
    json, plot, log = (getattr(args, name, None) for name in ("json", "plot", "log"))
    report.publish(json_path=json, plot_dir=plot, log_stem=log, out=out, quiet=quiet)
    return report.exit_code
