"""ButterflyOrbit-v0 against the package's own episode, its seeds, spaces, reward and errors."""

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import butterfly_mj.envs
from butterfly_mj.envs.orbit import ButterflyOrbitEnv
from butterfly_mj.envs.policies import TransverseLQRPolicy, state_from_observation
from butterfly_mj.envs.task import tolerance
from butterfly_mj.errors import UserInputError
from butterfly_mj.model.robots import robot_torque_max
from butterfly_mj.mujoco.episode import EpisodeConfig, run_episode
from butterfly_mj.mujoco.runtime import ButterflyMujoco
from butterfly_mj.runs.timestep import resolve
from butterfly_mj.sensing.camera_model import CameraModel


def _run(env, policy, seed=0, options=None):
    """(observations, infos, rewards, last info) of one episode."""
    obs, info = env.reset(seed=seed, options=options)
    observations, infos, rewards = [obs], [info], []
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        observations.append(obs)
        infos.append(info)
        rewards.append(reward)
        if terminated or truncated:
            return np.array(observations), infos, np.array(rewards), info


@pytest.mark.parametrize(
    "kwargs",
    [{}, {"observe_transverse": True, "observe_phase": True}, {"residual": True},
     {"sensor": "camera-model", "residual": True, "randomize": {"camera.noise_rad": (0, 1e-3)}},
     {"vhc": "surov2015", "randomize": {"scale.m": (0.9, 1.1), "noise.phi": (0, 1e-3)}}],
    ids=["default", "extended", "residual", "camera-model", "randomized"],
)  # fmt: skip
def test_check_env_passes_for_every_registered_environment_and_variant(kwargs):
    for env_id in butterfly_mj.envs.ENV_IDS:
        env = gym.make(env_id, duration=0.05, render_mode="rgb_array", **kwargs)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the unbounded velocities' advice
            check_env(env.unwrapped)
        env.close()


@pytest.mark.parametrize("vhc", ["designed", "surov2015"])
def test_the_lqr_as_a_policy_reproduces_the_episode(vhc):
    """The transverse LQR applied to the observation (angles from their sines and cosines) for
    10 s: phi within 1e-9 rad of ``run_episode``'s at every control instant, the same verdict
    (measured 1.5e-13 rad on both orbits). Both at ``--timestep auto``, the episode command's
    default (1 ms designed, 0.5 ms surov2015)."""
    env = gym.make("ButterflyOrbit-v0", vhc=vhc, duration=10.0)
    _, infos, _, last = _run(env, TransverseLQRPolicy(env))
    task = env.unwrapped.task
    dt = resolve("auto", task.orbit)
    assert env.unwrapped.model.opt.timestep == dt
    log = run_episode(ButterflyMujoco.from_params(task.params, timestep=dt), task.law,
                      task.orbit.state(np.array(task.orbit.phi0)),
                      EpisodeConfig(duration=10.0))  # fmt: skip
    phi = np.array([info["state"][1] for info in infos[:-1]])
    assert phi.size == log.t.size == 10000
    np.testing.assert_allclose(phi, log.state[:, 1], rtol=0, atol=1e-9)
    assert last["verdict"] == log.summary()["verdict"] == "attracted"
    assert last["Fn_min_N"] == pytest.approx(log.outcome().row()["Fn_min_N"], rel=1e-9)


def test_residual_mode_with_a_zero_action_is_the_lqr_on_the_true_state():
    """residual=True with zero actions equals the LQR applied to info["state"] (the true state)
    in a plain environment, bit for bit: the sum is the LQR's torque, nothing else."""
    residual = gym.make("ButterflyOrbit-v0", duration=1.0, residual=True)
    plain = gym.make("ButterflyOrbit-v0", duration=1.0)
    law = plain.unwrapped.task.law
    obs_r, *_ = _run(residual, lambda obs: np.zeros(1))
    state = {"x": None}

    def on_state(obs):
        return np.array([law.torque_from_floats(*state["x"])])

    obs, info = plain.reset(seed=0)
    seen = [obs]
    while True:
        state["x"] = info["state"]
        obs, _, terminated, truncated, info = plain.step(on_state(obs))
        seen.append(obs)
        if terminated or truncated:
            break
    np.testing.assert_array_equal(obs_r, np.array(seen))


