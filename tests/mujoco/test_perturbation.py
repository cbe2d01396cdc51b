"""The batched runner's actuation and disturbance perturbations: the delay line and the torque
resolution against their definitions, impulses against the angular-momentum balance about the
hinge, and no perturbation equal to none at all."""

import numpy as np
import pytest

from butterfly_mj.mujoco.batch import BatchRunner
from butterfly_mj.mujoco.episode import EpisodeConfig
from butterfly_mj.mujoco.sweep import Perturbation, _Actuation, _Kicks, run_sweep


def test_the_delay_line_applies_each_torque_its_delay_later():
    delay = np.array([0, 1, 3])
    line = _Actuation(delay, None, 3)
    computed = np.random.default_rng(0).normal(size=(8, 3))
    alive = np.arange(3)
    applied = np.array([line.applied(computed[k], k, alive) for k in range(8)])
    for i, d in enumerate(delay):
        np.testing.assert_array_equal(applied[d:, i], computed[: 8 - d, i])
        assert np.all(applied[:d, i] == 0.0)  # nothing has arrived yet
    # a shrinking live set keeps each episode's own line
    line = _Actuation(delay, None, 3)
    out = [line.applied(computed[k], k, alive) for k in range(4)]
    out.append(line.applied(computed[4, [2]], 4, np.array([2])))
    assert out[-1][0] == computed[1, 2]


def test_the_torque_resolution_rounds_to_its_multiples():
    quantum = np.array([0.0, 1e-3, 2.5e-4])
    q = _Actuation(None, quantum, 3)
    u = np.random.default_rng(1).uniform(-0.01, 0.01, (50, 3))
    out = np.array([q.quantize(row, np.arange(3)) for row in u])
    np.testing.assert_array_equal(out[:, 0], u[:, 0])
    for j in (1, 2):
        steps = out[:, j] / quantum[j]
        np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)
        assert np.all(np.abs(out[:, j] - u[:, j]) <= quantum[j] / 2 + 1e-15)


def _hinge_momentum(runner: BatchRunner) -> np.ndarray:
    """Angular momentum of plates and ball about the hinge (world z) [N m s]."""
    p = runner.params
    q, v = runner.qpos, runner.qvel
    b = runner.ball
    x, y, vx, vy = q[:, b.x], q[:, b.y], v[:, b.vx], v[:, b.vy]
    # the ball's spin about world z: its body angular velocity (qvel) turned into the world
    qw, qx, qy, qz = q[:, b.quat].T
    om = v[:, b.omega]
    wz = 2 * (qx * qz - qw * qy) * om[:, 0] + 2 * (qy * qz + qw * qx) * om[:, 1]
    wz = wz + (1 - 2 * (qx * qx + qy * qy)) * om[:, 2]
    return p.J_p * v[:, runner._hv] + p.m * (x * vy - y * vx) + p.J_b * wz


def test_an_impulse_changes_the_angular_momentum_about_the_hinge_by_its_moment(params, mj_model):
    """Contact forces are internal and the hinge's reaction has no moment about the hinge: over
    the blow's step the system's angular momentum changes by the blow's moment (ball: r x J;
    plates: L) plus gravity's (measured: to 2e-7 relative)."""
    n = 4
    runner = BatchRunner(params, mj_model, n, 1)
    runner.set_states([[0.0, 0.3, 0.0, 0.5], [0.2, -1.0, 0.5, 1.0], [0.0, 2.0, 0.0, 0.0],
                       [-0.3, 0.8, -1.0, 2.0]])  # fmt: skip
    rng = np.random.default_rng(2)
    ball = rng.normal(scale=1e-4, size=(n, 2))
    plates = rng.normal(scale=1e-4, size=n)
    kicks = _Kicks(Perturbation(ball_impulse=ball, plate_impulse=plates, impulse_time=np.zeros(n)),
                   runner, 1e-3)  # fmt: skip
    ids = np.arange(n)
    runner.update_contact_geometry(ids)
    before = _hinge_momentum(runner)
    x, y = runner.qpos[:, runner.ball.x].copy(), runner.qpos[:, runner.ball.y].copy()
    kicks.start(0, ids)
    runner.advance(np.zeros(n), ids)
    kicks.stop()
    dt = float(mj_model.opt.timestep)
    expected = x * ball[:, 1] - y * ball[:, 0] + plates - params.m * params.g * x * dt
    np.testing.assert_allclose(_hinge_momentum(runner) - before, expected, rtol=1e-6, atol=0)
    assert np.all(runner.batch.bind("qfrc_applied") == 0.0)  # the blow lasted one step


def test_zero_perturbations_change_nothing(params, mj_model, controller, designed):
    states = designed.state(np.array([0.0, 1.0, 2.0]))
    config = EpisodeConfig(duration=0.3, judge_window_s=0.1)
    plain = run_sweep(params, mj_model, controller, states, config).columns()
    zero = Perturbation(delay_periods=np.zeros(3, dtype=np.int64), torque_quantum=np.zeros(3),
                        ball_impulse=np.zeros((3, 2)), plate_impulse=np.zeros(3),
                        impulse_time=np.full(3, 0.1))  # fmt: skip
    same = run_sweep(params, mj_model, controller, states, config, perturbation=zero).columns()
    for name, values in plain.items():
        if name != "states":
            np.testing.assert_array_equal(values, same[name], err_msg=name)


def test_a_delay_of_many_periods_destabilises_what_none_keeps(params, mj_model, controller,
                                                              designed):  # fmt: skip
    states = designed.state(np.array([0.5, 0.5]))
    config = EpisodeConfig(duration=3.0)
    res = run_sweep(params, mj_model, controller, states, config,
                    perturbation=Perturbation(delay_periods=np.array([0, 150])))  # fmt: skip
    assert res.verdict[0] == "attracted" and res.verdict[1] != "attracted"


def test_an_impulse_needs_its_time():
    with pytest.raises(ValueError, match="impulse_time"):
        Perturbation(ball_impulse=np.zeros((1, 2)))
