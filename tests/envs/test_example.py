"""examples/env_policies.py runs as a user runs it (a short search) and writes what it says."""

import json
import runpy
import sys
from pathlib import Path

import numpy as np

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "env_policies.py"


def test_the_policies_example_writes_its_figure_and_numbers(tmp_path, monkeypatch):
    out = tmp_path / "policies.png"
    argv = ["env_policies.py", "--iterations", "1", "--directions", "2", "--duration", "0.4",
            "--out", str(out)]  # fmt: skip
    monkeypatch.setattr(sys, "argv", argv)
    try:
        runpy.run_path(str(EXAMPLE), run_name="__main__")
    except SystemExit as done:
        assert done.code == 0
    data = json.loads(out.with_suffix(".json").read_text())
    returns = data["returns"]
    assert out.stat().st_size > 0 and len(returns["linear_search"]) == 2
    # the LQR holds the orbit for the whole 0.4 s (400 steps of reward near 1): more than the
    # random actions, which lose the ball, and than the search's zero start
    assert returns["lqr"] > 0.95 * 400
    assert returns["lqr"] > returns["random"] and returns["lqr"] > returns["linear_search"][0]
    assert np.all(np.isfinite(data["linear_weights"]))