def test_a_seed_reproduces_a_randomised_noisy_camera_episode_bit_for_bit():
    """Randomised plant, actuation delay, observation noise and camera: the same seed gives the
    same observations, rewards and draws bit for bit; another seed gives others."""
    kwargs = {"duration": 0.3, "sensor": "camera-model", "residual": True,
              "randomize": {"scale.m": (0.8, 1.2), "actuation.delay": (0, 0.004),
                            "noise.theta": (0, 1e-3), "camera.noise_rad": (0, 2e-3)}}  # fmt: skip
    runs = []
    for seed in (7, 7, 8):
        env = gym.make("ButterflyOrbit-v0", **kwargs)
        actions = np.random.default_rng(0).normal(0, 0.002, (400, 1))
        steps = iter(actions)
        obs, infos, rewards, _ = _run(env, lambda obs, s=steps: next(s), seed=seed)
        runs.append((obs, rewards, infos[0]["randomized"], env.unwrapped.sim.params.m))
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])
    assert runs[0][2] == runs[1][2]
    assert runs[0][2] != runs[2][2] and not np.array_equal(runs[0][0][-1], runs[2][0][-1])
    nominal = gym.make("ButterflyOrbit-v0").unwrapped.task.params.m
    assert runs[0][3] == pytest.approx(nominal * runs[0][2]["scale.m"])  # the plant changed


def test_a_zero_action_from_rest_ends_as_the_plain_episode():
    """From rest (q = 0) with zero torque, 2 s: the environment ends as run_episode with a zero
    controller does (same reason, same end time, same verdict)."""
    env = gym.make("ButterflyOrbit-v0", duration=2.0, start="rest")
    _, infos, _, last = _run(env, lambda obs: np.zeros(1))
    task = env.unwrapped.task
    sim = ButterflyMujoco.from_params(task.params, timestep=resolve("auto", task.orbit),
                                      torque_limit=task.torque_max)  # fmt: skip
    log = run_episode(sim, lambda x: 0.0, np.zeros(4), EpisodeConfig(duration=2.0))
    assert last["reason"] == log.terminated_reason
    assert last["end_time_s"] == pytest.approx(log.duration_s, abs=1e-12)
    assert last["verdict"] == log.summary()["verdict"]
    assert len(infos) - 1 == log.t.size


@pytest.mark.parametrize("bad", ["fast", 0.0, 0.02, -1e-3])
def test_a_timestep_outside_auto_or_the_range_is_refused_by_name(bad):
    with pytest.raises(UserInputError, match="timestep"):
        gym.make("ButterflyOrbit-v0", timestep=bad)


def test_the_action_bound_is_the_robots_motor_and_the_models_ctrlrange():
    for robot, vhc in (("report", "designed"), ("ntnu", "ntnu")):
        env = gym.make("ButterflyOrbit-v0", robot=robot, vhc=vhc).unwrapped
        tau = robot_torque_max(robot)
        assert env.action_space.high.tolist() == [tau] and env.action_space.low.tolist() == [-tau]
        assert env.model.actuator_ctrlrange[0].tolist() == [-tau, tau]
        assert env.dt == pytest.approx(1e-3) and env.frame_skip * env.model.opt.timestep == env.dt
    env = gym.make("ButterflyOrbit-v0", duration=0.5, residual=True)
    *_, rewards, last = _run(env, lambda obs: np.array([1.0]))  # far past the bound
    assert last["torque_peak_Nm"] == pytest.approx(robot_torque_max("report"))


def test_the_reward_is_the_tolerance_of_the_transverse_norm_times_the_control_factor():
    env = gym.make("ButterflyOrbit-v0", duration=0.3, reward={"margin": 0.2}).unwrapped
    task = env.task
    assert tolerance(0.2, 0.2, 0.1) == pytest.approx(0.1)
    assert task.reward(0.0, 0.0) == 1.0 and task.reward(0.2, 0.0) == pytest.approx(0.1)
    assert task.reward(0.0, task.torque_max) == pytest.approx(0.8)  # the control share 0.2
    _, infos, rewards, _ = _run(env, lambda obs: np.array([0.01]))
    for info, reward in zip(infos[1:], rewards, strict=True):
        expected = tolerance(info["transverse_norm"], 0.2, 0.1) * (1 - 0.2 * (0.01 / 0.1) ** 2)
        assert reward == pytest.approx(expected, rel=1e-12) and 0.0 <= reward <= 1.0


