"""`butterfly-mj balance`: 30 s at the top waist in MuJoCo from a perturbation inside the
analytic region; the balance campaign against that region; bad input."""

import json

import numpy as np
import pytest

from butterfly_mj.cli import main
from butterfly_mj.errors import UserInputError
from butterfly_mj.runs.campaign import shipped_spec, spec_from_text
from butterfly_mj.runs.campaign_run import run_in_memory


def test_balance_holds_the_waist_for_30_s_from_inside_its_region(tmp_path):
    out = tmp_path / "balance.json"
    code = main(["balance", "--duration", "30", "--torque-limit", "0.1", "--perturb-phi", "0.05",
                 "--perturb-theta", "0.02", "--json", str(out), "--no-progress"])  # fmt: skip
    s = json.loads(out.read_text())
    assert code == 0
    assert s["perturbation"]["lyapunov_over_level"] < 1.0  # inside the analytic estimate
    assert s["verdict"] == "balanced" and s["contact_drops"] == 0
    assert s["duration_s"] == pytest.approx(30.0)
    assert s["final_deviation_rad"] < 0.005 <= s["max_deviation_rad"]
    assert s["torque_peak_Nm"] <= 0.1
    assert s["Fn_min_N"] > 0.5 * 3e-3 * 9.81
    eq = s["equilibrium"]
    assert (eq["theta"], eq["phi"], eq["torque"]) == (0.0, 0.0, 0.0)
    assert s["linearization"]["max_relative_error"] < 0.01


def test_balance_on_a_lobe_of_the_lab_robot(tmp_path):
    out = tmp_path / "lobe.json"
    main(["balance", "--robot", "ntnu", "--equilibrium", "lobe", "--duration", "5",
          "--perturb-phi", "0.002", "--json", str(out), "--no-progress"])  # fmt: skip
    s = json.loads(out.read_text())
    assert s["perturbation"]["lyapunov_over_level"] < 1.0
    assert s["verdict"] == "balanced" and s["contact_drops"] == 0
    assert s["equilibrium"]["phi"] == pytest.approx(np.pi / 2)


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--equilibrium", "middle"], "--equilibrium"),
        (["--perturb-phi", "2"], "--perturb-phi"),
        (["--duration", "0"], "--duration"),
        (["--camera-delay", "0.01"], "--camera"),  # a camera setting with the state sensor
    ],
)
def test_balance_refuses_bad_input_with_exit_2(argv, words, capsys):
    assert main(["balance", "--duration", "0.1", *argv, "--no-progress"]) == 2
    assert words in capsys.readouterr().err


def test_the_balance_campaign_attracts_every_start_of_the_analytic_region():
    from controllers.balance import design_balance
    from controllers.choice import design_for_spec

    spec = shipped_spec("balance-roa")
    law = design_for_spec(spec)
    assert law.source["method"].startswith("discrete LQR")
    limited = design_balance(spec.nominal(), "waist", torque_limit=0.1)
    roa = limited.region_of_attraction(samples=2000)
    columns = run_in_memory(spec, law)
    x = np.column_stack([columns[f"start_{k}"] for k in ("theta", "phi", "dtheta", "dphi")])
    inside = limited.lyapunov(x) <= roa["level"]
    assert inside.sum() >= 5
    assert np.all(columns["verdict"][inside] == "attracted")
    # the estimate is conservative, not vacuous: MuJoCo balances more than it claims
    assert (columns["verdict"] == "attracted").sum() > inside.sum()


def test_an_equilibrium_start_needs_the_balancing_controller():
    text = shipped_spec("balance-roa").text.replace('controller = "balance"', "")
    spec = spec_from_text(text, "test")
    with pytest.raises(UserInputError, match="equilibrium"):
        spec.start_states(None, [0])
    pid = spec_from_text(text.replace("[base]", '[base]\ncontroller = "pid"'), "test")
    with pytest.raises(UserInputError, match="controller"):
        _ = pid.controller_kind
