"""The crashes an audit reported (issue "physics at speed"), run as the user ran them."""

import json

from butterfly_mj.cli import main


def test_episode_through_an_excluded_contact(tmp_path):
    """On this start MuJoCo reported (at the former 1 ms step) a contact at dist == 0 with no
    constraint rows (efc_address -1); the force read-out now skips such contacts."""
    out = tmp_path / "ep.json"
    start = ["--phi0", "2.677603563503715", "--phidot0", "1.5377674372154764", "--start", "orbit"]
    args = ["episode", "--vhc", "surov2015", *start, "--duration", "1", "--json", str(out)]
    assert main(args) == 0
    data = json.loads(out.read_text())
    assert data["contact_drops"] == 0 and data["Fn_min_N"] > 0


def test_lmi_gains_on_a_perturbed_rim_are_periodic_and_reported(tmp_path):
    """rim_delta2 +10 % made the LMI gains differ at t = 0 and t = T by rounding, which the
    periodic spline refused; Clarabel's inexact status is reported, and the Floquet check of
    the gains actually used is what decides."""
    out = tmp_path / "stab.json"
    args = ["stabilize", "--solver", "lmi", "--param", "rim_delta2=0.044550000000000006"]
    assert main([*args, "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["lmi_status"] in ("Solved", "AlmostSolved")
    # The report's method still lands near the accurate solution: its relative gap in X is
    # 0.1 % on the nominal rim, 2.3 % measured on this one; 5 % says the LMI did not degrade.
    assert data["lmi_gap_to_reference"] < 0.05
