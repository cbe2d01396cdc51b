"""Many closed-loop episodes at once: batched MuJoCo, the episode rule, live-only stepping.

:func:`run_sweep` runs one episode per initial state under a vectorised controller
(``controller((n, 4) states) -> (n,) torques``, with ``transverse``), in chunks of
:class:`~butterfly_mj.mujoco.batch.BatchRunner`. Every episode is ended by the same
:class:`~butterfly_mj.mujoco.termination.Termination` as a single episode with the same
:class:`~butterfly_mj.mujoco.episode.EpisodeConfig`, and gets the same verdict. Between steps only
the live simulations are processed (most starts of a region-of-attraction grid lose contact within
a second, and finished simulations are not stepped again).

Per episode it records the verdict and metrics: the largest transverse norm over the judging
window, the time after which the transverse norm stayed below the tolerance, the smallest normal
force (from the ball's acceleration: m (a - g) is the summed contact force, at the first physics
step of each control period as a single episode reads it), the largest slip speed and torque.

A :class:`Perturbation` departs per episode from the nominal loop: noise on the state the
controller reads, the motor's torque limit, delay (whole control periods) and resolution, and
blows to the ball and the plates (each a force over one physics step, so the soft contact
reacts within the step as to a blow; during it the in-plane normal force can read negative:
the wedged ball's out-of-plane friction holds it).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from butterfly_mj.control import as_controller, fresh, rows_of
from butterfly_mj.io import Progress
from butterfly_mj.mujoco.batch import BatchRunner
from butterfly_mj.mujoco.episode import (
    EpisodeConfig,
    check_control_period,
    control_substeps,
    termination_for,
)
from butterfly_mj.outcome import METRICS, Outcome

__all__ = ["SweepResult", "Perturbation", "run_sweep"]

Array = NDArray[np.float64]
#: Control periods of state noise drawn at once per episode.
NOISE_BLOCK = 256


@dataclasses.dataclass(frozen=True)
class Perturbation:
    """Per-episode departures from the nominal closed loop (arrays of length n, or (n, k)).

    Attributes
    ----------
    state_noise : (n, 4) or None
        Standard deviation of white noise on the state the controller reads, per component
        (theta, phi, theta', phi') [rad, rad/s]; the verdict and metrics use the true state.
    seeds : (n,) int or None
        Each episode's noise seed: its noise depends on nothing else (not on the batch).
    torque_limit : (n,) or None
        Motor torque limit per episode [N m] (inf: none), on top of the config's.
    delay_periods : (n,) int or None
        Actuation delay in whole control periods: the torque computed in period k acts in
        period k + delay (zero torque before the first one arrives).
    torque_quantum : (n,) or None
        The motor's torque resolution [N m]: the command is rounded to a multiple of it (0:
        none), before the limit.
    ball_impulse : (n, 2) or None
        An impulse on the ball [N s], world x and y, applied as a force over the first physics
        step of the control period nearest ``impulse_time``; the contact reacts within it.
    plate_impulse : (n,) or None
        An angular impulse on the plates about the hinge [N m s], the same way.
    impulse_time : (n,) or None
        When the impulses act [s] (needed with either impulse).
    """

    state_noise: Array | None = None
    seeds: NDArray[np.int64] | None = None
    torque_limit: Array | None = None
    delay_periods: NDArray[np.int64] | None = None
    torque_quantum: Array | None = None
    ball_impulse: Array | None = None
    plate_impulse: Array | None = None
    impulse_time: Array | None = None

    def __post_init__(self) -> None:
        if self.state_noise is not None and self.seeds is None:
            raise ValueError("Perturbation: state_noise needs seeds")
        kicks = self.ball_impulse is not None or self.plate_impulse is not None
        if kicks and self.impulse_time is None:
            raise ValueError("Perturbation: an impulse needs impulse_time")

    def part(self, sel: slice) -> Perturbation:
        return Perturbation(**{f.name: None if getattr(self, f.name) is None
                               else np.asarray(getattr(self, f.name))[sel]
                               for f in dataclasses.fields(self)})  # fmt: skip


class _Noise:
    """Each episode's own noise stream, drawn in blocks of :data:`NOISE_BLOCK` periods."""

    def __init__(self, sigma: Array, seeds: NDArray[np.int64]) -> None:
        self.sigma = np.asarray(sigma, dtype=float)
        self.generators = [np.random.default_rng(int(seed)) for seed in seeds]
        self.block = np.zeros((self.sigma.shape[0], NOISE_BLOCK, 4))

    def at(self, k: int, alive: NDArray[np.intp]) -> Array:
        if k % NOISE_BLOCK == 0:
            for i in alive.tolist():
                self.block[i] = self.generators[i].standard_normal((NOISE_BLOCK, 4))
        return self.block[alive, k % NOISE_BLOCK] * self.sigma[alive]


