import dataclasses
import math

import mujoco
import numpy as np
import pytest

from butterfly_mj.errors import UserInputError
from butterfly_mj.mujoco import contact
from butterfly_mj.mujoco.episode import EpisodeConfig, control_substeps, run_episode
from butterfly_mj.mujoco.log import load_log
from butterfly_mj.mujoco.runtime import ButterflyMujoco


@pytest.fixture(scope="module")
def sim(params):
    return ButterflyMujoco.from_params(params)


def test_ten_periods_on_the_designed_orbit_with_contact(sim, designed, controller):
    log = run_episode(
        sim,
        controller,
        designed.state(np.array(0.0)),
        EpisodeConfig(duration=10.1 * designed.period),
        period_s=designed.period,
    )
    s = log.summary()
    assert s["terminated_reason"] is None and s["periods_completed"] >= 10
    assert not s["lost_contact"] and s["contact_drops"] == 0 and s["Fn_min_N"] > 0
    assert s["transverse_norm_last_period"] <= 5e-3  # sampled-data gains; 0.004 continuous
    assert s["verdict"] == "attracted"


def test_from_rest_converges_to_the_orbit(sim, designed, controller):
    config = EpisodeConfig(duration=4 * designed.period)
    log = run_episode(sim, controller, np.zeros(4), config, period_s=designed.period)
    s = log.summary()
    assert np.max(np.linalg.norm(log.x_perp, axis=1)) > 0.3  # started far from the orbit
    assert s["transverse_norm_last_period"] <= 1e-2 and not s["lost_contact"]


def test_episodes_are_deterministic_and_logs_round_trip(sim, controller, tmp_path):
    cfg = EpisodeConfig(duration=1.0, seed=7)
    a = run_episode(sim, controller, np.zeros(4), cfg)
    b = run_episode(sim, controller, np.zeros(4), cfg)
    for name in a.ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    npz, meta_path = a.save(tmp_path / "ep")
    assert npz.name == "ep.npz" and meta_path.name == "ep.meta.json"
    arrays, meta = load_log(tmp_path / "ep")
    np.testing.assert_array_equal(arrays["state"], a.state)
    assert meta["seed"] == 7 and meta["mujoco_version"] and "params" in meta
    assert meta["summary"]["duration_s"] == pytest.approx(1.0)


def test_the_fast_loop_logs_what_the_public_step_api_gives(sim, designed, controller):
    """The episode loop, written for speed, against a plain loop over the runtime's public
    methods (read the state, call the controller with an array, step, read the forces): the same
    floats, bit for bit."""
    x0 = designed.state(np.array(0.3))
    log = run_episode(sim, controller, x0, EpisodeConfig(duration=0.3))
    sim.set_state(x0)
    rows, forces = [], []
    per_control = control_substeps(sim.model.opt.timestep, 1000.0)
    for _ in range(300):  # control periods: the torque, then the physics steps holding it
        x = sim.get_state()
        u = controller(np.array(x))
        sim.update_contact_geometry(impedance=True)
        th, dth, cx, cy, vx, vy = sim._plate_frame()
        tx, ty = sim._tangent
        slip = contact.slip_speed(vx, vy, tx, ty, sim.ball_spin(), dth, sim.radius)
        rows.append([*x, u, slip])
        sim._ctrl[sim.actuator] = u
        mujoco.mj_step(sim.model, sim.data)
        forces.append(sim.contact_forces_per_plate())
        for _ in range(per_control - 1):
            sim.update_contact_geometry(impedance=False)
            mujoco.mj_step(sim.model, sim.data)
    rows, forces = np.array(rows), np.array(forces)
    np.testing.assert_array_equal(log.state, rows[:, :4])
    np.testing.assert_array_equal(log.torque, rows[:, 4])
    np.testing.assert_array_equal(log.slip, rows[:, 5])
    np.testing.assert_array_equal(log.Fn, forces[:, :2])
    np.testing.assert_array_equal(log.Fs, forces[:, 2:4])


def test_logged_forces_agree_with_the_multipliers(sim, designed, controller):
    log = run_episode(sim, controller, designed.state(np.array(0.0)), EpisodeConfig(duration=2.0))
    settled = log.t > 0.01
    fn = log.Fn.sum(axis=1)[settled]
    np.testing.assert_allclose(fn, log.Fn_analytic[settled], rtol=0.01)
    np.testing.assert_allclose(log.Fn[settled, 0], log.Fn[settled, 1], rtol=1e-6)  # symmetric
    assert np.max(np.abs(log.ball_z)) < 1e-4


