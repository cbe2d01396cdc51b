import numpy as np
import pytest
from scipy.interpolate import CubicSpline
from scipy.linalg import solve_continuous_are

from butterfly_mj.planning.presets import orbit_from_preset
from controllers.floquet import floquet, monodromy
from controllers.riccati_reference import solve_periodic_riccati
from controllers.transverse import TransverseModel


def test_constant_system_gives_the_algebraic_riccati_solution():
    """For time-invariant (A, B) the periodic solution is the ARE's (scipy, independent)."""
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.3, -0.2, 0.1]])
    B = np.array([0.0, 1.0, 0.5])
    t = np.linspace(0.0, 2.0, 50, endpoint=False)
    sol = solve_periodic_riccati(
        t, np.repeat(A[None], 50, 0), np.repeat(B[None], 50, 0), np.eye(3), 2.0, 2.0
    )
    X_are = solve_continuous_are(A, B[:, None], np.eye(3), np.array([[2.0]]))
    np.testing.assert_allclose(
        sol.X, np.repeat(X_are[None], sol.X.shape[0], 0), rtol=1e-8, atol=1e-9
    )


@pytest.fixture(scope="module")
def solved(params, geometry):
    orbit = orbit_from_preset(params, "surov2015")
    tm = TransverseModel(orbit)
    t, A, B = tm.linearization_in_time(4000)
    return orbit, t, A, B, solve_periodic_riccati(t, A, B, np.eye(3), 1.0, orbit.period)


def test_prde_residual_periodicity_and_definiteness(solved):
    _, _, _, _, sol = solved
    assert sol.residual <= 1e-8
    np.testing.assert_allclose(sol.X[-1], sol.X[0], rtol=1e-12)
    assert np.min(np.linalg.eigvalsh(sol.X)) > 0


def test_lqr_gains_stabilise_the_transverse_linearisation(solved):
    orbit, t, A, B, sol = solved
    T = orbit.period
    As = CubicSpline(np.append(t, T), np.concatenate([A, A[:1]]), bc_type="periodic")
    Bs = CubicSpline(np.append(t, T), np.concatenate([B, B[:1]]), bc_type="periodic")
    Ks = CubicSpline(sol.t, sol.K, bc_type="periodic")
    result = floquet(monodromy(lambda s: As(s) + np.outer(Bs(s), Ks(s)), T, 3), T)
    assert result.stable
    # Lyapunov decrease over one period: x0' X(0) x0 > x(T)' X(T) x(T) for the closed loop.
    x0 = np.array([1.0, -0.5, 0.2])
    xT = result.monodromy @ x0
    assert xT @ sol.X[-1] @ xT < x0 @ sol.X[0] @ x0
