"""The orbit task the environments share: robot, orbit, gains, observation and reward.

:func:`orbit_task` plans the orbit (``vhc``, a preset of :mod:`butterfly_mj.planning.presets`)
on the robot and designs the transverse LQR for it with the MuJoCo commands' weights
(:data:`controllers.EPISODE_Q`, sampled-data gains for the control period), as
``butterfly-mj episode`` does. The gains serve three ends: the transverse coordinates of the
reward and of the optional observation, the residual mode's base torque, and the policy of
:mod:`butterfly_mj.envs.policies`. The plant of a randomised episode differs from the robot the
gains were designed on, as in a campaign.

Observation (float64; the names and slices are in :attr:`OrbitTask.observation_structure`):

* ``angles``: sin theta, cos theta, sin phi, cos phi (with the camera model phi is the newest
  frame the camera has delivered: noisy and its latency old);
* ``velocities``: theta' [rad/s] and phi' [rad/s] (with the camera model, the age of that frame
  [s] instead of phi': the camera does not measure a velocity);
* ``transverse`` (``observe_transverse=True``): x_perp = (y, y', z) of the true state;
* ``phase`` (``observe_phase=True``): sin and cos of 2 pi s, s = t(phi) / T the orbit's time
  phase at the ball angle (the orbit is slow at its top, fast at its bottom).

Reward, in [0, 1]: ``tolerance(|x_perp|) * (1 - w + w * (1 - (u / tau_max)^2))`` with dm_control's
Gaussian tolerance (1 on the orbit, ``value_at_margin`` at ``margin``) and the control share
``w``; ``tau_max`` is the action bound.
"""

from __future__ import annotations

import dataclasses
import json
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import cumulative_trapezoid

import controllers
from butterfly_mj.errors import UserInputError
from butterfly_mj.fields import check, setting
from butterfly_mj.model.params import RobotParams, parse_param_overrides
from butterfly_mj.model.robots import DEFAULT_TORQUE_MAX, robot_params, robot_torque_max
from butterfly_mj.planning.orbit import PeriodicOrbit
from butterfly_mj.planning.presets import OrbitSpec

__all__ = ["RewardSettings", "OrbitTask", "orbit_task", "tolerance"]

Array = NDArray[np.float64]
TWO_PI = 2.0 * math.pi


@dataclasses.dataclass(frozen=True)
class RewardSettings:
    """The reward's shape (see the module docstring)."""

    margin: float = setting(
        0.1, "transverse norm at which the tracking reward is value_at_margin", lo=0, hi=100,
        open_lo=True,
    )  # fmt: skip
    value_at_margin: float = setting(
        0.1, "tracking reward at the margin", lo=0, hi=0.99, open_lo=True
    )
    control_weight: float = setting(0.2, "share of the reward the torque cost can take", lo=0, hi=1)

    def __post_init__(self) -> None:
        check(self)


def tolerance(distance: Any, margin: float, value_at_margin: float) -> Any:
    """dm_control's ``rewards.tolerance`` with bounds (0, 0) and the Gaussian sigmoid. Written
    here for the one formula: dm_control is not a dependency.

    Parameters
    ----------
    distance : float or ndarray
        Distance from the target (>= 0), any shape.
    margin : float
        The distance at which the value is ``value_at_margin`` (> 0).
    value_at_margin : float
        In (0, 1).

    Returns
    -------
    float or ndarray
        In (0, 1], 1 at distance 0; the shape of ``distance``.
    """
    scale = math.sqrt(-2.0 * math.log(value_at_margin))
    z = distance / margin * scale
    return np.exp(-0.5 * z * z) if isinstance(z, np.ndarray) else math.exp(-0.5 * z * z)


