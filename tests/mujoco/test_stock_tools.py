"""The packaged model stepped by MuJoCo alone (plain mj_step with nstep, rollout), as any MuJoCo
user opens it: after ``import butterfly_mj`` (or any ``import mujoco`` where the package is
installed) the rim contact is in MuJoCo's narrow phase."""

import mujoco
import mujoco.rollout
import numpy as np
import pytest

import butterfly_mj  # noqa: F401  (installs the rim contact)
import controllers
from butterfly_mj.api import plan, robot
from butterfly_mj.mujoco import rim_contact
from butterfly_mj.mujoco.episode import EpisodeConfig, run_episode
from butterfly_mj.mujoco.files import packaged_model_dir
from butterfly_mj.mujoco.runtime import ButterflyMujoco

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not rim_contact.installed(), reason="no engine rim contact"),
]


def _scene() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(packaged_model_dir() / "scene.xml"))


def test_plain_nstep_from_rest_and_rolling_steps_as_the_package_does():
    """At rest on the top waist (2 s) and rolling from phi = 0.3 (0.5 s; zero torque, the
    plates free to swing): mj_step(nstep) alone against the package's own stepping, phi within
    1e-5 rad and the same contacts at every sample (2 throughout at rest)."""
    params = robot("report")
    for start, samples in (([0.0, 0.0, 0.0, 0.0], 400), ([0.0, 0.3, 0.0, 0.0], 100)):
        model = _scene()
        stock, own = ButterflyMujoco(params, model), ButterflyMujoco.from_params(params)
        stock.set_state(start)  # the package only sets the start and reads the state
        own.set_state(start)
        phi_stock, phi_own = [], []
        for _ in range(samples):  # samples of 20 steps of 0.25 ms
            mujoco.mj_step(model, stock.data, nstep=20)
            for _ in range(20):
                own.step(0.0)
            assert stock.data.ncon == own.data.ncon and (start[1] or stock.data.ncon == 2)
            phi_stock.append(stock.get_state()[1])
            phi_own.append(own.get_state()[1])
        np.testing.assert_allclose(phi_stock, phi_own, rtol=0, atol=1e-5)
    assert abs(phi_stock[-1] - 0.3) > 0.05  # the second ball rolled


def test_plain_nstep_under_the_controller_follows_the_packages_episode():
    """On the designed orbit with the plates driven by the transverse LQR: the torque set
    between calls of mj_step(m, d, nstep=4) (one 1 ms control period), 5 s, against the
    package's episode from the same state: phi within 1e-5 rad (measured 3.2e-6)."""
    params = robot("report")
    orbit = plan(params, "designed")
    law = controllers.stabilize(orbit, Q=controllers.EPISODE_Q).controller
    x0 = orbit.state(np.array(orbit.phi0))
    log = run_episode(ButterflyMujoco.from_params(params), law, x0, EpisodeConfig(duration=5.0))
    model = _scene()
    stock = ButterflyMujoco(params, model)
    stock.set_state(x0)
    phi = []
    for _ in range(5000):
        x = stock.get_state()
        phi.append(x[1])
        stock.data.ctrl[0] = law(x)
        mujoco.mj_step(model, stock.data, nstep=4)
        assert stock.data.ncon == 2
    np.testing.assert_allclose(phi, log.state[:5000, 1], rtol=0, atol=1e-5)
    assert phi[-1] - phi[0] > 3.0  # it went round


def test_rollout_in_threads_rolls_the_ball_as_a_step_loop():
    """mujoco.rollout on two threads from starts on the designed orbit (zero torque, 0.5 s):
    the same states as mj_step from each start, and the balls stay on the rims."""
    params = robot("report")
    orbit = plan(params, "designed")
    model = _scene()
    sim = ButterflyMujoco(params, model)
    kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
    starts = []
    for phi in (0.0, 1.5, 3.0):
        sim.set_state(orbit.state(np.array(phi)))
        state = np.empty(mujoco.mj_stateSize(model, kind))
        mujoco.mj_getState(model, sim.data, state, kind)
        starts.append(state)
    datas = [mujoco.MjData(model) for _ in range(2)]
    states, _ = mujoco.rollout.rollout(model, datas, np.array(starts), nstep=2000)
    for start, rolled in zip(starts, states, strict=True):
        data = mujoco.MjData(model)
        mujoco.mj_setState(model, data, start, kind)
        mujoco.mj_step(model, data, nstep=2000)
        final = np.empty_like(start)
        mujoco.mj_getState(model, data, final, kind)
        np.testing.assert_array_equal(rolled[-1], final)
        assert data.ncon == 2
