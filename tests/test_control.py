"""The Controller protocol: the package's transverse LQR has every member a runner uses, and a
plain callable is completed to it with defaults a runner can rely on."""

import numpy as np
import pytest

from butterfly_mj.control import Controller, as_controller


def test_the_transverse_lqr_is_a_controller_as_it_is(controller):
    assert isinstance(controller, Controller)
    assert as_controller(controller) is controller
    states = np.array([[0.1, 0.3, 0.0, 1.0], [0.0, 1.0, 0.2, 0.9]])
    u, x_perp = controller.torque_and_transverse(states)
    np.testing.assert_allclose(u, controller(states), rtol=0, atol=1e-15)
    np.testing.assert_allclose(x_perp, controller.transverse(states), rtol=0, atol=1e-15)
    assert controller.torque_from_floats(*states[0]) == pytest.approx(float(controller(states[0])))


def test_a_plain_callable_is_completed_with_stated_defaults():
    calls = []

    def law(x):
        calls.append(np.shape(x))
        return 0.01 * np.asarray(x)[..., 0]

    done = as_controller(law)
    assert isinstance(done, Controller) and done is not law
    assert done.torque_from_floats(2.0, 0.0, 0.0, 0.0) == pytest.approx(0.02)
    assert calls[-1] == (4,)  # one state reaches the law as a (4,) array
    u, x_perp = done.torque_and_transverse(np.ones((3, 4)))
    np.testing.assert_allclose(u, 0.01)
    assert x_perp.shape == (3, 3) and np.isnan(x_perp).all()
    assert (done.hold_period, done.source, done.orbit, done.describe()) == (
        None,
        None,
        None,
        "function",
    )
    with pytest.raises(TypeError, match="controller: expected a callable"):
        as_controller(3.0)
