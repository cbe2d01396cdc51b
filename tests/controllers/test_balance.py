"""The balancing LQR: the discrete Riccati identity, a stable sampled loop, the law's fast path,
and its region-of-attraction estimate against the nonlinear analytic closed loop."""

import numpy as np
import pytest

from butterfly_mj.errors import UserInputError
from butterfly_mj.model.dynamics import GeneralizedModel
from butterfly_mj.model.robots import robot_params
from butterfly_mj.model.sampled_sim import simulate_sampled
from controllers.balance import BALANCE_Q, BALANCE_R, design_balance, discretize


@pytest.mark.parametrize("robot", ["report", "ntnu"])
@pytest.mark.parametrize("where", ["waist", "lobe"])
def test_the_gains_satisfy_the_riccati_identity_and_stabilise(robot, where):
    law = design_balance(robot_params(robot), where)
    A_d, B_d = discretize(law.A, law.B, law.hold_period)
    closed = A_d - np.outer(B_d, law.gain)
    Q = np.diag(BALANCE_Q)
    # P = Q + K' R K + A_cl' P A_cl: the cost-to-go of the closed loop
    rhs = Q + BALANCE_R * np.outer(law.gain, law.gain) + closed.T @ law.P @ closed
    np.testing.assert_allclose(law.P, rhs, rtol=1e-8, atol=1e-8 * np.abs(law.P).max())
    assert np.abs(law.closed_loop_multipliers()).max() < 1.0
    # the open loop it stabilises is unstable
    assert np.abs(np.linalg.eigvals(A_d)).max() > 1.0


def test_the_fast_path_equals_the_vector_law_and_holds_the_equilibrium_torque(params):
    law = design_balance(params, "lobe", torque_limit=0.05)
    rng = np.random.default_rng(3)
    states = law.equilibrium.state + rng.normal(scale=0.05, size=(50, 4))
    vector = law(states)
    single = [law.torque_from_floats(*x) for x in states.tolist()]
    np.testing.assert_allclose(vector, single, rtol=0, atol=1e-15)
    assert np.abs(vector).max() <= 0.05
    assert law(law.equilibrium.state) == pytest.approx(law.equilibrium.torque, abs=1e-15)
    assert np.all(law.transverse(law.equilibrium.state) == 0.0)


def test_starts_inside_the_estimated_region_are_balanced_by_the_analytic_loop(params):
    law = design_balance(params, "waist", torque_limit=0.1)
    roa = law.region_of_attraction(samples=1000, seed=1)
    assert roa["level"] > 0
    rng = np.random.default_rng(7)
    w = rng.standard_normal((40, 4))
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    L = np.linalg.cholesky(np.linalg.inv(law.P))
    starts = law.equilibrium.state + 0.95 * np.sqrt(roa["level"]) * w @ L.T
    run = simulate_sampled(GeneralizedModel(params), law, starts, 8.0, unilateral=True)
    assert not run.lost_contact.any()
    final = np.abs(run.states[:, -1] - law.equilibrium.state).max()
    assert final < 1e-4
    # and V never grew along the way (the estimate's own claim, on states it did not sample)
    V = law.lyapunov(run.states)
    assert np.all(np.diff(V, axis=1) <= 1e-12 * V[:, :1])


@pytest.mark.parametrize("bad", [dict(Q=(1, 1, 1)), dict(Q=(0, 0, 0, 0)), dict(R=0.0),
                                 dict(R=float("nan")), dict(control_rate=-1.0)])  # fmt: skip
def test_bad_weights_are_refused_by_name(params, bad):
    with pytest.raises(UserInputError, match=next(iter(bad))):
        design_balance(params, "waist", **bad)
