"""The campaign commands: ``campaign run``, ``campaign report``, ``campaign compare``."""

from __future__ import annotations

import argparse
from pathlib import Path

from butterfly_mj.cli.options import add_outputs, bar, command, deliver
from butterfly_mj.fields import add_option, out_dir

__all__ = ["register"]


def cmd_run(args: argparse.Namespace) -> int:
    """Run a campaign spec into a dataset folder (resumable).

    SPEC is a TOML file or a shipped spec (quick, roa-report, robustness, disturbances, camera):
    a base scenario and axes over start states, plant mismatch, state noise or the camera model,
    torque limit, delay and resolution, and blows to the ball and the plates. The chunks run on
    local processes (--workers) or a Dask scheduler; each finished chunk is a Parquet file in
    --out, and --resume skips those already there."""
    from butterfly_mj.io import Report
    from butterfly_mj.runs.campaign import load_spec
    from butterfly_mj.runs.campaign_run import run_campaign
    from controllers.choice import design_for_spec

    spec = load_spec(args.spec, controller=args.controller)
    controller = design_for_spec(spec)
    out = args.out or Path("renders") / "campaigns" / spec.name
    with bar(args, spec.size, spec.name, unit="ep") as progress:
        counts: dict[str, int] = {}

        def count(columns) -> None:
            for verdict in columns["verdict"].tolist():
                counts[verdict] = counts.get(verdict, 0) + 1
            progress.set_postfix(counts, refresh=False)

        kw = dict(engine=args.engine, workers=args.workers, scheduler=args.scheduler)
        kw.update(model=args.model, resume=args.resume, progress=progress.update, on_chunk=count)
        summary = run_campaign(spec, controller, out, **kw)
    summary.update(out=str(out), verdicts_this_run=dict(sorted(counts.items())))
    return deliver(args, Report(f"campaign run {spec.name}", summary))


def cmd_report(args: argparse.Namespace) -> int:
    """Survival per axis, failure reasons and figures of a finished campaign.

    Per axis column the attracted fraction by value (random columns in equal-count bins), the
    verdict counts; figures: survival curves, a heatmap over the first two grid columns, and
    Fig. 5.2-style slices when the axes set the start state."""
    from butterfly_mj.runs.campaign_report import campaign_report

    return deliver(args, campaign_report(args.dir))


def cmd_compare(args: argparse.Namespace) -> int:
    """Agreement of two campaigns' verdicts, episode by episode."""
    from butterfly_mj.runs.campaign_report import compare_report

    return deliver(args, compare_report(args.dir_a, args.dir_b))


def cmd_versus(args: argparse.Namespace) -> int:
    """Controllers compared on the same episodes (campaign run SPEC --controller NAME).

    Per axis value each controller's survival, median final transverse norm, median torque
    total variation per second (chattering) and median peak torque; the survival winner per
    axis; a figure per axis (--plot)."""
    from butterfly_mj.runs.campaign_report import versus_report

    return deliver(args, versus_report(args.dirs))


def register(sub: argparse._SubParsersAction) -> None:
    from butterfly_mj.runs.campaign import CONTROLLERS

    group = sub.add_parser("campaign", help="sweeps at scale: run, report and compare campaigns")
    campaign = group.add_subparsers(dest="campaign_command", required=True, metavar="SUBCOMMAND")
    p = command(campaign, "run", cmd_run, robot=False)  # the spec names the robot
    p.add_argument("spec", metavar="SPEC", help="a spec file or a shipped spec's name")
    p.add_argument("--out", metavar="DIR", type=out_dir, help="dataset (renders/campaigns/NAME)")
    p.add_argument("--engine", choices=("local", "dask"), default="local", help="where chunks run")
    p.add_argument("--scheduler", metavar="ADDRESS", help="dask scheduler (default: a local one)")
    p.add_argument("--model", choices=("mujoco", "analytic"), default="mujoco",
                   help="MuJoCo, or the analytic loop with unilateral contact")  # fmt: skip
    add_option(p, "--workers", None, "local processes (default: the CPUs)", lo=1, hi=512, kind=int)
    p.add_argument("--resume", action="store_true", help="skip the chunks already in --out")
    p.add_argument("--controller", choices=CONTROLLERS, help="run it under this controller"
                   " instead of [base] controller (the dataset's name gets -NAME)")  # fmt: skip
    add_outputs(p, plot=False)
    p = command(campaign, "report", cmd_report, robot=False)
    p.add_argument("dir", metavar="DIR", type=Path, help="a campaign's dataset folder")
    add_outputs(p)
    p = command(campaign, "compare", cmd_compare, robot=False)
    p.add_argument("dir_a", metavar="DIR_A", type=Path, help="a campaign's dataset folder")
    p.add_argument("dir_b", metavar="DIR_B", type=Path, help="another, of the same episodes")
    add_outputs(p, plot=False)
    p = command(campaign, "versus", cmd_versus, robot=False)
    help = "datasets of one spec under other controllers"
    p.add_argument("dirs", metavar="DIR", type=Path, nargs="+", help=help)
    add_outputs(p)
