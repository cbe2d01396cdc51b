"""The linear periodic response to a constant phi bias against the nonlinear analytic closed
loop with the same biased measurement (two independent computations)."""

import numpy as np
from scipy.integrate import solve_ivp

from controllers import EPISODE_Q
from controllers.sensitivity import bias_sensitivity
from controllers.synthesis import stabilize
from controllers.transverse import TransverseModel


def test_the_linear_bias_response_matches_the_nonlinear_closed_loop(designed, gen_model):
    ctrl = stabilize(designed, Q=EPISODE_Q, gains="continuous").controller
    linear = bias_sensitivity(designed, ctrl)
    assert linear["periodic_closure"] < 1e-6
    bias = 0.5e-3

    def rhs(t, x):
        u = float(ctrl(x + np.array([0.0, bias, 0.0, 0.0])))
        acc = gen_model.accelerations(x, u)
        return [x[2], x[3], acc[0], acc[1]]

    T = designed.period
    x0 = designed.state(np.array(designed.phi0))
    run = solve_ivp(rhs, (0.0, 6 * T), x0, rtol=1e-9, atol=1e-11, max_step=0.01)
    last = run.t >= 5 * T
    _, x_perp = TransverseModel(designed).coordinates(run.y[:, last].T)
    nonlinear = np.max(np.linalg.norm(x_perp, axis=1)) / (1e3 * bias)
    assert abs(nonlinear / linear["per_mrad"] - 1) < 0.1