def test_control_rate_holds_the_torque_and_log_every_thins_the_log(sim, designed, controller):
    x0 = designed.state(np.array(0.0))
    continuous = dataclasses.replace(controller, hold_period=None)  # no designed hold to refuse
    log = run_episode(sim, continuous, x0, EpisodeConfig(duration=1.0, control_rate=100.0))
    assert log.t.size == 100 and np.allclose(np.diff(log.t), 0.01)
    assert log.physics_steps == round(1.0 / sim.model.opt.timestep)
    thin = run_episode(sim, controller, x0, EpisodeConfig(duration=1.0, log_every=10))
    full = run_episode(sim, controller, x0, EpisodeConfig(duration=1.0))
    np.testing.assert_array_equal(thin.state, full.state[::10])  # same physics, fewer rows
    np.testing.assert_array_equal(thin.Fn, full.Fn[::10])


@pytest.mark.parametrize(
    ("controller", "config", "reason"),
    [
        (lambda x: 0.5, EpisodeConfig(duration=3.0), {"lost_contact", "ball_fell", "slip"}),
        (lambda x: 0.0, EpisodeConfig(duration=3.0, slip_threshold=1e-9), {"slip"}),
    ],
)
def test_early_termination_is_recorded(sim, designed, controller, config, reason):
    log = run_episode(sim, controller, designed.state(np.array(0.0)), config)
    assert log.terminated_reason in reason
    assert log.t[-1] < config.duration - 0.1
    # the reason is borne out by what the log recorded at its end
    if log.terminated_reason == "slip":
        assert log.slip[-1] > config.slip_threshold
    elif log.terminated_reason == "lost_contact":
        assert log.contacts[-1] == 0
    else:
        assert log.state[-1, 3] != log.state[0, 3]  # the ball fell: it did not stay put


def test_a_non_finite_torque_ends_the_episode_as_diverged(sim, designed):
    log = run_episode(sim, lambda x: math.nan, designed.state(np.array(0.0)), EpisodeConfig(1.0))
    assert log.terminated_reason == "diverged"


def test_a_control_rate_other_than_the_gains_hold_is_refused_naming_both(sim, designed, controller):
    """One control period: 1 kHz gains at 250 Hz would hold each torque 4 ms under gains
    designed for 1 ms; the episode, the sweep and the API refuse it, and the API takes the
    controller's rate when none is given."""
    import butterfly_mj as bmj
    from butterfly_mj.mujoco.sweep import run_sweep

    assert controller.hold_period == pytest.approx(1e-3)
    x0 = designed.state(np.array(0.0))
    with pytest.raises(UserInputError, match=r"250 Hz.*4 ms.*1 ms hold"):
        run_episode(sim, controller, x0, EpisodeConfig(duration=0.1, control_rate=250.0))
    with pytest.raises(UserInputError, match=r"control_rate: 250 Hz"):
        run_sweep(sim.params, sim.model, controller, x0[None], EpisodeConfig(0.1, 250.0))
    with pytest.raises(UserInputError, match=r"control_rate: 250 Hz"):
        bmj.episode(sim.params, designed, controller, duration=0.1, control_rate=250.0)
    slow = dataclasses.replace(controller, hold_period=4e-3)
    summary, log = bmj.episode(sim.params, designed, slow, duration=0.1)
    assert np.allclose(np.diff(log.t), 4e-3)  # the controller's 4 ms, not the default 1 ms


def test_bad_config_is_rejected_naming_the_flag(sim):
    with pytest.raises(UserInputError, match="--control-rate"):
        EpisodeConfig(control_rate=0.0)
    with pytest.raises(UserInputError, match="--torque-limit"):
        EpisodeConfig(torque_limit=-1.0)
    with pytest.raises(UserInputError, match="--duration: must lie in"):
        EpisodeConfig(duration=1e9)
    # 10 hours at 1 kHz would need a 6 GiB log: refused before anything is allocated
    with pytest.raises(UserInputError, match="duration: the log .* GiB"):
        run_episode(sim, lambda x: 0.0, np.zeros(4), EpisodeConfig(duration=36000))


def test_the_log_documents_exactly_its_fields():
    """EpisodeLog's Attributes name every field and only fields (a documented attribute it
    lacked was the stale-docs finding)."""
    import re

    from butterfly_mj.mujoco.log import EpisodeLog

    section = EpisodeLog.__doc__.split("Attributes\n    ----------\n")[1]
    documented = set()
    for line in section.splitlines():
        if not line.startswith("    ") or line.startswith("        "):
            continue  # a description line, not a name line
        for part in line.split(";"):
            head = re.match(r"\s*(\w[\w, ]*?) : ", part)
            if head:
                documented |= {n.strip() for n in head[1].split(",")}
    fields = {f.name for f in dataclasses.fields(EpisodeLog)}
    assert documented == fields, (documented - fields, fields - documented)


def test_the_gain_table_names_each_of_its_columns(controller):
    from controllers.lqr import TABLE_COLUMNS

    assert len(TABLE_COLUMNS) == len(set(TABLE_COLUMNS)) == controller._table(0.0).shape[-1]
