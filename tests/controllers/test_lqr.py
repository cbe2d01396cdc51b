import numpy as np
import pytest
from scipy.linalg import expm

from butterfly_mj.errors import UserInputError
from butterfly_mj.model.dynamics import GeneralizedModel
from butterfly_mj.planning.feasibility import invariance_torque
from controllers.floquet import floquet, monodromy
from controllers.gramian import controllability_gramian
from controllers.lqr import TransverseLQR
from controllers.synthesis import stabilize
from controllers.transverse import TransverseModel


@pytest.fixture(scope="module")
def designed_pair(designed):
    """Continuous-time gains: the identities below are those of the continuous law (the
    sampled-data law evaluates it half a hold period ahead)."""
    return designed, stabilize(designed, gains="continuous")


def test_controller_equals_feedback_linearisation_with_gains(designed_pair):
    """The hot-path table implementation agrees with the model-based one."""
    orbit, result = designed_pair
    ctrl, tm = result.controller, TransverseModel(orbit)
    rng = np.random.default_rng(3)
    phi = rng.uniform(-2, 9, 40)
    xp = rng.normal(0, 0.05, (40, 3))
    states = tm.state(phi, xp)
    gains = np.array(
        [
            np.interp(
                np.mod(p - orbit.phi0, 2 * np.pi),
                np.mod(orbit.phi_of_time(result.t) - orbit.phi0, 2 * np.pi)[:-1],
                result.K[:-1, 0],
            )
            for p in phi
        ]
    )
    u_table = ctrl(states)
    np.testing.assert_allclose(ctrl.transverse(states), xp, atol=1e-9)
    K = ctrl.gains_at(phi)
    # The gains, given at sample times, are tabulated against phi*(t): same values at phi.
    np.testing.assert_allclose(K[:, 0], gains, rtol=2e-3)
    u_model = tm.torque(states, np.sum(K * xp, axis=1))
    np.testing.assert_allclose(u_table, u_model, rtol=1e-8, atol=1e-12)
    # Vectorised over many states = one at a time.
    np.testing.assert_allclose([ctrl(s) for s in states], u_table, rtol=1e-12)


def test_on_the_orbit_the_torque_keeps_the_vhc_invariant(params, designed_pair):
    orbit, result = designed_pair
    phi = np.linspace(0, 2 * np.pi, 50)
    expected = invariance_torque(GeneralizedModel(params), orbit, phi)
    np.testing.assert_allclose(result.controller(orbit.state(phi)), expected, atol=1e-9)


def test_torque_limit_saturates(designed_pair):
    orbit, result = designed_pair
    limited = TransverseLQR(orbit, orbit.phi_of_time(result.t), result.K, torque_limit=1e-3)
    u = limited(np.column_stack([np.linspace(-1, 1, 30), np.zeros(30), np.zeros(30), np.zeros(30)]))
    assert np.max(np.abs(u)) <= 1e-3 and np.any(np.abs(u) == 1e-3)
    with pytest.raises(ValueError, match="torque_limit"):
        TransverseLQR(orbit, result.t, result.K, torque_limit=-1.0)


def _closed_loop_multipliers(orbit, result):
    """Floquet multipliers of the transverse linearisation under the tabulated gains, computed
    here from the controller's own table (independent of the synthesis' check)."""
    tm = TransverseModel(orbit)

    def A_cl(t):
        phi = orbit.phi_of_time(np.array(t))
        A, B = tm.linearization(phi)
        return A + np.outer(B, result.controller.gains_at(phi))

    return np.abs(floquet(monodromy(A_cl, orbit.period, 3), orbit.period).multipliers)


@pytest.mark.parametrize(
    ("solver", "kwargs"),
    [
        ("reference", {}),
        ("lmi", {"fourier": 16, "samples": 400}),
        pytest.param("lyapunov", {}, marks=pytest.mark.slow),
    ],
)
def test_every_solver_stabilises(surov, solver, kwargs):
    result = stabilize(surov, solver=solver, **kwargs)
    # The controller's table stabilises the linearisation (computed afresh from the table), and
    # the open loop, with multipliers 1, 1, 1, is not stable: the gains do the work.
    assert np.max(_closed_loop_multipliers(surov, result)) < 0.5
    assert np.all(result.gramian_eigenvalues > 0)  # controllable on [0, T]
    summary = result.summary()
    assert summary["solver"] == solver and len(summary["floquet_multipliers_abs"]) == 3
    if solver == "lyapunov":
        assert max(summary["lifted_multipliers_abs"]) <= 0.97**200 * 1.01


def test_the_lmi_gap_shrinks_with_M_as_measured(surov):
    """The convex method's lower bound converges slowly in M (BENCHMARKS.md: 43 % at M = 10,
    11.5 % at M = 20, 0.19 % at M = 40 on surov2015): pinned within a factor of 1.5."""
    gaps = [
        stabilize(surov, solver="lmi", fourier=M, samples=1000).lmi_gap_to_reference
        for M in (10, 20)
    ]
    assert 0.43 / 1.5 < gaps[0] < 0.43 * 1.5
    assert 0.115 / 1.5 < gaps[1] < 0.115 * 1.5


def test_bad_weights_are_rejected(designed_pair):
    orbit, _ = designed_pair
    with pytest.raises(UserInputError, match="--Q"):
        stabilize(orbit, Q=-np.eye(3))
    with pytest.raises(UserInputError, match="--gamma"):
        stabilize(orbit, gamma=0.0)


def test_gramian_of_a_constant_system_by_matrix_exponentials():
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.4, 0.1, -0.2]])
    B = np.array([0.0, 1.0, 0.3])
    T = 1.5
    s = np.linspace(0, T, 3001)
    integrand = np.array([expm(-A * x) @ np.outer(B, B) @ expm(-A * x).T for x in s])
    expected = np.trapezoid(integrand, s, axis=0)
    W = controllability_gramian(lambda t: A, lambda t: B, T, 3)
    np.testing.assert_allclose(W, expected, rtol=1e-6, atol=1e-9)


def test_torque_and_transverse_share_one_lookup_with_the_same_numbers(controller, designed):
    """The sweep's combined call gives exactly the separate calls' floats."""
    rng = np.random.default_rng(3)
    x = designed.state(rng.uniform(0, 2 * np.pi, 50)) + rng.normal(0, 0.05, (50, 4))
    u, x_perp = controller.torque_and_transverse(x)
    np.testing.assert_array_equal(u, controller(x))
    np.testing.assert_array_equal(x_perp, controller.transverse(x))
