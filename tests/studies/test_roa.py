import json

import numpy as np
import pytest

from butterfly_mj.cli import main
from butterfly_mj.errors import UserInputError
from butterfly_mj.mujoco.episode import EpisodeConfig, run_episode
from butterfly_mj.mujoco.runtime import ButterflyMujoco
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
    assert np.all(res.final_transverse_norm[:2] < 0.05)
    assert res.summary()["rest_attracted"] is True


def test_a_sweep_and_single_episodes_give_the_same_verdicts(params, designed, controller, mj_model):
    """One termination rule: batched sweeps and single episodes judge a start alike."""
    rng = np.random.default_rng(5)
    grid = report_grid(5)
    sample = np.vstack([grid[rng.choice(len(grid), 10, replace=False)], np.zeros(4)])
    config = EpisodeConfig(duration=3.0)
    res = sweep(params, mj_model, controller, sample, config=config, batch_size=4)
    sim = ButterflyMujoco(params, mj_model)
    single = [run_episode(sim, controller, x0, config).summary()["verdict"] for x0 in sample]
    assert res.sweep.verdict.tolist() == single
    assert len(set(single)) >= 2  # the sample holds attracted and failing starts


def test_cli_roa_small_grid(tmp_path):
    out = tmp_path / "roa.json"
    argv = ["roa", "--points", "3", "--duration", "3", "--json", str(out), "--no-progress"]
    assert main(argv + ["--log", str(tmp_path / "roa")]) == 0
    data = json.loads(out.read_text())
    assert data["n_initial"] == 135
    assert sum(data["verdicts"].values()) == 135
    assert data["n_attracted"] == data["verdicts"]["attracted"]
    # q = 0 at rest is on every odd grid and is attracted (the report's start-up claim)
    assert data["rest_attracted"] is True and data["n_attracted"] >= 1
    with np.load(tmp_path / "roa.npz") as log:
        assert log["verdict"].shape == (135,)
        assert np.sum(log["verdict"] == "attracted") == data["n_attracted"]
    assert main(["roa", "--duration", "0.5", "--no-progress"]) == 2
