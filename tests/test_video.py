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
    # The ball moves: consecutive frames differ; the overlay text is drawn (bright pixels top-left).
    assert np.abs(frames[-1].astype(int) - frames[0].astype(int)).sum() > 0
    assert frames[5][5:30, 5:60].max() > 200


def test_bad_video_options_exit_2(tmp_path, capsys):
    assert (
        main(
            [
                "episode",
                "--duration",
                "0.1",
                "--video",
                str(tmp_path / "v.mp4"),
                "--width",
                "5000",
                "--no-progress",
            ]
        )
        == 2
    )
    assert "--width" in capsys.readouterr().err
