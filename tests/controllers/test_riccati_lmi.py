import numpy as np
import pytest

from butterfly_mj.planning.presets import orbit_from_preset
from controllers.riccati_lmi import is_half_periodic, solve_lmi, solve_lmi_cvxpy
from controllers.riccati_reference import solve_periodic_riccati
from controllers.transverse import TransverseModel


@pytest.fixture(scope="module")
def problem(params):
    orbit = orbit_from_preset(params, "surov2015")
    t, A, B = TransverseModel(orbit).linearization_in_time(2000)
    ref = solve_periodic_riccati(t, A, B, np.eye(3), 1.0, orbit.period)
    return orbit, t, A, B, ref


def test_vectorised_assembly_equals_cvxpy_statement(problem):
    orbit, t, A, B, _ = problem
    a = solve_lmi(t, A, B, np.eye(3), 1.0, orbit.period, fourier=3, samples=40, symmetric=False)
    b = solve_lmi_cvxpy(t, A, B, np.eye(3), 1.0, orbit.period, fourier=3, samples=40)
    assert np.trace(a.coefficients[0]) == pytest.approx(np.trace(b.coefficients[0]), rel=1e-6)
    tt = np.linspace(0, orbit.period, 50)
    np.testing.assert_allclose(a.X(tt), b.X(tt), rtol=1e-4, atol=1e-4 * np.abs(b.X(tt)).max())


def test_symmetry_is_detected_and_halving_changes_nothing(problem):
    orbit, t, A, B, _ = problem
    assert is_half_periodic(t, A, B, orbit.period)
    full = solve_lmi(t, A, B, np.eye(3), 1.0, orbit.period, fourier=8, samples=200, symmetric=False)
    half = solve_lmi(t, A, B, np.eye(3), 1.0, orbit.period, fourier=8, samples=200, symmetric=True)
    # With T/2-periodic data the optimum has only even harmonics: same objective.
    assert np.trace(half.coefficients[0]) == pytest.approx(np.trace(full.coefficients[0]), rel=1e-5)


def test_lmi_solution_is_a_lower_bound_converging_in_M(problem):
    """Any X with R(X) >= 0 satisfies X <= X+ (Sec. 4.2.3); the bound tightens as M grows."""
    orbit, t, A, B, ref = problem
    gaps = []
    for M in (6, 16):
        sol = solve_lmi(t, A, B, np.eye(3), 1.0, orbit.period, fourier=M, samples=600)
        X = sol.X(ref.t)
        lowest = np.min(np.linalg.eigvalsh(ref.X - X))
        assert lowest >= -1e-4 * np.max(np.abs(ref.X))
        gaps.append(
            np.max(np.linalg.norm(ref.X - X, axis=(1, 2)) / np.linalg.norm(ref.X, axis=(1, 2)))
        )
    assert gaps[1] < gaps[0]
