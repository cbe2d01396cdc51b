"""``ButterflyOrbit-v0`` vectorised over the package's batched stepping.

:class:`ButterflyOrbitVectorEnv` steps ``num_envs`` simulations of one model together
(:class:`~butterfly_mj.mujoco.batch.BatchRunner`: one ``mujoco.batch.Batch``, MuJoCo's thread
pool, the sweep's control period :meth:`~butterfly_mj.mujoco.batch.BatchRunner.control_period`),
with the single environment's task, reward, end rule and verdicts, so that it equals
``num_envs`` single environments (to rounding: the batched contact impedance is computed with
numpy, the single one with ``math``). Gymnasium's ``NEXT_STEP`` autoreset: the step after an
environment's episode ended resets it (its action is ignored, its reward 0).

Built with ``gymnasium.make_vec("ButterflyOrbit-v0", num_envs=64,
vectorization_mode="vector_entry_point", ...)`` and the single environment's keyword arguments,
except those that give each environment its own model or estimator (``randomize``,
``sensor="camera-model"``, ``render_mode``): those need ``vectorization_mode="sync"``.
``reset(options=...)`` takes ``start``, ``state`` ((4,) or (num_envs, 4)), ``orbit_phi`` (a
number or (num_envs,)) and Gymnasium's ``reset_mask``.

>>> import gymnasium as gym
>>> import butterfly_mj.envs
>>> envs = gym.make_vec("ButterflyOrbit-v0", num_envs=3, vectorization_mode="vector_entry_point",
...                     duration=0.01)
>>> obs, info = envs.reset(seed=0)
>>> obs.shape, envs.action_space.shape
((3, 6), (3, 1))
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from butterfly_mj.envs.orbit import check_start, env_timestep, initial_state, task_and_config
from butterfly_mj.envs.task import RewardSettings
from butterfly_mj.errors import UserInputError
from butterfly_mj.mujoco.batch import BatchRunner
from butterfly_mj.mujoco.files import load_model
from butterfly_mj.mujoco.loop import control_substeps, termination_for
from butterfly_mj.outcome import METRICS, REASONS

__all__ = ["ButterflyOrbitVectorEnv"]

Array = NDArray[np.float64]
_REASONS = np.array(REASONS, dtype=object)
_PER_ENV = ("randomize", "sensor", "camera", "render_mode")


class ButterflyOrbitVectorEnv(VectorEnv):
    """``num_envs`` orbit environments stepped as one batch (see the module docstring).

    Parameters
    ----------
    num_envs : int
        Simulations stepped together, [1, 100000].
    nthread : int
        MuJoCo threads (0: one per CPU).
    robot, vhc, params, param, control_rate, duration, timestep, torque_max
        As :class:`~butterfly_mj.envs.orbit.ButterflyOrbitEnv`.
    observe_transverse, observe_phase, residual, reward, start, episode
        As :class:`~butterfly_mj.envs.orbit.ButterflyOrbitEnv`.
    **per_env
        ``randomize``, ``sensor``, ``camera``, ``render_mode``: refused (each environment would
        need its own model or estimator; use ``vectorization_mode="sync"``).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int,
        *,
        nthread: int = 0,
        robot: str = "report",
        vhc: str = "designed",
        params: Any = None,
        param: dict[str, float] | None = None,
        control_rate: float = 1000.0,
        duration: float = 20.0,
        timestep: float | str | None = "auto",
        torque_max: float | None = None,
        observe_transverse: bool = False,
        observe_phase: bool = False,
        residual: bool = False,
        reward: RewardSettings | dict[str, float] | None = None,
        start: str = "orbit",
        episode: dict[str, Any] | None = None,
        **per_env: Any,
    ) -> None:
        given = {k: v for k, v in per_env.items() if v not in (None, "state")}
        if given:
            raise UserInputError(
                f"{', '.join(sorted(given))}: the vectorised environment shares one model and"
                " sees the state; use gymnasium.make_vec(..., vectorization_mode='sync') for"
                " per-environment randomisation, the camera model or rendering"
            )
        unknown = set(per_env) - set(_PER_ENV)
        if unknown:
            raise UserInputError(f"unknown keyword arguments {sorted(unknown)}")
        if not (isinstance(num_envs, int) and 1 <= num_envs <= 100_000):
            raise UserInputError(f"num_envs: an integer in [1, 100000], got {num_envs!r}")
        self.task, self.config = task_and_config(
            start, duration, episode, robot=robot, vhc=vhc, params=params, param=param,
            control_rate=control_rate, torque_max=torque_max, reward=reward,
            observe_transverse=observe_transverse, observe_phase=observe_phase,
        )  # fmt: skip
        self.num_envs, self.residual, self.start = num_envs, residual, start
        params = self.task.params
        model = load_model(params, timestep=env_timestep(timestep, self.task),
                           torque_limit=self.task.torque_max)  # fmt: skip
        self.runner = BatchRunner(params, model, num_envs, nthread)
        self.timestep = dt = float(model.opt.timestep)
        self.rule = termination_for(params, dt, self.config)
        self.per_control = control_substeps(dt, self.config.control_rate)
        self.period = self.per_control * dt
        self.n_ctrl = max(1, int(round(self.config.duration / self.period)))
        tau = self.task.torque_max
        self.single_action_space = gym.spaces.Box(-tau, tau, shape=(1,), dtype=np.float64)
        low, high = self.task.bounds()
        self.single_observation_space = gym.spaces.Box(low, high, dtype=np.float64)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.observation_structure = self.task.observation_structure
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.period))}
        self._all = np.arange(num_envs)
        self._none = self._all[:0]
        self._k = np.zeros(num_envs, dtype=int)
        # the instants the verdict is judged on: (t, |x_perp|, F_n, slip, torque) per period
        self._trace = np.zeros((num_envs, self.n_ctrl, 5))
        self._ended = np.zeros(num_envs, dtype=bool)
        self._states = np.zeros((num_envs, 4))
        self._norms = np.zeros(num_envs)
        self._base = np.zeros(num_envs)
        self._started = False

    @property
    def dt(self) -> float:
        return self.period

    def _starts(self, ids: Array, options: dict[str, Any]) -> Array:
        """The start states (len(ids), 4) of ``options`` (per environment where given so)."""
        options = dict(options)
        for key, size in (("state", 4), ("orbit_phi", 1)):
            if key in options:
                value = np.asarray(options[key], dtype=float)
                if value.ndim == (2 if size == 4 else 1) and len(value) == self.num_envs:
                    return np.stack([initial_state(self.task, *check_start({key: v}, self.start))
                                     for v in value[ids]])  # fmt: skip
        kind, value = check_start(options, self.start)
        return np.repeat(initial_state(self.task, kind, value)[None], ids.size, axis=0)

    def _reset_ids(self, ids: Array, options: dict[str, Any]) -> None:
        self.runner.set_states(
            self._starts(ids, options), None if ids.size == self.num_envs else ids
        )
        self._k[ids] = 0
        self._ended[ids] = False
        self._states[ids] = self.runner.get_states(ids)

    def _observe(self) -> Array:
        """The observations of every environment; keeps the transverse norms and (residual
        mode) the LQR's torques at the states, which share the gains' table lookup."""
        x = self._states
        if self.residual:
            self._base, x_perp = self.task.law.torque_and_transverse(x)
        else:
            x_perp = self.task.law.transverse(x)
        self._norms = np.sqrt(np.einsum("ij,ij->i", x_perp, x_perp))
        return self.task.observe(x, x_perp)

    def reset(self, *, seed: int | list[int] | None = None,
              options: dict[str, Any] | None = None) -> tuple[Array, dict[str, Any]]:  # fmt: skip
        """Reset every environment (or those of ``options["reset_mask"]``)."""
        super().reset(seed=seed if isinstance(seed, int) or seed is None else seed[0])
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        ids = self._all if mask is None else self._all[np.asarray(mask, dtype=bool)]
        if mask is not None and not self._started:
            raise UserInputError("reset_mask: the first reset resets every environment")
        self._reset_ids(ids, options)
        self._started = True
        return self._observe(), self._infos(np.zeros(self.num_envs), np.zeros(self.num_envs),
                                np.zeros(self.num_envs), [None] * self.num_envs)  # fmt: skip

    def step(self, actions: Any) -> tuple[Array, Array, Array, Array, dict[str, Any]]:
        if not self._started:
            raise gym.error.ResetNeeded("step: call reset() first")
        a = np.asarray(actions, dtype=float).reshape(-1)
        if a.shape != (self.num_envs,) or not np.all(np.isfinite(a)):
            raise UserInputError(
                f"actions: expected {self.num_envs} finite torques [N m], got shape"
                f" {np.shape(actions)}"
            )
        restart, live = self._none, self._all
        if self._ended.any():  # NEXT_STEP autoreset: these only reset
            restart, live = self._all[self._ended], self._all[~self._ended]
            self._reset_ids(restart, {})
        tau = self.task.torque_max
        u = np.zeros(self.num_envs)
        fn, slip = np.zeros(self.num_envs), np.zeros(self.num_envs)
        code = np.zeros(self.num_envs, dtype=int)
        if live.size:
            # every environment live and in step (the common case): slices and one scalar
            # physics step, without fancy indexing
            sel = slice(None) if live.size == self.num_envs else live
            k = self._k[sel]
            k0 = int(k[0])
            if not (k == k0).all():
                k0 = None
            step = k * self.per_control if k0 is None else k0 * self.per_control
            base = self._base[sel] if self.residual else 0.0
            u[sel] = np.clip(a[sel] + base, -tau, tau)
            fn[sel], slip[sel], code[sel] = self.runner.control_period(
                u[sel], live, self.rule, step, self.per_control
            )
            row = np.column_stack([np.broadcast_to(step * self.timestep, live.shape),
                                   self._norms[sel], fn[sel], slip[sel], u[sel]])  # fmt: skip
            if k0 is None:
                self._trace[live, k] = row
            else:
                self._trace[sel, k0] = row
            self._k[sel] += 1
            x = self.runner.get_states(None if live.size == self.num_envs else live)
            diverged = ~np.isfinite(x).all(axis=1)
            if diverged.any():
                code[sel] = np.where(diverged & (code[sel] == 0), 1, code[sel])
                x[diverged] = 0.0
            self._states[sel] = x
        obs = self._observe()
        rewards = np.where(code == 0, self.task.reward(self._norms, u), 0.0)
        terminated = code > 0
        truncated = ~terminated & (self._k >= self.n_ctrl)
        if restart.size:
            rewards[restart] = 0.0
            terminated[restart] = truncated[restart] = False
        done = terminated | truncated
        infos = self._infos(u, fn, slip, _REASONS[code])
        if done.any():
            ended = self._all[done]
            self._outcomes(infos, ended, code)
            self._ended[ended] = True
        return obs, rewards, terminated, truncated, infos

    def _infos(self, u: Array, fn: Array, slip: Array, reasons: list) -> dict[str, Any]:
        every = np.ones(self.num_envs, dtype=bool)
        infos = {
            "time_s": self._k * self.period,
            "state": self._states.copy(),
            "torque_Nm": u,
            "Fn_N": fn,
            "slip_m_s": slip,
            "transverse_norm": self._norms.copy(),
            "reason": np.asarray(reasons, dtype=object),
        }
        for key in list(infos):
            infos[f"_{key}"] = every
        return infos

    def _outcomes(self, infos: dict[str, Any], ended: Array, code: Array) -> None:
        """The verdict and metrics of the episodes ``ended`` (masked like Gymnasium's infos)."""
        rows = {name: np.full(self.num_envs, None, dtype=object) for name in METRICS}
        mask = np.zeros(self.num_envs, dtype=bool)
        mask[ended] = True
        for i in ended.tolist():
            k = int(self._k[i])
            t, norm, fn, slip, u = self._trace[i, :k].T
            row = self.rule.judge(
                t,
                norm,
                fn=fn,
                slip=slip,
                torque=u,
                reason=code[i],
                end_s=k * self.period,
                control_period=self.period,
            ).row()
            for name in METRICS:
                rows[name][i] = row[name]
        for name in METRICS:
            infos[name], infos[f"_{name}"] = rows[name], mask

    def close_extras(self, **kwargs: Any) -> None:
        self.runner = None
