import json

import numpy as np
import pytest

from butterfly_mj.cli import main
from butterfly_mj.errors import UserInputError
from butterfly_mj.mujoco.batch import BatchRunner
from butterfly_mj.mujoco.runtime import load_model
from butterfly_mj.studies.roa import report_grid, sweep
from controllers.lqr import orbit_from_preset
from controllers.synthesis import stabilize


def test_report_grid_is_eq_5_2():
    grid = report_grid(11)
    assert grid.shape == (5 * 11**3, 4)
    assert np.any(np.all(grid == 0.0, axis=1))  # q = 0 at rest is on the grid
    np.testing.assert_allclose(sorted(set(grid[:, 1])), np.pi / 4 * np.arange(-2, 3))
    assert grid[:, 0].min() == pytest.approx(-np.pi) and grid[:, 2].max() == pytest.approx(10)
    with pytest.raises(UserInputError):
        report_grid(0)


def test_sweep_classifies_known_states(params):
    orbit = orbit_from_preset(params, "designed")
    ctrl = stabilize(orbit, Q=np.diag([1.0, 1.0, 10.0])).controller
    states = np.vstack(
        [
            np.zeros(4),  # at rest: the report's start-up claim
            orbit.state(np.array(0.0)),  # on the orbit
            [np.pi, 0.0, 0.0, 0.0],  # plates upside down: the ball hangs and falls
        ]
    )
    model = load_model(params)
    res = sweep(lambda n: BatchRunner(params, model, n), ctrl, states, duration=12.0, batch_size=2)
    assert res.attracted.tolist() == [True, True, False]
    assert res.lost_contact[2] and np.all(res.final_transverse_norm[:2] < 0.05)
    assert res.summary()["rest_attracted"] is True


def test_cli_roa_small_grid(tmp_path):
    out = tmp_path / "roa.json"
    assert (
        main(["roa", "--points", "3", "--duration", "3", "--json", str(out), "--no-progress"]) == 0
    )
    data = json.loads(out.read_text())
    assert data["n_initial"] == 135 and 0 <= data["n_attracted"] <= 135
    assert main(["roa", "--duration", "0.5", "--no-progress"]) == 2
