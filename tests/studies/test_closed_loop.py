import json

import numpy as np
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
        "implemented_multipliers_abs",
        "implemented_phase_multiplier_abs",
    ):
        assert key in data
    assert data["prde_residual_max"] <= 1e-8
    # The lifted multipliers of the digital law (v held, the gains at the state predicted half
    # a hold ahead) against an independent lifting: the linearisation frozen at each hold's
    # middle, exact exponentials, the gains read from the controller's own table.
    dominant = _lifted_dominant_multiplier("surov2015")
    assert max(data["sampled_multipliers_abs"]) == pytest.approx(dominant, rel=1e-3)


def _lifted_dominant_multiplier(preset: str, hold: float = 1e-3) -> float:
    from scipy.linalg import expm

    from butterfly_mj.model.params import RobotParams
    from butterfly_mj.planning.presets import orbit_from_preset
    from controllers import stabilize
    from controllers.riccati_reference import periodic_splines
    from controllers.transverse import TransverseModel

    orbit = orbit_from_preset(RobotParams(), preset)
    law = stabilize(orbit).controller  # the command's defaults: Q = I, 1 ms sampled law
    n = round(orbit.period / hold)
    h = orbit.period / n
    A_of, B_of = periodic_splines(*TransverseModel(orbit).linearization_in_time(4000),
                                  orbit.period)  # fmt: skip
    M = np.eye(3)
    for t_i in np.arange(n) * h:
        K_now, K_mid = law.gains_at(orbit.phi_of_time(np.array([t_i, t_i + h / 2])))
        predict = np.eye(3) + 0.5 * h * (A_of(t_i) + np.outer(B_of(t_i), K_now))
        block = np.zeros((4, 4))
        block[:3, :3], block[:3, 3] = A_of(t_i + h / 2), B_of(t_i + h / 2)
        E = expm(block * h)  # [[Phi, Gamma], [0, 1]]: the held input's exact response
        M = (E[:3, :3] + np.outer(E[:3, 3], K_mid @ predict)) @ M
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def test_stabilize_rejects_bad_weights(capsys):
    assert main(["stabilize", "--Q", "1,0,1"]) == 2
    assert "--Q" in capsys.readouterr().err
