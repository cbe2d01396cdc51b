import numpy as np
import pytest

from butterfly_mj.model.analytic_sim import simulate_excessive, simulate_generalized
from butterfly_mj.model.dynamics import ball_kinematics, contact_forces

RNG = np.random.default_rng(42)
STATES = np.column_stack(
    [RNG.uniform(-np.pi, np.pi, 50), RNG.uniform(-np.pi, 3 * np.pi, 50), RNG.normal(0, 2, (50, 2))]
)


def test_mass_matrix_symmetric_positive_definite(gen_model):
    M = gen_model.mass_matrix(np.linspace(0, 2 * np.pi, 1001))
    np.testing.assert_array_equal(M, np.swapaxes(M, -1, -2))
    assert np.all(np.linalg.eigvalsh(M) > 0)


def test_mass_matrix_derivative_and_gravity_by_finite_differences(gen_model):
    phi, theta, h = np.linspace(0.1, 6.0, 30), np.linspace(-2, 2, 30), 1e-6
    dM = (gen_model.mass_matrix(phi + h) - gen_model.mass_matrix(phi - h)) / (2 * h)
    np.testing.assert_allclose(gen_model.mass_matrix_derivative(phi), dM, atol=1e-9)
    V = gen_model.potential_energy
    grad = np.stack(
        [
            (V(theta + h, phi) - V(theta - h, phi)) / (2 * h),
            (V(theta, phi + h) - V(theta, phi - h)) / (2 * h),
        ],
        axis=-1,
    )
    np.testing.assert_allclose(gen_model.gravity(theta, phi), grad, atol=1e-10)


def test_excessive_mass_matrix_partials_by_finite_differences(exc_model, geometry):
    s, w, h = np.linspace(0.0, geometry.perimeter, 25), np.linspace(-2e-3, 2e-3, 25), 1e-7
    M, Ms, Mw = exc_model.mass_matrix_and_partials(s, w)
    Ms_fd = (
        exc_model.mass_matrix_and_partials(s + h, w)[0]
        - exc_model.mass_matrix_and_partials(s - h, w)[0]
    ) / (2 * h)
    Mw_fd = (
        exc_model.mass_matrix_and_partials(s, w + h)[0]
        - exc_model.mass_matrix_and_partials(s, w - h)[0]
    ) / (2 * h)
    np.testing.assert_allclose(Ms, Ms_fd, atol=1e-9)
    np.testing.assert_allclose(Mw, Mw_fd, atol=1e-9)
    assert np.all(np.linalg.eigvalsh(M) > 0)


def test_excessive_reduces_to_generalized_kinetic_energy(gen_model, exc_model):
    q, dq = exc_model.from_generalized(STATES)
    np.testing.assert_allclose(exc_model.energy(q, dq), gen_model.energy(STATES), rtol=1e-12)


def test_energy_conserved_without_torque(gen_model):
    run = simulate_generalized(gen_model, [0.0, np.pi / 2, 0.0, 0.0], 10.0, sample_rate=200)
    kinetic = run.energy - gen_model.potential_energy(run.states[:, 0], run.states[:, 1])
    assert np.ptp(run.states[:, 0]) > 1.0  # plates and ball both move a lot
    assert np.max(np.abs(run.energy - run.energy[0])) <= 1e-8 * np.max(kinetic)


def test_energy_change_equals_torque_work(gen_model):
    def torque(t, x):
        return 0.02 * np.sin(2.0 * t) - 0.01 * x[2]

    run = simulate_generalized(gen_model, [0.1, 0.3, 0.0, 0.5], 5.0, torque=torque, sample_rate=200)
    gained = run.energy - run.energy[0]
    assert np.max(np.abs(gained)) > 1e-3  # the torque does real work
    np.testing.assert_allclose(gained, run.work, atol=1e-9 * np.max(np.abs(gained)))


def test_generalized_and_excessive_models_agree(gen_model, exc_model):
    x0 = [0.2, 0.4, -0.3, 1.0]

    def torque(t, x):
        return 0.01 * np.cos(3.0 * t)

    t = np.linspace(0.0, 5.0, 501)
    a = simulate_generalized(gen_model, x0, 5.0, torque=torque, t_eval=t)
    b = simulate_excessive(exc_model, x0, 5.0, torque=torque, t_eval=t)
    assert np.max(np.abs(a.states[:, :2] - b.states[:, :2])) <= 1e-6
    assert np.max(np.abs(b.constraint_error)) <= 1e-9


def test_multipliers_obey_newton_and_spin_equations(params, gen_model, exc_model):
    torque = RNG.normal(0.0, 0.02, len(STATES))
    acc = gen_model.accelerations(STATES, torque)
    Fn, Fs = contact_forces(exc_model, STATES, torque)
    kin = ball_kinematics(gen_model, STATES, acc)
    contact = params.m * kin["acc"] - params.m * np.array([0.0, -params.g])  # Newton
    scale = np.max(np.abs(contact))
    np.testing.assert_allclose(Fn, np.sum(contact * kin["n"], -1), atol=1e-12 * scale)
    np.testing.assert_allclose(Fs, np.sum(contact * kin["tau"], -1), atol=1e-12 * scale)
    R = params.effective_radius
    spin = params.J_b * (acc[:, 0] - kin["s_ddot"] / R) / R  # J_b omega_b' = R F_s
    np.testing.assert_allclose(Fs, spin, atol=1e-12 * scale)


def test_ball_at_rest_on_top_waist_weighs_mg(params, exc_model):
    Fn, Fs = contact_forces(exc_model, np.zeros(4), lock="theta")
    assert Fn == pytest.approx(params.m * params.g, rel=1e-12)
    assert abs(Fs) < 1e-15


def test_locks_hold(gen_model):
    held = simulate_generalized(gen_model, [0.0, 1.0, 0.0, 0.0], 1.0, lock="theta")
    assert np.all(held.states[:, 0] == 0.0) and np.ptp(held.states[:, 1]) > 0.1
    glued = simulate_generalized(gen_model, [0.0, 1.0, 0.0, 0.0], 1.0, lock="phi")
    assert np.all(glued.states[:, 1] == 1.0) and np.ptp(glued.states[:, 0]) > 0.1
