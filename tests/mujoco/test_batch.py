import numpy as np

from butterfly_mj.mujoco.batch import BatchRunner
from butterfly_mj.mujoco.episode import EpisodeConfig, run_episode
from butterfly_mj.mujoco.files import load_model
from butterfly_mj.mujoco.runtime import ButterflyMujoco
from butterfly_mj.planning.presets import orbit_from_preset
from controllers.synthesis import stabilize


def test_batched_episodes_equal_single_episodes(params):
    orbit = orbit_from_preset(params, "designed")
    ctrl = stabilize(orbit).controller
    starts = np.vstack([orbit.state(np.array(0.0)), np.zeros(4), orbit.state(np.array(1.0))])
    runner = BatchRunner(params, load_model(params), nsim=3)
    runner.set_states(starts)
    np.testing.assert_allclose(runner.get_states(), starts, atol=1e-12)
    for _ in range(300):
        runner.step(ctrl(runner.get_states()))
    final = runner.get_states()
    sim = ButterflyMujoco.from_params(params)
    for i, x0 in enumerate(starts):
        log = run_episode(sim, ctrl, x0, EpisodeConfig(duration=0.301))
        np.testing.assert_allclose(final[i], log.state[-1], atol=1e-9)