def test_observations_decode_to_the_state_and_carry_the_transverse_coordinates():
    # at 0.25 ms, where the held orbit's residual (which moves the phase rate) is below 1e-3
    env = gym.make("ButterflyOrbit-v0", duration=0.2, observe_transverse=True,
                   observe_phase=True, residual=True, timestep=0.00025).unwrapped  # fmt: skip
    obs, infos, _, _ = _run(env, lambda obs: np.zeros(1), options={"orbit_phi": 2.0})
    task = env.task
    s = env.observation_structure
    for o, info in zip(obs, infos, strict=True):
        x = info["state"]
        decoded = state_from_observation(task, o)
        assert abs(math.remainder(decoded[1] - x[1], 2 * math.pi)) < 1e-12
        assert abs(math.remainder(decoded[0] - x[0], 2 * math.pi)) < 1e-12
        np.testing.assert_allclose(o[s["transverse"]], task.law.transverse(x), atol=1e-12)
        assert np.linalg.norm(o[s["transverse"]]) == pytest.approx(info["transverse_norm"])
    # on the orbit (the LQR holds it) the time phase advances at 1 / T
    phase = np.unwrap(np.arctan2(obs[:, s["phase"]][:, 0], obs[:, s["phase"]][:, 1]))
    rate = np.diff(phase) / (2 * np.pi * env.dt)
    np.testing.assert_allclose(rate, 1.0 / task.orbit.period, rtol=1e-3)


def test_the_camera_model_observation_is_the_delayed_frame():
    """With a noiseless camera the observed phi is the true phi of the frame's exposure, its
    age at least the latency and below latency plus a frame period."""
    camera = CameraModel(rate_hz=100.0, delay_s=0.01)
    env = gym.make("ButterflyOrbit-v0", duration=0.3, sensor="camera-model", camera=camera,
                   residual=True).unwrapped  # fmt: skip
    obs, infos, _, _ = _run(env, lambda obs: np.zeros(1))
    phi_true = np.array([info["state"][1] for info in infos])
    for k in range(20, len(obs)):
        age = obs[k, 5]
        assert 0.01 - 1e-9 <= age < 0.02 + 1e-9
        exposed = k - int(round(age / env.dt))
        seen = math.atan2(obs[k, 2], obs[k, 3])
        assert abs(math.remainder(seen - phi_true[exposed], 2 * math.pi)) < 1e-12


def test_render_gives_frames_and_human_mode_needs_a_display(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    env = gym.make("ButterflyOrbit-v0", duration=0.01, render_mode="rgb_array", width=160,
                   height=120)  # fmt: skip
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.std() > 0
    with pytest.raises(UserInputError, match="DISPLAY"):
        gym.make("ButterflyOrbit-v0", duration=0.01, render_mode="human")
    assert env.metadata["render_modes"] == ["rgb_array"]  # as check_env must see it here


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"randomize": {"scale.nothing": (0, 1)}}, "unknown column"),
     ({"randomize": {"camera.noise_rad": (0, 1)}}, "camera-model"),
     ({"randomize": {"scale.m": (1.2, 0.8)}}, "low <= high"),
     ({"camera": CameraModel()}, "sensor='camera-model'"),
     ({"sensor": "camera"}, "sensor"), ({"start": "top"}, "start"),
     ({"torque_max": -1.0}, "torque_max"), ({"episode": {"nothing": 1}}, "episode"),
     ({"reward": {"margin": 0}}, "margin")],
)  # fmt: skip
def test_bad_arguments_are_refused_naming_them(kwargs, match):
    with pytest.raises(UserInputError, match=match):
        ButterflyOrbitEnv(**kwargs)


def test_bad_steps_and_resets_are_refused():
    env = ButterflyOrbitEnv(duration=0.002)
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(1))
    with pytest.raises(UserInputError, match="reset options"):
        env.reset(options={"begin": "orbit"})
    with pytest.raises(UserInputError, match="state"):
        env.reset(options={"state": [0.0, np.nan, 0.0, 0.0]})
    env.reset(seed=0)
    with pytest.raises(UserInputError, match="action"):
        env.step(np.array([np.nan]))
    env.step(np.zeros(1))
    *_, truncated, _ = env.step(np.zeros(1))
    assert truncated
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(1))


def test_the_swing_up_environment_starts_at_rest_and_the_swing_up_law_solves_it():
    """ButterflySwingUp-v0 starts every episode at rest; the package's swing-up law, as a
    policy, ends it attracted (the environment's verdict, from its own termination rule)."""
    from butterfly_mj.envs.policies import state_from_observation
    from controllers.swingup import swing_up

    env = gym.make("ButterflySwingUp-v0", duration=10.0)
    task = env.unwrapped.task
    law = swing_up(task.law).fresh()
    obs, info = env.reset(seed=3)
    assert np.allclose(state_from_observation(task, obs), 0.0)
    while True:
        action = np.array([law(state_from_observation(task, obs))], dtype=np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    assert truncated and not terminated
    assert info["verdict"] == "attracted"
