"""The ``butterfly-mj`` command line: a thin layer from arguments to library calls.

Outputs are published at the end (a failed or interrupted run leaves none). Exit codes: 2 for bad
input (one line naming the flag), 1 for no answer (no stabilising gain), 130/143 SIGINT/SIGTERM.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from collections.abc import Sequence

from butterfly_mj import __version__, fields
from butterfly_mj.errors import NoSolution, UserInputError

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``butterfly-mj`` (all subcommands)."""
    from butterfly_mj.cli import analytic, camera, campaign, engine

    parser = fields.Parser(  # errors in one line; the subcommands' parsers too
        prog="butterfly-mj",
        description="Model, plan, stabilise and simulate the Butterfly Robot; validate in MuJoCo.",
        epilog="Run `butterfly-mj COMMAND --help` for a command's options.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    analytic.register(sub)
    engine.register(sub)
    camera.register(sub)
    campaign.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the process exit code (2 for bad input)."""
    os.environ.setdefault("MPLBACKEND", "Agg")  # headless figures, chosen before matplotlib loads
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or bad input (2, message printed)
        return int(exc.code or 0)
    from butterfly_mj import cache
    from butterfly_mj.io import exit_if_threads_linger, interrupt_on_signals, received_signal

    name = f"butterfly-mj {args.command}"
    try:
        with interrupt_on_signals():
            cache.configure(args.cache, enabled=not args.no_cache)
            return args.func(args)
    except UserInputError as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        return 2
    except NoSolution as exc:  # the computation ran and found no answer (e.g. no stable gain)
        print(f"{name}: no solution: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        signum = received_signal() or signal.SIGINT
        print(f"{name}: {'terminated' if signum == signal.SIGTERM else 'interrupted'}",
              file=sys.stderr)  # fmt: skip
        if argv is None:  # the process's own command: it does not wait on lingering threads
            exit_if_threads_linger(128 + signum)
        return 128 + signum
    except BrokenPipeError:  # stdout closed early (e.g. piped into `head`)
        sys.stderr.close()
        return 0
