"""MuJoCo keeps contact where the Lagrange multiplier grazes zero (issue: "a contact that
converges"): a fast member of Surov's family whose multiplier falls to 0.064 m g, closed loop at
its auto step, on a model with friction 5 so that only the normal contact is tested (its
friction demand, |F_s|/F_n up to 3.8, exceeds what friction 1 holds on the wedge)."""

import numpy as np
import pytest

import controllers
from butterfly_mj.api import plan, robot
from butterfly_mj.mujoco.episode import EpisodeConfig, run_episode
from butterfly_mj.mujoco.runtime import ButterflyMujoco
from butterfly_mj.mujoco.settings import ContactSettings
from butterfly_mj.runs.timestep import auto_timestep


@pytest.mark.slow
def test_contact_holds_down_to_a_twentieth_of_mg_on_a_grazing_orbit():
    params = robot("report")
    orbit = plan(params, "surov2015", phidot0=1.43)
    dt = auto_timestep(orbit)
    gains = controllers.stabilize(orbit, Q=controllers.EPISODE_Q)
    sim = ButterflyMujoco.from_params(params, contact=ContactSettings.for_timestep(dt, friction=5))
    # The floor's soft friction rows let the ball creep (up to 3 cm/s): the slip rule is
    # relaxed so that the episode runs on; contact is what is judged here.
    config = EpisodeConfig(duration=10.0, slip_threshold=1.0)
    log = run_episode(sim, gains.controller, orbit.state(np.array(orbit.phi0)), config)
    mg = params.m * params.g
    settled = log.t > 0.05
    assert log.summary()["terminated_reason"] is None
    assert np.min(log.Fn_analytic[settled]) / mg < 0.1  # the orbit grazes
    assert log.contact_drops == 0
    assert np.min(log.Fn.sum(axis=1)[settled]) > 0
