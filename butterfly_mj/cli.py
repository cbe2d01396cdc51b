"""The ``butterfly-mj`` command line.

Every command prints a human-readable summary on stdout, writes machine-readable results with
``--json PATH`` (atomically), and reports bad input on stderr with exit code 2. Parameters come
from Table 2.1, optionally a TOML file (``--params FILE``) and per-field overrides
(``--param name=value``, repeatable).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from butterfly_mj import __version__
from butterfly_mj.errors import UserInputError
from butterfly_mj.io import save_figure, write_json
from butterfly_mj.params import SETTABLE_NAMES, RobotParams, load_params, parse_param_overrides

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
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        print(f"  {key:<{width}}  {text}")


def _emit(args: argparse.Namespace, title: str, summary: dict[str, Any]) -> None:
    _print_summary(title, summary)
    if getattr(args, "json", None):
        write_json(args.json, summary)
        print(f"  wrote {args.json}")


# --------------------------------------------------------------------------- verify
def _cmd_verify(args: argparse.Namespace) -> int:
    from butterfly_mj import verify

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


# --------------------------------------------------------------------------- demo
def _cmd_demo(args: argparse.Namespace) -> int:
    print(
        "demo: the MuJoCo closed-loop episode is not built yet; running the best main job"
        " available: the report's Sec. 2.5 model verification."
    )
    for scenario in ("fixed-ball", "fixed-plates"):
        ns = argparse.Namespace(
            scenario=scenario,
            params=args.params,
            param=args.param,
            duration=10.0,
            json=str(RENDERS / f"verify_{scenario}.json"),
            plot=str(RENDERS / f"verify_{scenario}.png"),
        )
        _cmd_verify(ns)
    return 0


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
    except UserInputError as exc:
        print(f"butterfly-mj {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
