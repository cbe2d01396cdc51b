import numpy as np
import pytest

from butterfly_mj.mujoco.batch import BatchRunner
from butterfly_mj.mujoco.episode import EpisodeConfig, control_substeps, run_episode
from butterfly_mj.mujoco.runtime import ButterflyMujoco


def test_batched_episodes_equal_single_episodes(params, designed, controller, mj_model):
    """The batch (arrays, VECTOR) and the single simulation (floats, SCALAR) run the same
    contact core: the same states after 0.3 s of closed loop, to rounding."""
    starts = np.vstack([designed.state(np.array(0.0)), np.zeros(4), designed.state(np.array(1.0))])
    runner = BatchRunner(params, mj_model, nsim=3)
    runner.set_states(starts)
    np.testing.assert_allclose(runner.get_states(), starts, atol=1e-12)
    per_control = control_substeps(mj_model.opt.timestep, 1000.0)
    for _ in range(300):  # the control period of run_episode: torque, then the held steps
        u = controller(runner.get_states())
        for sub in range(per_control):
            runner.update_contact_geometry(impedance=sub == 0)
            runner.advance(u if sub == 0 else None)
    final = runner.get_states()
    sim = ButterflyMujoco(params, mj_model)
    for i, x0 in enumerate(starts):
        log = run_episode(sim, controller, x0, EpisodeConfig(duration=0.301))
        np.testing.assert_allclose(final[i], log.state[-1], atol=1e-9)


@pytest.mark.parametrize("path", ["tangent boxes", "engine contact"])
def test_the_native_batch_poses_equal_the_numpy_poses(params, path):
    """The batch's box poses (tangent boxes) or impedances (engine contact) in C (the single
    simulation's C code) and in numpy agree to rounding over 200 steps of many states, with a
    live subset changing between steps."""
    from butterfly_mj.mujoco import native, rim_contact
    from butterfly_mj.mujoco.files import load_model

    if not native.available():
        pytest.skip("the native extension is not built")
    mj_model = load_model(params)
    if path == "tangent boxes":
        rim_contact.use_tangent_boxes(mj_model)
    rng = np.random.default_rng(0)
    states = np.column_stack([rng.uniform(-3, 3, 40), rng.uniform(-3, 3, 40),
                              rng.uniform(-5, 5, 40), rng.uniform(-5, 5, 40)])  # fmt: skip
    fast, plain = BatchRunner(params, mj_model, 40, 1), BatchRunner(params, mj_model, 40, 1,
                                                                   native=False)  # fmt: skip
    assert fast._native and not plain._native
    for runner in (fast, plain):
        runner.set_states(states)
    for k in range(200):
        ids = np.arange(0, 40, 1 + k % 3)
        for runner in (fast, plain):
            runner.update_contact_geometry(ids, impedance=k % 4 == 0)
            runner.advance(np.full(ids.size, 1e-3), ids)
    assert fast.engine_contact == (path == "engine contact")
    names = ("pair_solimp", "qpos", "qvel")
    if not fast.engine_contact:
        names += ("body_pos", "body_quat")
    for name in names:
        np.testing.assert_allclose(getattr(fast, name), getattr(plain, name), rtol=0, atol=1e-12,
                                   err_msg=name)  # fmt: skip


def test_the_native_state_and_slip_reads_equal_numpys(params, designed, mj_model):
    """get_states and slip_speeds in C (the extension) against numpy (native=False), on balls
    rolling from starts on the orbit just before phi = 2 pi, over a second: the same numbers
    to rounding, phi unwrapped past 2 pi by both (half of them cross it)."""
    from butterfly_mj.mujoco import native

    if not native.available():
        pytest.skip("no C extension")
    starts = designed.state(np.linspace(6.05, 6.25, 6))  # just before phi = 2 pi, rolling on
    runners = [BatchRunner(params, mj_model, nsim=6, native=flag) for flag in (True, False)]
    assert runners[0]._reads and not runners[1]._reads
    for runner in runners:
        runner.set_states(starts)
    ids = np.array([5, 1, 3])
    for _ in range(1000):
        for runner in runners:
            runner.step(np.zeros(6))
        states = [r.get_states() for r in runners]
        np.testing.assert_allclose(states[0], states[1], rtol=0, atol=1e-12)
        np.testing.assert_allclose(runners[0].slip_speeds(ids), runners[1].slip_speeds(ids),
                                   rtol=0, atol=1e-12)  # fmt: skip
    assert np.sum(states[0][:, 1] > 2 * np.pi) >= 3  # balls went past 2 pi, unwrapped
