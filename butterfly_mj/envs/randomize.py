"""Domain randomisation over the campaign axes, drawn at each reset from the environment's seed.

The names are a campaign spec's columns (:mod:`butterfly_mj.runs.campaign`), each with a
uniform range ``(low, high)``:

* the plant, which the gains do not know: ``scale.NAME`` (a factor on the nominal value) or
  ``param.NAME`` (the value) for any ``--param`` name, e.g. ``scale.m``, ``scale.R_b``,
  ``param.rim_cos2``; a new plant compiles a new MuJoCo model at that reset;
* actuation: ``actuation.delay`` [s] (rounded to whole control periods);
* sensing: ``noise.theta``, ``noise.phi``, ``noise.dtheta``, ``noise.dphi`` (standard deviation
  of white noise on the observed state [rad, rad/s]), and with ``sensor="camera-model"`` the
  camera's ``camera.rate_hz``, ``camera.delay_s``, ``camera.jitter_s``, ``camera.noise_rad``,
  ``camera.bias_rad``, ``camera.dropout``.

>>> import numpy as np
>>> rand = DomainRandomization({"scale.m": (0.9, 1.1), "actuation.delay": (0.0, 0.004)})
>>> a, b = rand.draw(np.random.default_rng(1)), rand.draw(np.random.default_rng(1))
>>> a == b and 0.9 <= a["scale.m"] <= 1.1
True
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np

from butterfly_mj.errors import UserInputError
from butterfly_mj.model.params import RobotParams, is_settable
from butterfly_mj.runs.campaign import CAMERA_COLUMNS, NOISE_COLUMNS
from butterfly_mj.sensing.camera_model import CameraModel

__all__ = ["DomainRandomization"]

DELAY = "actuation.delay"


def _known(name: str, camera: bool) -> bool:
    kind, _, rest = name.partition(".")
    if kind in ("scale", "param"):
        return is_settable(rest)
    return name in (DELAY, *NOISE_COLUMNS) or (camera and name in CAMERA_COLUMNS)


class DomainRandomization:
    """Uniform draws of campaign columns (see the module docstring).

    Parameters
    ----------
    ranges : mapping of str to (low, high)
    camera_sensor : bool
        Whether the camera model's columns may be drawn (``sensor="camera-model"``).
    """

    def __init__(self, ranges: Mapping[str, tuple[float, float]], *,
                 camera_sensor: bool = False) -> None:  # fmt: skip
        self.ranges: dict[str, tuple[float, float]] = {}
        for name in sorted(ranges):  # sorted: the draws do not depend on the mapping's order
            if not _known(name, camera_sensor):
                hint = (" (camera.* needs sensor='camera-model')"
                        if name in CAMERA_COLUMNS else "")  # fmt: skip
                raise UserInputError(
                    f"randomize: unknown column {name!r}{hint}; known: scale.NAME, param.NAME"
                    f" (--param names), {DELAY}, {', '.join(NOISE_COLUMNS)}, camera.* "
                )
            try:
                low, high = (float(v) for v in ranges[name])
            except (TypeError, ValueError):
                raise UserInputError(
                    f"randomize[{name!r}]: expected a (low, high) pair, got {ranges[name]!r}"
                ) from None
            if not (math.isfinite(low) and math.isfinite(high) and low <= high):
                raise UserInputError(
                    f"randomize[{name!r}]: need finite low <= high, got ({low}, {high})"
                )
            if (name == DELAY or name.startswith("noise.")) and low < 0:
                raise UserInputError(f"randomize[{name!r}]: must be >= 0, got low {low}")
            self.ranges[name] = (low, high)

    def __bool__(self) -> bool:
        return bool(self.ranges)

    @property
    def changes_plant(self) -> bool:
        return any(n.startswith(("scale.", "param.")) for n in self.ranges)

    def draw(self, rng: np.random.Generator) -> dict[str, float]:
        """One draw of every column, in name order."""
        return {n: float(rng.uniform(lo, hi)) for n, (lo, hi) in self.ranges.items()}

    @staticmethod
    def plant(nominal: RobotParams, draws: Mapping[str, float]) -> RobotParams:
        """The nominal robot with the drawn plant columns."""
        changes: dict[str, float] = {}
        for name, value in draws.items():
            kind, _, param = name.partition(".")
            if kind == "scale":
                changes[param] = nominal.value_of(param) * value
            elif kind == "param":
                changes[param] = value
        try:
            return nominal.replace(**changes) if changes else nominal
        except UserInputError as exc:
            raise UserInputError(f"randomize: the drawn plant is not a robot: {exc}") from None

    @staticmethod
    def delay_periods(draws: Mapping[str, float], period: float) -> int:
        """The actuation delay in whole control periods of ``period`` [s]."""
        return int(round(draws.get(DELAY, 0.0) / period))

    @staticmethod
    def noise(draws: Mapping[str, float]) -> np.ndarray:
        """Standard deviations (4,) of the observed (theta, phi, theta', phi')."""
        return np.array([draws.get(name, 0.0) for name in NOISE_COLUMNS])

    @staticmethod
    def camera(base: CameraModel, draws: Mapping[str, float], seed: int) -> CameraModel:
        """The camera model ``base`` with the drawn camera columns and the noise ``seed``."""
        changes = {n.partition(".")[2]: v for n, v in draws.items() if n in CAMERA_COLUMNS}
        try:
            return dataclasses.replace(base, seed=seed, **changes)
        except UserInputError as exc:
            raise UserInputError(f"randomize: the drawn camera is not valid: {exc}") from None
