import numpy as np
import pytest

from butterfly_mj.errors import UserInputError
from butterfly_mj.sensing.camera_model import CameraModel, ModelledCamera


def _frames(model, steps=10_000):
    cam = ModelledCamera(model, control_dt=1e-3)
    out = []
    for k in range(steps):
        if cam.exposes(k):
            out.append((k, cam.measure(1.0)))
    return out


@pytest.mark.parametrize("rate", [15.0, 60.0, 240.0])
def test_frames_come_at_the_rate_even_with_jitter(rate):
    for jitter in (0.0, 0.003):
        frames = _frames(CameraModel(rate_hz=rate, jitter_s=jitter))
        assert abs(len(frames) - 10 * rate) <= 1
        gaps = np.diff([k for k, _ in frames]) * 1e-3
        assert np.all(gaps > 0) and abs(np.mean(gaps) - 1 / rate) < 2e-3 / rate + 1e-3 / 10


def test_noise_bias_and_dropouts_have_their_statistics_and_the_seed_repeats_them():
    model = CameraModel(rate_hz=240, noise_rad=2e-3, bias_rad=1e-3, dropout=0.2, seed=5)
    frames = _frames(model, 50_000)
    values = np.array([v for _, v in frames if v is not None])
    lost = sum(v is None for _, v in frames) / len(frames)
    assert abs(lost - 0.2) < 0.03
    assert abs(np.mean(values) - 1.001) < 5 * 2e-3 / np.sqrt(len(values))
    assert abs(np.std(values) / 2e-3 - 1) < 0.05
    assert frames == _frames(model, 50_000)
    assert frames != _frames(CameraModel(rate_hz=240, noise_rad=2e-3, dropout=0.2, seed=6), 50_000)


def test_the_calibration_file_is_read_and_bad_ones_are_refused(tmp_path):
    good = tmp_path / "cal.json"
    good.write_text('{"camera_model": {"rate_hz": 90, "noise_rad": 0.0004, "unknown": 1}}')
    model = CameraModel.from_file(good, delay_s=0.01)
    assert (model.rate_hz, model.noise_rad, model.delay_s) == (90, 0.0004, 0.01)
    (tmp_path / "bad.json").write_text("[1, 2]")
    with pytest.raises(UserInputError, match="--camera-calibration"):
        CameraModel.from_file(tmp_path / "bad.json")
    with pytest.raises(UserInputError, match="--camera-dropout"):
        CameraModel(dropout=1.0)
