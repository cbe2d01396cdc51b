"""The sliding-mode orbital controllers: the surface is invariant with the slow Floquet modes'
multipliers, s follows the reaching law in the nonlinear loop, the laws hold the orbits in
MuJoCo, and the super-twisting memory is per simulation."""

import json

import numpy as np
import pytest

from butterfly_mj.cli import main
from butterfly_mj.model.dynamics import GeneralizedModel
from butterfly_mj.model.sampled_sim import simulate_sampled
from butterfly_mj.mujoco.episode import EpisodeConfig, run_episode
from butterfly_mj.mujoco.files import load_model
from butterfly_mj.mujoco.runtime import ButterflyMujoco
from butterfly_mj.mujoco.sweep import run_sweep
from butterfly_mj.planning.orbit import start_state
from butterfly_mj.runs.timestep import auto_timestep
from controllers import EPISODE_Q, stabilize
from controllers.orbital import orbital_controller
from controllers.smc import sliding_mode


@pytest.fixture(scope="module")
def smc(controller):
    return sliding_mode(controller, "smc")


def test_the_surface_is_invariant_and_carries_the_slow_floquet_modes(smc):
    surface = smc.surface
    assert surface.invariance_error < 1e-8
    assert surface.periodicity_error < 1e-6
    full = np.sort(np.abs(surface.closed_loop_multipliers))
    # the restricted flow's multipliers (computed on the plane) are the closed loop's two slow
    # ones (of the full monodromy): two computations agree
    np.testing.assert_allclose(np.sort(np.abs(surface.surface_multipliers)), full[1:], rtol=1e-6)
    assert np.abs(surface.surface_multipliers).max() < 1.0
    assert surface.exponent == pytest.approx(np.log(full[0]) / smc.orbit.period, rel=1e-9)
    assert surface.sigma_B.min() > 0.0


def test_at_the_lqr_rate_the_boundary_layer_law_is_the_lqr(controller, smc, designed):
    same = sliding_mode(controller, "smc", rate=-smc.surface.exponent, layer=1.0)
    rng = np.random.default_rng(5)
    states = designed.state(rng.uniform(0, 2 * np.pi, 64)) + rng.normal(0, 1e-3, (64, 4))
    np.testing.assert_allclose(same(states), controller(states), rtol=0, atol=1e-12)


def _decay_rate(law, designed, params):
    """The slope of log |s| over 0.05-0.25 s of the analytic digital loop, off the orbit."""
    x0 = designed.state(np.array([1.0])) + np.array([[0.002, 0.0, 0.0, 0.0]])
    run = simulate_sampled(GeneralizedModel(params), law, x0, 0.3)
    surface = law if hasattr(law, "sliding_variable") else sliding_mode(law, "smc")
    s = np.abs(surface.sliding_variable(run.states[0]))
    pick = (run.t > 0.05) & (run.t < 0.25)
    return np.polyfit(run.t[pick], np.log(s[pick]), 1)[0]


def test_s_decays_at_the_reaching_rate_in_the_nonlinear_loop(controller, smc, designed, params):
    """Inside the layer s' = -rate s; under the LQR s' = lambda_f s (the surface's construction):
    measured on the nonlinear model, not the linearisation it was built on."""
    assert _decay_rate(smc, designed, params) == pytest.approx(-smc.rate, rel=0.1)
    assert _decay_rate(controller, designed, params) == pytest.approx(smc.surface.exponent,
                                                                      rel=0.1)  # fmt: skip


@pytest.mark.parametrize("kind", ["smc", "smc-twisting"])
@pytest.mark.parametrize("vhc", ["designed", "surov2015"])
def test_the_sliding_mode_laws_hold_the_orbits_in_mujoco(kind, vhc, designed, surov, params):
    orbit = designed if vhc == "designed" else surov
    law = orbital_controller(stabilize(orbit, Q=EPISODE_Q).controller, kind)
    sim = ButterflyMujoco.from_params(params, timestep=auto_timestep(orbit))
    log = run_episode(sim, law, start_state(orbit, "orbit"), EpisodeConfig(duration=20.0),
                      period_s=orbit.period)  # fmt: skip
    s = log.summary()
    assert s["verdict"] == "attracted" and s["contact_drops"] == 0
    if vhc == "designed":
        assert s["transverse_norm_last_period"] <= 0.01  # the bar
    else:
        assert s["transverse_norm_last_period"] <= 0.02


def test_super_twisting_memory_is_per_simulation(controller, designed, params):
    """A batch equals the same starts one at a time, also when some end early and the batch's
    rows shrink; and two episodes in a row start from a cleared memory."""
    law = sliding_mode(controller, "smc-twisting")
    rng = np.random.default_rng(2)
    starts = designed.state(rng.uniform(0, 2 * np.pi, 4)) + rng.normal(0, 0.02, (4, 4))
    starts[1] = [3.0, 0.0, 0.0, 0.0]  # upside down: ends at once
    model = GeneralizedModel(params)
    batch = simulate_sampled(model, law, starts, 0.5, unilateral=True)
    assert batch.lost_contact[1] and not batch.lost_contact[[0, 2, 3]].any()
    for i in (0, 2, 3):
        alone = simulate_sampled(model, law, starts[i : i + 1], 0.5, unilateral=True)
        np.testing.assert_array_equal(alone.states[0], batch.states[i])
    mj = load_model(params, timestep=0.001)
    sweep = run_sweep(params, mj, law, starts[[0, 2]], EpisodeConfig(duration=0.5))
    sim = ButterflyMujoco(params, mj)
    for j, i in enumerate((0, 2)):
        for _ in range(2):  # twice: the second run does not inherit the first's memory
            alone = run_episode(sim, law, starts[i], EpisodeConfig(duration=0.5)).summary()
            assert alone["torque_peak_Nm"] == pytest.approx(sweep.torque_peak_Nm[j], rel=1e-9)


def test_the_cli_runs_and_refuses_the_controllers(tmp_path, capsys):
    out = tmp_path / "ep.json"
    assert main(["episode", "--controller", "smc", "--duration", "2", "--json", str(out),
                 "--no-progress"]) == 0  # fmt: skip
    assert json.loads(out.read_text())["verdict"] == "attracted"
    assert main(["stabilize", "--controller", "none", "--no-progress"]) == 2
    assert "--controller none" in capsys.readouterr().err
    argv = ["simulate", "--controller", "smc-twisting", "--gains", "continuous", "--no-progress"]
    assert main(argv) == 2
    assert "digital loop" in capsys.readouterr().err
    assert main(["episode", "--controller", "pid"]) == 2
    assert "invalid choice: 'pid'" in capsys.readouterr().err
