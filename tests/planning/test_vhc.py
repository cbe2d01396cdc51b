import numpy as np
import pytest

from butterfly_mj.planning.presets import PRESETS
from butterfly_mj.planning.vhc import (
    ArctanFamily,
    CallableVHC,
    FourierFamily,
    ReportFamily,
    Surov2015,
)

PHI = np.linspace(-1.0, 7.0, 101)


FAMILIES = [
    lambda g: ReportFamily(0.3, -0.1),
    lambda g: Surov2015(PRESETS["surov2015"].a, g),
    lambda g: ArctanFamily(),
]


@pytest.mark.parametrize("make", FAMILIES)
def test_derivatives_by_finite_differences(geometry, make):
    vhc, h = make(geometry), 1e-5
    th, d1, d2 = vhc.evaluate(PHI)
    thp, d1p, _ = vhc.evaluate(PHI + h)
    thm, d1m, _ = vhc.evaluate(PHI - h)
    np.testing.assert_allclose((thp - thm) / (2 * h), d1, atol=1e-7)
    np.testing.assert_allclose((d1p - d1m) / (2 * h), d2, atol=1e-6)


@pytest.mark.parametrize("make", FAMILIES)
def test_plates_turn_once_per_lap(geometry, make):
    vhc = make(geometry)
    a, _, _ = vhc.evaluate(PHI)
    b, _, _ = vhc.evaluate(PHI + 2 * np.pi)
    np.testing.assert_allclose(b - a, 2 * np.pi, atol=1e-10)


def test_surov_constraint_tilts_the_track_as_specified(geometry):
    """Eq. 3.10: the world angle of the rim tangent at the ball is arctan(a sin(2 phi - pi))."""
    vhc = Surov2015(PRESETS["surov2015"].a, geometry)
    th, _, _ = vhc.evaluate(PHI)
    tau = geometry.evaluate(PHI).tau
    world = np.arctan2(
        np.sin(th) * tau[:, 0] + np.cos(th) * tau[:, 1],
        np.cos(th) * tau[:, 0] - np.sin(th) * tau[:, 1],
    )
    np.testing.assert_allclose(world, np.arctan(-0.03 * np.sin(2 * PHI - np.pi)), atol=1e-12)


def test_fourier_family_contains_the_report_family():
    a = ReportFamily(0.2, 0.05).evaluate(PHI)
    b = FourierFamily(sin_k=(0.0, 0.2, 0.0, 0.05)).evaluate(PHI)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(x, y, atol=1e-14)


def test_callable_vhc_and_presets():
    vhc = CallableVHC(lambda p: (p, np.ones_like(p), np.zeros_like(p)))
    th, d1, d2 = vhc.evaluate(PHI)
    assert np.all(d1 == 1) and np.all(d2 == 0)
    assert set(PRESETS) == {"report", "surov2015", "designed", "designed-robust", "ntnu"}
    assert (PRESETS["report"].a, PRESETS["report"].b, PRESETS["report"].phidot0) == (
        0.585,
        0.105,
        1.9,
    )
    assert (PRESETS["surov2015"].a, PRESETS["surov2015"].phidot0) == (-0.03, 0.975)


def test_the_ntnu_vhc_is_the_published_formula_and_runs_the_ntnu_robot():
    """Theta = phi + c1 atan(c2 sin 2phi + c3 sin 4phi + c4 sin 6phi + c5 sin 8phi) with the
    published c; on --robot ntnu its preset is a feasible rotation at the design margin 0.25."""
    from butterfly_mj.model.robots import robot_params
    from butterfly_mj.planning.feasibility import orbit_feasibility
    from butterfly_mj.planning.presets import orbit_from_preset

    c = (-6.926763, 0.08305011, 0.01438304, -0.002502948, -0.004531121)
    inner = sum(ck * np.sin(2 * k * PHI) for k, ck in enumerate(c[1:], start=1))
    np.testing.assert_allclose(ArctanFamily().evaluate(PHI)[0], PHI + c[0] * np.arctan(inner))
    params = robot_params("ntnu")
    orbit = orbit_from_preset(params, "ntnu")
    feas = orbit_feasibility(orbit)
    assert orbit.separatrix_margin == pytest.approx(0.25, abs=1e-4)
    assert feas["Fn_min_N"] > 0.5 * params.m * params.g and feas["friction_ratio_max"] < 0.3
    assert orbit.period_time_integration == pytest.approx(orbit.period, rel=1e-8)
