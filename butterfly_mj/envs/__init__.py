"""Gymnasium environments of the Butterfly robot (the optional extra ``butterfly-mj[rl]``).

Importing this package registers

* ``ButterflyOrbit-v0``: hold the ball on the planned orbit (:mod:`butterfly_mj.envs.orbit`;
  keyword arguments choose the robot, the orbit, the sensor, residual mode, randomisation);
  ``gymnasium.make_vec("ButterflyOrbit-v0", num_envs, vectorization_mode="vector_entry_point")``
  gives the batched :class:`~butterfly_mj.envs.vector.ButterflyOrbitVectorEnv`;
* ``ButterflySwingUp-v0``: the same task from rest (``start="rest"``): bring the ball from the
  waist equilibrium up to the orbit and hold it there (the package's own answer is
  :mod:`controllers.swingup`).

``gymnasium.make("butterfly_mj.envs:ButterflyOrbit-v0")`` imports it on the way.
:mod:`butterfly_mj.envs.policies` has the transverse LQR as a policy and a linear policy.
"""

try:
    import gymnasium as _gym
except ImportError as exc:  # the optional extra is missing: say how to get it
    from butterfly_mj.errors import UserInputError as _UserInputError

    raise _UserInputError(
        f"butterfly_mj.envs needs gymnasium ({exc}); install it with: pip install"
        " 'butterfly-mj[rl]'"
    ) from None

__all__ = ["ENV_IDS"]

#: The registered environments.
ENV_IDS = ("ButterflyOrbit-v0", "ButterflySwingUp-v0")

for _id, _defaults in zip(ENV_IDS, ({}, {"start": "rest"}), strict=True):
    if _id not in _gym.registry:
        _gym.register(
            id=_id,
            entry_point="butterfly_mj.envs.orbit:ButterflyOrbitEnv",
            vector_entry_point="butterfly_mj.envs.vector:ButterflyOrbitVectorEnv",
            # the time limit is the environment's own (``duration``), so that its verdict sees it
            max_episode_steps=None,
            kwargs=_defaults,
        )
