import numpy as np
import pytest

from butterfly_mj.mujoco.runtime import ButterflyMujoco


@pytest.fixture(scope="module")
def sim(params):
    return ButterflyMujoco.from_params(params)


def test_state_round_trip_rolling_without_slip(sim, params):
    for state in ([0.3, 1.2, -0.4, 0.8], [-1.0, 5.5, 0.2, 1.7], [0.0, -2.0, 0.0, -0.5]):
        sim.set_state(state)
        np.testing.assert_allclose(sim.get_state(), state, atol=1e-12)
        assert sim.slip_speed() < 1e-12
        geo = sim.geometry.evaluate(np.array(state[1]))
        expected_spin = state[2] - geo.ds * state[3] / params.effective_radius
        # The start depth (static_penetration, ~0.2 um toward the hinge) slows the centre's
        # speed along the rim by depth/|rho| ~ 1e-6, and the spin with it.
        assert sim.ball_spin() == pytest.approx(float(expected_spin), rel=1e-5, abs=1e-12)


def test_phi_unwraps_across_laps(sim):
    sim.set_state([0.0, 6.2, 0.0, 2.0])
    for _ in range(200):
        sim.step(0.0)
    assert sim.get_state()[1] > 2 * np.pi  # continuous, not wrapped to (-pi, pi]


def test_ball_at_rest_on_top_weighs_mg(params):
    sim = ButterflyMujoco.from_params(params, plates_locked=True)
    sim.set_state([0.0, 0.0, 0.0, 0.0])
    for _ in range(300):
        sim.step()
    Fn, Fs, n = sim.contact_forces()
    assert n == 2
    assert Fn == pytest.approx(params.m * params.g, rel=1e-3)
    assert abs(Fs) < 1e-6 * params.m * params.g


def test_locked_model_rejects_a_plate_angle(params):
    sim = ButterflyMujoco.from_params(params, plates_locked=True)
    with pytest.raises(ValueError, match="locked"):
        sim.set_state([0.1, 0.0, 0.0, 0.0])


def test_the_step_rate_is_measured_in_contact(params):
    """The bare-step floor of the benchmarks counts a ball in contact on every step."""
    from butterfly_mj.studies.validate_mujoco import step_rate

    assert step_rate(params, steps=8000)["contact_fraction"] == 1.0
