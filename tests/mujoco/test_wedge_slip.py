"""MuJoCo on the wedge's friction limit (:mod:`butterfly_mj.model.friction`): below it the
slip MuJoCo reports is the soft contact's creep, which halves with the time step and does not
depend on the friction coefficient; past it the ball slips at any step. Closed loop from the
orbit, 3 s, surov2015 members of the report robot."""

import numpy as np
import pytest

import controllers
from butterfly_mj.api import plan, robot
from butterfly_mj.mujoco.episode import EpisodeConfig, run_episode
from butterfly_mj.mujoco.runtime import ButterflyMujoco
from butterfly_mj.mujoco.settings import ContactSettings
from butterfly_mj.planning.feasibility import orbit_feasibility


def _slip_max(params, orbit, dt, friction=1.0):
    gains = controllers.stabilize(orbit, Q=controllers.EPISODE_Q)
    sim = ButterflyMujoco.from_params(params, contact=ContactSettings.for_timestep(dt))
    sim.model.pair_friction[:, :2] = friction  # the ball-rim pairs' sliding friction only
    config = EpisodeConfig(duration=3.0, slip_threshold=1.0)  # measured, not judged, here
    log = run_episode(sim, gains.controller, orbit.state(np.array(orbit.phi0)), config)
    assert log.summary()["terminated_reason"] is None
    return float(np.max(np.abs(log.slip[log.t > 0.05])))


@pytest.mark.slow
def test_below_the_wedge_limit_mujoco_creeps_and_past_it_the_ball_slips():
    params = robot("report")
    held = plan(params, "surov2015", phidot0=1.35)  # in-plane 1.34, mu needed 0.875
    past = plan(params, "surov2015", phidot0=1.40)  # in-plane 1.94, mu needed 1.27
    assert (
        orbit_feasibility(held)["mu_required_max"]
        < 1
        < orbit_feasibility(held)["friction_ratio_max"]
    )
    assert orbit_feasibility(past)["mu_required_max"] > 1
    coarse, fine = 1.25e-4, 6.25e-5
    # held: first order in the step (measured 17.2 and 8.3 mm/s)
    held_coarse, held_fine = _slip_max(params, held, coarse), _slip_max(params, held, fine)
    assert held_coarse / held_fine > 1.7
    assert held_fine < 0.01  # below the episodes' slip rule
    # well inside the cone the creep does not depend on mu (the soft friction row's creep is
    # set by its force and impedance; mu only bounds the force): mu needed 0.65, measured
    # 8.04 and 8.03 mm/s at mu = 1 and 2
    inside = plan(params, "surov2015", phidot0=1.30)
    at_one = _slip_max(params, inside, coarse)
    assert _slip_max(params, inside, coarse, friction=2.0) == pytest.approx(at_one, rel=0.02)
    # past the limit: a slip that the finer step does not remove (measured 129 and 100 mm/s)
    past_coarse, past_fine = _slip_max(params, past, coarse), _slip_max(params, past, fine)
    assert past_fine > 0.05 and past_coarse / past_fine < 1.5
