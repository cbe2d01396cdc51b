"""plan and simulate judge friction on the wedge: the two tilted contacts' capacity."""

import json
import math

import pytest

from butterfly_mj.cli import main

# surov2015 members (report robot): in-plane |F_s|/F_n 1.34, mu needed 0.875 (feasible at
# mu = 1 only on the wedge); in-plane 1.94, mu needed 1.27 (past it)
HELD, PAST = "1.35", "1.4"


def test_plan_admits_an_orbit_past_the_in_plane_ratio_and_refuses_one_past_the_wedge(
    tmp_path, capsys
):
    out = tmp_path / "plan.json"
    assert main(["plan", "--vhc", "surov2015", "--phidot0", HELD, "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["feasible"] and data["friction_ratio_max"] > 1.2
    tilt = data["contact_tilt_deg"]
    assert data["mu_required_max"] == pytest.approx(
        data["friction_ratio_max"] * math.cos(math.radians(tilt))
    )
    assert data["friction_ratio"] == pytest.approx(data["mu_required_max"])  # mu = 1
    assert main(["plan", "--vhc", "surov2015", "--phidot0", PAST]) == 2
    err = capsys.readouterr().err
    assert "needs mu = 1.27" in err and "tilted by 49 deg" in err
    # a smaller friction coefficient refuses the first one too, naming the bound
    assert main(["plan", "--vhc", "surov2015", "--phidot0", HELD, "--friction-max", "0.8"]) == 2


def test_simulate_calls_a_run_past_the_wedge_a_slip(tmp_path):
    for phidot0, verdict in ((HELD, "attracted"), (PAST, "slip")):
        out = tmp_path / f"sim{phidot0}.json"
        argv = ["simulate", "--vhc", "surov2015", "--phidot0", phidot0, "--duration", "3",
                "--tol", "0.01", "--no-progress", "--json", str(out)]  # fmt: skip
        assert main(argv) == 0
        data = json.loads(out.read_text())
        assert data["verdict"] == verdict, data
        assert (data["friction_ratio"] > 1) == (verdict == "slip")
