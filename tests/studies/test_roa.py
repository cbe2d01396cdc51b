import json

import numpy as np
import pytest

from butterfly_mj.cli import main
from butterfly_mj.errors import UserInputError
from butterfly_mj.mujoco.episode import EpisodeConfig, run_episode
from butterfly_mj.mujoco.files import load_model
from butterfly_mj.mujoco.runtime import ButterflyMujoco
from butterfly_mj.outcome import METRICS
from butterfly_mj.studies.roa import report_grid, sweep


def test_report_grid_is_eq_5_2():
    grid = report_grid(11)
    assert grid.shape == (5 * 11**3, 4)
    assert np.any(np.all(grid == 0.0, axis=1))  # q = 0 at rest is on the grid
    np.testing.assert_allclose(sorted(set(grid[:, 1])), np.pi / 4 * np.arange(-2, 3))
    assert grid[:, 0].min() == pytest.approx(-np.pi) and grid[:, 2].max() == pytest.approx(10)
    with pytest.raises(UserInputError):
        report_grid(0)


@pytest.mark.slow
def test_sweep_classifies_known_states(params, designed, controller, mj_model):
    states = np.vstack(
        [
            np.zeros(4),  # at rest: the report's start-up claim
            designed.state(np.array(0.0)),  # on the orbit
            [np.pi, 0.0, 0.0, 0.0],  # plates upside down: the ball hangs and falls
        ]
    )
    res = sweep(params, mj_model, controller, states, config=EpisodeConfig(12.0), batch_size=2)
    assert res.attracted.tolist() == [True, True, False]
    assert res.sweep.verdict[2] in ("lost_contact", "ball_fell", "slip")  # it falls off
    assert np.all(res.transverse_norm_final[:2] < 0.05)
    assert res.summary()["rest_attracted"] is True


def test_a_sweep_and_single_episodes_give_the_same_outcomes(params, designed, controller, mj_model):
    """One outcome: a batched sweep and single episodes (each its own log, judged by the
    recorder fed whole traces) give every start the same verdict and the same metrics row
    to 1e-9 (the force is read two ways: from the ball's acceleration and from the solver's
    contact forces). The one exception is an episode that ends by slipping (here one from
    theta' = -10, phi' = 10 rad/s, ended at 6 ms): the sweep projects its force and slip on
    the posed tangent, three Newton steps warm-started from each runner's own last pose, and on
    a ball that far off rolling the two agree to 1e-5 relative (measured 1.2e-6)."""
    rng = np.random.default_rng(5)
    grid = report_grid(5)
    sample = np.vstack([grid[rng.choice(len(grid), 10, replace=False)], np.zeros(4)])
    config = EpisodeConfig(duration=3.0)
    res = sweep(params, mj_model, controller, sample, config=config, batch_size=4)
    sim = ButterflyMujoco(params, mj_model)
    single = [run_episode(sim, controller, x0, config).outcome() for x0 in sample]
    verdicts = [o.verdict[0] for o in single]
    assert res.sweep.verdict.tolist() == verdicts
    assert len(set(verdicts)) >= 2  # the sample holds attracted and failing starts
    for name in METRICS[1:]:
        values = np.concatenate([getattr(o, name) for o in single])
        ours = getattr(res.sweep, name)
        slipped = (res.sweep.verdict == "slip") & (name in ("Fn_min_N", "slip_max"))
        np.testing.assert_allclose(ours[~slipped], values[~slipped], rtol=0, atol=1e-9,
                                   err_msg=name)  # fmt: skip
        np.testing.assert_allclose(ours[slipped], values[slipped], rtol=1e-5, atol=1e-9,
                                   err_msg=name)  # fmt: skip
        if name != "time_to_converge_s":  # NaN unless attracted
            assert np.isfinite(values).any(), name  # compared, not NaN to NaN


def test_cli_roa_small_grid(tmp_path, params, controller):
    out = tmp_path / "roa.json"
    argv = ["roa", "--points", "3", "--duration", "3", "--json", str(out), "--no-progress"]
    assert main(argv + ["--log", str(tmp_path / "roa")]) == 0
    data = json.loads(out.read_text())
    assert data["n_initial"] == 135
    assert sum(data["verdicts"].values()) == 135
    # q = 0 at rest is on every odd grid and is attracted (the report's start-up claim)
    assert data["rest_attracted"] is True and data["n_attracted"] >= 1
    with np.load(tmp_path / "roa.npz") as log:
        states, verdicts = log["states"], log["verdict"]
    assert verdicts.shape == (135,) and np.sum(verdicts == "attracted") == data["n_attracted"]
    # The campaign's verdicts, re-judged apart: single episodes from an attracted start and
    # two failing ones get the verdicts the worker processes gave them.
    sim = ButterflyMujoco(params, load_model(params, timestep=data["timestep_s"]))
    picks = [
        np.flatnonzero(verdicts == "attracted")[0],
        *np.flatnonzero(verdicts != "attracted")[:2],
    ]
    for i in picks:
        log = run_episode(sim, controller, states[i], EpisodeConfig(duration=3.0))
        assert log.outcome().verdict[0] == verdicts[i], i
    assert main(["roa", "--duration", "0.5", "--no-progress"]) == 2
