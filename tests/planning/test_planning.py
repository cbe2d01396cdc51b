import json

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from butterfly_mj.cli import main
from butterfly_mj.model.dynamics import GeneralizedModel
from butterfly_mj.planning.design import DesignSettings, design_orbit, evaluate_candidate
from butterfly_mj.planning.feasibility import invariance_torque, orbit_feasibility
from butterfly_mj.planning.orbit import plan_orbit
from butterfly_mj.planning.presets import PRESETS, make_vhc
from butterfly_mj.planning.reduced import FeasibilityError, ReducedDynamics
from butterfly_mj.planning.vhc import ReportFamily, Surov2015


@pytest.fixture(scope="module")
def surov(params, geometry):
    p = PRESETS["surov2015"]
    vhc = Surov2015(p.a, geometry)
    return plan_orbit(ReducedDynamics(params, vhc, geometry), p.phi0, p.phidot0)


@pytest.fixture(scope="module")
def designed(params, geometry):
    p = PRESETS["designed"]
    reduced = ReducedDynamics(params, make_vhc(p.family, p.a, p.b, geometry), geometry)
    return plan_orbit(reduced, p.phi0, p.phidot0)


def test_report_vhc_violates_condition_37_with_physical_radius(params):
    reduced = ReducedDynamics(params, ReportFamily(0.585, 0.105))
    zeros = reduced.alpha_zeros()
    assert zeros and 0.1 < zeros[0] < 0.2  # DESIGN.md: first near phi = 0.16
    alpha = reduced.alpha(np.array(zeros))
    assert np.max(np.abs(alpha)) < 1e-10
    with pytest.raises(FeasibilityError, match="condition 3.7"):
        plan_orbit(reduced, 0.0, 1.9)


def test_cli_plan_report_exits_2_then_reproduces_with_typo_radius(params, tmp_path, capsys):
    assert main(["plan", "--vhc", "report"]) == 2
    err = capsys.readouterr().err
    assert "condition 3.7" in err and "0.164" in err
    out = tmp_path / "plan.json"
    typo = f"effective_radius={params.R_b * params.d / 2}"
    # With the typo radius the ball would have to spin 50 times faster: friction |F_s|/F_n
    # reaches 3.85 (the report does not check it), so plan refuses it unless told.
    assert main(["plan", "--vhc", "report", "--param", typo]) == 2
    assert "|F_s|/F_n" in capsys.readouterr().err
    args = ["plan", "--vhc", "report", "--param", typo, "--allow-infeasible", "--json", str(out)]
    assert main(args) == 0
    data = json.loads(out.read_text())
    assert data["feasible"] is False and data["friction_ratio_max"] > 1
    assert data["alpha_sign_definite"] is True
    assert data["phidot_max"] == pytest.approx(1.9, rel=1e-6)  # the report's max phi'
    assert data["period_s"] == pytest.approx(data["period_time_integration_s"], rel=1e-8)
    for key in (
        "vhc",
        "params",
        "phidot_min",
        "Fn_min_N",
        "friction_ratio_max",
        "u_peak_Nm",
        "equilibria",
    ):
        assert key in data


def test_period_two_ways_and_phidot_agree(surov):
    assert surov.period == pytest.approx(surov.period_time_integration, rel=1e-9)
    assert surov.phidot_mismatch < 1e-7
    assert surov.phi_of_time(surov.period) == pytest.approx(2 * np.pi, abs=1e-9)


def test_integral_of_motion_is_constant_along_zero_dynamics(surov):
    reduced, zero = surov.reduced, surov.zero

    def rhs(t, x):
        a, b, g = reduced.coefficients(np.array([x[0]]))
        return [x[1], -(b[0] * x[1] ** 2 + g[0]) / a[0]]

    # A motion of the first kind (an oscillation) and a rotation: H is conserved for both.
    for x0 in ([0.3, 0.0], [0.0, 1.3]):
        sol = solve_ivp(rhs, (0, 6), x0, rtol=1e-12, atol=1e-12, t_eval=np.linspace(0, 6, 300))
        H = zero.integral_of_motion(sol.y[0], sol.y[1])
        assert np.ptp(H) <= 1e-8 * np.max(np.abs(H))


def test_orbit_symmetric_under_half_turn(surov, designed):
    phi = np.linspace(0, np.pi, 50)
    for orbit in (surov, designed):
        np.testing.assert_allclose(orbit.phidot(phi + np.pi), orbit.phidot(phi), rtol=1e-9)


def test_invariance_torque_keeps_the_full_model_on_the_constraint(params, geometry, surov):
    """Full generalized model + invariance torque reproduces Theta'' phi'^2 + Theta' phi'' and the
    zero dynamics' phi'' (reduced and full models agree)."""
    model = GeneralizedModel(params, geometry)
    phi = np.linspace(0, 2 * np.pi, 77)
    u = invariance_torque(model, surov, phi)
    acc = model.accelerations(surov.state(phi), u)
    _, d1, d2 = surov.vhc.evaluate(phi)
    phidd = surov.phiddot(phi)
    np.testing.assert_allclose(acc[:, 1], phidd, atol=1e-9 * np.max(np.abs(phidd)))
    v = surov.phidot(phi)
    np.testing.assert_allclose(acc[:, 0], d2 * v**2 + d1 * phidd, atol=1e-9)


def test_alpha_sign_and_equilibria(designed):
    alpha = designed.reduced.alpha(np.linspace(0, 2 * np.pi, 2001))
    assert np.all(alpha > 0) or np.all(alpha < 0)
    eqs = designed.reduced.equilibria()
    types = [e["type"] for e in eqs]
    assert len(eqs) >= 2 and "saddle" in types and "center" in types
    gamma = designed.reduced.coefficients(np.array([e["phi"] for e in eqs]))[2]
    np.testing.assert_allclose(gamma, 0.0, atol=1e-10)


