import numpy as np
import pytest

from butterfly_mj.errors import UserInputError
from butterfly_mj.mujoco.episode import EpisodeConfig, load_log, run_episode
from butterfly_mj.mujoco.runtime import ButterflyMujoco
from controllers.lqr import orbit_from_preset
from controllers.synthesis import stabilize


@pytest.fixture(scope="module")
def setup(params):
    orbit = orbit_from_preset(params, "designed")
    ctrl = stabilize(orbit, Q=np.diag([1.0, 1.0, 10.0])).controller
    return orbit, ctrl, ButterflyMujoco.from_params(params)


def test_ten_periods_on_the_designed_orbit_with_contact(setup):
    orbit, ctrl, sim = setup
    log = run_episode(
        sim,
        ctrl,
        orbit.state(np.array(0.0)),
        EpisodeConfig(duration=10.1 * orbit.period),
        period_s=orbit.period,
    )
    s = log.summary()
    assert s["terminated_reason"] is None and s["periods_completed"] >= 10
    assert not s["lost_contact"] and s["Fn_min_N"] > 0
    assert s["transverse_norm_last_period"] <= 1e-2


def test_from_rest_converges_to_the_orbit(setup):
    orbit, ctrl, sim = setup
    log = run_episode(
        sim, ctrl, np.zeros(4), EpisodeConfig(duration=4 * orbit.period), period_s=orbit.period
    )
    s = log.summary()
    assert np.max(np.linalg.norm(log.x_perp, axis=1)) > 0.3  # started far from the orbit
    assert s["transverse_norm_last_period"] <= 1e-2 and not s["lost_contact"]


def test_episodes_are_deterministic_and_logs_round_trip(setup, tmp_path):
    orbit, ctrl, sim = setup
    cfg = EpisodeConfig(duration=1.0, seed=7)
    a = run_episode(sim, ctrl, np.zeros(4), cfg)
    b = run_episode(sim, ctrl, np.zeros(4), cfg)
    for name in a.ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    npz, js = a.save(tmp_path / "ep")
    arrays, meta = load_log(npz)
    np.testing.assert_array_equal(arrays["state"], a.state)
    assert meta["seed"] == 7 and meta["mujoco_version"] and "params" in meta
    assert meta["summary"]["duration_s"] == pytest.approx(1.0)


def test_logged_forces_agree_with_the_multipliers(setup):
    orbit, ctrl, sim = setup
    log = run_episode(sim, ctrl, orbit.state(np.array(0.0)), EpisodeConfig(duration=2.0))
    settled = log.t > 0.01
    fn = log.Fn.sum(axis=1)[settled]
    np.testing.assert_allclose(fn, log.Fn_analytic[settled], rtol=0.01)
    np.testing.assert_allclose(log.Fn[settled, 0], log.Fn[settled, 1], rtol=1e-6)  # symmetric
    assert np.max(np.abs(log.ball_z)) < 1e-4


def test_control_rate_holds_the_torque(setup):
    orbit, ctrl, sim = setup
    log = run_episode(
        sim, ctrl, orbit.state(np.array(0.0)), EpisodeConfig(duration=1.0, control_rate=100.0)
    )
    assert log.t.size == 100 and np.allclose(np.diff(log.t), 0.01)
    assert log.physics_steps == 1000


@pytest.mark.parametrize(
    ("controller", "config", "reason"),
    [
        (lambda x: 0.5, EpisodeConfig(duration=3.0), {"lost_contact", "ball_fell", "slip"}),
        (lambda x: 0.0, EpisodeConfig(duration=3.0, slip_threshold=1e-9), {"slip"}),
    ],
)
def test_early_termination_is_recorded(setup, controller, config, reason):
    orbit, _, sim = setup
    log = run_episode(sim, controller, orbit.state(np.array(0.0)), config)
    assert log.terminated_reason in reason
    assert log.t[-1] < config.duration - 0.1


def test_bad_config_is_rejected():
    with pytest.raises(UserInputError, match="control_rate"):
        EpisodeConfig(control_rate=0.0)
    with pytest.raises(UserInputError, match="torque_limit"):
        EpisodeConfig(torque_limit=-1.0)
