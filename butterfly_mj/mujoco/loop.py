"""One simulation stepped one control period at a time, under the package's end rule.

A control period is: read the state, (the caller computes the torque), :meth:`ControlLoop.begin`
sets the torque and the contact impedance for the state and returns the slip speed, then
:meth:`ControlLoop.finish` runs the period's physics steps with the torque held and judges the
end rule (:class:`~butterfly_mj.mujoco.termination.Termination`) once. This is the body of
:func:`~butterfly_mj.mujoco.episode.run_episode` and of the Gymnasium environments
(:mod:`butterfly_mj.envs`): one implementation, so that an environment driven by a controller
steps exactly as the episode does.

Example
-------
>>> from butterfly_mj.model.params import RobotParams
>>> from butterfly_mj.mujoco.episode import EpisodeConfig
>>> loop = ControlLoop(ButterflyMujoco.from_params(RobotParams()), EpisodeConfig(duration=0.01))
>>> x = loop.reset([0.0, 0.2, 0.0, 0.0])
>>> slip = loop.begin(0.0)
>>> loop.finish(slip), loop.k, loop.n_ctrl          # (end code: 0 goes on), periods done, nominal
(0, 1, 10)
"""

from __future__ import annotations

import math
from typing import Any

from numpy.typing import ArrayLike

from butterfly_mj.model.xp import SCALAR
from butterfly_mj.mujoco.native import period_steps
from butterfly_mj.mujoco.runtime import ButterflyMujoco
from butterfly_mj.mujoco.termination import Termination

__all__ = ["ControlLoop", "control_substeps", "termination_for"]


def termination_for(sim_params, timestep: float, config: Any) -> Termination:
    """The end rule of episodes with ``config`` (an
    :class:`~butterfly_mj.mujoco.episode.EpisodeConfig`) on a robot of ``sim_params``."""
    reach = sim_params.rim.max_radius() + sim_params.R_b
    return Termination.for_robot(
        reach,
        timestep=timestep,
        lost_contact_s=config.lost_contact_s,
        slip_threshold=config.slip_threshold,
        settle_s=config.settle_s,
        converge_tol=config.converge_tol,
        judge_window_s=config.judge_window_s,
    )


def control_substeps(timestep: float, control_rate: float) -> int:
    """Physics steps per control period (at least one)."""
    return max(1, int(round(1.0 / (control_rate * timestep))))


class ControlLoop:
    """The control periods of one simulation (see the module docstring).

    Parameters
    ----------
    sim : ButterflyMujoco
        The simulation (its state is overwritten by :meth:`reset`).
    config : EpisodeConfig
        Control rate, duration (the nominal number of periods :attr:`n_ctrl`) and end rule.
    native : bool
        Run the physics steps in C when the extension is built (bit-identical).

    Attributes
    ----------
    k : int
        Control periods finished since :meth:`reset`.
    step : int
        Physics steps at the start of the current period.
    drops : int
        Physics steps without contact after settling, so far.
    """

    def __init__(self, sim: ButterflyMujoco, config: Any, *, native: bool = True) -> None:
        self.sim, self.config = sim, config
        self.timestep = dt = float(sim.model.opt.timestep)
        self.rule = termination_for(sim.params, dt, config)
        self.per_control = control_substeps(dt, config.control_rate)
        self.period = self.per_control * dt
        self.n_ctrl = max(1, int(round(config.duration / self.period)))
        self.physics = period_steps(sim, native=native)
        self.k = self.step = self.drops = 0
        self._ctrl, self._act = sim._ctrl, sim.actuator
        self._warn, self._qpos, self._ball_y = sim._warnings, sim._qpos, sim.ball.y

    def reset(self, x0: ArrayLike) -> tuple[float, float, float, float]:
        """Set the state (theta, phi, theta', phi') and start counting; the state read back."""
        self.sim.set_state(x0)
        self.physics.load()
        self.k = self.step = self.drops = 0
        return self.read()

    def read(self) -> tuple[float, float, float, float]:
        """The state (theta, phi, theta', phi') now, phi unwrapped (floats: the hot path)."""
        return self.sim.read_state()

    @staticmethod
    def finite(x: tuple[float, float, float, float]) -> bool:
        """Whether every entry of the state ``x`` is finite (else the episode diverged)."""
        isfinite = math.isfinite
        return isfinite(x[0]) and isfinite(x[1]) and isfinite(x[2]) and isfinite(x[3])

    def begin(self, torque: float) -> float:
        """Hold ``torque`` [N m] for this period, set the contact impedance for the state;
        the slip speed [m/s]."""
        if self._act >= 0:
            self._ctrl[self._act] = torque  # before begin(): the impedance reads it
        return self.physics.begin()

    def finish(self, slip: float, forces: bool = True) -> int:
        """Run the period's physics steps and judge the end rule: the end code (an index into
        :data:`~butterfly_mj.outcome.REASONS`, 0: go on). With ``forces`` the period's first
        step's contact forces are in ``physics.force``."""
        step = self.step
        longest, self.drops = self.physics.steps(self.per_control, step, self.rule, forces)
        self.k += 1
        self.step = step + self.per_control
        return self.rule.reason_code(
            step=step,
            finite=True,
            warned=any(self._warn.tolist()),
            slip=slip,
            without=longest,
            ball_y=self._qpos[self._ball_y],
            xp=SCALAR,
        )

    @property
    def force(self) -> tuple[float, float, float, float, int]:
        """(F_n front, F_n back, F_s front, F_s back, contacts) of the last period's first step."""
        return self.physics.force

    def store(self) -> None:
        """Give the simulation its contact state back (for its own read-outs and rendering)."""
        self.physics.store()
