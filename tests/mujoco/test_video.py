import json

import cv2
import numpy as np

from butterfly_mj.cli import main


def test_episode_video_and_json_contract(tmp_path):
    video, out = tmp_path / "ep.mp4", tmp_path / "ep.json"
    argv = [
        "episode",
        "--duration",
        "1.0",
        "--video",
        str(video),
        "--fps",
        "20",
        "--width",
        "160",
        "--height",
        "120",
        "--json",
        str(out),
        "--no-progress",
    ]
    assert main(argv) == 0
    data = json.loads(out.read_text())
    for key in (
        "duration_s",
        "periods_completed",
        "terminated_reason",
        "lost_contact",
        "Fn_min_N",
        "transverse_norm_last_period",
        "realtime_factor",
        "steps_per_second",
    ):
        assert key in data
    cap = cv2.VideoCapture(str(video))
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames.append(frame)
    assert len(frames) == 20 and frames[0].shape == (120, 160, 3)

    # The ball moves on the image (its red pixels, away from the overlay and the inset), by about
    # what the episode says it rolled; the overlay text is drawn (bright pixels top-left).
    def ball_centre(frame):
        hsv = cv2.cvtColor(frame, cv2.COLOR_BGR2HSV)
        red = (hsv[..., 0] < 10) | (hsv[..., 0] > 170)
        mask = red & (hsv[..., 1] > 120) & (hsv[..., 2] > 80)
        mask[:35, :] = False  # overlay text
        mask[-50:, -70:] = False  # phase inset
        ys, xs = np.nonzero(mask)
        assert xs.size > 5, "no ball pixels found"
        return np.array([xs.mean(), ys.mean()])

    shift = np.linalg.norm(ball_centre(frames[-1]) - ball_centre(frames[0]))
    assert shift > 4.0  # px; about 10 px for the designed orbit's first second at this size
    assert frames[5][5:30, 5:60].max() > 200


def test_bad_video_options_exit_2_and_write_nothing(tmp_path, capsys):
    argv = ["episode", "--duration", "0.1", "--video", str(tmp_path / "v.mp4"), "--no-progress"]
    assert main(argv + ["--width", "5000"]) == 2
    assert "--width" in capsys.readouterr().err
    assert main(argv + ["--fps", "0"]) == 2
    assert "--fps" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_the_camera_sensor_draws_its_detection_into_the_video(tmp_path):
    """With --sensor camera the detected circle is drawn (green, a colour the scene lacks)."""
    video, out = tmp_path / "cam.mp4", tmp_path / "cam.json"
    argv = ["episode", "--duration", "0.5", "--sensor", "camera", "--video", str(video),
            "--fps", "10", "--json", str(out), "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    data = json.loads(out.read_text())
    keys = ("phi_est_rms_rad", "phidot_est_rms_rad_s", "detection_rms_rad", "detection_bias_rad",
            "frames", "camera_rate_hz", "latency_s", "cpu_s_per_sim_s")  # fmt: skip
    assert all(key in data for key in keys)
    assert data["frames"] == 30 and data["detection_rms_rad"] < 2e-3
    cap = cv2.VideoCapture(str(video))
    ok, frame = cap.read()
    cap.release()
    assert ok
    b, g, r = (frame[..., i].astype(int) for i in range(3))
    assert np.count_nonzero((g > 180) & (r < 90) & (b < 90)) > 20


def test_the_inset_orbit_does_not_run_back_across_the_inset(tmp_path):
    """The phase-portrait inset draws the orbit lap by lap: where phi wraps from 2 pi to 0 no line
    joins the right edge to the left (it did: a grey line across the inset at phi'(0))."""
    from butterfly_mj.model.params import RobotParams
    from butterfly_mj.mujoco.files import load_model
    from butterfly_mj.mujoco.video import EpisodeVideo
    from butterfly_mj.planning.presets import orbit_from_preset

    params = RobotParams()
    orbit = orbit_from_preset(params, "designed")
    phi = np.linspace(0.0, 2 * np.pi, 400)
    with EpisodeVideo(load_model(params), tmp_path / "v.mp4", width=640, height=480,
                      orbit_phi=phi, orbit_phidot=orbit.phidot(phi)) as video:  # fmt: skip
        base, to_px = video._inset
        row = to_px(0.0, float(orbit.phidot(np.array(0.0))))[1]
    inner = base[row, 20:-20]  # the row of phi'(0), away from the two ends the orbit touches
    grey = np.all(inner < 200, axis=-1) & np.all(inner > 100, axis=-1)
    assert grey.mean() < 0.2, grey.mean()