class OrbitTask:
    """What the orbit environments share (see the module docstring); built by
    :func:`orbit_task`.

    Attributes
    ----------
    params : RobotParams
        The nominal robot (the gains' and the unrandomised plant's).
    orbit : PeriodicOrbit
    law : controllers.lqr.TransverseLQR
        The transverse LQR designed for the control period.
    torque_max : float
        The action bound [N m].
    control_rate : float
        Control periods per second [Hz].
    observe_transverse, observe_phase : bool
        Add the transverse coordinates (y, y', z), and the orbit's time phase as (sin, cos),
        to the observation.
    reward : RewardSettings, optional
        The reward's shape (default :class:`RewardSettings`).
    name : str
        The task's name, for logs.
    """

    def __init__(
        self,
        params: RobotParams,
        orbit: PeriodicOrbit,
        law: Any,
        *,
        torque_max: float,
        control_rate: float,
        observe_transverse: bool = False,
        observe_phase: bool = False,
        reward: RewardSettings | None = None,
        name: str = "",
    ) -> None:
        self.params, self.orbit, self.law = params, orbit, law
        self.torque_max, self.control_rate, self.name = torque_max, control_rate, name
        self.observe_transverse, self.observe_phase = observe_transverse, observe_phase
        self.reward_settings = reward or RewardSettings()
        r = self.reward_settings
        self._scale = math.sqrt(-2.0 * math.log(r.value_at_margin)) / r.margin
        # The orbit's time phase as a function of phi: t(phi) = int dphi / phi' over one lap
        # (phi' > 0 along an orbit of the second kind), on a periodic grid.
        grid = orbit.phi0 + np.linspace(0.0, TWO_PI, 4097)
        t = cumulative_trapezoid(1.0 / orbit.phidot(grid), grid, initial=0.0)
        self._phase_grid, self._phase_of = grid - orbit.phi0, t / t[-1]
        parts = [("angles", 4), ("velocities", 2)]
        parts += [("transverse", 3)] if observe_transverse else []
        parts += [("phase", 2)] if observe_phase else []
        self.observation_structure: dict[str, slice] = {}
        start = 0
        for part, n in parts:
            self.observation_structure[part] = slice(start, start + n)
            start += n
        self.observation_size = start

    def bounds(self) -> tuple[Array, Array]:
        """(low, high) of the observation (angles and phase in [-1, 1], the rest unbounded)."""
        low = np.full(self.observation_size, -np.inf)
        high = np.full(self.observation_size, np.inf)
        for part in ("angles", "phase"):
            if part in self.observation_structure:
                low[self.observation_structure[part]] = -1.0
                high[self.observation_structure[part]] = 1.0
        return low, high

    def phase(self, phi: ArrayLike) -> Array:
        """The orbit's time phase s in [0, 1) at ball angles ``phi`` [rad]."""
        rel = np.mod(np.asarray(phi, dtype=float) - self.orbit.phi0, TWO_PI)
        return np.interp(rel, self._phase_grid, self._phase_of) % 1.0

    def observe(self, states: ArrayLike, x_perp: ArrayLike, phi_seen: ArrayLike | None = None,
                frame_age: ArrayLike | None = None) -> Array:  # fmt: skip
        """Observations ``(..., observation_size)`` of true states ``(..., 4)`` with their
        transverse coordinates ``(..., 3)``; with the camera model, the frame's phi and age."""
        x = np.asarray(states, dtype=float)
        th, phi, dth, dphi = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
        if phi_seen is not None:
            phi, dphi = np.asarray(phi_seen, dtype=float), np.asarray(frame_age, dtype=float)
        cols = [np.sin(th), np.cos(th), np.sin(phi), np.cos(phi), dth, dphi]
        if self.observe_transverse:
            xp = np.asarray(x_perp, dtype=float)
            cols += [xp[..., 0], xp[..., 1], xp[..., 2]]
        if self.observe_phase:
            s = TWO_PI * self.phase(x[..., 1])
            cols += [np.sin(s), np.cos(s)]
        return np.stack(cols, axis=-1)

    def observe_one(self, x: tuple[float, float, float, float],
                    x_perp: tuple[float, float, float], phi_seen: float | None = None,
                    frame_age: float = 0.0) -> Array:  # fmt: skip
        """:meth:`observe` of one state given as floats (the per-step path, in ``math``)."""
        th, phi, dth, dphi = x
        seen, last = (phi, dphi) if phi_seen is None else (phi_seen, frame_age)
        cols = [math.sin(th), math.cos(th), math.sin(seen), math.cos(seen), dth, last]
        if self.observe_transverse:
            cols += list(x_perp)
        if self.observe_phase:
            s = TWO_PI * float(self.phase(phi))
            cols += [math.sin(s), math.cos(s)]
        return np.array(cols)

    def reward(self, norm: Any, torque: Any) -> Any:
        """The reward (see the module docstring) of transverse norms and torques [N m]."""
        w = self.reward_settings.control_weight
        z = norm * self._scale
        u = torque / self.torque_max
        exp = np.exp if isinstance(z, np.ndarray) else math.exp
        return exp(-0.5 * z * z) * (1.0 - w * u * u)

    def describe(self) -> dict[str, Any]:
        return {
            "task": "orbit",
            "robot": self.name,
            "orbit": self.orbit.describe(),
            "torque_max_Nm": self.torque_max,
            "control_rate_hz": self.control_rate,
            "reward": dataclasses.asdict(self.reward_settings),
        }


