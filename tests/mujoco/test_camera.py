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


def test_the_max_margin_circle_recovers_a_rasterised_disc_far_below_a_pixel():
    """Discs drawn by the pixel-centre rule (as a frame without multisampling is): the pairs of
    pixels across the edge pin the centre to 0.02 px rms (measured), a least-squares circle
    through the pairs' midpoints to 0.055 px."""
    from butterfly_mj.mujoco.camera import _algebraic_circle, _max_margin_circle

    rng = np.random.default_rng(7)
    v, u = np.mgrid[0:64, 0:64].astype(float)
    err_lp, err_lsq, err_r = [], [], []
    for _ in range(100):
        cu, cv, r = 32 + rng.uniform(-1, 1), 32 + rng.uniform(-1, 1), rng.uniform(12, 20)
        disc = np.hypot(u - cu, v - cv) < r
        inner, outer = [], []
        for du, dv in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            edge = disc & ~np.roll(np.roll(disc, -dv, axis=0), -du, axis=1)
            ys, xs = np.nonzero(edge)
            inner.append(np.column_stack([xs, ys]))
            outer.append(np.column_stack([xs + du, ys + dv]))
        inner, outer = np.concatenate(inner).astype(float), np.concatenate(outer).astype(float)
        guess = _algebraic_circle(0.5 * (inner + outer))
        fu, fv, fr = _max_margin_circle(inner, outer, guess)
        err_lp.append(np.hypot(fu - cu, fv - cv))
        err_lsq.append(np.hypot(guess[0] - cu, guess[1] - cv))
        err_r.append(fr - r)
    rms = lambda e: float(np.sqrt(np.mean(np.square(e))))  # noqa: E731
    assert rms(err_lp) < 0.035 and rms(err_r) < 0.02
    assert rms(err_lsq) > 1.8 * rms(err_lp)
