"""The wedge's friction: two tilted rim contacts against the planar model's in-plane forces."""

import math

import numpy as np
import pytest

from butterfly_mj.model.friction import friction_required, wedge_cos
from butterfly_mj.model.params import RobotParams
from butterfly_mj.model.robots import robot_params


@pytest.mark.parametrize("robot", ["report", "ntnu"])
def test_the_tilt_is_the_one_the_effective_radius_comes_from(robot):
    """cos(beta) R_b is the effective rolling radius sqrt(R_b^2 - (d/2)^2)."""
    params = robot_params(robot)
    assert wedge_cos(params) * params.R_b == pytest.approx(params.effective_radius, rel=1e-12)


def test_two_tilted_coulomb_contacts_give_mu_fn_over_cos_beta_along_the_rim():
    """Built in 3-D: the two contact normals (in-plane part along n, out-of-plane +-sin beta)
    carrying an in-plane force F_n; each contact's friction, perpendicular to its normal, is at
    most mu N; the largest force along the rim tangent (perpendicular to both normals) is then
    mu F_n / cos(beta), so the coefficient needed for F_s is |F_s| cos(beta) / F_n."""
    params = RobotParams()
    s = params.d / (2 * params.R_b)
    c = math.sqrt(1 - s * s)
    normals = np.array([[c, 0.0, s], [c, 0.0, -s]])  # in-plane normal along x, tangent y
    fn, mu = 0.02, 0.7
    # equal normal forces N (symmetry) whose sum has no z part and in-plane part F_n
    n_each = np.linalg.lstsq(normals.T[[0, 2]], [fn, 0.0], rcond=None)[0]
    assert np.allclose(n_each, n_each[0]) and np.all(n_each > 0)
    tangent = np.array([0.0, 1.0, 0.0])
    assert np.allclose(normals @ tangent, 0.0)  # the rim tangent lies in both contact planes
    fs_max = mu * n_each.sum()
    assert fs_max == pytest.approx(mu * fn / wedge_cos(params), rel=1e-12)
    assert friction_required(params, fn, fs_max) == pytest.approx(mu, rel=1e-12)


def test_no_normal_force_needs_infinite_friction():
    params = RobotParams()
    got = friction_required(params, np.array([0.01, 0.0, -0.01]), np.array([0.005, 0.001, 0.0]))
    assert got[0] == pytest.approx(0.5 * wedge_cos(params)) and np.isinf(got[1:]).all()
