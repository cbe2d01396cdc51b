import dataclasses

import numpy as np
import pytest
from scipy.linalg import expm, solve_discrete_are

from butterfly_mj.model.dynamics import GeneralizedModel
from butterfly_mj.model.sampled_sim import simulate_sampled
from controllers import EPISODE_Q
from controllers.lqr import TransverseLQR
from controllers.riccati_reference import periodic_splines
from controllers.riccati_sampled import discretize, solve_sampled_riccati
from controllers.synthesis import stabilize
from controllers.transverse import TransverseModel

A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.4, 0.1, -0.2]])
B = np.array([0.0, 1.0, 0.3])


def constant(matrix):
    return lambda t: np.broadcast_to(matrix, np.shape(t) + matrix.shape)


def test_discretisation_is_the_exact_zero_order_hold():
    """Phi = e^{A h}, G = int e^{A s} B ds (Van Loan's block exponential), for constant A, B."""
    data = discretize(constant(A), constant(B), 1.0, 0.01)
    block = np.zeros((4, 4))
    block[:3, :3], block[:3, 3] = A, B
    ex = expm(block * 0.01)
    np.testing.assert_allclose(data["Phi"][0], ex[:3, :3], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(data["G"][0], ex[:3, 3], rtol=1e-10, atol=1e-14)
    assert data["Phi"].shape == (100, 3, 3) and data["h"] == pytest.approx(0.01)


def test_periodic_discrete_riccati_of_a_constant_system_is_the_dare():
    h = 0.01
    data = discretize(constant(A), constant(B), 1.0, h, Q=np.eye(3), gamma=2.0)
    sol = solve_sampled_riccati(data, np.eye(3))
    P = solve_discrete_are(data["Phi"][0], data["G"][0][:, None], data["Qd"][0],
                           np.array([[data["Rd"][0]]]), s=data["Md"][0][:, None])  # fmt: skip
    np.testing.assert_allclose(sol.P[0], P, rtol=1e-7)
    # The DARE's own gain closes the loop x+ = (Phi - G K) x each hold: over the period's 100
    # holds the multipliers are its eigenvalues to the 100th power (magnitudes, sorted).
    Phi, G, Rd, Md = data["Phi"][0], data["G"][0][:, None], data["Rd"][0], data["Md"][0][:, None]
    K = np.linalg.solve(Rd + G.T @ P @ G, G.T @ P @ Phi + Md.T)
    expected = np.sort(np.abs(np.linalg.eigvals(Phi - G @ K)) ** 100)
    np.testing.assert_allclose(np.sort(np.abs(sol.multipliers)), expected, rtol=1e-6)


def _laws(orbit, hold):
    """The four digital laws that separate the two factors: gains from the periodic discrete
    Riccati equation of the exact ZOH discretisation or the continuous ones, each evaluated at
    the state read or at the state predicted half a hold ahead."""
    continuous = stabilize(orbit, Q=EPISODE_Q, gains="continuous")
    t, A, B = TransverseModel(orbit).linearization_in_time(4000)
    A_of, B_of = periodic_splines(t, A, B, orbit.period)
    data = discretize(A_of, B_of, orbit.period, hold, Q=EPISODE_Q, gamma=1.0)
    discrete = solve_sampled_riccati(data, continuous.X[0])
    K_c = continuous.controller
    K_d = TransverseLQR(orbit, orbit.phi_of_time(discrete.t), discrete.K)
    return {
        "discrete gains": K_d,
        "continuous gains": K_c,
        "discrete gains, predicted": dataclasses.replace(K_d, hold_period=hold),
        "continuous gains, predicted": dataclasses.replace(K_c, hold_period=hold),
    }


def _hold_residual(params, orbit, ctrl, hold):
    """Largest transverse-coordinate norm over the second period of a run started on the orbit,
    the control held for ``hold`` seconds (analytic model, exact ZOH)."""
    model = GeneralizedModel(params)
    run = simulate_sampled(model, ctrl, [orbit.state(np.array(0.0))], 2 * orbit.period,
                           control_period=hold)  # fmt: skip
    last = run.t >= run.t[-1] - orbit.period
    return float(np.max(np.linalg.norm(ctrl.transverse(run.states[0][last]), axis=1)))


def test_the_prediction_not_the_discrete_gains_removes_the_hold_residual(params, designed):
    """One factor at a time, 10 ms holds on the designed orbit (measured: 0.0500, 0.0478,
    0.00172, 0.00169): discrete Riccati gains alone leave the continuous law's O(h) residual;
    the half-hold prediction alone removes it (28 times smaller); both together are no better
    than the prediction alone. So the package's sampled law is the continuous gains at the
    predicted state, and stabilize(gains="sampled") is exactly that."""
    hold = 1e-2
    res = {name: _hold_residual(params, designed, law, hold)
           for name, law in _laws(designed, hold).items()}  # fmt: skip
    assert res["continuous gains"] > 0.02  # the known O(h) residual
    assert res["discrete gains"] == pytest.approx(res["continuous gains"], rel=0.25)
    assert res["continuous gains, predicted"] < res["continuous gains"] / 20
    assert res["discrete gains, predicted"] == pytest.approx(res["continuous gains, predicted"],
                                                             rel=0.05)  # fmt: skip
    shipped = stabilize(designed, Q=EPISODE_Q, gains="sampled", hold=hold).controller
    assert _hold_residual(params, designed, shipped, hold) == res["continuous gains, predicted"]


@pytest.mark.slow
def test_hold_residual_orders_in_the_hold_period(params, designed):
    """Halving h halves the continuous law's residual (order 1) and quarters the predicted
    law's (order 2)."""
    ratios = {}
    for name in ("continuous gains", "continuous gains, predicted"):
        r = [_hold_residual(params, designed, _laws(designed, h)[name], h) for h in (1e-2, 5e-3)]
        ratios[name] = r[0] / r[1]
    assert ratios["continuous gains"] == pytest.approx(2.0, rel=0.15)
    assert ratios["continuous gains, predicted"] == pytest.approx(4.0, rel=0.25)


def test_sampled_gains_report_complex_exponents(designed):
    """The lifted loop's multipliers are complex (a conjugate pair on the designed orbit): the
    exponents keep their imaginary parts, exp(lambda T) gives the multipliers back."""
    result = stabilize(designed).floquet
    assert np.any(np.abs(result.multipliers.imag) > 0)
    np.testing.assert_allclose(np.exp(result.exponents * designed.period), result.multipliers,
                               rtol=1e-9, atol=0)  # fmt: skip
    assert sorted(result.exponents.imag) == pytest.approx(sorted(-result.exponents.imag))
