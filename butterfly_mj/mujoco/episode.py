"""Closed-loop MuJoCo episodes, headless, with any controller.

A controller is a :class:`~butterfly_mj.control.Controller`: any callable ``controller(state) ->
torque`` taking the generalized state (theta, phi, theta', phi') as a (4,) array and returning
the plate torque [N m], completed by :func:`~butterfly_mj.control.as_controller` (the fast
float path, the transverse coordinates of the log, ``describe()`` for the metadata, the hold
period its gains were designed for). This module never imports :mod:`controllers`; the CLI
wires the two.

The torque acts only through the plate motor, held for one control period (default 1 kHz, the
real robot's loop). The episode ends early, with the reason recorded, by the rule of
:class:`~butterfly_mj.mujoco.termination.Termination` - the same rule the batched sweeps apply.

Example
-------
>>> from butterfly_mj.model.params import RobotParams
>>> from butterfly_mj.mujoco.runtime import ButterflyMujoco
>>> sim = ButterflyMujoco.from_params(RobotParams())
>>> log = run_episode(sim, lambda x: 0.0, [0.0, 0.0, 0.0, 0.0], EpisodeConfig(duration=0.2))
>>> log.summary()["terminated_reason"] is None   # a ball at rest on the top waist stays there
True
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from butterfly_mj.control import Controller, as_controller, fresh
from butterfly_mj.errors import UserInputError
from butterfly_mj.fields import check, setting
from butterfly_mj.io import Progress, to_jsonable
from butterfly_mj.model.dynamics import ExcessiveModel, contact_forces
from butterfly_mj.mujoco.log import EpisodeLog
from butterfly_mj.mujoco.loop import ControlLoop, control_substeps, termination_for
from butterfly_mj.mujoco.runtime import ButterflyMujoco
from butterfly_mj.mujoco.termination import DIVERGED, Termination
from butterfly_mj.outcome import REASONS

__all__ = ["Controller", "EpisodeConfig", "run_episode", "termination_for", "check_control_period"]

Array = NDArray[np.float64]

#: Bytes per logged row of an episode (arrays of EpisodeLog), for the memory check.
LOG_ROW_BYTES = 8 * 22
LOG_MEMORY_LIMIT = 2 * 2**30


@dataclasses.dataclass(frozen=True)
class EpisodeConfig:
    """Settings of an episode (each field's help, unit and range are declared below).

    ``torque_limit`` saturates the plate torque on top of the controller's own; ``settle_s`` is
    the start-up time excluded from the contact checks (a state set exactly touching gets its
    contacts on the first steps); ``log_every`` logs one row (and reads MuJoCo's contact forces)
    every this many control steps; ``seed`` is recorded in the metadata (the episode itself is
    deterministic).
    """

    duration: float = setting(20.0, "simulated time [s]", lo=0.001, hi=36000)
    control_rate: float = setting(1000.0, "controller calls per second [Hz]", lo=1, hi=10000)
    torque_limit: float | None = setting(
        None, "saturate the plate torque [N m]", lo=0, hi=10, open_lo=True, optional=True
    )
    lost_contact_s: float = setting(
        0.02, "longest time without contact [s]", lo=0, hi=10, open_lo=True
    )
    slip_threshold: float = setting(
        0.01, "slip speed that ends an episode [m/s]", lo=0, hi=10, open_lo=True
    )
    settle_s: float = setting(0.005, "start-up time without contact checks [s]", lo=0, hi=1)
    converge_tol: float = setting(
        0.05, "transverse norm of an attracted verdict", lo=0, hi=10, open_lo=True, flag="--tol"
    )
    judge_window_s: float = setting(1.0, "final window of the verdict [s]", lo=0, hi=3600)
    log_every: int = setting(1, "log one row every N control steps", lo=1, hi=10**6, kind=int)
    seed: int = setting(0, "seed, recorded in the log", lo=0, hi=2**32 - 1, kind=int)

    def __post_init__(self) -> None:
        check(self)


def check_control_period(controller: Any, control_rate: float) -> None:
    """Refuse a control rate whose hold is not the one the controller's gains were designed for.

    Raises
    ------
    UserInputError
        If ``controller.hold_period`` is set and differs from ``1 / control_rate`` (relative
        1e-9), naming both.
    """
    hold = as_controller(controller).hold_period
    if hold is not None and abs(hold * control_rate - 1.0) > 1e-9:
        raise UserInputError(
            f"control_rate: {control_rate:g} Hz holds the torque {1e3 / control_rate:g} ms, but"
            f" the controller's gains were designed for a {1e3 * hold:g} ms hold (its"
            f" hold_period); run at {1.0 / hold:g} Hz or design the gains at {control_rate:g} Hz"
        )


def run_episode(
    sim: ButterflyMujoco,
    controller: Controller,
    x0: ArrayLike,
    config: EpisodeConfig | None = None,
    *,
    frame_callback: Callable[[ButterflyMujoco, float, Array], None] | None = None,
    frame_interval_s: float | None = None,
    progress: Progress | None = None,
    metadata: dict[str, Any] | None = None,
    period_s: float | None = None,
    native: bool = True,
) -> EpisodeLog:
    """Run one closed-loop episode from the generalized state ``x0``.

    Parameters
    ----------
    sim : ButterflyMujoco
        The simulation (its state is overwritten).
    controller : Controller
    x0 : array_like, shape (4,)
    config : EpisodeConfig
    frame_callback : callable, optional
        ``f(sim, t, state)`` called every ``frame_interval_s`` of simulated time (video), with
        the kinematics of the current state computed.
    frame_interval_s : float, optional
        Simulated time between frame callbacks [s] (default 1/30).
    progress : callable, optional
        Called with the number of control steps done since the last call.
    metadata : dict, optional
        Extra metadata for the log (orbit, gains' source, ...).
    period_s : float, optional
        Orbit period, for the last-period transverse norm.
    native : bool
        Run the physics steps in C when the extension is built (bit-identical; see
        :mod:`butterfly_mj.mujoco.native`).

    Returns
    -------
    EpisodeLog
        The per-step log, its end reason and its metadata (``log.summary()``, ``log.outcome()``).
    """
    config = config or EpisodeConfig()
    controller = fresh(as_controller(controller))  # a law with memory starts it cleared
    check_control_period(controller, config.control_rate)
    m, d = sim.model, sim.data
    dt = float(m.opt.timestep)
    loop = ControlLoop(sim, config, native=native)
    rule, per_control, n_ctrl = loop.rule, loop.per_control, loop.n_ctrl
    n_rows = -(-n_ctrl // config.log_every)
    if n_rows * LOG_ROW_BYTES > LOG_MEMORY_LIMIT:
        raise UserInputError(
            f"duration: the log of {config.duration:g} s would need"
            f" {n_rows * LOG_ROW_BYTES / 2**30:.1f} GiB (limit {LOG_MEMORY_LIMIT / 2**30:.0f}"
            " GiB); shorten the episode or log less often (--log-every N; log_every in the API)"
        )
    frame_interval = (frame_interval_s or 1 / 30) if frame_callback is not None else None
    loop.reset(x0)
    fast = controller.torque_from_floats
    limit, log_every = config.torque_limit, config.log_every
    rows: list[tuple] = []
    forces: list[tuple] = []
    reason = done = k = 0
    next_frame = 0.0
    qpos, ball_z = sim._qpos, sim.ball.z
    read, finite, begin, finish = loop.read, loop.finite, loop.begin, loop.finish
    mj_kinematics = mujoco.mj_kinematics
    start, cpu0 = time.perf_counter(), time.process_time()
    # One control period (ControlLoop, the Gymnasium environments' too): read the state,
    # compute the torque, set it and the contact impedance, log; then the period's physics
    # steps with the torque held. The end rule is judged once per period.
    for k in range(n_ctrl):
        step = k * per_control
        x = read()
        if not finite(x):
            reason = DIVERGED
            break
        u = float(fast(*x))
        if limit is not None:
            u = min(max(u, -limit), limit)
        slip = begin(u)
        logged = k % log_every == 0
        if logged:
            rows.append((step * dt, *x, u, slip, float(qpos[ball_z])))
        if frame_interval is not None and step * dt >= next_frame - 1e-9:
            loop.store()
            mj_kinematics(m, d)  # draw the state the controller just read, not the last step's
            frame_callback(sim, step * dt, np.array(x))
            next_frame += frame_interval
        reason = finish(slip, logged)
        if logged:
            forces.append(loop.force)
        if progress is not None:
            done += 1
            if done == 1000:
                progress(done)
                done = 0
        if reason:
            break
    loop.store()
    drops = loop.drops
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu0
    if progress is not None and done:
        progress(done)
    physics_steps = (k + (reason != DIVERGED)) * per_control
    return _make_log(
        sim,
        controller,
        x0,
        config,
        rule,
        rows,
        forces,
        REASONS[reason],
        wall,
        cpu,
        physics_steps,
        drops,
        metadata,
        period_s,
    )


def _make_log(
    sim: ButterflyMujoco,
    controller: Controller,
    x0: ArrayLike,
    config: EpisodeConfig,
    rule: Termination,
    rows: list[tuple],
    forces: list[tuple],
    reason: str | None,
    wall: float,
    cpu: float,
    physics_steps: int,
    drops: int,
    metadata: dict[str, Any] | None,
    period_s: float | None,
) -> EpisodeLog:
    """Arrays, multipliers, transverse coordinates and metadata of a finished episode."""
    k = min(len(rows), len(forces))  # a row without its forces (ended before the step) drops
    table = np.array(rows[:k], dtype=float).reshape(k, 8)
    f = np.array(forces[:k], dtype=float).reshape(k, 5)
    state, torque = table[:, 1:5], table[:, 5]
    x_perp = np.asarray(controller.transverse(state)) if k else np.full((0, 3), np.nan)
    if k:
        Fn_a, Fs_a = contact_forces(ExcessiveModel(sim.params, sim.geometry), state, torque)
    else:
        Fn_a = Fs_a = np.empty(0)
    meta = {
        "params": sim.params.to_dict(),
        "controller": controller.describe(),
        "config": dataclasses.asdict(config),
        "termination": rule.to_dict(),
        "x0": np.asarray(x0, dtype=float).tolist(),
        "mujoco_version": mujoco.__version__,
        "timestep_s": float(sim.model.opt.timestep),
        "control_period_s": control_substeps(float(sim.model.opt.timestep), config.control_rate)
        * float(sim.model.opt.timestep),
        "seed": config.seed,
        **(metadata or {}),
    }
    return EpisodeLog(
        t=table[:, 0],
        state=state,
        torque=torque,
        Fn=f[:, 0:2],
        Fs=f[:, 2:4],
        contacts=f[:, 4],
        slip=table[:, 6],
        ball_z=table[:, 7],
        x_perp=x_perp,
        Fn_analytic=Fn_a,
        Fs_analytic=Fs_a,
        terminated_reason=reason,
        wall_time_s=wall,
        cpu_time_s=cpu,
        physics_steps=physics_steps,
        contact_drops=drops,
        metadata=to_jsonable(meta),
        period_s=period_s,
    )
