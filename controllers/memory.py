"""Laws with memory stepped once per control period: one memory value per simulation.

A law such as the super-twisting sliding mode (its integral w) or the swing-up (whether it has
switched to the LQR) keeps a value per simulation that changes once per control period. The
runners give each episode its own (:func:`butterfly_mj.control.fresh` calls :meth:`fresh`) and
tell a batch which simulations its rows are (``rows=``, :func:`butterfly_mj.control.rows_of`).
:class:`PeriodMemory` is the mixin (listed before :class:`~controllers.lqr.TransverseLQR`) that
does this bookkeeping; a law defines :meth:`~PeriodMemory._before` (the value this period's
torque reads, from the state) and :meth:`~PeriodMemory._after` (the value carried to the next
period) and reads the current value as ``self._now`` in its law.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["PeriodMemory"]

Array = NDArray[np.float64]


class PeriodMemory:
    """Per-simulation memory (module docstring). ``_initial`` is a fresh simulation's value."""

    _initial = 0.0

    def _reset_memory(self, n: int = 0) -> None:
        self._single = self._initial
        self._memory = np.full(n, self._initial)
        self._now: Any = self._initial

    @property
    def stateful(self) -> bool:
        """Whether the law has memory (a runner then gives each simulation its own)."""
        return True

    def fresh(self, n: int = 1) -> Any:
        """A copy with the memory of ``n`` fresh simulations (the tables shared)."""
        other = copy.copy(self)
        other._reset_memory(n)
        return other

    def _before(self, memory: Array, states: Array) -> Array:
        """The memory this period's torque reads, from the memory carried in and the states
        (m, 4) (default: unchanged)."""
        return memory

    def _after(self, memory: Array, states: Array) -> Array:
        """The memory carried to the next period (default: unchanged)."""
        return memory

    def torque_from_floats(self, theta: float, phi: float, dtheta: float, dphi: float) -> float:
        if not self.stateful:
            return super().torque_from_floats(theta, phi, dtheta, dphi)
        x = np.array([[theta, phi, dtheta, dphi]])
        self._now = float(self._before(np.array([self._single]), x)[0])
        u = super().torque_from_floats(theta, phi, dtheta, dphi)
        self._single = float(self._after(np.array([self._now]), x)[0])
        self._now = self._initial
        return u

    def __call__(self, state: ArrayLike, rows: Any = None) -> Array | float:
        x = np.asarray(state, dtype=float)
        if x.shape == (4,):
            return self.torque_from_floats(*x.tolist())
        return self.torque_and_transverse(x, rows)[0]

    def torque_and_transverse(self, states: ArrayLike, rows: Any = None) -> tuple[Array, Array]:
        """Torques (n,) and x_perp (n, 3) of states (n, 4); ``rows`` (n,): which of the
        simulations of :meth:`fresh` they are (default: the first n)."""
        x = np.asarray(states, dtype=float)
        if not self.stateful:
            return super().torque_and_transverse(x)
        index = np.arange(x.shape[0]) if rows is None else np.asarray(rows)
        if index.size and index.max() >= self._memory.size:
            raise ValueError(f"row {index.max()} beyond the law's memory: fresh(n) first")
        now = self._before(self._memory[index], x)
        self._now = now
        u, x_perp = super().torque_and_transverse(x)
        self._memory[index] = self._after(now, x)
        self._now = self._initial
        return u, x_perp
