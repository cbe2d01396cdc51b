"""A camera without rendering: phi sampled at the frame times with latency, jitter, noise, bias
and dropped frames, for sweeps.

:class:`CameraModel` holds the numbers (``butterfly-mj camera calibrate`` measures them for the
rendered detector and writes them in the JSON form :meth:`CameraModel.from_file` reads);
:class:`ModelledCamera` produces the measurements from the true ball angle at each exposure.
Exposures fall on the control grid (the loop can only act on a frame at a control instant):
the frame period is ``1 / rate`` with each exposure moved by a uniform jitter of +-``jitter_s``
and rounded to the grid; the frame arrives ``delay_s`` after its exposure. The random draws come
from one seeded generator: same settings and seed, same frames.

Example
-------
>>> cam = ModelledCamera(CameraModel(rate_hz=100, delay_s=0.01, noise_rad=0.0), control_dt=1e-3)
>>> [cam.exposes(k) for k in range(12)].count(True)
2
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

from butterfly_mj.errors import UserInputError
from butterfly_mj.fields import check, setting

__all__ = ["CameraModel", "ModelledCamera", "with_calibration"]


@dataclasses.dataclass(frozen=True)
class CameraModel:
    """What the camera measures of the ball, and when (the ``--camera-*`` options)."""

    rate_hz: float = setting(
        60.0, "camera frames per second [Hz]", lo=1, hi=1000, flag="--camera-rate"
    )
    delay_s: float = setting(0.008, "camera latency [s]", lo=0, hi=0.2, flag="--camera-delay")
    jitter_s: float = setting(
        0.0, "exposure-time jitter, uniform +- [s]", lo=0, hi=0.05, flag="--camera-jitter"
    )
    noise_rad: float = setting(
        0.0, "phi noise per frame, standard deviation [rad]", lo=0, hi=0.1, flag="--camera-noise"
    )
    bias_rad: float = setting(0.0, "constant phi bias [rad]", lo=-0.1, hi=0.1, flag="--camera-bias")
    dropout: float = setting(
        0.0, "probability that a frame is lost", lo=0, hi=0.9, flag="--camera-dropout"
    )
    uncompensated: bool = setting(
        False, "fuse each frame as if it were current (ignore the latency)", kind=bool,
        flag="--camera-uncompensated",
    )  # fmt: skip
    seed: int = setting(0, "seed of the noise, jitter and dropouts", lo=0, hi=2**32 - 1, kind=int)

    def __post_init__(self) -> None:
        check(self)

    @classmethod
    def from_file(cls, path: str | Path, **overrides: Any) -> CameraModel:
        """The model ``butterfly-mj camera calibrate`` wrote (its ``camera_model`` entry)."""
        try:
            data = json.loads(Path(path).read_text())["camera_model"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise UserInputError(
                f"--camera-calibration {path}: not a calibration file ({exc})"
            ) from None
        known = {f.name for f in dataclasses.fields(cls)}
        return cls(**{**{k: v for k, v in data.items() if k in known}, **overrides})


def with_calibration(given: CameraModel, path: str | Path | None) -> CameraModel:
    """``given`` (the options) over the numbers of a calibration file, when there is one: an
    option set away from its default wins over the file."""
    if path is None:
        return given
    changed = {k: v for k, v in vars(given).items() if v != getattr(CameraModel(), k)}
    return CameraModel.from_file(path, **changed)


class ModelledCamera:
    """Frames of a :class:`CameraModel` on a control grid of period ``control_dt`` [s]."""

    def __init__(self, model: CameraModel, *, control_dt: float) -> None:
        self.model, self.dt = model, control_dt
        self._rng = np.random.default_rng(model.seed)
        self.delay_steps = int(round(model.delay_s / control_dt))
        self._period = 1.0 / model.rate_hz
        self._next = 0.0
        self._due = self._draw_exposure()

    def _draw_exposure(self) -> int:
        jitter = self.model.jitter_s
        t = self._next + (self._rng.uniform(-jitter, jitter) if jitter > 0 else 0.0)
        return max(0, int(round(t / self.dt)))

    def exposes(self, step: int) -> bool:
        """Whether a frame is exposed at control step ``step`` (call once per step, in order)."""
        if step < self._due:
            return False
        self._next += self._period
        self._due = max(step + 1, self._draw_exposure())
        return True

    def measure(self, phi_true: float) -> float | None:
        """The frame's phi [rad], or None for a dropped frame."""
        m = self.model
        lost = m.dropout > 0 and self._rng.random() < m.dropout
        noise = self._rng.normal(0.0, m.noise_rad) if m.noise_rad > 0 else 0.0
        return None if lost else phi_true + m.bias_rad + noise

    def measure_state(self, state, phi_near: float) -> float | None:
        """The frame of the true generalized ``state`` (a frame source of
        :class:`~butterfly_mj.sensing.feedback.EstimatedFeedback`)."""
        return self.measure(float(state[1]))

    def describe(self) -> dict[str, Any]:
        return {"sensor": "camera-model", **dataclasses.asdict(self.model)}
