"""The vectorised ButterflyOrbit-v0 against single environments, and its autoreset."""

import gymnasium as gym
import numpy as np
import pytest

import butterfly_mj.envs  # noqa: F401
from butterfly_mj.envs.orbit import ButterflyOrbitEnv
from butterfly_mj.envs.vector import ButterflyOrbitVectorEnv
from butterfly_mj.errors import UserInputError


def test_the_vectorised_environment_equals_64_single_ones():
    """64 starts about the orbit (some lose the ball), random small residual actions, 0.4 s:
    every observation and reward within 1e-9 of 64 single environments', the same
    terminations at the same steps and the same verdicts (measured 3e-12)."""
    n, steps = 64, 400
    rng = np.random.default_rng(0)
    kwargs = {"duration": 0.3, "residual": True, "observe_transverse": True}
    envs = gym.make_vec("ButterflyOrbit-v0", num_envs=n, vectorization_mode="vector_entry_point",
                        **kwargs)  # fmt: skip
    orbit = envs.unwrapped.task.orbit
    starts = orbit.state(rng.uniform(0, 2 * np.pi, n))
    starts[:, 2:] += rng.normal(0, 0.8, (n, 2))
    obs, _ = envs.reset(seed=3, options={"state": starts})
    singles = [ButterflyOrbitEnv(**kwargs) for _ in range(n)]
    single_obs = [env.reset(seed=3 + i, options={"state": starts[i]})[0]
                  for i, env in enumerate(singles)]  # fmt: skip
    np.testing.assert_allclose(obs, single_obs, rtol=0, atol=1e-9)
    actions = rng.normal(0, 0.003, (steps, n, 1))
    ended = np.zeros(n, dtype=bool)
    verdicts = {}
    for k in range(steps):
        obs, reward, terminated, truncated, info = envs.step(actions[k])
        for i, env in enumerate(singles):
            if ended[i]:
                continue
            o, r, te, tr, one = env.step(actions[k, i])
            np.testing.assert_allclose(obs[i], o, rtol=0, atol=1e-9)
            assert abs(reward[i] - r) <= 1e-9 and (te, tr) == (terminated[i], truncated[i])
            if te or tr:
                ended[i] = True
                verdicts[i] = (one["verdict"], info["verdict"][i])
                assert info["_verdict"][i]
        if ended.all():
            break
    assert ended.all() and all(a == b for a, b in verdicts.values())
    kinds = {a for a, _ in verdicts.values()}
    assert len(kinds) >= 2, kinds  # some held, some lost the ball: both paths compared


def test_next_step_autoreset_restarts_an_ended_environment():
    envs = ButterflyOrbitVectorEnv(2, duration=0.003)
    obs0, _ = envs.reset(seed=0)
    for _ in range(3):
        obs, reward, terminated, truncated, info = envs.step(np.zeros((2, 1)))
    assert truncated.all() and info["_verdict"].all()
    obs, reward, terminated, truncated, info = envs.step(np.full((2, 1), 0.05))
    np.testing.assert_array_equal(obs, obs0)  # reset, the action ignored
    assert not (terminated | truncated).any() and np.all(reward == 0)
    assert np.all(info["time_s"] == 0)


def test_reset_mask_resets_only_the_chosen_environments():
    envs = ButterflyOrbitVectorEnv(3, duration=1.0)
    obs0, _ = envs.reset(seed=0)
    for _ in range(5):
        obs, *_ = envs.step(np.zeros((3, 1)))
    again, _ = envs.reset(options={"reset_mask": [True, False, False]})
    np.testing.assert_array_equal(again[0], obs0[0])
    np.testing.assert_array_equal(again[1:], obs[1:])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"randomize": {"scale.m": (0.9, 1.1)}}, "sync"), ({"sensor": "camera-model"}, "sync"),
     ({"render_mode": "rgb_array"}, "sync"), ({"num_envs": 0}, "num_envs")],
)  # fmt: skip
def test_what_needs_one_model_each_is_refused_pointing_to_sync(kwargs, match):
    kwargs = {"num_envs": 2, **kwargs}
    with pytest.raises(UserInputError, match=match):
        ButterflyOrbitVectorEnv(**kwargs)


def test_bad_actions_are_refused():
    envs = ButterflyOrbitVectorEnv(2, duration=0.01)
    envs.reset(seed=0)
    with pytest.raises(UserInputError, match="actions"):
        envs.step(np.zeros((3, 1)))
    with pytest.raises(UserInputError, match="actions"):
        envs.step(np.array([[0.0], [np.inf]]))


def test_the_contact_count_with_a_step_per_simulation_equals_the_scalar_rule():
    """Termination.count_without_contact on environments out of step (an array of physics
    steps, some inside the settling time) equals the scalar rule applied one by one."""
    rule = ButterflyOrbitVectorEnv(1, duration=0.01).rule
    rng = np.random.default_rng(0)
    without = rng.integers(0, 50, 40)
    ncon = rng.integers(0, 3, 40)
    steps = rng.integers(0, 3 * rule.settle_steps, 40)
    together = rule.count_without_contact(without, ncon, steps)
    one_by_one = [rule.count_without_contact(w, c, int(s))
                  for w, c, s in zip(without, ncon, steps, strict=True)]  # fmt: skip
    np.testing.assert_array_equal(together, one_by_one)
    assert (steps < rule.settle_steps).any() and (together > 0).any()
