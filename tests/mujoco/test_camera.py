import numpy as np
import pytest

from butterfly_mj.errors import UserInputError
from butterfly_mj.model.dynamics import GeneralizedModel
from butterfly_mj.mujoco.camera import BallCamera, CameraInTheLoop
from butterfly_mj.mujoco.episode import EpisodeConfig, run_episode
from butterfly_mj.mujoco.runtime import ButterflyMujoco
from butterfly_mj.planning.presets import orbit_from_preset
from controllers.synthesis import stabilize


@pytest.fixture(scope="module")
def setup(params):
    orbit = orbit_from_preset(params, "designed")
    sim = ButterflyMujoco.from_params(params)
    return orbit, sim


def test_camera_finds_the_ball_to_a_millimetre(setup):
    orbit, sim = setup
    cam = BallCamera(sim.model, width=640, height=480)
    errors = []
    for phi in np.linspace(0, 2 * np.pi, 12, endpoint=False):
        sim.set_state(orbit.state(np.array(phi)))
        x, y = cam.measure(sim.data)
        errors.append(
            np.hypot(x - sim.data.qpos[sim.ball_qpos], y - sim.data.qpos[sim.ball_qpos + 1])
        )
    cam.close()
    assert max(errors) < 1e-3  # 1 px is ~1 mm here


def test_camera_in_the_loop_tracks_phi(setup, params):
    orbit, sim = setup
    ctrl = stabilize(orbit, Q=np.diag([1.0, 1.0, 10.0])).controller
    model = GeneralizedModel(params)
    cil = CameraInTheLoop(
        ctrl,
        BallCamera(sim.model, width=320, height=240),
        sim.data,
        rate_hz=30.0,
        predictor=lambda x, u: float(model.accelerations(x, u)[1]),
    )
    log = run_episode(sim, cil, orbit.state(np.array(0.0)), EpisodeConfig(duration=1.5))
    err = np.array(cil.errors)
    assert cil.frames == 45 and cil.misses == 0
    assert np.sqrt(np.mean(err[500:, 1] ** 2)) < 0.01  # phi from the camera, not from MuJoCo
    assert log.terminated_reason is None
    assert cil.describe()["sensor"] == "camera"


def test_camera_rejects_bad_settings(setup):
    orbit, sim = setup
    with pytest.raises(UserInputError):
        CameraInTheLoop(lambda x: 0.0, None, sim.data, rate_hz=0.0)
    with pytest.raises(UserInputError, match="camera"):
        BallCamera(sim.model, camera="oblique")
