"""MuJoCo's own linearisation (mjd_transitionFD, reduced to the generalized coordinates) against
the analytic one at the named equilibria: the issue's bar, 1 % per entry or 1e-6 absolute."""

import numpy as np
import pytest

from butterfly_mj.model.equilibria import equilibrium, linearize
from butterfly_mj.model.robots import robot_params
from butterfly_mj.mujoco.linearize import mujoco_linearization


@pytest.mark.parametrize("robot", ["report", "ntnu"])
@pytest.mark.parametrize("where", ["waist", "lobe"])
@pytest.mark.parametrize("timestep", [0.001, 0.00025])
def test_mujoco_linearisation_equals_the_analytic_one(robot, where, timestep):
    params = robot_params(robot)
    eq = equilibrium(params, where)
    A, B = linearize(params, eq.theta, eq.phi)
    A_mj, B_mj = mujoco_linearization(params, eq.state, eq.torque, timestep=timestep)
    for ours, theirs in ((A, A_mj), (B, B_mj)):
        bound = np.maximum(0.01 * np.abs(ours), 1e-6)
        assert np.all(np.abs(theirs - ours) <= bound), np.abs(theirs - ours) / bound
