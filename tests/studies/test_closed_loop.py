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
    ):
        assert key in data
    assert data["prde_residual_max"] <= 1e-8
    # The reported multipliers are those of the digital loop: an independent lifting (the
    # linearisation frozen at each hold's middle, exact exponentials, the gains of the API's
    # same synthesis held over each hold) finds the same dominant one.
    dominant = _lifted_dominant_multiplier("surov2015")
    assert max(data["floquet_multipliers_abs"]) == pytest.approx(dominant, rel=1e-4)  # 2e-6


def _lifted_dominant_multiplier(preset: str) -> float:
    from scipy.linalg import expm

    from butterfly_mj.model.params import RobotParams
    from butterfly_mj.planning.presets import orbit_from_preset
    from controllers import stabilize
    from controllers.riccati_reference import periodic_splines
    from controllers.transverse import TransverseModel

    orbit = orbit_from_preset(RobotParams(), preset)
    gains = stabilize(orbit)  # the command's defaults: Q = I, 1 ms sampled-data gains
    h = orbit.period / len(gains.t)
    A_of, B_of = periodic_splines(*TransverseModel(orbit).linearization_in_time(4000),
                                  orbit.period)  # fmt: skip
    M = np.eye(3)
    for t_i, K_i in zip(gains.t, gains.K, strict=True):
        mid = t_i + h / 2
        block = np.zeros((4, 4))
        block[:3, :3], block[:3, 3] = A_of(mid), B_of(mid)
        E = expm(block * h)  # [[Phi, Gamma], [0, 1]]: the held input's exact response
        M = (E[:3, :3] + np.outer(E[:3, 3], K_i)) @ M
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def test_stabilize_rejects_bad_weights(capsys):
    assert main(["stabilize", "--Q", "1,0,1"]) == 2
    assert "--Q" in capsys.readouterr().err
