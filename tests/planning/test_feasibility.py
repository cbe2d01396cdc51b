import json

import numpy as np
import pytest

from butterfly_mj.cli import main
from butterfly_mj.planning.design import ROBUST_BOX, box_corners, parse_box
from butterfly_mj.planning.feasibility import FeasibilityBounds, orbit_verdict
from butterfly_mj.planning.presets import orbit_from_preset
from butterfly_mj.studies.closed_loop import simulate_closed_loop


def test_plan_refuses_an_orbit_on_which_the_ball_would_leave(capsys, tmp_path):
    """surov2015 on a ball 10 % larger: the multiplier F_n goes negative (-44.8 m g)."""
    argv = ["plan", "--vhc", "surov2015", "--param", "R_b=0.018205"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "F_n falls to" in err and "leave the rim" in err
    out = tmp_path / "plan.json"
    assert main([*argv, "--allow-infeasible", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["feasible"] is False and data["Fn_min_N"] < 0
    assert any("F_n" in r for r in data["infeasible_reasons"])


def test_the_presets_are_feasible(params, designed, surov):
    for orbit in (designed, surov):
        assert orbit_verdict(orbit, FeasibilityBounds()) == []


def test_analytic_loop_ends_where_the_ball_would_leave(params):
    """A bilateral model would "converge" there; the unilateral reading stops at F_n < 0."""
    big = params.replace(R_b=0.018205)
    orbit = orbit_from_preset(big, "surov2015")
    from controllers.synthesis import stabilize

    ctrl = stabilize(orbit, gains="sampled").controller
    summary, run, _ = simulate_closed_loop(big, orbit, ctrl, start="orbit", duration=5.0)
    assert summary["lost_contact"] and not summary["converged"]
    assert summary["terminated_reason"] == "lost_contact" and run.t[-1] < 5.0
    assert np.min(run.Fn) < 0 <= run.Fn[0]


def test_box_corners_and_parsing(params):
    corners = box_corners(params, ROBUST_BOX)
    assert len(corners) == 8 and params not in corners
    assert {round(c.m / params.m, 6) for c in corners} == {0.9, 1.1}
    assert len({(c.m, c.R_b, c.rim_delta2) for c in corners}) == 8
    assert parse_box("m=0.1,R_b=0.02") == (("m", 0.1), ("R_b", 0.02))
    for bad in ("m", "mass=0.1", "m=2", ""):
        with pytest.raises(ValueError):
            parse_box(bad)


def test_designed_robust_meets_the_bounds_on_every_corner_of_its_box(params):
    """The preset planned (as `plan --vhc designed-robust --param ...` plans it) on each corner
    of m +-2 %, R_b +-0.5 %, rim_delta2 +-2 %: F_n >= 0.5 m g, |F_s|/F_n <= 0.3 and the
    separatrix margin >= 0.25 (to the search's rounding) everywhere."""
    from butterfly_mj.planning.feasibility import orbit_feasibility

    box = parse_box("m=0.02,R_b=0.005,rim_delta2=0.02")
    for corner in box_corners(params, box):
        orbit = orbit_from_preset(corner, "designed-robust")
        feas = orbit_feasibility(orbit, n=1001)
        assert feas["Fn_min_N"] >= 0.5 * corner.m * corner.g
        assert feas["friction_ratio_max"] <= 0.3
        assert orbit.separatrix_margin >= 0.25 - 1e-3


def test_the_default_fn_floor_sits_above_what_the_contact_model_cannot_hold():
    """plan's default F_n floor follows from the contact model: above the impedance floor the
    packaged model declares (MuJoCo cannot hold the ball below it) and above the lowest F_n a
    closed loop in MuJoCo held (0.064 m g, tests/mujoco/test_grazing.py)."""
    from butterfly_mj.model.params import RobotParams
    from butterfly_mj.mujoco.files import load_model
    from butterfly_mj.planning.feasibility import FeasibilityBounds

    floor = float(load_model(RobotParams()).numeric("butterfly_impedance").data[2])
    default = FeasibilityBounds().fn_min_over_mg
    assert default >= 1.5 * 0.064 and default >= 3 * floor
