"""Closed-loop MuJoCo episodes, headless, with any controller.

A controller is any callable ``controller(state) -> torque`` taking the generalized state
(theta, phi, theta', phi') as a (4,) array (or (n, 4) for batches) and returning the plate torque
[N m]. Optional attributes are used when present: ``transverse(states) -> (n, 3)`` for logging the
transverse coordinates, and ``describe() -> dict`` for the log's metadata. This module never
imports :mod:`controllers`; the CLI wires the two.

The torque acts only through the plate motor, held for one control period (default 1 kHz, the
real robot's loop; MuJoCo steps at 1 ms). The episode ends early, with the reason recorded, when

* ``lost_contact`` — no ball-plate contact for more than ``lost_contact_s`` (20 ms),
* ``ball_fell`` — the ball centre is below every point of the plates,
* ``slip`` — the slip speed exceeds ``slip_threshold`` [m/s],
* ``diverged`` — MuJoCo raised a warning, or the state is not finite.

Example
-------
>>> log = run_episode(sim, controller, x0, EpisodeConfig(duration=5.0))   # doctest: +SKIP
>>> log.summary()["terminated_reason"]                                      # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from butterfly_mj.errors import UserInputError
from butterfly_mj.io import save_npz, to_jsonable, write_json
from butterfly_mj.model.dynamics import ExcessiveModel, contact_forces
from butterfly_mj.mujoco.runtime import ButterflyMujoco

__all__ = ["Controller", "EpisodeConfig", "EpisodeLog", "run_episode", "load_log"]

Array = NDArray[np.float64]
TWO_PI = 2.0 * math.pi


class Controller(Protocol):
    """What the episode runner needs of a controller."""

    def __call__(self, state: Array) -> float | Array: ...


@dataclasses.dataclass(frozen=True)
class EpisodeConfig:
    """Settings of an episode.

    Attributes
    ----------
    duration : float
        Simulated time [s].
    control_rate : float
        Controller calls per second [Hz]; the torque is held in between.
    torque_limit : float or None
        Saturation of the plate torque [N m], on top of the controller's own.
    lost_contact_s : float
        Longest tolerated time without a ball-plate contact [s].
    slip_threshold : float
        Largest tolerated slip speed [m/s].
    settle_s : float
        Start-up time excluded from the contact checks (a state set exactly touching gets its
        contacts on the first steps) [s].
    seed : int
        Recorded in the metadata; the episode itself is deterministic.
    """

    duration: float = 20.0
    control_rate: float = 1000.0
    torque_limit: float | None = None
    lost_contact_s: float = 0.02
    slip_threshold: float = 0.01
    settle_s: float = 0.005
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("duration", "control_rate", "lost_contact_s", "slip_threshold"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise UserInputError(f"{name}: must be positive and finite, got {value!r}")
        if self.torque_limit is not None and not (
            math.isfinite(self.torque_limit) and self.torque_limit > 0
        ):
            raise UserInputError(f"torque_limit: must be positive, got {self.torque_limit!r}")


@dataclasses.dataclass
class EpisodeLog:
    """Per-control-step log of an episode (arrays of length n) and its metadata.

    Attributes
    ----------
    t : (n,) times [s]; state : (n, 4); torque : (n,) [N m];
    Fn, Fs : (n, 2) MuJoCo's force on the ball from the front and back plate [N];
    contacts : (n,) number of ball-plate contacts; slip : (n,) [m/s]; ball_z : (n,) [m];
    x_perp : (n, 3) transverse coordinates (NaN if the controller has none);
    Fn_analytic, Fs_analytic : (n,) Lagrange multipliers on the same states and torques [N].
    """

    t: Array
    state: Array
    torque: Array
    Fn: Array
    Fs: Array
    contacts: Array
    slip: Array
    ball_z: Array
    x_perp: Array
    Fn_analytic: Array
    Fs_analytic: Array
    terminated_reason: str | None
    wall_time_s: float
    physics_steps: int
    metadata: dict[str, Any]
    period_s: float | None = None

    ARRAYS = (
        "t",
        "state",
        "torque",
        "Fn",
        "Fs",
        "contacts",
        "slip",
        "ball_z",
        "x_perp",
        "Fn_analytic",
        "Fs_analytic",
    )

    def summary(self) -> dict[str, Any]:
        """The JSON summary of ``butterfly-mj episode``."""
        duration = float(self.t[-1] + (self.t[1] - self.t[0])) if self.t.size > 1 else 0.0
        settled = self.t >= self.metadata["config"]["settle_s"]
        fn_total = self.Fn.sum(axis=1)
        laps = (self.state[-1, 1] - self.state[0, 1]) / TWO_PI
        out: dict[str, Any] = {
            "duration_s": duration,
            "periods_completed": int(max(0.0, math.floor(laps + 1e-9))),
            "terminated_reason": self.terminated_reason,
            "lost_contact": bool(np.any(self.contacts[settled] == 0))
            or self.terminated_reason in ("lost_contact", "ball_fell"),
            "Fn_min_N": float(np.min(fn_total[settled])) if settled.any() else None,
            "transverse_norm_last_period": None,
            "realtime_factor": duration / self.wall_time_s if self.wall_time_s > 0 else None,
            "steps_per_second": self.physics_steps / self.wall_time_s
            if self.wall_time_s > 0
            else None,
            "slip_speed_max": float(np.max(self.slip)),
            "torque_peak_Nm": float(np.max(np.abs(self.torque))),
            "ball_z_max_m": float(np.max(np.abs(self.ball_z))),
        }
        if np.all(np.isfinite(self.x_perp)):
            window = self.period_s or duration
            last = self.t >= self.t[-1] - window
            out["transverse_norm_last_period"] = float(
                np.max(np.linalg.norm(self.x_perp[last], axis=1))
            )
        return out

    def save(self, path: str | Path) -> tuple[Path, Path]:
        """Write ``path`` (.npz arrays) and the same name with .json (metadata and summary),
        each atomically."""
        path = Path(path).with_suffix(".npz")
        save_npz(path, **{name: getattr(self, name) for name in self.ARRAYS})
        meta = {**self.metadata, "summary": self.summary()}
        write_json(path.with_suffix(".json"), meta)
        return path, path.with_suffix(".json")


def load_log(path: str | Path) -> tuple[dict[str, Array], dict[str, Any]]:
    """Arrays and metadata of a saved episode log."""
    path = Path(path).with_suffix(".npz")
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    return arrays, json.loads(path.with_suffix(".json").read_text())


def run_episode(
    sim: ButterflyMujoco,
    controller: Controller,
    x0: ArrayLike,
    config: EpisodeConfig | None = None,
    *,
    frame_callback: Callable[[ButterflyMujoco, float, Array], None] | None = None,
    frame_interval_s: float | None = None,
    progress: Callable[[int], None] | None = None,
    metadata: dict[str, Any] | None = None,
    period_s: float | None = None,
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
        ``f(sim, t, state)`` called every ``frame_interval_s`` of simulated time (video).
    progress : callable, optional
        Called with the number of control steps done since the last call.
    metadata : dict, optional
        Extra metadata for the log (orbit, gains' source, ...).
    period_s : float, optional
        Orbit period, for the last-period transverse norm.
    """
    config = config or EpisodeConfig()
    dt = float(sim.model.opt.timestep)
    per_control = max(1, int(round(1.0 / (config.control_rate * dt))))
    n_steps = int(round(config.duration / dt))
    n_ctrl = -(-n_steps // per_control)
    frame_interval = (frame_interval_s or 1 / 30) if frame_callback is not None else None
    next_frame = 0.0
    sim.set_state(x0)
    warnings0 = sim.warnings()
    limit = config.torque_limit
    rim_low = -(sim.params.rim_delta0 + abs(sim.params.rim_delta2) + sim.params.R_b)
    lost_limit = int(round(config.lost_contact_s / dt))
    settle_steps = int(round(config.settle_s / dt))

    t = np.empty(n_ctrl)
    state = np.empty((n_ctrl, 4))
    torque = np.empty(n_ctrl)
    Fn = np.empty((n_ctrl, 2))
    Fs = np.empty((n_ctrl, 2))
    contacts = np.empty(n_ctrl)
    slip = np.empty(n_ctrl)
    ball_z = np.empty(n_ctrl)
    reason = None
    without_contact = 0
    u = 0.0
    k = 0  # control steps logged
    d = sim.data
    start = time.perf_counter()
    step = 0
    get_state, slip_speed, sim_step = sim.get_state, sim.slip_speed, sim.step
    forces = sim.contact_forces_per_plate
    isfinite = math.isfinite
    ball_y = sim.ball_qpos + 1
    for step in range(n_steps):
        if step % per_control == 0:
            x = get_state()
            if not (isfinite(x[0]) and isfinite(x[1]) and isfinite(x[2]) and isfinite(x[3])):
                reason = "diverged"
                break
            u = float(controller(x))
            if limit is not None:
                u = min(max(u, -limit), limit)
            t[k] = step * dt
            state[k] = x
            torque[k] = u
            slip[k] = slip_speed()
            ball_z[k] = d.qpos[ball_y + 1]
        if frame_interval is not None and step * dt >= next_frame - 1e-9:
            frame_callback(sim, step * dt, x)  # x: the latest controller reading
            next_frame += frame_interval
        sim_step(u)
        if step % per_control == 0:
            fn0, fn1, fs0, fs1, count = forces()
            Fn[k] = fn0, fn1
            Fs[k] = fs0, fs1
            contacts[k] = count
            k += 1
            if progress is not None and k % 1000 == 0:
                progress(1000)
            if step >= settle_steps:
                if slip[k - 1] > config.slip_threshold:
                    reason = "slip"
                    break
        if d.ncon == 0 and step >= settle_steps:
            without_contact += 1
            if without_contact > lost_limit:
                reason = "lost_contact"
                break
        else:
            without_contact = 0
        if d.qpos[ball_y] < rim_low:
            reason = "ball_fell"
            break
        if step % 100 == 99 and sim.warnings() > warnings0:  # (reading warnings is slow)
            reason = "diverged"
            break
    wall = time.perf_counter() - start
    if reason is None and sim.warnings() > warnings0:
        reason = "diverged"
    physics_steps = step + 1
    sl = slice(0, k)
    t, state, torque = t[sl], state[sl], torque[sl]
    transverse = getattr(controller, "transverse", None)
    x_perp = (
        np.asarray(transverse(state)) if transverse is not None and k else np.full((k, 3), np.nan)
    )
    if k:
        Fn_a, Fs_a = contact_forces(ExcessiveModel(sim.params, sim.geometry), state, torque)
    else:
        Fn_a = Fs_a = np.empty(0)
    describe = getattr(controller, "describe", None)
    meta = {
        "params": sim.params.to_dict(),
        "controller": describe() if describe is not None else type(controller).__name__,
        "config": dataclasses.asdict(config),
        "x0": np.asarray(x0, dtype=float).tolist(),
        "mujoco_version": mujoco.__version__,
        "timestep_s": dt,
        "seed": config.seed,
        **(metadata or {}),
    }
    return EpisodeLog(
        t=t,
        state=state,
        torque=torque,
        Fn=Fn[sl],
        Fs=Fs[sl],
        contacts=contacts[sl],
        slip=slip[sl],
        ball_z=ball_z[sl],
        x_perp=x_perp,
        Fn_analytic=Fn_a,
        Fs_analytic=Fs_a,
        terminated_reason=reason,
        wall_time_s=wall,
        physics_steps=physics_steps,
        metadata=to_jsonable(meta),
        period_s=period_s,
    )
