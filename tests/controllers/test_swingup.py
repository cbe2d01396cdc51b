"""The swing-up: the pumping raises the orbit's integral of motion from rest, the switch is
latched onto the transverse LQR, and in MuJoCo it reaches the designed orbit from rest."""

import json

import numpy as np
import pytest

from butterfly_mj.cli import main
from butterfly_mj.errors import UserInputError
from butterfly_mj.model.dynamics import GeneralizedModel
from butterfly_mj.model.sampled_sim import simulate_sampled
from controllers.smc import sliding_mode
from controllers.swingup import swing_up


def test_the_pumping_raises_the_integral_toward_the_orbit(controller, designed, params):
    law = swing_up(controller)
    run = simulate_sampled(GeneralizedModel(params), law, np.zeros((1, 4)), 3.0)
    x = run.states[0]
    integral = designed.integral_of_motion(x[:, 1], x[:, 3])
    captured = np.flatnonzero(law.captures(x))
    assert captured.size, "never switched in 3 s"
    k = captured[0]
    assert integral[0] == pytest.approx(-(designed.phidot(np.array(0.0)) ** 2))
    assert abs(integral[k]) < 0.25 * abs(integral[0])  # pumped most of the way up
    # and the analytic loop then settles on the orbit under the LQR
    assert np.linalg.norm(controller.transverse(x[-1:])) < 0.01


def test_the_switch_is_latched_onto_the_lqr(controller, designed):
    law = swing_up(controller).fresh()
    on = designed.state(np.array(0.3))
    far = on + np.array([0.5, 0.0, 0.0, -0.5])  # |x_perp| > capture_norm
    assert not law.captures(far[None])[0] and law.captures(on[None])[0]
    pumping = law(far)
    assert pumping != pytest.approx(controller(far))  # before the switch: the pumping law
    law(on)  # switches here
    assert law(far) == pytest.approx(controller(far), abs=1e-15)  # and stays switched
    batch = swing_up(controller).fresh(2)
    u, _ = batch.torque_and_transverse(np.stack([on, far]))
    assert u[0] == pytest.approx(controller(on), abs=1e-15) and u[1] == pytest.approx(pumping)


def test_swing_up_in_mujoco_from_rest_within_2_s_and_the_motor_limit(tmp_path):
    out = tmp_path / "swing.json"
    assert main(["episode", "--task", "swingup", "--torque-limit", "0.1", "--duration", "20",
                 "--json", str(out), "--no-progress"]) == 0  # fmt: skip
    s = json.loads(out.read_text())
    assert s["start"] == "rest" and s["task"] == "swingup"
    assert s["verdict"] == "attracted" and s["contact_drops"] == 0
    assert 0 < s["capture_time_s"] <= 2.0
    assert s["peak_torque_Nm"] <= 0.1


def test_swing_up_refuses_what_it_cannot_do(controller, capsys):
    with pytest.raises(UserInputError, match="--controller lqr"):
        swing_up(sliding_mode(controller, "smc"))
    with pytest.raises(UserInputError, match="k_e"):
        swing_up(controller, k_e=0.0)
    assert main(["episode", "--task", "swingup", "--start", "orbit", "--no-progress"]) == 2
    assert "--start rest" in capsys.readouterr().err


@pytest.mark.slow
def test_the_swingup_campaign_survives_the_mass_band_at_every_torque_limit():
    """The shipped swingup campaign (45 episodes of 10 s from rest): every episode with the
    ball's mass within 10 % of the design is attracted, at every torque limit down to 0.02 N m
    and every noise level."""
    from butterfly_mj.runs.campaign import shipped_spec
    from butterfly_mj.runs.campaign_run import run_in_memory
    from controllers.choice import design_for_spec

    spec = shipped_spec("swingup")
    columns = run_in_memory(spec, design_for_spec(spec))
    band = np.abs(columns["scale.m"] - 1.0) <= 0.1 + 1e-9
    assert band.sum() == 27
    assert np.all(columns["verdict"][band] == "attracted")
    assert np.all(columns["verdict"] != "lost_contact")
