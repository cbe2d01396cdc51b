"""``ButterflyOrbit-v0``: hold the ball on the planned orbit with the plate torque.

The environment steps the package's own MuJoCo simulation one control period per ``step``
(:class:`~butterfly_mj.mujoco.loop.ControlLoop`: the body of ``butterfly-mj episode``'s loop, the
engine's rim contact, the episode's time step and end rule), so that the transverse LQR applied
as a policy reproduces the episode. Not a Gymnasium ``MujocoEnv``: that class loads a model
file, builds its action space from ``actuator_ctrlrange`` and steps with
``mj_step(nstep=frame_skip)``, which would skip the per-period contact impedance. The members a
``MujocoEnv`` user reaches for are here: ``model``, ``data``, ``frame_skip``, ``dt``,
``observation_structure``.

* action: the plate torque [N m], ``Box(-tau_max, tau_max, (1,))``; tau_max is the robot's motor
  (0.1 N m), and the model's motor gets that ``ctrlrange``. With ``residual=True`` the action is
  added to the transverse LQR's torque (the sum clipped to the bound).
* observation, reward: :mod:`butterfly_mj.envs.task`.
* ``terminated`` when the episode ends by the package's rule (:data:`~butterfly_mj.outcome.
  REASONS`: diverged, slip, lost contact, ball fell); ``truncated`` at ``duration``.
* ``info``: ``time_s``, ``state`` (theta, phi, theta', phi'; phi unwrapped), ``torque_Nm`` (as
  applied), ``Fn_N`` (MuJoCo's normal force, both plates, the period's first step),
  ``friction_ratio`` (|F_s| / F_n), ``slip_m_s``, ``contacts``, ``transverse_norm``, ``reason``;
  at the end also ``verdict`` and the episode's metrics (:data:`~butterfly_mj.outcome.METRICS`),
  by the same recorder as ``butterfly-mj episode``.

>>> import gymnasium as gym
>>> import butterfly_mj.envs
>>> env = gym.make("ButterflyOrbit-v0", duration=0.01)
>>> obs, info = env.reset(seed=0)
>>> obs.shape, env.action_space.high.tolist()
((6,), [0.1])
>>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
>>> 0.0 <= reward <= 1.0, terminated, round(info["time_s"], 6)
(True, False, 0.001)
"""

from __future__ import annotations

import collections
import math
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from numpy.typing import NDArray

from butterfly_mj.control import as_controller
from butterfly_mj.envs.randomize import DomainRandomization
from butterfly_mj.envs.task import OrbitTask, RewardSettings, orbit_task
from butterfly_mj.errors import UserInputError
from butterfly_mj.mujoco.episode import EpisodeConfig
from butterfly_mj.mujoco.loop import ControlLoop
from butterfly_mj.mujoco.runtime import ButterflyMujoco
from butterfly_mj.mujoco.termination import DIVERGED
from butterfly_mj.outcome import METRICS, REASONS
from butterfly_mj.planning.orbit import START_STATES, start_state
from butterfly_mj.runs.episode import SensorSettings, sensing_controller
from butterfly_mj.sensing.camera_model import CameraModel

__all__ = ["ButterflyOrbitEnv", "SENSORS", "START_OPTIONS"]

Array = NDArray[np.float64]
SENSORS = ("state", "camera-model")
#: The keys ``reset(options=...)`` takes.
START_OPTIONS = ("start", "state", "orbit_phi")


def check_start(options: dict[str, Any] | None, default: str) -> tuple[str, Any]:
    """(start kind, value) of ``reset``'s ``options``: ``{"start": "orbit" | "rest"}``,
    ``{"state": (theta, phi, theta', phi')}`` or ``{"orbit_phi": phi}`` (on the orbit there)."""
    options = dict(options or {})
    unknown = set(options) - set(START_OPTIONS)
    if unknown:
        raise UserInputError(
            f"reset options: unknown {sorted(unknown)}; known: {', '.join(START_OPTIONS)}"
        )
    if "state" in options:
        x = np.asarray(options["state"], dtype=float)
        if x.shape != (4,) or not np.all(np.isfinite(x)):
            raise UserInputError(f"reset options: state must be 4 finite numbers, got {x!r}")
        return "state", x
    if "orbit_phi" in options:
        phi = float(options["orbit_phi"])
        if not math.isfinite(phi):
            raise UserInputError(f"reset options: orbit_phi must be finite, got {phi!r}")
        return "orbit_phi", phi
    start = options.get("start", default)
    if start not in START_STATES:
        raise UserInputError(
            f"reset options: start must be one of {', '.join(START_STATES)}, got {start!r}"
        )
    return start, None


