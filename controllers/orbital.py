"""The orbital laws by name (``--controller``, ``[base] controller``).

They share the transverse LQR's design (its gains, its partial feedback
linearisation, its transverse coordinates): ``lqr`` the law itself, ``smc`` and ``smc-twisting``
the sliding-mode laws on the surface of its closed loop's slow Floquet subspace
(:mod:`controllers.smc`), ``none`` no torque at all (the passive robot, a baseline; its
transverse coordinates are still the orbit's, so the verdicts mean the same).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from butterfly_mj.errors import UserInputError

__all__ = ["ORBITAL", "Passive", "orbital_controller"]

Array = NDArray[np.float64]

#: The orbital controllers by name, for ``--controller`` and ``[base] controller``.
ORBITAL = ("lqr", "smc", "smc-twisting", "none")


class Passive:
    """No torque, with the transverse coordinates of ``law`` (a
    :class:`~butterfly_mj.control.Controller`)."""

    hold_period = None

    def __init__(self, law: Any) -> None:
        self._law = law
        self.orbit, self.source = law.orbit, {"controller": "none"}

    def __call__(self, state: ArrayLike) -> Array | float:
        x = np.asarray(state, dtype=float)
        return 0.0 if x.shape == (4,) else np.zeros(x.shape[:-1])

    def torque_from_floats(self, theta: float, phi: float, dtheta: float, dphi: float) -> float:
        return 0.0

    def transverse(self, states: ArrayLike) -> Array:
        return self._law.transverse(states)

    def torque_and_transverse(self, states: ArrayLike) -> tuple[Array, Array]:
        x = np.asarray(states, dtype=float)
        return np.zeros(x.shape[:-1]), self._law.transverse(x)

    def describe(self) -> dict[str, Any]:
        return {"type": "none", "note": "no torque: the passive robot"}


def orbital_controller(law: Any, kind: str) -> Any:
    """The orbital law ``kind`` (:data:`ORBITAL`) built on the transverse LQR ``law``.

    Raises
    ------
    UserInputError
        For an unknown name (naming ``--controller``).
    """
    if kind not in ORBITAL:
        raise UserInputError(f"--controller: expected one of {', '.join(ORBITAL)}, got {kind!r}")
    if kind == "lqr":
        return law
    if kind == "none":
        return Passive(law)
    from controllers.smc import sliding_mode

    return sliding_mode(law, kind)
