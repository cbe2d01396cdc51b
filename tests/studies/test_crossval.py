import json

import pytest

from butterfly_mj.cli import main


@pytest.mark.slow
def test_crossval_meets_the_bars(tmp_path):
    out = tmp_path / "cv.json"
    assert main(["crossval", "--json", str(out), "--plot", str(tmp_path), "--no-progress"]) == 0
    v = json.loads(out.read_text())
    assert v["periods"] >= 5
    assert v["Fn_rel_rms_err"] <= 0.03
    assert v["Fn_min_mujoco_N"] > 0 and v["Fn_min_analytic_N"] > 0
    assert v["Fs_rms_err_N"] <= 0.1 * v["Fs_rms_N"]
    assert v["Fs_rel_rms_err"] <= 0.01  # the forces projected with the state they were solved at
    assert v["phi_err_one_period_rad"] <= 0.02
    assert (tmp_path / "crossval_forces.png").stat().st_size > 10_000
