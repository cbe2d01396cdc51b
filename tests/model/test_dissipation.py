"""The ball's dissipation (viscous spin damping, rolling resistance) in the two Lagrange models
and in MuJoCo: the generalized equations against the excessive model's KKT solve, the power
balance, the conservative path unchanged, and MuJoCo against the analytic model on fixed
plates."""

import numpy as np
import pytest

from butterfly_mj.model.analytic_sim import simulate_prescribed
from butterfly_mj.model.dynamics import (
    ExcessiveModel,
    GeneralizedModel,
    InertiaConstants,
    dissipation_terms,
    drift_and_input,
    geometry_columns,
)
from butterfly_mj.model.params import ParameterError, RobotParams, load_params
from butterfly_mj.model.robots import robot_params
from butterfly_mj.model.xp import SCALAR, VECTOR

DAMPED = RobotParams(ball_damping=2e-6, rolling_resistance=3e-4)
RNG = np.random.default_rng(7)
STATES = np.column_stack(
    [RNG.uniform(-3, 3, 300), RNG.uniform(-3, 3, 300), RNG.normal(0, 2, 300), RNG.normal(0, 3, 300)]
)
TORQUES = RNG.uniform(-0.01, 0.01, 300)


@pytest.mark.parametrize(
    "params",
    [DAMPED, RobotParams(ball_damping=5e-6), RobotParams(rolling_resistance=1e-3)],
    ids=["both", "damping", "rolling"],
)
def test_generalized_accelerations_equal_the_excessive_kkt_solve(params):
    """Two derivations: the generalized equations with the rolling resistance's F_n folded in
    (affine in theta'') against the excessive model, where F_n is a multiplier of the solve."""
    gen, exc = GeneralizedModel(params), ExcessiveModel(params)
    acc = gen.accelerations(STATES, TORQUES)
    q, dq = exc.from_generalized(STATES)
    ddq, lam = exc.solve(q, dq, TORQUES)
    geo = gen.geometry.evaluate(STATES[:, 1])
    ddphi = (ddq[:, 1] - geo.dds * STATES[:, 3] ** 2) / geo.ds  # s'' = s'' phi'^2 + s' phi''
    np.testing.assert_allclose(acc[:, 0], ddq[:, 0], atol=1e-10)
    np.testing.assert_allclose(acc[:, 1], ddphi, atol=1e-9)
    # the normal force the generalized equations use is the solve's multiplier
    k = InertiaConstants.of(params)
    cols = geometry_columns(geo)
    *_, fn0, fn_theta = dissipation_terms(k, cols, STATES[:, 0], STATES[:, 2], STATES[:, 3], VECTOR)
    np.testing.assert_allclose(fn0 + fn_theta * acc[:, 0], lam[:, 0], atol=1e-12)
    # the prescribed-motion equation and the inverse torque are the same second and first rows
    np.testing.assert_allclose(gen.ball_acceleration(STATES, acc[:, 0]), acc[:, 1], atol=1e-9)
    np.testing.assert_allclose(gen.inverse_torque(STATES, acc[:, 0]), TORQUES, atol=1e-14)


def test_power_balance_of_the_dissipation():
    """dE/dt (central differences of the energy along the motion) equals the input power plus
    the generalized dissipative forces' power, -c omega_b^2 - mu F_n |psi'| tanh(|psi'|/eps)."""
    gen = GeneralizedModel(DAMPED)
    x, u, h = STATES[:50], TORQUES[:50], 1e-6
    acc = gen.accelerations(x, u)
    ahead = np.column_stack([x[:, :2] + h * x[:, 2:], x[:, 2:] + h * acc])
    behind = np.column_stack([x[:, :2] - h * x[:, 2:], x[:, 2:] - h * acc])
    power = (gen.energy(ahead) - gen.energy(behind)) / (2 * h)
    k = InertiaConstants.of(DAMPED)
    geo = gen.geometry.evaluate(x[:, 1])
    q_th, q_ph, e, fn0, fn_th = dissipation_terms(
        k, geometry_columns(geo), x[:, 0], x[:, 2], x[:, 3], VECTOR
    )
    expected = u * x[:, 2] + q_th * x[:, 2] + (q_ph + e * (fn0 + fn_th * acc[:, 0])) * x[:, 3]
    np.testing.assert_allclose(power, expected, rtol=1e-5, atol=1e-9)
    # the dissipation never adds energy where the ball presses on the rims (F_n > 0)
    pressing = fn0 + fn_th * acc[:, 0] > 0
    assert pressing.sum() > 10
    assert np.all((expected - u * x[:, 2])[pressing] <= 0)


def test_zero_dissipation_runs_the_conservative_equations_bit_for_bit(params):
    """Dissipation coefficients of zero take the conservative branch: the same floats."""
    k = InertiaConstants.of(params)
    forced = InertiaConstants(**{**k.__dict__, "dissipative": True})
    geo = GeneralizedModel(params).geometry.evaluate(np.array(0.7))
    cols = tuple(float(c) for c in geometry_columns(geo))
    plain = drift_and_input(k, cols, 0.3, 0.5, -1.2, SCALAR)
    general = drift_and_input(forced, cols, 0.3, 0.5, -1.2, SCALAR)
    np.testing.assert_allclose(plain, general, rtol=1e-14)
    assert not RobotParams().dissipative and RobotParams().conservative() == RobotParams()


def test_dissipation_parameters_are_validated_and_round_trip(tmp_path):
    with pytest.raises(ParameterError, match="ball_damping: must be zero or positive"):
        RobotParams(ball_damping=-1e-7)
    with pytest.raises(ParameterError, match="rolling_resistance"):
        RobotParams().replace(rolling_resistance=float("nan"))
    path = tmp_path / "p.toml"
    path.write_text(DAMPED.to_toml("damped"))
    assert load_params(path) == DAMPED
    assert DAMPED.value_of("ball_damping") == 2e-6 and DAMPED.conservative().dissipative is False


@pytest.mark.parametrize(
    "change", [{"ball_damping": 3e-7}, {"rolling_resistance": 1e-4}], ids=["damping", "rolling"]
)
def test_mujoco_dissipates_as_the_analytic_model_on_fixed_plates(change):
    """The ball rocking on the NTNU robot's held plates loses a quarter of its swing energy per
    swing; MuJoCo (dof damping; the rolling-resistance torque) follows the analytic phi(t)."""
    from butterfly_mj.mujoco.drive import run_driven
    from butterfly_mj.mujoco.runtime import ButterflyMujoco

    params = robot_params("ntnu").replace(**change)
    sim = ButterflyMujoco.from_params(params)
    held = lambda t: (np.zeros_like(t),) * 3  # noqa: E731
    run = run_driven(sim, held, [0.0, 0.6, 0.0, 0.0], 1.5)
    t = run["t"][: len(run["state"])]
    analytic = simulate_prescribed(GeneralizedModel(params), held, 0.6, 0.0, t)
    conservative = simulate_prescribed(GeneralizedModel(params.conservative()), held, 0.6, 0.0, t)
    error = np.abs(run["state"][:, 1] - analytic[:, 1])
    effect = np.abs(conservative[:, 1] - analytic[:, 1])
    assert np.max(effect) > 0.05  # the dissipation changes the motion by far more than ...
    assert np.max(error) < 0.02 * np.max(effect) + 2e-3  # ... MuJoCo differs from the model
    assert np.min(run["contacts"]) >= 1
