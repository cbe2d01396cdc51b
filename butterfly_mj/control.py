"""What every runner needs of a controller: the :class:`Controller` protocol, and
:func:`as_controller`, which completes any callable to it.

The runners (the MuJoCo episode and sweep, the campaign chunks, the analytic closed loop, the
estimator's feedback) use exactly the members of :class:`Controller` and nothing else. The
package's own transverse LQR (``controllers.TransverseLQR``) has them all; a plain callable
``state -> torque`` (a user's law, a lambda) is completed by :func:`as_controller` with the
defaults its docstring lists, so a runner never probes for a member.

>>> law = as_controller(lambda x: 0.0)
>>> law.torque_from_floats(0.0, 0.0, 0.0, 0.0), law.hold_period, law.describe()
(0.0, None, 'function')
>>> law.transverse([[0.0, 0.0, 0.0, 0.0]]).shape   # no transverse coordinates: NaN
(1, 3)
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Controller", "as_controller", "CONTROLLER_MEMBERS", "fresh", "rows_of"]

Array = NDArray[np.float64]

#: The members of :class:`Controller` (what :func:`as_controller` checks for).
CONTROLLER_MEMBERS = ("__call__", "torque_from_floats", "transverse", "torque_and_transverse",
                      "describe", "hold_period", "source", "orbit")  # fmt: skip


@runtime_checkable
class Controller(Protocol):
    """A plate-torque law of the generalized state (theta, phi, theta', phi') [rad, rad/s].

    Attributes
    ----------
    hold_period : float or None
        The zero-order-hold period its gains were designed for [s] (None: a continuous law).
        A runner refuses a control rate with another period.
    source : dict or None
        How the gains were obtained (solver, weights), for logs and reports.
    orbit : PeriodicOrbit or None
        The orbit it stabilises (a campaign starts its episodes on it).
    """

    hold_period: float | None
    source: dict[str, Any] | None
    orbit: Any

    def __call__(self, state: ArrayLike) -> float | Array:
        """Torque [N m] of one state (4,) (a float) or of many (n, 4) (an (n,) array)."""
        ...

    def torque_from_floats(self, theta: float, phi: float, dtheta: float, dphi: float) -> float:
        """The torque of one state given as four floats (a runner's fast path) [N m]."""
        ...

    def transverse(self, states: ArrayLike) -> Array:
        """Transverse coordinates (n, 3) of states (n, 4) (NaN: the law has none)."""
        ...

    def torque_and_transverse(self, states: ArrayLike) -> tuple[Array, Array]:
        """Torques (n,) and transverse coordinates (n, 3) of states (n, 4) in one call."""
        ...

    def describe(self) -> dict[str, Any] | str:
        """What the law is, for the log's metadata."""
        ...


class _Completed:
    """A callable completed to :class:`Controller` (see :func:`as_controller`)."""

    def __init__(self, law: Callable[[Array], Any]) -> None:
        self._law = law
        self.hold_period = getattr(law, "hold_period", None)
        self.source = getattr(law, "source", None)
        self.orbit = getattr(law, "orbit", None)

    def __call__(self, state: ArrayLike) -> float | Array:
        return self._law(np.asarray(state, dtype=float))

    def torque_from_floats(self, theta: float, phi: float, dtheta: float, dphi: float) -> float:
        return float(self._law(np.array((theta, phi, dtheta, dphi))))

    def transverse(self, states: ArrayLike) -> Array:
        own = getattr(self._law, "transverse", None)
        if own is not None:
            return np.asarray(own(states), dtype=float)
        return np.full((np.atleast_2d(np.asarray(states)).shape[0], 3), np.nan)

    def torque_and_transverse(self, states: ArrayLike) -> tuple[Array, Array]:
        states = np.asarray(states, dtype=float)
        return np.asarray(self._law(states), dtype=float), self.transverse(states)

    def describe(self) -> dict[str, Any] | str:
        own = getattr(self._law, "describe", None)
        return own() if own is not None else type(self._law).__name__


def as_controller(law: Any) -> Controller:
    """``law`` itself when it has every member of :class:`Controller`, else ``law`` completed
    with defaults: the fast path calls it on a (4,) array, ``transverse`` is the law's own or
    NaN, ``torque_and_transverse`` calls the two, ``describe`` is the law's own or its type's
    name, and ``hold_period``, ``source`` and ``orbit`` are the law's own or None.

    Raises
    ------
    TypeError
        If ``law`` is not callable.
    """
    if all(hasattr(law, name) for name in CONTROLLER_MEMBERS):
        return law
    if not callable(law):
        raise TypeError(f"controller: expected a callable state -> torque, got {law!r}")
    return _Completed(law)


def fresh(law: Any, n: int = 1) -> Any:
    """``law`` ready for ``n`` new simulations: a law with memory (``law.stateful``, the
    super-twisting one) is copied with its memory cleared (``law.fresh(n)``), so that episodes,
    and threads sharing one law, never share a memory; any other law is returned as it is."""
    return law.fresh(n) if getattr(law, "stateful", False) else law


def rows_of(law: Any, rows: Any) -> dict[str, Any]:
    """The keyword a law with memory takes with a batch of states: which of its ``n``
    simulations the rows are (``{"rows": rows}``); nothing for a memoryless law."""
    return {"rows": rows} if getattr(law, "stateful", False) else {}
