import json

import pytest

from butterfly_mj.cli import main


def test_fixed_ball_period_matches_elliptic_integral(tmp_path, capsys):
    out = tmp_path / "fb.json"
    assert main(["verify", "fixed-ball", "--json", str(out), "--plot", str(tmp_path)]) == 0
    data = json.loads(out.read_text())
    assert data["pendulum_period_s"] == pytest.approx(
        data["pendulum_period_closed_form_s"], rel=1e-5
    )
    assert data["energy_drift_rel"] <= 1e-8
    assert data["constraint_residual_max"] <= 1e-9
    # The ball is glued on the outside and hangs below: the plates pull it (F_n <= 0).
    assert data["Fn_max_N"] <= 1e-12
    assert (tmp_path / "fixed-ball.png").stat().st_size > 10_000


def test_fixed_plates_rest_and_rolling(tmp_path):
    out = tmp_path / "fp.json"
    assert main(["verify", "fixed-plates", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["Fn_at_rest_top_over_mg"] == pytest.approx(1.0, abs=1e-9)
    assert data["energy_drift_rel"] <= 1e-8
    assert data["Fn_min_N"] < 0 < data["Fn_max_N"]  # lifts off on the lower half, presses on top


def test_verify_rejects_bad_duration(capsys):
    assert main(["verify", "fixed-ball", "--duration", "-1"]) == 2
    assert "--duration" in capsys.readouterr().err


@pytest.mark.parametrize("robot", ["report", "ntnu"])
def test_fixed_plates_small_rocking_has_the_linearised_period(robot, tmp_path):
    """The lab robot's fixed-plate experiment: from phi0 = 0.002 at rest on the top waist the ball
    rocks with period 2 pi sqrt(M22 / (dG2/dphi)) at phi = 0 (the linearised ball equation,
    computed here from the mass matrix and gravity alone), pressing on the rims throughout. (The
    waist is strongly anharmonic: from 0.02 rad the period is already 0.7 % shorter.)"""
    import numpy as np

    from butterfly_mj.model.dynamics import GeneralizedModel
    from butterfly_mj.model.robots import robot_params

    model, h = GeneralizedModel(robot_params(robot)), 1e-6
    stiffness = (model.gravity(0.0, h)[..., 1] - model.gravity(0.0, -h)[..., 1]) / (2 * h)
    period = 2 * np.pi * np.sqrt(float(model.mass_matrix(0.0)[..., 1, 1]) / float(stiffness))
    out = tmp_path / "fp.json"
    argv = ["verify", "fixed-plates", "--robot", robot, "--phi0", "0.002", "--json", str(out)]
    assert main(argv) == 0
    data = json.loads(out.read_text())
    assert data["oscillation_period_s"] == pytest.approx(period, rel=2e-3)
    assert data["Fn_positive"] and data["phi0"] == 0.002


def test_from_the_side_tip_the_ball_leaves_the_rims(tmp_path):
    """The report's own start (phi0 = pi/2): F_n changes sign (the bilateral model holds the ball
    on; a real ball would lift off)."""
    out = tmp_path / "fp.json"
    assert main(["verify", "fixed-plates", "--duration", "3", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["Fn_min_N"] < 0 < data["Fn_max_N"] and not data["Fn_positive"]
