"""The Gymnasium environments beside the plain episode, in one run.

Every path holds the designed orbit from its start with the transverse LQR (the plain episode:
``run_episode``; the environments: ``residual=True`` and a zero action, so the LQR runs inside
them as in the episode), 1 kHz control, every path at the time step ``--timestep auto`` gives
the orbit (1 ms: one physics step per control period). Interleaved A B C D E, A B C D E, ... so
that a drift of the shared machine's speed hits all alike; each figure is the best wall time of
the repeats (the vectorised environment runs MuJoCo on every core, so CPU time would not
compare).
"""

from __future__ import annotations

import time
import warnings
from typing import Any

import numpy as np

REPEAT = 3
SINGLE_STEPS = 5000
VECTOR_STEPS = 300
NUM_ENVS = 64


def _plain_episode() -> float:
    """Control periods per second of run_episode."""
    from butterfly_mj.envs.task import orbit_task
    from butterfly_mj.mujoco.episode import EpisodeConfig, run_episode
    from butterfly_mj.mujoco.runtime import ButterflyMujoco
    from butterfly_mj.runs.timestep import resolve

    task = orbit_task()
    sim = ButterflyMujoco.from_params(task.params, timestep=resolve("auto", task.orbit),
                                      torque_limit=task.torque_max)  # fmt: skip
    x0 = task.orbit.state(np.array(task.orbit.phi0))
    start = time.perf_counter()
    run_episode(sim, task.law, x0, EpisodeConfig(duration=SINGLE_STEPS / 1000.0))
    return SINGLE_STEPS / (time.perf_counter() - start)


def _single(env) -> float:
    env.reset(seed=0)
    action = np.zeros(1)
    start = time.perf_counter()
    for _ in range(SINGLE_STEPS):
        env.step(action)
    return SINGLE_STEPS / (time.perf_counter() - start)


def _vector(envs) -> float:
    envs.reset(seed=0)
    actions = np.zeros((NUM_ENVS, 1))
    start = time.perf_counter()
    for _ in range(VECTOR_STEPS):
        envs.step(actions)
    return NUM_ENVS * VECTOR_STEPS / (time.perf_counter() - start)


def _physics_floor(envs) -> float:
    """Environment steps per second of the vectorised environment's physics alone: one
    ``Batch.rollout`` of a control period's substeps for every simulation, recording what its
    step records (the bound of any vectorised environment on this model and machine)."""
    inner = envs.unwrapped
    envs.reset(seed=0)
    start = time.perf_counter()
    for _ in range(VECTOR_STEPS):
        inner.runner.batch.rollout(inner.per_control, record=["ncon", "qacc"])
    return NUM_ENVS * VECTOR_STEPS / (time.perf_counter() - start)


def run() -> tuple[list[tuple[str, str]], dict[str, Any]]:
    import gymnasium as gym

    import butterfly_mj.envs  # noqa: F401

    warnings.simplefilter("ignore")  # Gymnasium's checker's advice on unbounded spaces
    kwargs = {"duration": 20.0, "residual": True}
    made = gym.make("ButterflyOrbit-v0", **kwargs)
    bare = made.unwrapped
    sync = gym.make_vec("ButterflyOrbit-v0", NUM_ENVS, vectorization_mode="sync", **kwargs)
    batched = gym.make_vec("ButterflyOrbit-v0", NUM_ENVS, vectorization_mode="vector_entry_point",
                           **kwargs)  # fmt: skip
    paths = {
        "plain episode (run_episode)": _plain_episode,
        "ButterflyOrbit-v0 (gym.make, its wrappers)": lambda: _single(made),
        "ButterflyOrbit-v0, unwrapped": lambda: _single(bare),
        f"SyncVectorEnv, {NUM_ENVS} environments": lambda: _vector(sync),
        f"vectorised (vector_entry_point), {NUM_ENVS} environments": lambda: _vector(batched),
        f"its physics alone (Batch.rollout, {NUM_ENVS} simulations, MuJoCo threads on every"
        " core)": lambda: _physics_floor(batched),
    }
    best = {name: 0.0 for name in paths}
    for _ in range(REPEAT):
        for name, path in paths.items():
            best[name] = max(best[name], path())
    names = list(paths)
    rows = [(name, f"{best[name]:,.0f} steps/s") for name in names]
    plain, single, sync_rate, vector_rate = best[names[0]], best[names[1]], best[names[3]], \
        best[names[4]]  # fmt: skip
    ratios = {
        "plain_over_single": plain / single,
        "plain_over_unwrapped": plain / best[names[2]],
        "vector_over_sync": vector_rate / sync_rate,
        "physics_floor_over_sync": best[names[5]] / sync_rate,
    }
    rows += [
        ("plain episode / gym.make'd environment (bar: at most 1.5)",
         f"{ratios['plain_over_single']:.2f}x"),
        ("plain episode / unwrapped environment", f"{ratios['plain_over_unwrapped']:.2f}x"),
        (f"vectorised / SyncVectorEnv at {NUM_ENVS} (bar: at least 5)",
         f"{ratios['vector_over_sync']:.2f}x"),
        ("physics alone / SyncVectorEnv (no vectorised environment can pass this)",
         f"{ratios['physics_floor_over_sync']:.2f}x"),
    ]  # fmt: skip
    made.close()
    sync.close()
    batched.close()
    return rows, {"steps_per_second": best, "ratios": ratios, "repeat": REPEAT}


if __name__ == "__main__":
    for name, value in run()[0]:
        print(f"| {name} | {value} |")