_DESIGNS: dict[str, tuple[PeriodicOrbit, Any]] = {}


def _design(params: RobotParams, vhc: str, control_rate: float) -> tuple[PeriodicOrbit, Any]:
    """The orbit and its gains (memoised in the process; the orbit is in the set-up cache)."""
    key = json.dumps([params.to_dict(), vhc, control_rate], sort_keys=True, default=str)
    if key not in _DESIGNS:
        orbit = OrbitSpec(vhc).plan(params)
        law = controllers.stabilize(
            orbit, Q=controllers.EPISODE_Q, hold=1.0 / control_rate, cache=True
        ).controller
        _DESIGNS[key] = (orbit, law)
    return _DESIGNS[key]


def orbit_task(
    *,
    robot: str = "report",
    vhc: str = "designed",
    params: RobotParams | None = None,
    param: dict[str, float] | None = None,
    control_rate: float = 1000.0,
    torque_max: float | None = None,
    observe_transverse: bool = False,
    observe_phase: bool = False,
    reward: RewardSettings | dict[str, float] | None = None,
) -> OrbitTask:
    """The orbit task of a robot on an orbit preset, with its transverse LQR.

    Parameters
    ----------
    robot : str
        Robot preset (``report``, ``ntnu``).
    vhc : str
        Orbit preset (``designed``, ``surov2015``, ``ntnu``, ...).
    params : RobotParams, optional
        The robot itself, instead of a preset.
    param : dict, optional
        Overrides, as ``--param`` (``{"m": 0.004}``).
    control_rate : float
        Control periods per second [Hz], [1, 10000]; the gains are designed for it.
    torque_max : float, optional
        Action bound [N m], (0, 10]; default the robot's motor
        (:func:`~butterfly_mj.model.robots.robot_torque_max`).
    observe_transverse, observe_phase : bool
        Extend the observation (see :class:`OrbitTask`).
    reward : RewardSettings or dict, optional
        The reward's shape.

    Returns
    -------
    OrbitTask
    """
    base = robot_params(robot) if params is None else params
    if param:
        items = [f"{k}={v}" for k, v in dict(param).items()]
        base = base.replace(**parse_param_overrides(items))
    if not (math.isfinite(control_rate) and 1.0 <= control_rate <= 10000.0):
        raise UserInputError(f"control_rate: must be in [1, 10000] Hz, got {control_rate!r}")
    if torque_max is None:
        torque_max = robot_torque_max(robot) if params is None else DEFAULT_TORQUE_MAX
    if not (math.isfinite(torque_max) and 0 < torque_max <= 10):
        raise UserInputError(f"torque_max: must be in (0, 10] N m, got {torque_max!r}")
    if isinstance(reward, dict):
        try:
            reward = RewardSettings(**reward)
        except TypeError as exc:
            raise UserInputError(f"reward: {exc}") from None
    orbit, law = _design(base, vhc, float(control_rate))
    return OrbitTask(base, orbit, law, torque_max=float(torque_max),
                     control_rate=float(control_rate), observe_transverse=observe_transverse,
                     observe_phase=observe_phase, reward=reward,
                     name=robot if params is None else "custom")  # fmt: skip
