"""
An environment rollout: the LQR as a policy, and random actions
===============================================================

``ButterflyOrbit-v0`` (Gymnasium) holds the ball on the planned orbit with the plate torque.
Run the transverse LQR as a policy on the observation, and random torques, from the same
seeded start, and plot the transverse norm and the reward of each.
"""

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np

import butterfly_mj.envs  # noqa: F401  (registers the environments)
from butterfly_mj.envs.policies import TransverseLQRPolicy

env = gym.make("ButterflyOrbit-v0", duration=3.0)
rng = np.random.default_rng(0)
policies = {
    "transverse LQR": TransverseLQRPolicy(env),
    "random": lambda obs: rng.uniform(-0.01, 0.01, size=1),
}
fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 5), sharex=True, layout="constrained")
for name, policy in policies.items():
    obs, info = env.reset(seed=1, options={"orbit_phi": 0.5})
    t, norm, rewards = [], [], []
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        t.append(info["time_s"])
        norm.append(info["transverse_norm"])
        rewards.append(reward)
        if terminated or truncated:
            break
    print(f"{name}: return {sum(rewards):.0f}, ended {info['verdict']}")
    ax1.semilogy(t, norm, label=name)
    ax2.plot(t, rewards, label=name)
ax1.set(ylabel="|x_perp|")
ax2.set(xlabel="t [s]", ylabel="reward")
ax1.legend()
env.close()
plt.show()
