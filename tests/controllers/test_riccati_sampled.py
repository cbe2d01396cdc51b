import numpy as np
import pytest
from scipy.linalg import expm, solve_discrete_are

from butterfly_mj.model.dynamics import GeneralizedModel
from butterfly_mj.model.sampled_sim import simulate_sampled
from controllers import EPISODE_Q
from controllers.riccati_sampled import discretize, solve_sampled_riccati
from controllers.synthesis import stabilize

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


def _hold_residual(params, orbit, gains, hold):
    """Largest transverse-coordinate norm over the second period of a run started on the orbit,
    the control held for ``hold`` seconds (analytic model, exact ZOH)."""
    model = GeneralizedModel(params)
    ctrl = stabilize(orbit, Q=EPISODE_Q, gains=gains, hold=hold).controller
    run = simulate_sampled(model, ctrl, [orbit.state(np.array(0.0))], 2 * orbit.period,
                           control_period=hold)  # fmt: skip
    last = run.t >= run.t[-1] - orbit.period
    return float(np.max(np.linalg.norm(ctrl.transverse(run.states[0][last]), axis=1)))


def test_sampled_gains_remove_the_hold_residual(params, designed):
    """Held for 10 ms, the continuous law leaves a residual of order h (the hold acts like a
    delay of half a period); the sampled-data controller (discrete gains, its law evaluated
    mid-period) leaves one of order h^2, here 20 times smaller."""
    continuous = _hold_residual(params, designed, "continuous", 1e-2)
    sampled = _hold_residual(params, designed, "sampled", 1e-2)
    assert continuous > 0.02  # the known O(h) residual: 0.0046 at 1 ms
    assert sampled < continuous / 20


@pytest.mark.slow
def test_hold_residual_orders_in_the_hold_period(params, designed):
    """Halving h halves the continuous law's residual (order 1) and quarters the sampled-data
    controller's (order 2)."""
    ratios = {
        g: _hold_residual(params, designed, g, 1e-2) / _hold_residual(params, designed, g, 5e-3)
        for g in ("continuous", "sampled")
    }
    assert ratios["continuous"] == pytest.approx(2.0, rel=0.15)
    assert ratios["sampled"] == pytest.approx(4.0, rel=0.25)


def test_sampled_gains_report_complex_exponents(designed):
    """The lifted loop's multipliers are complex (a conjugate pair on the designed orbit): the
    exponents keep their imaginary parts, exp(lambda T) gives the multipliers back."""
    result = stabilize(designed).floquet
    assert np.any(np.abs(result.multipliers.imag) > 0)
    np.testing.assert_allclose(np.exp(result.exponents * designed.period), result.multipliers,
                               rtol=1e-9, atol=0)  # fmt: skip
    assert sorted(result.exponents.imag) == pytest.approx(sorted(-result.exponents.imag))
