"""The camera in the loop on the designed orbit, from rest: the estimator against full state
feedback, and the rendered camera (slow)."""

import json

import pytest

from butterfly_mj.cli import main
from butterfly_mj.mujoco.episode import EpisodeConfig
from butterfly_mj.runs.episode import SensorSettings, run_mujoco_episode
from butterfly_mj.sensing.camera_model import CameraModel


def _run(params, orbit, controller, seconds, **sensor):
    camera = sensor.pop("camera", None)
    config = EpisodeConfig(duration=seconds)
    return run_mujoco_episode(params, orbit, controller, config, start="rest",
                              sensor=SensorSettings(**sensor), camera=camera)[0]  # fmt: skip


def test_true_phi_at_60_hz_and_8_ms_through_the_estimator_nearly_matches_full_state(
    params, designed, controller
):
    """The camera issue's timing check. The loop before it (the predictor paired the new plate
    angle with the old ball angle; an alpha-beta tracker) ended at 0.10 with contact glitches.
    Measured: full state 0.00159, camera model 0.00162 (+2 %; +14 % before the estimate was
    shifted onto MuJoCo's semi-implicit phi', EstimatedFeedback._position_lead)."""
    full = _run(params, designed, controller, 30.0)
    est = _run(params, designed, controller, 30.0, sensor="camera-model",
               camera=CameraModel(rate_hz=60, delay_s=0.008, noise_rad=0.0))  # fmt: skip
    assert est["verdict"] == "attracted" and est["contact_drops"] == 0
    assert est["transverse_norm_last_period"] <= 0.01  # the bar
    assert est["transverse_norm_last_period"] <= 1.1 * full["transverse_norm_last_period"]
    assert est["phi_est_rms_rad"] < 1e-5 and est["frames"] == 1800
    assert est["latency_s"] == 0.008 and est["camera_rate_hz"] == 60


def test_an_uncompensated_latency_costs_more_than_a_compensated_one(params, designed, controller):
    kw = {"rate_hz": 60, "delay_s": 0.03, "noise_rad": 0.0}
    good = _run(params, designed, controller, 20.0, sensor="camera-model", camera=CameraModel(**kw))
    bad = _run(params, designed, controller, 20.0, sensor="camera-model",
               camera=CameraModel(**kw, uncompensated=True))  # fmt: skip
    assert good["transverse_norm_last_period"] < 0.5 * bad["transverse_norm_last_period"]


@pytest.mark.slow
def test_the_rendered_camera_holds_the_orbit_for_a_minute(tmp_path, readme_command):
    """640 x 480, 60 Hz, 8 ms, run as the README writes it: the camera issue's bars, and the
    loop's noise level where the camera model with the detector's measured 0.37 mrad puts it.

    The level is the mean |x_perp| over the second half, not the last period's peak: that peak
    is heavy-tailed (8 seeds of the camera model: 0.044-0.064 and one 0.142; the rendered run
    read 0.039 on one machine and 0.066 on another, MuJoCo 4.2 both), the mean is not (the 8
    seeds: 0.0089-0.0101; rendered: 0.0081). The band is the seeds' range widened by a third."""
    out = tmp_path / "camera.json"
    argv = readme_command("episode --sensor camera ")
    assert argv[argv.index("--duration") + 1] == "60"
    assert main([*argv, "--no-progress", "--json", str(out)]) == 0
    s = json.loads(out.read_text())
    assert (s["camera_rate_hz"], s["latency_s"], s["camera"]["image"]) == (60, 0.008, [640, 480])
    assert s["terminated_reason"] is None and not s["lost_contact"]
    assert 0.75 * 0.0089 <= s["transverse_norm_mean_second_half"] <= 1.33 * 0.0101
    assert s["detection_rms_rad"] <= 1e-3 and abs(s["detection_bias_rad"]) <= 0.2e-3
    assert s["cpu_s_per_sim_s"] > 0


@pytest.mark.slow
def test_a_finer_faster_camera_holds_it_tighter(params, designed, controller):
    """1280 x 960 at 180 Hz (measured from rest: 0.017 over 60 s, 0.026 over 20 s, with the
    max-margin detector, 0.19 mrad per frame; 0.040 over 60 s with the least-squares one; 7.3 CPU
    s per simulated s). The test runs 20 s: a minute costs 7 minutes."""
    s = _run(params, designed, controller, 20.0, sensor="camera", camera_size=(1280, 960),
             camera=CameraModel(rate_hz=180))  # fmt: skip
    assert s["terminated_reason"] is None and not s["lost_contact"]
    assert s["transverse_norm_last_period"] <= 0.05


@pytest.mark.slow
def test_the_detector_is_as_results_states_on_the_installed_mujoco(tmp_path, readme_command):
    """`camera calibrate` as written: 0.37 mrad rms and a bias below 0.02 mrad (measured 0.373 and
    0.014 on MuJoCo 4.2)."""
    out = tmp_path / "cal.json"
    argv = readme_command("camera calibrate")
    assert main([*argv[: argv.index("--json")], "--no-progress", "--json", str(out)]) == 0
    s = json.loads(out.read_text())
    assert round(s["detection_rms_rad"] * 1e3, 2) == 0.37
    assert abs(s["detection_bias_rad"]) < 0.02e-3


@pytest.mark.slow
def test_the_rendered_budget_is_as_results_states_on_the_installed_mujoco(tmp_path, readme_command):
    """`camera budget --rendered` as written: at every rate the rendered camera in the loop acts
    as the camera model with the detector's calibrated noise and bias: the mean transverse norm
    over each run's second half within a third of the model's (measured 0.95, 1.03, 0.99 at 30,
    60, 120 Hz; the last period's peaks, one realisation each, gave 1.32, 0.94, 0.55 on one
    machine and 0.73, 0.72, 0.64 on another)."""
    out = tmp_path / "budget.json"
    argv = readme_command("camera budget --rendered")
    cut = argv.index("--json")
    assert main([*argv[:cut], "--no-progress", "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["rendered_vs_model"]
    assert [r["rate_hz"] for r in rows] == [30.0, 60.0, 120.0]
    assert all(0.75 <= r["ratio_mean"] <= 1.33 for r in rows), [r["ratio_mean"] for r in rows]
