"""The engine's rim contact against the tangent-box path (two independent implementations of
the exact rim contact: a C narrow phase, and boxes re-posed by the runtime before every step)."""

import numpy as np
import pytest

import controllers
from butterfly_mj.api import plan, robot
from butterfly_mj.mujoco import rim_contact
from butterfly_mj.mujoco.episode import EpisodeConfig, run_episode
from butterfly_mj.mujoco.files import load_model
from butterfly_mj.mujoco.runtime import ButterflyMujoco

pytestmark = pytest.mark.skipif(not rim_contact.installed(), reason="no engine rim contact")


@pytest.mark.slow
@pytest.mark.parametrize(("name", "vhc"), [("report", "designed"), ("report", "surov2015"),
                                           ("ntnu", "ntnu")])  # fmt: skip
def test_ten_seconds_of_closed_loop_agree_on_both_contact_paths(name, vhc):
    """Both paths from the same start on the orbit, 10 s of closed loop: phi within 1e-5 rad,
    F_n within 1e-4 m g (measured: 1e-11 rad and 1e-8 m g), no contact drop on either."""
    params = robot(name)
    orbit = plan(params, vhc)
    gains = controllers.stabilize(orbit, Q=controllers.EPISODE_Q)
    logs = []
    for tangent in (False, True):
        model = load_model(params)
        if tangent:
            rim_contact.use_tangent_boxes(model)
        sim = ButterflyMujoco(params, model)
        assert sim.engine_contact != tangent
        config = EpisodeConfig(duration=10.0)
        logs.append(run_episode(sim, gains.controller, orbit.state(np.array(0.0)), config))
    engine, boxes = logs
    assert engine.summary()["contact_drops"] == boxes.summary()["contact_drops"] == 0
    np.testing.assert_allclose(engine.state[:, 1], boxes.state[:, 1], rtol=0, atol=1e-5)
    mg = params.m * params.g
    np.testing.assert_allclose(engine.Fn.sum(axis=1), boxes.Fn.sum(axis=1), rtol=0, atol=1e-4 * mg)
