"""The package in a few calls, with the command line's defaults.

Parameters, an orbit, a MuJoCo episode and its forces; the gains come from
:func:`controllers.stabilize` (the controllers package stands beside this one). Each call is what
the command of the same purpose does, with the same defaults:

================================  ==========================================
``robot("report")``               ``--robot report`` (Table 2.1), ``--params``, ``--param``
``plan(params, "designed")``      ``butterfly-mj plan --vhc designed``
``controllers.stabilize(orbit)``  ``butterfly-mj stabilize`` (Q = I, sampled-data gains)
``episode(params, orbit, ctrl)``  ``butterfly-mj episode`` (20 s from the orbit, 1 kHz)
``contact_forces(log)``           the forces an episode logged, beside the multipliers
``mujoco_model(params)``          the compiled model (``butterfly-mj mjcf`` writes its folder)
================================  ==========================================

Disk cache: ``plan``, ``mujoco_model`` and the geometry tables they build keep their results in
the set-up cache (:mod:`butterfly_mj.cache`: the user cache folder, keyed by every input and the
source code), so a second call is fast; ``BUTTERFLY_MJ_CACHE=off`` or
``butterfly_mj.cache.configure(enabled=False)`` keeps everything in memory.
``controllers.stabilize`` writes to it only with ``cache=True``.

Example (``butterfly-mj episode`` weights z ten times more than the report's Q = I; both are
stabilising, see :data:`controllers.EPISODE_Q`):

>>> import numpy as np
>>> import butterfly_mj as bmj
>>> import controllers
>>> params = bmj.robot("report")
>>> orbit = bmj.plan(params, "designed")
>>> round(orbit.period, 2)
8.28
>>> gains = controllers.stabilize(orbit, Q=controllers.EPISODE_Q)
>>> summary, log = bmj.episode(params, orbit, gains.controller, duration=2.0)
>>> summary["verdict"], summary["contact_drops"]
('attracted', 0)
>>> forces = bmj.contact_forces(log)
>>> bool(np.all(forces["Fn"] > 0))
True
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from butterfly_mj.control import as_controller
from butterfly_mj.io import Outputs, check_output_file
from butterfly_mj.model.params import RobotParams, load_params
from butterfly_mj.model.robots import robot_params
from butterfly_mj.mujoco.episode import EpisodeConfig
from butterfly_mj.mujoco.log import EpisodeLog
from butterfly_mj.mujoco.runtime import ButterflyMujoco
from butterfly_mj.planning.orbit import PeriodicOrbit
from butterfly_mj.planning.presets import OrbitSpec
from butterfly_mj.runs.episode import SensorSettings, VideoSettings, run_mujoco_episode
from butterfly_mj.sensing.camera_model import CameraModel

__all__ = ["robot", "plan", "episode", "contact_forces", "mujoco_model", "CameraModel"]


def robot(
    name: str = "report", *, params_file: str | Path | None = None, **overrides: float
) -> RobotParams:
    """A robot's parameters: the preset, then a TOML file, then single overrides, as
    ``--robot``, ``--params`` and ``--param`` apply them.

    Parameters
    ----------
    name : {"report", "ntnu"}
        The preset: the report's Table 2.1, or the NTNU lab robot.
    params_file : path, optional
        A TOML file of parameters on the preset (``--params``).
    **overrides : float
        Single parameters (``m=0.004``, ``rim_delta2=0.0445``), SI units.

    Returns
    -------
    RobotParams
    """
    return load_params(params_file, overrides, base=robot_params(name))


def plan(params: RobotParams, vhc: str = "designed", **orbit: float) -> PeriodicOrbit:
    """The periodic orbit of a preset on ``params``, as ``butterfly-mj plan`` plans it.

    Parameters
    ----------
    params : RobotParams
    vhc : str
        The orbit preset: ``designed``, ``designed-robust``, ``surov2015``, ``ntnu``,
        ``report``, or ``family`` with ``a``, ``b``, ``phidot0``.
    **orbit : float
        Overrides of the preset's ``a``, ``b``, ``phi0`` [rad], ``phidot0`` [rad/s].

    Returns
    -------
    PeriodicOrbit
        Written to the set-up cache (see the module docstring).

    Raises
    ------
    UserInputError
        A VHC or speed that gives no rotation (the message says where and why).
    """
    return OrbitSpec(vhc, **orbit).plan(params)


def episode(
    params: RobotParams,
    orbit: PeriodicOrbit,
    controller: Callable[[NDArray[np.float64]], float],
    *,
    start: str = "orbit",
    duration: float = 20.0,
    video: str | Path | None = None,
    sensor: str = "state",
    camera: CameraModel | None = None,
    **config: Any,
) -> tuple[dict[str, Any], EpisodeLog]:
    """One closed-loop MuJoCo episode; returns (summary, log) as ``butterfly-mj episode`` prints
    and logs them.

    Parameters
    ----------
    params : RobotParams
        The simulated robot (the controller may be designed on another).
    orbit : PeriodicOrbit
        The orbit the episode starts on (``start="orbit"``) and is judged against.
    controller : callable
        ``controller(state) -> torque`` [N m], e.g. ``controllers.stabilize(orbit).controller``.
    start : {"orbit", "rest"}
    duration : float
        Simulated time [s].
    video : path, optional
        Render an mp4 there (written whole at the end, or not at all).
    sensor : {"state", "camera", "camera-model"}
        What the controller sees (the rendered camera or the camera model go through the
        delay-aware estimator).
    camera : CameraModel, optional
        Frame rate, latency, noise, ... of the camera (default: 60 Hz, 8 ms, no noise).
    config
        Further :class:`~butterfly_mj.mujoco.episode.EpisodeConfig` fields (``log_every``,
        ``seed``, ...). ``control_rate`` defaults to the controller's: ``1 / hold_period`` of
        sampled-data gains (else 1 kHz); a rate other than the gains' is refused
        (:class:`~butterfly_mj.errors.UserInputError` naming both).

    Returns
    -------
    summary : dict
        What ``butterfly-mj episode --json`` writes (verdict, contact drops, F_n, ...).
    log : EpisodeLog
        The per-step log.
    """
    hold = as_controller(controller).hold_period
    if hold is not None:
        config.setdefault("control_rate", 1.0 / hold)
    settings = EpisodeConfig(duration=duration, **config)
    sensors = SensorSettings(sensor=sensor)
    if video is None:
        return run_mujoco_episode(params, orbit, controller, settings, start=start,
                                  sensor=sensors, camera=camera)  # fmt: skip
    with Outputs() as out:
        target = out.reserve(check_output_file(video, (".mp4",)))
        result = run_mujoco_episode(
            params, orbit, controller, settings, start=start, sensor=sensors, camera=camera,
            video=VideoSettings(path=target),
        )  # fmt: skip
        out.commit()
    return result


def contact_forces(log: EpisodeLog) -> dict[str, NDArray[np.float64]]:
    """What an episode measured of the contact, per logged step.

    Parameters
    ----------
    log : EpisodeLog
        An episode's log (:func:`episode`).

    Returns
    -------
    dict of ndarray, each shape (n,)
        ``t`` [s]; MuJoCo's normal and tangential force on the ball, both plates together,
        ``Fn`` and ``Fs`` [N]; the constrained model's multipliers on the same states and
        torques, ``Fn_multiplier`` and ``Fs_multiplier`` [N] (an independent computation:
        F_n > 0 means the ball presses on the rims).
    """
    return {
        "t": log.t,
        "Fn": log.Fn.sum(axis=1),
        "Fs": log.Fs.sum(axis=1),
        "Fn_multiplier": log.Fn_analytic,
        "Fs_multiplier": log.Fs_analytic,
    }


def mujoco_model(params: RobotParams, **variant: Any) -> ButterflyMujoco:
    """The MuJoCo simulation of ``params``.

    Parameters
    ----------
    params : RobotParams
        The packaged model for the default robot, else a generated variant (its model folder
        is kept in the set-up cache, see the module docstring).
    **variant
        ``plates_locked``, ``torque_limit`` [N m], ``timestep`` [s], ``contact``
        (:class:`~butterfly_mj.mujoco.settings.ContactSettings`).

    Returns
    -------
    ButterflyMujoco
        ``set_state``, ``step``, ``contact_forces``, its ``model`` and ``data``.
    """
    return ButterflyMujoco.from_params(params, **variant)
