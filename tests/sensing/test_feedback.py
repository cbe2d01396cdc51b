"""Output feedback against MuJoCo's state: the velocity the estimate is shifted onto."""

import numpy as np

from butterfly_mj.mujoco.runtime import ButterflyMujoco
from butterfly_mj.sensing.ekf import BallEKF


def test_phi_positions_lead_mujocos_phi_dot_by_the_semi_implicit_rule(params, designed, controller):
    """The central difference of MuJoCo's phi positions equals its projected phi' plus h/2 times
    (phi'' minus the straight-step curvature -2 (d ln|rho|/d phi) phi' (phi' - theta')), to a
    small fraction of what h/2 phi'' alone leaves (EstimatedFeedback._position_lead)."""
    sim = ButterflyMujoco.from_params(params)
    sim.set_state(designed.state(np.array([0.3]))[0])
    h, u, states = sim.model.opt.timestep, 0.0, []
    for k in range(8000):  # 2 s of physics steps, the torque held over each control period
        x = sim.read_state()
        u = float(controller(np.array(x))) if k % 4 == 0 else u
        states.append(x)
        sim.step(u)
    th, phi, dth, dphi = np.array(states).T
    lead = (phi[2:] - phi[:-2]) / (2 * h) - dphi[1:-1]
    phiddot = (dphi[2:] - dphi[:-2]) / (2 * h)
    left = lead - 0.5 * h * phiddot
    ekf = BallEKF(params, dt=1e-3, sigma_phi=1e-3, geometry=sim.geometry)
    slope = np.array([ekf.radius_slope(p) for p in phi[1:-1]])
    curvature = -2.0 * slope * dphi[1:-1] * (dphi[1:-1] - dth[1:-1])
    rms = lambda r: float(np.sqrt(np.mean(r**2)))  # noqa: E731
    assert rms(left) > 1e-5  # the term matters: comparable to the estimate's error budget
    assert rms(left + 0.5 * h * curvature) < 0.02 * rms(left)


def test_the_radius_slope_is_the_derivative_of_log_rho(params, geometry):
    ekf = BallEKF(params, dt=1e-3, sigma_phi=1e-3, geometry=geometry)
    phi = np.linspace(0.0, 2 * np.pi, 13)[:-1] + 0.1
    log_r = lambda p: np.log(np.hypot(*geometry.evaluate(p).rho.T))  # noqa: E731
    numeric = (log_r(phi + 1e-6) - log_r(phi - 1e-6)) / 2e-6
    slope = np.array([ekf.radius_slope(p) for p in phi])
    np.testing.assert_allclose(slope, numeric, rtol=1e-4, atol=1e-6)
    assert np.ptp(slope) > 0.5  # the figure-eight: the distance from the hinge varies strongly


def test_the_motor_waits_for_a_first_frame_that_finds_the_ball(params, geometry, controller):
    """A dropped first frame is no error: the torque stays 0 until a frame finds the ball,
    which then initialises the estimate; a camera that never finds it is refused."""
    import pytest

    from butterfly_mj.errors import UserInputError
    from butterfly_mj.sensing.camera_model import CameraModel, ModelledCamera
    from butterfly_mj.sensing.feedback import EstimatedFeedback

    class Blind(ModelledCamera):
        def __init__(self, misses: int | None, **kw) -> None:
            super().__init__(**kw)
            self.misses_left = misses

        def measure_state(self, state, phi_near):
            if self.misses_left is None or self.misses_left > 0:
                self.misses_left = None if self.misses_left is None else self.misses_left - 1
                return None
            return super().measure_state(state, phi_near)

    def loop(misses):
        cam = Blind(misses, model=CameraModel(rate_hz=100.0, delay_s=0.0), control_dt=1e-3)
        ekf = BallEKF(params, dt=1e-3, sigma_phi=1e-3, geometry=geometry)
        return EstimatedFeedback(controller, ekf, cam, first_frame_steps=50)

    state = np.array([0.0, 0.4, 0.0, 0.5])
    fb = loop(2)  # frames at steps 0 and 10 are lost, the one at step 20 finds the ball
    torques = [fb(state) for _ in range(21)]
    assert torques[:20] == [0.0] * 20 and torques[20] != 0.0
    assert fb.estimator.phi == 0.4 and (fb.frames, fb.misses) == (3, 2)  # the frame, noiseless
    blind = loop(None)
    with pytest.raises(UserInputError, match="no frame found the ball"):
        for _ in range(60):
            blind(state)
