"""Contact at speed: the adaptive impedance, the static-penetration start, the native steps."""

import dataclasses

import numpy as np
import pytest

from butterfly_mj.mujoco import native
from butterfly_mj.mujoco.episode import EpisodeConfig, run_episode
from butterfly_mj.mujoco.runtime import ButterflyMujoco
from butterfly_mj.mujoco.settings import ContactSettings
from butterfly_mj.planning.presets import orbit_from_preset
from controllers import EPISODE_Q
from controllers.synthesis import stabilize


@pytest.fixture(scope="module")
def surov_controller(surov):
    return stabilize(surov, Q=EPISODE_Q).controller


def _surov_run(params, surov, controller, contact: ContactSettings, duration: float):
    sim = ButterflyMujoco.from_params(params, contact=contact)
    x0 = surov.state(np.array(surov.phi0))
    return run_episode(sim, controller, x0, EpisodeConfig(duration=duration), period_s=surov.period)


def test_adaptive_impedance_keeps_contact_on_the_fast_orbit(params, surov, surov_controller):
    """On surov2015 (max phi' 2.26 rad/s) the flat face's soft-contact force floor d m a0 makes
    the ball leave the faces for single steps near the lobes at solimp's fixed dmin 0.95; the
    adaptive impedance removes every drop, and MuJoCo's F_n then follows the Lagrange multiplier
    (an independent computation on the same states) to well within the 0.5 % m g bar."""
    fixed = _surov_run(params, surov, surov_controller, ContactSettings(adaptive=False), 4.3)
    adaptive = _surov_run(params, surov, surov_controller, ContactSettings(), 4.3)
    assert fixed.contact_drops > 0  # the failure the adaptive rule is for
    assert adaptive.contact_drops == 0
    mg = params.m * params.g
    err = (adaptive.Fn.sum(axis=1) - adaptive.Fn_analytic) / mg
    assert np.sqrt(np.mean(err**2)) < 5e-3


def test_the_ball_starts_at_its_static_penetration(params):
    """set_state places the ball at the depth where the soft contact holds it: set at rest on
    the top waist it stays where it was put (a ball set exactly touching sinks by the depth,
    0.16 um), and in contact with both faces from the first step."""
    sim = ButterflyMujoco.from_params(params, plates_locked=True)
    depth = sim.static_penetration
    assert 5e-8 < depth < 1e-6  # (1 - dmin) g / (k dmin^2) = 1.3e-7 for one frictionless face
    sim.set_state([0.0, 0.0, 0.0, 0.0])
    start = sim.ball_height()
    moved = []
    for _ in range(400):
        sim.step(0.0)
        assert sim.contact_forces()[2] == 2
        moved.append(abs(sim.ball_height() - start))
    assert max(moved) < 1e-3 * depth


def _assert_native_equals_python(sim, designed, controller) -> None:
    """One second from phi = 0.4 on the designed orbit: the native and Python logs are equal."""
    x0 = designed.state(np.array(0.4))
    config = EpisodeConfig(duration=1.0)
    fast = run_episode(sim, controller, x0, config, period_s=designed.period, native=True)
    slow = run_episode(sim, controller, x0, config, period_s=designed.period, native=False)
    for name in fast.ARRAYS:
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name), err_msg=name)
    assert fast.contact_drops == slow.contact_drops


@pytest.mark.skipif(not native.available(), reason="the C extension was not built")
def test_native_steps_are_bit_identical_to_python(sim_designed, designed, controller):
    _assert_native_equals_python(sim_designed, designed, controller)


@pytest.fixture(scope="module")
def sim_designed(params):
    return ButterflyMujoco.from_params(params)


def test_contact_settings_reject_bad_values():
    for bad in (
        {"timestep": 0.0},
        {"solimp": (0.99, 0.95, 0.001)},
        {"impedance_floor": 0.99},
        {"friction": -1.0},
    ):
        with pytest.raises(ValueError, match=next(iter(bad)).split("_")[0]):
            dataclasses.replace(ContactSettings(), **bad)


def test_an_orbit_past_4_rad_s_keeps_contact(params):
    """surov2015 on a rim with rim_delta2 +10 % reaches phi' 4.1 rad/s with F_n down to 0.46 m g:
    the impedance floor 0.2 follows it without a drop; the former floor 0.5 (safety 2) could not
    go soft enough there and dropped contact."""
    fast = params.replace(rim_delta2=params.rim_delta2 * 1.1)
    orbit = orbit_from_preset(fast, "surov2015")
    assert orbit.phidot_max > 4.0
    ctrl = stabilize(orbit, Q=EPISODE_Q).controller
    drops = {}
    for floor, safety in ((0.2, 1.5), (0.5, 2.0)):
        contact = ContactSettings(impedance_floor=floor, impedance_safety=safety)
        log = _surov_run(fast, orbit, ctrl, contact, 2 * orbit.period)
        drops[floor] = log.contact_drops
    assert drops[0.2] == 0 and drops[0.5] > 0


@pytest.mark.skipif(not native.available(), reason="the C extension was not built")
def test_a_dissipative_ball_in_closed_loop_native_equals_python(params, designed, controller):
    """The ball's spin damping is MuJoCo's own dof damping: the native steps stay bit-identical
    to Python. The rolling resistance is a torque the Python steps apply, so the native path
    steps aside for it. No VHC orbit survives dissipation (the ball's own equation loses
    energy), so the controller, designed on the conservative robot, settles near the orbit:
    measured 0.12 and 0.06 for these coefficients, 0.42 and 0.28 for four times and five times
    more, against 0.0016 without."""
    damped = ButterflyMujoco.from_params(params.replace(ball_damping=5e-8))
    rolling = ButterflyMujoco.from_params(params.replace(rolling_resistance=1e-5))
    assert isinstance(native.period_steps(damped), native.NativeSteps)
    assert isinstance(native.period_steps(rolling), native.PythonSteps)
    _assert_native_equals_python(damped, designed, controller)
    x0 = designed.state(np.array(0.4))
    config = EpisodeConfig(duration=2 * designed.period)
    for sim in (damped, rolling):
        summary = run_episode(sim, controller, x0, config, period_s=designed.period).summary()
        assert summary["contact_drops"] == 0 and summary["verdict"] == "attracted", summary
