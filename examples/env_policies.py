"""Policies through ``ButterflyOrbit-v0``: the transverse LQR, a random policy, and a random
search over a linear policy's weights (numpy only, no deep-learning library).

The linear policy (:class:`butterfly_mj.envs.policies.LinearPolicy`) sees the transverse
coordinates and the orbit phase and starts from zero torque, which loses the ball within a
second. Basic random search (Mania, Guy and Recht 2018, "Simple random search provides a
competitive approach to reinforcement learning", method V1) evaluates ``directions`` pairs of
perturbed weights on one vectorised environment per iteration (plus the current weights) and
steps along the reward differences. Writes a figure of the episode return per iteration beside
the LQR's and the random policy's, and the numbers as JSON.

    python examples/env_policies.py --iterations 12 --out renders/env_policies.png
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

try:
    import gymnasium as gym
except ImportError:
    sys.exit("this example needs gymnasium: pip install 'butterfly-mj[rl]'")

import butterfly_mj.envs  # noqa: F401  (registers ButterflyOrbit-v0)
from butterfly_mj.envs.policies import LinearPolicy, TransverseLQRPolicy
from butterfly_mj.io import interrupt_on_signals, save_figure, versions, write_json

#: Exploration scale of each weight [N m per feature unit]: the feed-forward torque and the
#: gains on (y, y', z) and on the phase harmonics.
SCALE = np.array([0.01, 0.05, 0.02, 0.02, 0.01, 0.01, 0.01, 0.01])


def episode_returns(envs, policy) -> np.ndarray:
    """Each environment's return over its first episode (the rewards until it ends)."""
    obs, _ = envs.reset(seed=0)
    total = np.zeros(envs.num_envs)
    alive = np.ones(envs.num_envs, dtype=bool)
    while alive.any():
        obs, reward, terminated, truncated, _ = envs.step(policy(obs))
        total += reward * alive
        alive &= ~(terminated | truncated)
    return total


def single_return(env, policy, seed: int = 0) -> float:
    obs, _ = env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(policy(obs))
        total, done = total + reward, terminated or truncated
    return total


def random_search(iterations: int, directions: int, duration: float, step_size: float,
                  seed: int) -> tuple[list[float], np.ndarray]:  # fmt: skip
    """The current weights' return per iteration (the first: zero weights) and the last
    weights."""
    kwargs = {"duration": duration, "observe_transverse": True, "observe_phase": True}
    envs = gym.make_vec("ButterflyOrbit-v0", num_envs=2 * directions + 1,
                        vectorization_mode="vector_entry_point", **kwargs)  # fmt: skip
    rng = np.random.default_rng(seed)
    weights = np.zeros(LinearPolicy.n_features)
    history = []
    for it in tqdm(range(iterations + 1), desc="random search", unit="iteration"):
        delta = rng.standard_normal((directions, weights.size)) * SCALE
        candidates = np.vstack([weights[None], weights + delta, weights - delta])
        returns = episode_returns(envs, LinearPolicy(envs, candidates))
        history.append(float(returns[0]))  # the current weights' return
        if it < iterations:
            plus, minus = returns[1 : directions + 1], returns[directions + 1 :]
            spread = np.std(returns[1:]) or 1.0
            weights = weights + step_size / (directions * spread) * ((plus - minus) @ delta)
    envs.close()
    return history, weights


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--iterations", type=int, default=12, help="search iterations")
    parser.add_argument("--directions", type=int, default=16, help="perturbation pairs")
    parser.add_argument("--duration", type=float, default=2.0, help="episode length [s]")
    parser.add_argument("--step-size", type=float, default=1.0, help="search step size")
    parser.add_argument("--seed", type=int, default=0, help="seed of the search")
    parser.add_argument("--out", type=Path, default=Path("renders/env_policies.png"),
                        help="the figure (PNG); the JSON goes beside it")  # fmt: skip
    args = parser.parse_args(argv)
    if not (1 <= args.iterations <= 1000 and 1 <= args.directions <= 512):
        parser.error("--iterations must be in [1, 1000] and --directions in [1, 512]")
    if not 0.01 <= args.duration <= 60:
        parser.error("--duration must be in [0.01, 60] s")
    with interrupt_on_signals():
        env = gym.make("ButterflyOrbit-v0", duration=args.duration)
        lqr = single_return(env, TransverseLQRPolicy(env))
        env.action_space.seed(args.seed)
        rand = single_return(env, lambda obs: env.action_space.sample())
        history, weights = random_search(args.iterations, args.directions, args.duration,
                                         args.step_size, args.seed)  # fmt: skip
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6), layout="constrained")
    ax.plot(range(len(history)), history, "o-", label="linear policy (random search)")
    ax.axhline(lqr, color="C2", ls="--", label="transverse LQR")
    ax.axhline(rand, color="C3", ls=":", label="random actions")
    ax.set(xlabel="iteration", ylabel=f"episode return ({args.duration:g} s)",
           title="ButterflyOrbit-v0, designed orbit")  # fmt: skip
    ax.legend(fontsize=8)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, args.out)
    result = {"returns": {"lqr": lqr, "random": rand, "linear_search": history},
              "linear_weights": weights.tolist(), "settings": vars(args) | {"out": str(args.out)},
              "versions": versions()}  # fmt: skip
    write_json(args.out.with_suffix(".json"), result)
    print(f"LQR {lqr:.1f}, random {rand:.1f}, linear {history[0]:.1f} -> {history[-1]:.1f}"
          f" (best {max(history):.1f}); wrote {args.out}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