def initial_state(task: OrbitTask, kind: str, value: Any) -> Array:
    """The generalized start state of :func:`check_start`'s answer."""
    if kind == "state":
        return np.array(value, dtype=float)
    if kind == "orbit_phi":
        return task.orbit.state(np.array(value))
    return start_state(task.orbit, kind)


def task_and_config(start: str, duration: float, episode: dict[str, Any] | None,
                    **task: Any) -> tuple[OrbitTask, EpisodeConfig]:  # fmt: skip
    """The orbit task (:func:`~butterfly_mj.envs.task.orbit_task` of ``task``) and the episode
    settings of an environment, its start checked."""
    check_start({"start": start}, start)
    made = orbit_task(**task)
    try:
        config = EpisodeConfig(duration=duration, control_rate=task["control_rate"],
                               **(episode or {}))  # fmt: skip
    except TypeError as exc:
        raise UserInputError(f"episode: {exc}") from None
    return made, config


def env_timestep(value: float | str | None, task: OrbitTask) -> float | None:
    """The MuJoCo time step [s] of an environment's ``timestep`` argument: ``"auto"`` (the
    default, as every MuJoCo command's ``--timestep``) is the largest step the task's orbit
    allows (:func:`~butterfly_mj.runs.timestep.auto_timestep`); ``None`` is the model's
    own (0.25 ms, kept as None); seconds in (0, 0.01] are taken as they are."""
    from butterfly_mj.runs.timestep import resolve

    if value is None:
        return None
    if isinstance(value, str) and value != "auto":
        raise UserInputError(f"timestep: 'auto' or seconds in (0, 0.01], got {value!r}")
    if not isinstance(value, str) and not (0 < value <= 0.01):
        raise UserInputError(f"timestep: must lie in (0, 0.01] s, got {value!r}")
    return resolve(value, task.orbit)


