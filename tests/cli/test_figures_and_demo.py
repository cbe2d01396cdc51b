"""Every --plot draws its figures, and the demo runs (the commands as a user types them)."""

import json

import pytest

from butterfly_mj.cli import main


def _figures(folder):
    return sorted(p.name for p in folder.iterdir() if p.stat().st_size > 10_000)


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (
            ["plan", "--vhc", "surov2015"],
            ["alpha_scan.png", "feasibility.png", "phase_portrait.png"],
        ),
        (["stabilize", "--vhc", "surov2015"], ["gains_reference.png"]),
        (["simulate", "--start", "rest", "--duration", "2"], ["simulate_rest.png"]),
        (["roa", "--points", "1", "--duration", "2", "--no-progress"], ["roa.png"]),
    ],
    ids=["plan", "stabilize", "simulate", "roa"],
)
def test_plot_draws_the_figures(tmp_path, argv, expected):
    assert main([*argv, "--plot", str(tmp_path / "figs")]) == 0
    assert _figures(tmp_path / "figs") == expected


@pytest.mark.slow
def test_plot_of_crossval(tmp_path):
    """(validate-mujoco's figure is checked with its bars, tests/studies/test_validate_mujoco.)"""
    assert main(["crossval", "--no-progress", "--plot", str(tmp_path)]) == 0
    assert _figures(tmp_path) == ["crossval_forces.png"]


@pytest.mark.slow
def test_demo_writes_its_video_summary_and_log(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "renders").mkdir()
    assert main(["demo"]) == 0
    summary = json.loads((tmp_path / "renders" / "demo.json").read_text())
    assert summary["terminated_reason"] is None and summary["video_frames"] == 600
    assert summary["transverse_norm_last_period"] <= 0.01
    names = sorted(p.name for p in (tmp_path / "renders").iterdir())
    assert names == ["demo.json", "demo.mp4", "demo_log.meta.json", "demo_log.npz"]
