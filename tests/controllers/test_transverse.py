import numpy as np
import pytest

from butterfly_mj.planning.orbit import plan_orbit
from butterfly_mj.planning.presets import PRESETS, make_vhc
from butterfly_mj.planning.reduced import ReducedDynamics
from controllers.floquet import floquet, monodromy
from controllers.transverse import TransverseModel


@pytest.fixture(scope="module", params=["surov2015", "designed"])
def transverse(request, params, geometry):
    p = PRESETS[request.param]
    vhc, phidot0 = make_vhc(p.family, p.a, p.b, geometry), p.phidot0
    return TransverseModel(plan_orbit(ReducedDynamics(params, vhc, geometry), 0.0, phidot0))


def test_coordinates_round_trip_and_vanish_on_the_orbit(transverse):
    rng = np.random.default_rng(1)
    states = np.column_stack(
        [rng.normal(0, 1, 20), rng.uniform(-3, 9, 20), rng.normal(0, 2, (20, 2))]
    )
    phi, xp = transverse.coordinates(states)
    np.testing.assert_allclose(transverse.state(phi, xp), states, atol=1e-12)
    phi = np.linspace(0, 2 * np.pi, 30)
    _, on = transverse.coordinates(transverse.orbit.state(phi))
    np.testing.assert_allclose(on, 0.0, atol=1e-12)


def test_integral_of_motion_coordinates(transverse):
    rng = np.random.default_rng(4)
    phi = rng.uniform(0, 2 * np.pi, 20)
    xp = np.column_stack([rng.normal(0, 0.1, (20, 2)), rng.uniform(-0.2, 0.5, 20)])
    states = transverse.state(phi, xp)
    p2, xi = transverse.coordinates_integral(states)
    np.testing.assert_allclose(transverse.state_from_integral(p2, xi), states, atol=1e-12)
    # I and z vanish together: I = (phi'* + z)^2 - phi'*^2 = 2 phi'* z + z^2.
    z = 1e-3
    near = transverse.state(phi, np.column_stack([np.zeros((20, 2)), np.full(20, z)]))
    _, xi = transverse.coordinates_integral(near)
    v = transverse.orbit.phidot(phi)
    np.testing.assert_allclose(xi[:, 2], 2 * v * z + z * z, atol=1e-8)


def test_feedback_linearisation_gives_double_integrator(transverse):
    rng = np.random.default_rng(2)
    phi = rng.uniform(0, 2 * np.pi, 15)
    xp = rng.normal(0, 0.05, (15, 3))
    v = rng.normal(0, 1, 15)
    state = transverse.state(phi, xp)
    u = transverse.torque(state, v)
    acc = transverse.model.accelerations(state, u)
    _, d1, d2 = transverse.orbit.vhc.evaluate(phi)
    ydd = acc[:, 0] - d2 * state[:, 3] ** 2 - d1 * acc[:, 1]
    np.testing.assert_allclose(ydd, v, atol=1e-9)


def test_linearisation_matches_finite_differences(transverse):
    phi = np.linspace(0.05, 6.2, 25)
    A, B = transverse.linearization(phi)
    h = 1e-6
    zero = np.zeros((phi.size, 3))
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        fd = (
            transverse.transverse_rhs(phi, zero + e, 0.0)
            - transverse.transverse_rhs(phi, zero - e, 0.0)
        ) / (2 * h)
        np.testing.assert_allclose(fd, A[:, :, j], atol=1e-6 * (1 + np.abs(A[:, :, j]).max()))
    fd = (transverse.transverse_rhs(phi, zero, h) - transverse.transverse_rhs(phi, zero, -h)) / (
        2 * h
    )
    np.testing.assert_allclose(fd, B, atol=1e-6 * (1 + np.abs(B).max()))
    np.testing.assert_allclose(transverse.transverse_rhs(phi, zero, 0.0), 0.0, atol=1e-9)


def test_open_loop_multipliers_are_one(transverse):
    """Conservative zero dynamics and a double integrator: multipliers 1, 1, 1 (DESIGN.md)."""
    orbit = transverse.orbit

    def A_of_t(t):
        return transverse.linearization(orbit.phi_of_time(np.array(t)))[0]

    result = floquet(monodromy(A_of_t, orbit.period, 3), orbit.period)
    np.testing.assert_allclose(np.abs(result.multipliers), 1.0, atol=1e-6)
    assert not result.stable
