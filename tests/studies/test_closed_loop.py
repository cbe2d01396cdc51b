import json

import pytest

from butterfly_mj.cli import main


@pytest.mark.parametrize("start", ["orbit", "rest"])
def test_analytic_closed_loop(tmp_path, start):
    """Report ch. 5: on the orbit the transverse coordinates stay small with F_n > 0; from rest
    (q = 0) the controlled robot converges to the orbit."""
    out = tmp_path / "sim.json"
    duration = "4" if start == "orbit" else "10"  # from rest it takes about 6 s to converge
    argv = ["simulate", "--model", "analytic", "--start", start, "--duration", duration]
    assert main([*argv, "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["converged"] and not data["lost_contact"] and data["Fn_min_N"] > 0
    if start == "orbit":
        assert data["transverse_norm_max"] <= 1e-3
    else:
        assert data["transverse_norm_max"] > 0.1  # it really started away from the orbit
        assert data["transverse_norm_final"] <= 1e-3


def test_stabilize_cli_json(tmp_path):
    out = tmp_path / "stab.json"
    assert main(["stabilize", "--vhc", "surov2015", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    for key in (
        "solver",
        "solve_time_s",
        "prde_residual_max",
        "floquet_multipliers_abs",
        "floquet_exponents",
        "gramian_eigenvalues",
        "gain_min",
        "gain_max",
    ):
        assert key in data
    assert data["prde_residual_max"] <= 1e-8
    assert max(data["floquet_multipliers_abs"]) < 1


def test_stabilize_rejects_bad_weights(capsys):
    assert main(["stabilize", "--Q", "1,0,1"]) == 2
    assert "--Q" in capsys.readouterr().err
