import json

import pytest

from butterfly_mj.cli import main


@pytest.mark.slow
def test_validate_mujoco_meets_the_fidelity_bars(tmp_path, monkeypatch, readme_command):
    """The issue's bars (uniform polygons lose ~4.7 %/s and fail them), and its figure; run as
    the README writes it."""
    monkeypatch.chdir(tmp_path)
    out, plots = tmp_path / "renders" / "vm.json", tmp_path / "plots"
    out.parent.mkdir()
    plots.mkdir()
    argv = readme_command("validate-mujoco")
    assert argv[argv.index("--json") + 1] == "renders/vm.json"
    assert main([*argv, "--plot", str(plots)]) == 0
    assert [p.name for p in plots.iterdir()] == ["validate_rolling.png"]
    assert (plots / "validate_rolling.png").stat().st_size > 10_000
    _assert_the_bars(json.loads(out.read_text()))


@pytest.mark.slow
def test_the_ntnu_robot_meets_the_same_bars(tmp_path):
    """The real robot's preset (5-term rim, 27 mm gap) on its own VHC for the fast regime."""
    out = tmp_path / "v.json"
    assert main(["validate-mujoco", "--robot", "ntnu", "--json", str(out)]) == 0
    v = json.loads(out.read_text())
    assert v["params"]["R_b"] == 0.0166
    _assert_the_bars(v)


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["report", "ntnu"])
@pytest.mark.parametrize("fraction", [2, 4])
def test_the_bars_hold_at_half_and_a_quarter_of_the_auto_step(tmp_path, robot, fraction):
    """The contact settings follow the step (solref 2 dt): refining the auto step keeps every
    bar (a fixed time constant brought contact drops back at a quarter of the step)."""
    from butterfly_mj.api import plan
    from butterfly_mj.model.robots import ROBOT_ORBITS, robot_params
    from butterfly_mj.runs.timestep import auto_timestep

    auto = auto_timestep(plan(robot_params(robot), ROBOT_ORBITS[robot][1]))
    out = tmp_path / "v.json"
    argv = ["validate-mujoco", "--robot", robot, "--timestep", str(auto / fraction)]
    assert main([*argv, "--json", str(out)]) == 0
    v = json.loads(out.read_text())
    assert v["timestep_s"] == pytest.approx(auto / fraction)
    _assert_the_bars(v)


def _assert_the_bars(v):
    """Every bar of :mod:`butterfly_mj.studies.validate_bars` (3x the largest value measured),
    the command's own verdict on them, and the counts that must be exact."""
    from butterfly_mj.studies.validate_bars import BARS, bar_values

    values = bar_values(v)
    assert set(values) == set(BARS)  # every bar is checked
    over = {name: (values[name], BARS[name]) for name in BARS if values[name] > BARS[name]}
    assert not over, over
    assert v["bars_ok"] and all(b["ok"] for b in v["bars"].values())
    assert v["warnings"] == 0
    assert v["details"]["rolling"]["contacts_min"] == 2
    # Every check counts its drops (the engine contact, issue "rim contact inside MuJoCo").
    assert v["contact_drops_fast"] == 0
    assert v["contact_drops_locked"] == 0 and v["contact_drops_driven"] == 0
