import numpy as np
import pytest

from butterfly_mj.errors import UserInputError
from butterfly_mj.model.dynamics import GeneralizedModel
from butterfly_mj.model.sampled_sim import simulate_sampled
from controllers.implemented import implemented_multipliers
from controllers.synthesis import ControlSettings, stabilize
from controllers.transverse import TransverseModel

# A weak input weight, so the loop's multipliers (about 0.05) are large enough to be measured by
# a finite difference of the nonlinear loop over one period (at gamma = 1 they are 1e-4).
GAMMA = 1000.0


def _measured_dominant(orbit, law, hold, start_time, delta=1e-5):
    """|dominant transverse multiplier| of the nonlinear held-torque loop: perturb (phi, y, y', z)
    by +-delta at a sample instant on the orbit, run one period of holds (RK4 in 4 substeps, not
    the linearisation's 1 ms steps), difference the end states in the same coordinates."""
    coords = TransverseModel(orbit)
    model = GeneralizedModel(orbit.reduced.params, orbit.reduced.geometry)
    n = round(orbit.period / hold)
    h = orbit.period / n
    starts = np.concatenate([delta * np.eye(4), -delta * np.eye(4)])
    starts[:, 0] += orbit.phi_of_time(start_time)
    run = simulate_sampled(model, law, coords.state(starts[:, 0], starts[:, 1:]), n * h,
                           control_period=h, substeps=4, unilateral=False)  # fmt: skip
    phi, x_perp = coords.coordinates(run.states[:, -1])
    end = np.column_stack([phi, x_perp])
    J = (end[:4] - end[4:]).T / (2 * delta)
    values = np.sort(np.abs(np.linalg.eigvals(J)))[::-1]
    # The largest is the phase's (near 1); the next the dominant transverse multiplier.
    assert abs(values[0] - 1.0) < 0.2
    return values[1]


@pytest.mark.parametrize(("hold", "starts"), [(0.01, 4), (0.001, 1)])
def test_implemented_multipliers_are_those_of_the_running_loop(surov, hold, starts):
    """The reported multiplier of the held-torque loop agrees within 2 % with one measured on
    the nonlinear loop over one period (at 10 ms from 4 start phases, which spread by 0.4 %;
    measured 0.0519-0.0521 against 0.0524). The v-held lifting (the textbook sampled-data
    analysis) misses the held torque by 10 % at 10 ms (0.0469) and agrees at 1 ms."""
    result = stabilize(surov, gamma=GAMMA, hold=hold)
    law = result.controller
    reported = implemented_multipliers(surov, law, hold)
    period = surov.period
    measured = [_measured_dominant(surov, law, hold, k * period / 4) for k in range(starts)]
    dominant = abs(reported.transverse[0])
    assert dominant == pytest.approx(np.mean(measured), rel=0.02)
    assert max(measured) - min(measured) <= 0.02 * dominant
    assert abs(reported.phase) == pytest.approx(1.0, abs=0.05 if hold > 0.005 else 0.002)
    v_held = result.extra["sampled_multipliers_abs"][0]
    if hold > 0.005:
        assert abs(v_held / np.mean(measured) - 1) > 0.05
    else:
        assert v_held == pytest.approx(np.mean(measured), rel=0.02)
    # The JSON carries the same numbers.
    assert result.extra["implemented_multipliers_abs"][0] == pytest.approx(dominant, rel=1e-12)


def test_a_continuous_law_has_a_neutral_phase(designed):
    """As the hold shrinks the loop tends to the continuous one: the phase multiplier tends to 1
    (its distance from 1 falls by about 100x from 10 ms to 1 ms, O(h^2)) and the transverse
    multipliers to the continuous Floquet multipliers."""
    result = stabilize(designed, gamma=100.0, hold=0.001)
    fine = implemented_multipliers(designed, result.controller, 0.001)
    floquet = np.sort(np.abs(result.floquet.multipliers))[::-1]
    np.testing.assert_allclose(np.abs(fine.transverse), floquet, rtol=0.02)
    coarse = stabilize(designed, gamma=100.0, hold=0.01)
    coarse_multipliers = implemented_multipliers(designed, coarse.controller, 0.01)
    assert abs(abs(fine.phase) - 1) < 0.05 * abs(abs(coarse_multipliers.phase) - 1)


def test_implemented_multipliers_refuse_a_bad_hold(designed):
    law = stabilize(designed).controller
    for hold in (0.0, -1e-3, float("nan"), designed.period):
        with pytest.raises(UserInputError, match="hold"):
            implemented_multipliers(designed, law, hold)


def test_the_sliding_mode_loop_reports_its_own_multipliers(designed):
    """The boundary-layer law keeps the LQR loop's slow multipliers and drives the fast one far
    faster (it acts on the surface of the slow Floquet subspace); super-twisting's integral is
    a state one hold does not see, so it reports none."""
    key = "implemented_multipliers_abs"
    lqr = stabilize(designed).extra[key]
    smc = stabilize(designed, ControlSettings(controller="smc")).extra[key]
    np.testing.assert_allclose(smc[:2], lqr[:2], rtol=0.02)
    assert smc[2] < 1e-3 * lqr[2]
    assert key not in stabilize(designed, ControlSettings(controller="smc-twisting")).extra


def test_the_loop_without_multipliers_steps_the_same_states(designed, gen_model):
    """``forces=False`` (what the linearisation uses) changes nothing but F_n, and is refused
    where the contact is judged on F_n."""
    law = stabilize(designed).controller
    phi = np.array([designed.phi0, designed.phi0 + 1.0])
    x0 = TransverseModel(designed).state(phi, np.array([[0.01, 0.0, 0.05], [0.0, -0.02, 0.0]]))
    kw = {"control_period": 1e-3, "unilateral": False}
    full = simulate_sampled(gen_model, law, x0, 0.2, **kw)
    bare = simulate_sampled(gen_model, law, x0, 0.2, forces=False, **kw)
    assert np.array_equal(full.states, bare.states) and np.all(np.isnan(bare.Fn))
    assert np.all(np.isfinite(full.Fn))
    with pytest.raises(UserInputError, match="forces"):
        simulate_sampled(gen_model, law, x0, 0.2, forces=False)
