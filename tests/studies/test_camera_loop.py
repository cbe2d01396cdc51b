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
    """640 x 480, 60 Hz, 8 ms, run as the README writes it: the camera issue's bars. Measured
    with the max-margin detector (0.37 mrad per frame): 0.051, and 0.052-0.059 with 0.5 ms of
    exposure jitter under three seeds (0.08-0.14 with the least-squares one, 0.58 mrad)."""
    out = tmp_path / "camera.json"
    argv = readme_command("episode --sensor camera ")
    assert argv[argv.index("--duration") + 1] == "60"
    assert main([*argv, "--no-progress", "--json", str(out)]) == 0
    s = json.loads(out.read_text())
    assert (s["camera_rate_hz"], s["latency_s"], s["camera"]["image"]) == (60, 0.008, [640, 480])
    assert s["terminated_reason"] is None and not s["lost_contact"]
    assert s["transverse_norm_last_period"] <= 0.10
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