class ButterflyOrbitEnv(gym.Env):
    """Hold the ball on the planned orbit (see the module docstring).

    Parameters
    ----------
    robot : str
        Robot preset (``report``, ``ntnu``).
    params : RobotParams, optional
        The robot itself, instead of a preset.
    vhc : str
        Orbit preset (``designed``, ``surov2015``, ``ntnu``, ...).
    param : dict, optional
        ``--param`` overrides of the robot, ``{"m": 0.004}``.
    control_rate : float
        Control periods per second [Hz] (one ``step``); the gains are designed for it.
    duration : float
        Episode length [s] (``truncated`` after ``duration * control_rate`` steps).
    timestep : float or "auto" or None
        MuJoCo time step [s]; ``"auto"`` (default): the largest the orbit allows, as the MuJoCo
        commands' ``--timestep auto`` (1 ms on the designed orbit); None: the model's own.
    torque_max : float, optional
        Action bound [N m] (default: the robot's motor).
    observe_transverse, observe_phase : bool
        Extend the observation (:mod:`butterfly_mj.envs.task`).
    sensor : {"state", "camera-model"}
        ``camera-model``: phi is seen through the camera model's delayed, noisy frames, and the
        residual mode's LQR sees the delay-aware estimate (as ``episode --sensor camera-model``).
    camera : CameraModel, optional
        The camera model's settings (its seed is drawn at each reset).
    residual : bool
        Add the action to the transverse LQR's torque.
    randomize : dict, optional
        Domain randomisation: campaign column -> (low, high) (:mod:`butterfly_mj.envs.randomize`).
    reward : dict or RewardSettings, optional
    start : {"orbit", "rest"}
        Default start of ``reset`` (``options`` override it).
    episode : dict, optional
        Further :class:`~butterfly_mj.mujoco.episode.EpisodeConfig` fields of the end rule
        (``lost_contact_s``, ``slip_threshold``, ``settle_s``, ``converge_tol``,
        ``judge_window_s``).
    render_mode : {None, "rgb_array", "human"}
    width, height : int
        ``rgb_array`` frame size [px].
    camera_name : {"vision", "oblique"}
        Scene camera of ``rgb_array``.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 1000}

    def __init__(
        self,
        *,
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
        sensor: str = "state",
        camera: CameraModel | None = None,
        residual: bool = False,
        randomize: dict[str, tuple[float, float]] | None = None,
        reward: RewardSettings | dict[str, float] | None = None,
        start: str = "orbit",
        episode: dict[str, Any] | None = None,
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
        camera_name: str = "vision",
    ) -> None:
        if sensor not in SENSORS:
            raise UserInputError(f"sensor: one of {', '.join(SENSORS)}, got {sensor!r}")
        if render_mode not in (None, *ButterflyOrbitEnv.metadata["render_modes"]):
            raise UserInputError(f"render_mode: None, 'rgb_array' or 'human', got {render_mode!r}")
        if camera is not None and sensor != "camera-model":
            raise UserInputError("camera: acts only with sensor='camera-model'")
        if camera_name not in ("vision", "oblique"):
            raise UserInputError(f"camera_name: 'vision' or 'oblique', got {camera_name!r}")
        self.task, self.config = task_and_config(
            start, duration, episode, robot=robot, vhc=vhc, params=params, param=param,
            control_rate=control_rate, torque_max=torque_max, reward=reward,
            observe_transverse=observe_transverse, observe_phase=observe_phase,
        )  # fmt: skip
        self.randomization = DomainRandomization(
            randomize or {}, camera_sensor=sensor == "camera-model"
        )
        self.sensor, self.camera_settings = sensor, camera or CameraModel()
        self.residual, self.start = residual, start
        self.timestep = env_timestep(timestep, self.task)
        self.render_mode, self.width, self.height = render_mode, width, height
        self.camera_name = camera_name
        tau = self.task.torque_max
        self.action_space = gym.spaces.Box(-tau, tau, shape=(1,), dtype=np.float64)
        low, high = self.task.bounds()
        self.observation_space = gym.spaces.Box(low, high, dtype=np.float64)
        self.observation_structure = self.task.observation_structure
        self._plant = self.task.params
        self._renderer = self._viewer = None
        self._build(self._plant)
        # "human" only where a window can open (Gymnasium's check_env makes every mode listed)
        from butterfly_mj.mujoco.viewer import display_problem

        problem = display_problem()
        if render_mode == "human" and problem:
            raise UserInputError(f"render_mode='human': {problem}")
        modes = ["rgb_array"] + ([] if problem else ["human"])
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt)),
                         "render_modes": modes}  # fmt: skip
        self._x: tuple[float, float, float, float] | None = None

    # ------------------------------------------------------------------ MujocoEnv's members
    def _build(self, params: Any) -> None:
        """The simulation and control loop of the plant ``params``."""
        self.sim = ButterflyMujoco.from_params(
            params, timestep=self.timestep, torque_limit=self.task.torque_max
        )
        self.loop = ControlLoop(self.sim, self.config)
        self.close()  # a renderer or viewer of the previous plant's model

    @property
    def model(self) -> mujoco.MjModel:
        return self.sim.model

    @property
    def data(self) -> mujoco.MjData:
        return self.sim.data

    @property
    def frame_skip(self) -> int:
        """Physics steps per ``step``."""
        return self.loop.per_control

    @property
    def dt(self) -> float:
        """Simulated time per ``step`` [s]."""
        return self.loop.period

    # ------------------------------------------------------------------ episode
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        kind, value = check_start(options, self.start)
        draws = self.randomization.draw(self.np_random) if self.randomization else {}
        plant = DomainRandomization.plant(self.task.params, draws)
        if plant != self._plant:
            self._plant = plant
            self._build(plant)
        self._draws = draws
        self._noise = DomainRandomization.noise(draws)
        self._noisy = bool(self._noise.any())
        self._noise_rng = np.random.default_rng(self.np_random.integers(2**63))
        delay = DomainRandomization.delay_periods(draws, self.dt)
        self._pending = collections.deque([0.0] * delay)
        self._feedback = None
        if self.sensor == "camera-model":
            self._feedback = self._camera_loop(draws, int(self.np_random.integers(2**32)))
        x = self.loop.reset(initial_state(self.task, kind, value))
        self._trace: list[tuple[float, float, float, float, float]] = []
        self._ended = False
        obs = self._observe(x)
        return obs, self._info(x, self._norm, 0.0, 0.0, (0.0,) * 5)

    def _camera_loop(self, draws: dict[str, float], seed: int) -> Any:
        """The camera model and delay-aware estimator ahead of the LQR (or of no torque)."""
        camera = DomainRandomization.camera(self.camera_settings, draws, seed)
        law = self.task.law if self.residual else as_controller(lambda x: 0.0)
        wrapped, _ = sensing_controller(self._plant, self.sim, law,
                                        SensorSettings(sensor="camera-model"), camera,
                                        self.config)  # fmt: skip
        return wrapped

    def _observe(self, x: tuple[float, float, float, float]) -> Array:
        """The observation of the true state ``x``; keeps ``x`` and its transverse norm."""
        self._x = x
        y, dy, z = x_perp = self.task.law.transverse_from_floats(*x)
        self._norm = math.sqrt(y * y + dy * dy + z * z)
        seen = x
        if self._noisy:
            seen = tuple((np.array(x) + self._noise * self._noise_rng.standard_normal(4)).tolist())
        if self._feedback is None:
            return self.task.observe_one(seen, x_perp)
        phi, age = self._newest_frame()
        return self.task.observe_one(seen, x_perp, phi_seen=phi, frame_age=age)

    def _newest_frame(self) -> tuple[float, float]:
        """(phi, age [s]) of the newest frame the camera has delivered (its latency elapsed);
        before the first, phi 0 and the time since the reset plus the latency."""
        fb, k = self._feedback, self.loop.k
        delay = fb.frames_from.delay_steps
        for exposed, phi, _ in reversed(fb.detections):
            if exposed + delay <= k:
                return phi, (k - exposed) * self.dt
        return 0.0, (k + delay) * self.dt

    def step(self, action: Any) -> tuple[Array, float, bool, bool, dict[str, Any]]:
        """One control period with the plate torque ``action`` (shape (1,) [N m], clipped to
        the action bound; in residual mode added to the LQR's torque).

        Returns
        -------
        observation : ndarray
            Named and sliced by the ``observation_structure`` attribute.
        reward : float
            In [0, 1] (:meth:`~butterfly_mj.envs.task.OrbitTask.reward`); 0 on the period the
            episode ends by a verdict.
        terminated : bool
            The ball lost contact, slipped or the state diverged (the package's end rule).
        truncated : bool
            ``duration`` reached.
        info : dict
            ``time_s``, ``state``, ``torque_Nm``, ``Fn_N``, ``friction_ratio``, ``slip_m_s``,
            ``transverse_norm``, ``reason``; at the end the verdict and the episode's metrics.
        """
        if self._x is None:
            raise gym.error.ResetNeeded("step: call reset() first")
        if self._ended:
            raise gym.error.ResetNeeded("step: the episode has ended; call reset()")
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != (1,) or not math.isfinite(a[0]):
            raise UserInputError(f"action: expected one finite torque [N m], got {action!r}")
        tau, x = self.task.torque_max, self._x
        u = float(a[0])
        if self._feedback is not None:
            u += self._feedback(np.array(x))  # frames and estimate advance every period
        elif self.residual:
            u += self.task.law.torque_from_floats(*x)
        u = min(max(u, -tau), tau)
        if self._pending:  # the actuation delay: this period's command acts later
            self._pending.append(u)
            u = self._pending.popleft()
        loop = self.loop
        t = loop.step * loop.timestep
        slip = loop.begin(u)
        code = loop.finish(slip)
        force = loop.force
        self._trace.append((t, self._norm, force[0] + force[1], slip, u))
        x = loop.read()
        if ControlLoop.finite(x):
            obs = self._observe(x)
            reward = self.task.reward(self._norm, u) if not code else 0.0
        else:  # diverged: a finite observation, no reward
            code, obs, reward = DIVERGED, np.zeros(self.task.observation_size), 0.0
            self._x, self._norm = x, math.inf
        terminated = bool(code)
        truncated = not terminated and loop.k >= loop.n_ctrl
        info = self._info(x, self._norm, u, slip, force, REASONS[code])
        if terminated or truncated:
            self._ended = True
            info.update(self.outcome(code))
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, info

    def _info(self, x, norm, u, slip, force, reason=None) -> dict[str, Any]:
        fn, fs = force[0] + force[1], force[2] + force[3]
        return {
            "time_s": self.loop.step * self.loop.timestep,
            "state": np.array(x),
            "torque_Nm": u,
            "Fn_N": fn,
            "friction_ratio": abs(fs) / fn if fn > 0 else math.inf,
            "slip_m_s": slip,
            "contacts": int(force[4]),
            "transverse_norm": norm,
            "reason": reason,
            **({"randomized": dict(self._draws)} if self._draws else {}),
        }

    def outcome(self, code: int) -> dict[str, Any]:
        """The verdict and metrics of the episode so far, ended with ``code`` (the recorder of
        ``butterfly-mj episode``, fed the same instants)."""
        loop = self.loop
        t, norm, fn, slip, u = np.array(self._trace, dtype=float).reshape(-1, 5).T
        row = loop.rule.judge(
            t,
            norm,
            fn=fn,
            slip=slip,
            torque=u,
            reason=code,
            end_s=loop.step * loop.timestep,
            control_period=loop.period,
        ).row()
        return {name: row[name] for name in METRICS}

    # ------------------------------------------------------------------ rendering
    def render(self) -> Array | None:
        if self.render_mode is None:
            gym.logger.warn("render: no render_mode was given at make()")
            return None
        self.loop.store()
        mujoco.mj_kinematics(self.model, self.data)  # the state the policy just saw
        if self.render_mode == "rgb_array":
            if self._renderer is None:
                from butterfly_mj.mujoco.render import make_renderer

                self._renderer = make_renderer(self.model, self.width, self.height)
            self._renderer.update_scene(self.data, camera=self.camera_name)
            return self._renderer.render()
        if self._viewer is None:
            from mujoco import viewer

            self._viewer = viewer.launch_passive(self.model, self.data)
        self._viewer.sync()
        return None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