class _Actuation:
    """Each episode's actuation delay (whole control periods) and torque resolution."""

    def __init__(self, delay: NDArray[np.int64] | None, quantum: Array | None, n: int) -> None:
        self.delay = None if delay is None else np.asarray(delay, dtype=np.int64)
        self.quantum = None if quantum is None else np.asarray(quantum, dtype=float)
        self.depth = 1 if self.delay is None else int(self.delay.max(initial=0)) + 1
        self.history = np.zeros((n, self.depth))

    def quantize(self, u: Array, alive: NDArray[np.intp]) -> Array:
        if self.quantum is None:
            return u
        q = self.quantum[alive]
        return np.where(q > 0, np.round(u / np.where(q > 0, q, 1.0)) * q, u)

    def applied(self, u: Array, k: int, alive: NDArray[np.intp]) -> Array:
        """The torque acting in period ``k``: the one computed ``delay`` periods before."""
        if self.delay is None:
            return u
        self.history[alive, k % self.depth] = u
        back = k - self.delay[alive]
        return np.where(back >= 0, self.history[alive, back % self.depth], 0.0)


class _Kicks:
    """Impulses as generalized forces over one physics step (the ball's x, y; the hinge)."""

    def __init__(self, perturbation: Perturbation, runner: BatchRunner, period_s: float) -> None:
        n, dt = runner.nsim, float(runner.model.opt.timestep)
        self.period = np.round(np.asarray(perturbation.impulse_time) / period_s).astype(np.int64)
        self.force = np.zeros((n, 3))  # ball x, ball y, hinge, as forces over one step
        if perturbation.ball_impulse is not None:
            self.force[:, :2] = np.asarray(perturbation.ball_impulse, dtype=float) / dt
        if perturbation.plate_impulse is not None:
            self.force[:, 2] = np.asarray(perturbation.plate_impulse, dtype=float) / dt
        self.qfrc = runner.batch.bind("qfrc_applied")
        self.dofs = [runner.ball.vx, runner.ball.vy, runner._hv]
        self.active: NDArray[np.intp] = np.zeros(0, dtype=np.intp)

    def start(self, k: int, alive: NDArray[np.intp]) -> None:
        self.active = alive[self.period[alive] == k]
        if self.active.size:
            self.qfrc[np.ix_(self.active, self.dofs)] = self.force[self.active]

    def stop(self) -> None:
        if self.active.size:
            self.qfrc[np.ix_(self.active, self.dofs)] = 0.0
            self.active = self.active[:0]


@dataclasses.dataclass
class SweepResult(Outcome):
    """The :class:`~butterfly_mj.outcome.Outcome` of each initial state (arrays of length n),
    with the states and the work done.

    Attributes
    ----------
    states : (n, 4) initial states.
    physics_steps : int
        Episode-steps really simulated (the sum over episodes).
    """

    states: Array = dataclasses.field(default_factory=lambda: np.empty((0, 4)))
    physics_steps: int = 0

    def columns(self) -> dict[str, Any]:
        """The metrics, then ``states`` and ``physics_steps`` (the ``roa --log`` arrays)."""
        return {**super().columns(), "states": self.states, "physics_steps": self.physics_steps}


