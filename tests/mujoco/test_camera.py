import math

import numpy as np
import pytest

from butterfly_mj.errors import UserInputError
from butterfly_mj.mujoco.camera import BallCamera, phi_in_plate_frame
from butterfly_mj.mujoco.runtime import ButterflyMujoco


@pytest.fixture(scope="module")
def sim(params):
    return ButterflyMujoco.from_params(params)


def _ball_phi(sim, theta):
    x, y = sim.data.xpos[sim.model.body("ball").id][:2]
    return phi_in_plate_frame(theta, float(x), float(y), 0.0)


def test_the_detector_reads_phi_to_a_milliradian_without_bias(sim):
    """Random plate and ball angles at 640 x 480: phi from the image against MuJoCo's ball
    centre, rms <= 1 mrad and |bias| <= 0.2 mrad (the camera issue's bars)."""
    cam = BallCamera(sim.model, width=640, height=480)
    rng = np.random.default_rng(3)
    errors = []
    for _ in range(60):
        theta, phi = rng.uniform(-math.pi, math.pi), rng.uniform(0, 2 * math.pi)
        sim.set_state([theta, phi, 0.0, 0.0])
        found = cam.locate(cam.image(sim.data))
        seen = phi_in_plate_frame(theta, found.x, found.y, _ball_phi(sim, theta))
        errors.append(seen - _ball_phi(sim, theta))
        assert len(found.points) >= BallCamera.MIN_POINTS  # the fitted, not the fallback, circle
    cam.close()
    e = np.array(errors)
    assert np.sqrt(np.mean(e**2)) <= 1e-3
    assert abs(np.mean(e)) <= 0.2e-3


def test_a_frame_shows_the_state_after_the_step_not_before(sim):
    """With the plates spinning at 20 rad/s (5 mrad per 0.25 ms step), a frame rendered right
    after mj_step sees the ball where MuJoCo's state is now, not at the step's start."""
    cam = BallCamera(sim.model, width=640, height=480)
    sim.set_state([0.0, 0.4, 20.0, 0.0])
    for _ in range(4):
        sim.step(0.0)
    theta = float(sim.data.qpos[sim.hinge_qpos])
    found = cam.locate(cam.image(sim.data))
    seen = phi_in_plate_frame(theta, found.x, found.y, 0.4)
    assert abs(seen - _ball_phi(sim, theta)) < 2e-3
    cam.close()


def test_camera_refuses_a_camera_not_looking_down(sim):
    with pytest.raises(UserInputError, match="camera"):
        BallCamera(sim.model, camera="oblique")
