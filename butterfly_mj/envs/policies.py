"""Policies of the orbit environment's observation: the transverse LQR, and a linear policy.

:class:`TransverseLQRPolicy` recovers the state from the observation (the angles from their sines
and cosines; theta on the branch of the constraint's theta*(phi), so that y = theta - theta*(phi)
is the physical deviation whatever the winding) and applies the task's transverse LQR: through
``ButterflyOrbit-v0`` it reproduces ``butterfly-mj episode``.

:class:`LinearPolicy` is ``u = clip(W @ features(obs))`` on the transverse coordinates and the
orbit phase's harmonics (an environment made with ``observe_transverse=True,
observe_phase=True``), for a gradient-free search over its weights (``examples/env_policies.py``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from butterfly_mj.errors import UserInputError

__all__ = ["TransverseLQRPolicy", "LinearPolicy", "state_from_observation"]

Array = NDArray[np.float64]
TWO_PI = 2.0 * math.pi


def state_from_observation(task: Any, obs: ArrayLike) -> Array:
    """The generalized state of observations (state sensor).

    Parameters
    ----------
    task : OrbitTask
        The task the observations are of.
    obs : array_like, shape (..., n)
        Observations (n: the task's ``observation_size``).

    Returns
    -------
    ndarray, shape (..., 4)
        (theta, phi, theta', phi'): phi in (-pi, pi], theta within pi of the constraint's
        ``theta*(phi)``.
    """
    o = np.asarray(obs, dtype=float)
    th = np.arctan2(o[..., 0], o[..., 1])
    phi = np.arctan2(o[..., 2], o[..., 3])
    th_star = task.orbit.vhc.evaluate(phi)[0]
    th = th_star + np.mod(th - th_star + math.pi, TWO_PI) - math.pi
    return np.stack([th, phi, o[..., 4], o[..., 5]], axis=-1)


class TransverseLQRPolicy:
    """The task's transverse LQR as a policy: ``policy(obs) -> action`` ``(1,)`` (or
    ``(n, 1)`` for a batch of observations).

    Parameters
    ----------
    env : gymnasium.Env or gymnasium.vector.VectorEnv
        A ``ButterflyOrbit-v0`` (wrapped or not) that observes the state and is not residual.
    """

    def __init__(self, env: Any) -> None:
        inner = getattr(env, "unwrapped", env)
        if getattr(inner, "sensor", "state") != "state":
            raise UserInputError(
                "TransverseLQRPolicy: needs phi' in the observation (sensor='state'); with the"
                " camera model use residual=True and a zero action"
            )
        if inner.residual:
            raise UserInputError("TransverseLQRPolicy: the environment already adds the LQR")
        self.task = inner.task

    def __call__(self, obs: ArrayLike) -> Array:
        x = state_from_observation(self.task, obs)
        if x.ndim == 1:
            return np.array([self.task.law.torque_from_floats(*x.tolist())])
        return np.asarray(self.task.law(x), dtype=float).reshape(-1, 1)


class LinearPolicy:
    """``u = clip(W @ f(obs), -tau_max, tau_max)`` with features f = (1, y, y', z, sin 2 pi s,
    cos 2 pi s, sin 4 pi s, cos 4 pi s): the transverse coordinates and the orbit phase's first
    two harmonics (see the module docstring).

    Parameters
    ----------
    env : gymnasium.Env or gymnasium.vector.VectorEnv
        Made with ``observe_transverse=True, observe_phase=True``.
    weights : (8,) or (n, 8), optional
        One weight vector, or one per environment of a vectorised environment (zeros).
    """

    n_features = 8

    def __init__(self, env: Any, weights: ArrayLike | None = None) -> None:
        inner = getattr(env, "unwrapped", env)
        structure = inner.observation_structure
        if "transverse" not in structure or "phase" not in structure:
            raise UserInputError(
                "LinearPolicy: make the environment with observe_transverse=True,"
                " observe_phase=True"
            )
        self._xp, self._phase = structure["transverse"], structure["phase"]
        self.torque_max = inner.task.torque_max
        self.weights = np.zeros(self.n_features) if weights is None else np.asarray(weights)

    def features(self, obs: ArrayLike) -> Array:
        """f(obs) ``(..., 8)``."""
        o = np.asarray(obs, dtype=float)
        s, c = o[..., self._phase.start], o[..., self._phase.start + 1]
        one = np.ones(o.shape[:-1] + (1,))
        harmonics = np.stack([s, c, 2 * s * c, c * c - s * s], axis=-1)  # 2 pi s and 4 pi s
        return np.concatenate([one, o[..., self._xp], harmonics], axis=-1)

    def __call__(self, obs: ArrayLike) -> Array:
        f = self.features(obs)
        u = np.sum(self.weights * f, axis=-1)
        return np.clip(u, -self.torque_max, self.torque_max)[..., None]