def run_sweep(
    params,
    model: mujoco.MjModel,
    controller,
    states: Array,
    config: EpisodeConfig | None = None,
    *,
    batch_size: int = 1024,
    nthread: int = 0,
    progress: Progress | None = None,
    perturbation: Perturbation | None = None,
) -> SweepResult:
    """One episode from each initial state (n, 4); see the module docstring. ``perturbation``:
    per-episode state noise and torque limits (:class:`Perturbation`)."""
    config = config or EpisodeConfig()
    controller = as_controller(controller)
    check_control_period(controller, config.control_rate)
    states = np.asarray(states, dtype=float).reshape(-1, 4)
    n_all = states.shape[0]
    parts, total_steps = [], 0
    for start in range(0, n_all, batch_size):
        chunk = slice(start, min(start + batch_size, n_all))
        part, steps = _run_chunk(
            params, model, controller, states[chunk], config, nthread, progress,
            (perturbation or Perturbation()).part(chunk),
        )  # fmt: skip
        parts.append(part.columns())
        total_steps += steps
    columns = {name: np.concatenate([p[name] for p in parts]) if parts else np.empty(0)
               for name in METRICS}  # fmt: skip
    return SweepResult(**columns, states=states, physics_steps=total_steps)


def _run_chunk(params, model, controller, states, config, nthread, progress, perturbation):
    n = states.shape[0]
    controller = fresh(controller, n)  # a law with memory: one per episode, cleared
    runner = BatchRunner(params, model, n, nthread)
    runner.set_states(states)
    dt = float(model.opt.timestep)
    rule = termination_for(params, dt, config)
    per_control = control_substeps(dt, config.control_rate)
    n_ctrl = max(1, int(round(config.duration / (dt * per_control))))
    recorder = rule.recorder(n, end_s=n_ctrl * per_control * dt, control_period=per_control * dt)
    reason = np.zeros(n, dtype=int)
    end = np.full(n, n_ctrl * per_control)
    alive = np.arange(n)
    limit = config.torque_limit
    limits = perturbation.torque_limit
    if limits is not None and limit is not None:
        limits = np.minimum(limits, limit)
    noise = None
    if perturbation.state_noise is not None:
        noise = _Noise(perturbation.state_noise, perturbation.seeds)
    actuation = _Actuation(perturbation.delay_periods, perturbation.torque_quantum, n)
    kicks = None
    if perturbation.impulse_time is not None:
        kicks = _Kicks(perturbation, runner, dt * per_control)
    steps_done = reported = 0
    # The structure of run_episode: per control period, read, control, pose (with the
    # impedance), then the period's physics steps; the end rule once per period.
    for k in range(n_ctrl):
        step = k * per_control
        x = runner.get_states(alive)
        finite = np.all(np.isfinite(x), axis=1)
        if not finite.all():
            reason[alive[~finite]] = 1
            end[alive[~finite]] = step
            alive, x = alive[finite], x[finite]
        if not alive.size:
            break
        if noise is None:  # one table lookup for the two
            u, x_perp = controller.torque_and_transverse(x, **rows_of(controller, alive))
        else:
            u = controller(x + noise.at(k, alive), **rows_of(controller, alive))
            x_perp = controller.transverse(x)  # of the true state
        u = actuation.quantize(np.asarray(u, dtype=float).reshape(-1), alive)
        if limits is not None:
            u = np.clip(u, -limits[alive], limits[alive])
        elif limit is not None:
            u = np.clip(u, -limit, limit)
        u = actuation.applied(u, k, alive)
        if kicks is not None:
            kicks.start(k, alive)
        fn, slip, code = runner.control_period(u, alive, rule, step, per_control, kicks)
        steps_done += alive.size * per_control
        recorder.record(alive, step * dt, np.linalg.norm(x_perp, axis=1), fn=fn, slip=slip,
                        torque=u, settled=rule.settled(step))  # fmt: skip
        ended = code > 0
        if ended.any():
            reason[alive[ended]] = code[ended]
            end[alive[ended]] = step + per_control
            alive = alive[~ended]
        if progress is not None and k % 100 == 99:
            progress(100 * per_control * n)
            reported += 100
    if progress is not None and reported < n_ctrl:  # the nominal rest: ended episodes are done
        progress((n_ctrl - reported) * per_control * n)
    return recorder.finish(reason, end * dt), steps_done
