"""Equilibria at rest: the model's own accelerations vanish there, the excessive model's
multiplier is m g, the analytic linearisation equals central differences of the model."""

import numpy as np
import pytest

from butterfly_mj.errors import UserInputError
from butterfly_mj.model.dynamics import ExcessiveModel, GeneralizedModel, contact_forces
from butterfly_mj.model.equilibria import equilibrium, equilibrium_family, linearize
from butterfly_mj.model.robots import robot_params

ROBOTS = ("report", "ntnu")
DISSIPATION = {"ball_damping": 2e-5, "rolling_resistance": 1e-4}


def _numeric_jacobians(model, state, torque, h=1e-6):
    def f(x, u):
        return np.concatenate([x[2:], model.accelerations(x, u)])

    A = np.column_stack([(f(state + h * e, torque) - f(state - h * e, torque)) / (2 * h)
                         for e in np.eye(4)])  # fmt: skip
    B = (f(state, torque + h) - f(state, torque - h)) / (2 * h)
    return A, B


@pytest.mark.parametrize("robot", ROBOTS)
def test_every_equilibrium_is_at_rest_with_the_ball_pressed_on_the_rim(robot):
    params = robot_params(robot)
    model, excessive = GeneralizedModel(params), ExcessiveModel(params)
    for eq in equilibrium_family(params, n=24):
        acc = model.accelerations(eq.state, eq.torque)
        assert np.abs(acc).max() < 1e-9
        fn, fs = contact_forces(excessive, eq.state, eq.torque)  # the multipliers, independently
        assert fn == pytest.approx(eq.normal_force, rel=1e-9)
        assert fn == pytest.approx(params.m * params.g, rel=1e-9)
        assert abs(fs) < 1e-12
        # the other root of the level-rim condition hangs the ball under the rim
        flipped = eq.state + np.array([np.pi, 0.0, 0.0, 0.0])
        assert contact_forces(excessive, flipped, -eq.torque)[0] < 0


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("dissipative", [False, True])
@pytest.mark.parametrize("where", ["waist", "lobe", 0.7, -2.1])
def test_the_analytic_linearisation_equals_central_differences(robot, dissipative, where):
    params = robot_params(robot)
    params = params.replace(**DISSIPATION) if dissipative else params
    eq = equilibrium(params, where)
    A, B = linearize(params, eq.theta, eq.phi)
    A_num, B_num = _numeric_jacobians(GeneralizedModel(params), eq.state, eq.torque)
    np.testing.assert_allclose(A, A_num, rtol=1e-5, atol=1e-5 * np.abs(A).max())
    np.testing.assert_allclose(B, B_num, rtol=1e-9, atol=1e-9 * np.abs(B).max())


@pytest.mark.parametrize("robot", ROBOTS)
def test_every_equilibrium_is_unstable_with_hamiltonian_eigenvalues(robot):
    """Conservative: the spectrum is symmetric about the imaginary axis, so no equilibrium is
    asymptotically stable and each has an eigenvalue with Re > 0 or a centre only."""
    for eq in equilibrium_family(robot_params(robot), n=24):
        ev = np.sort_complex(eq.eigenvalues)
        np.testing.assert_allclose(np.sort_complex(-ev), ev, atol=1e-6)
        assert not eq.stable
        assert eq.eigenvalues.real.max() > 0.1  # every one has an unstable mode


def test_the_waist_is_the_rest_state_and_needs_no_torque(params):
    eq = equilibrium(params, "waist")
    assert (eq.theta, eq.phi) == (0.0, 0.0)
    assert abs(eq.torque) < 1e-15


@pytest.mark.parametrize("bad", ["middle", "nan", "inf"])
def test_a_bad_equilibrium_is_refused_naming_the_option(params, bad):
    with pytest.raises(UserInputError, match="--equilibrium"):
        equilibrium(params, bad)
