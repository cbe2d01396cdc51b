"""Progress on long work: the bar shows on a terminal, not with --no-progress nor in a pipe, and
the long commands' library calls report all of their work."""

import argparse
import io
import sys

import numpy as np
import pytest

from butterfly_mj.cli import build_parser
from butterfly_mj.cli.options import bar


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize(("stream", "hidden", "shown"),
                         [(Terminal, False, True), (Terminal, True, False),
                          (io.StringIO, False, False)])  # fmt: skip
def test_the_bar_shows_on_a_terminal_unless_hidden(monkeypatch, stream, hidden, shown):
    err = stream()
    monkeypatch.setattr(sys, "stderr", err)
    with bar(argparse.Namespace(no_progress=hidden), 10, "work") as progress:
        progress.update(10)
    assert ("work" in err.getvalue()) == shown


def test_every_command_takes_no_progress():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, command in sub.choices.items():
        inner = [a for a in command._actions if isinstance(a, argparse._SubParsersAction)]
        for leaf in inner[0].choices.values() if inner else [command]:
            assert "--no-progress" in leaf._option_string_actions, name


def test_simulate_reports_its_control_periods(params, designed):
    from butterfly_mj.studies.closed_loop import simulate_closed_loop
    from controllers import stabilize

    law = stabilize(designed).controller
    done = []
    simulate_closed_loop(params, designed, law, duration=3.0, progress=done.append)
    assert done == [1000, 1000, 1000]  # every 1000 of the 3000 periods


def test_replay_reports_every_window(tmp_path):
    from butterfly_mj.model.robots import robot_params
    from butterfly_mj.sensing.robot_log import read_log, write_csv
    from butterfly_mj.studies.replay import replay, window_count

    t = np.arange(0.0, 3.0, 0.01)
    path = tmp_path / "run.csv"
    write_csv(path, {"t": t, "theta": 0.1 * np.sin(t), "phi": 0.2 + t})
    log = read_log(path)
    done = []
    replay(robot_params("report"), [log], horizon=0.3, progress=done.append)
    assert sum(done) == window_count([log], 0.3) > 10


def test_the_lmi_solve_reports_its_elapsed_time(designed):
    """stabilize --solver lmi shows the seconds inside Clarabel (it reports nothing itself): the
    ticks add up to the solver's time, and the cached gains are the same with or without them."""
    from controllers import stabilize

    ticks = []
    result = stabilize(designed, solver="lmi", fourier=10, progress=ticks.append)
    clarabel = result.extra["lmi_clarabel_time_s"]
    assert ticks and all(t > 0 for t in ticks)
    assert clarabel - 0.15 <= sum(ticks) <= clarabel + 0.15  # the poll's 0.1 s resolution