def test_separatrix_bounds_the_rotations(surov):
    """The separatrix passes through the saddles at zero speed and lies below the orbit."""
    phi = np.linspace(0, 2 * np.pi, 500)
    saddles = [e["phi"] for e in surov.reduced.equilibria() if e["type"] == "saddle"]
    branch = surov.zero.separatrix(phi, saddles[0])
    assert surov.zero.separatrix(np.array(saddles), saddles[0]) == pytest.approx(0.0, abs=1e-5)
    assert np.all(branch < surov.phidot(phi))
    np.testing.assert_allclose(surov.integral_of_motion(phi, surov.phidot(phi)), 0.0, atol=1e-9)


def test_below_separatrix_is_rejected(surov):
    with pytest.raises(FeasibilityError, match="below the separatrix"):
        plan_orbit(surov.reduced, 0.0, 0.5)


def test_designed_orbit_meets_its_margins_and_beats_surov(params, designed, surov):
    """The issue's bounds: F_n >= 0.5 m g, |F_s|/F_n <= 0.3, and slower than surov2015."""
    feas = orbit_feasibility(designed)
    assert feas["Fn_min_N"] >= 0.5 * params.m * params.g
    assert feas["friction_ratio_max"] <= 0.3
    assert designed.separatrix_margin >= 0.25 - 1e-4
    assert designed.phidot_min >= 0.5
    assert designed.phidot_max < surov.phidot_max


def test_design_picks_the_lowest_admissible_level_and_meets_every_bound(params, geometry):
    """Each candidate's orbit is the slowest its margins admit: planned independently at the
    design's phidot0 it meets the bounds, and 1 % slower it breaks the active margin."""
    settings = DesignSettings(
        report_a=(-0.6, -0.55, 2), report_b=(-0.12, -0.1, 2), surov_a=(-0.03, -0.02, 2)
    )
    best, table = design_orbit(params, settings, refine=False)
    assert best.feasible and best in table
    vhc = make_vhc(best.family, best.a, best.b, geometry)
    reduced = ReducedDynamics(params, vhc, geometry)
    orbit = plan_orbit(reduced, 0.0, best.phidot0)
    feas = orbit_feasibility(orbit)
    mg = params.m * params.g
    assert feas["Fn_min_N"] >= settings.fn_min_over_mg * mg
    assert feas["friction_ratio_max"] <= settings.friction_max
    assert orbit.separatrix_margin >= settings.min_margin - 1e-6
    assert orbit.phidot_min >= settings.phidot_floor - 1e-6
    assert orbit.phidot_max == pytest.approx(best.phidot_max, rel=1e-3)
    slower = plan_orbit(reduced, 0.0, 0.99 * best.phidot0)
    assert (
        slower.separatrix_margin < settings.min_margin or slower.phidot_min < settings.phidot_floor
    )


def test_a_search_candidate_is_the_cross_checked_orbit(params, geometry):
    """The search skips the time-integration cross-check only: the candidate's numbers are the
    checked orbit's, whose time integration agrees with the quadrature."""
    settings, p = DesignSettings(), PRESETS["designed"]
    cand = evaluate_candidate(params, geometry, p.family, p.a, p.b, settings)
    reduced = ReducedDynamics(params, make_vhc(p.family, p.a, p.b, geometry), geometry)
    orbit = plan_orbit(reduced, 0.0, cand.phidot0, n_grid=settings.n_grid)
    assert cand.feasible
    assert (cand.period_s, cand.phidot_max, cand.separatrix_margin) == (
        orbit.period,
        orbit.phidot_max,
        orbit.separatrix_margin,
    )
    assert orbit.period_time_integration == pytest.approx(orbit.period, rel=1e-8)
    assert orbit.phidot_mismatch < 1e-6


def test_cli_design_with_refinement(tmp_path, params, geometry):
    out = tmp_path / "design.json"
    argv = ["design", "--families", "surov2015", "--top", "3", "--no-progress", "--json", str(out)]
    assert main(argv) == 0
    data = json.loads(out.read_text())
    best = data["best"]
    # A local optimum, checked apart from the search: re-evaluated alone, the reported orbit is
    # feasible with the reported speed, and each neighbour a +- 1e-3 is infeasible or faster.
    settings = DesignSettings()
    again = evaluate_candidate(params, geometry, "surov2015", best["a"], 0.0, settings)
    assert again.feasible and again.phidot_max == pytest.approx(best["phidot_max"], rel=1e-3)
    for a in (best["a"] - 1e-3, best["a"] + 1e-3):
        near = evaluate_candidate(params, geometry, "surov2015", a, 0.0, settings)
        assert not near.feasible or near.phidot_max >= best["phidot_max"] - 1e-9
    # The package's designed preset is the refined optimum of this very search.
    assert data["best"]["a"] == pytest.approx(PRESETS["designed"].a, abs=5e-4)
    assert main(["design", "--fn-min", "-1"]) == 2


def test_the_surov2015_preset_is_the_cited_orbit():
    """The one place the paper's numbers are written in the tests: Surov et al., ICRA 2015, as
    the report's eq. 3.10 quotes them (a = -0.03, on the orbit through phi = 0 at 0.975 rad/s);
    every other test takes them from the preset."""
    p = PRESETS["surov2015"]
    assert (p.family, p.a, p.b, p.phi0, p.phidot0) == ("surov2015", -0.03, 0.0, 0.0, 0.975)
