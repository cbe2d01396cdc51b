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
