"""Controllability Gramian of the periodic transverse linearisation (corrected Sec. 4.2.1).

For an LTV system the Gramian over [0, T] uses the transition matrix, not exp(A(t) t)
(erratum 8):

    W(0, T) = int_0^T Phi(0, t) B(t) B(t)^T Phi(0, t)^T dt,   d/dt Phi(0, t) = -Phi(0, t) A(t).

(A, B) is controllable on [0, T] iff W is positive definite.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

__all__ = ["controllability_gramian"]

Array = NDArray[np.float64]


def controllability_gramian(
    A_of_t: Callable[[float], Array], B_of_t: Callable[[float], Array], period: float, n: int
) -> Array:
    """W(0, T), shape (n, n), for ``A_of_t(t) -> (n, n)`` and ``B_of_t(t) -> (n,)``."""

    def rhs(t: float, y: Array) -> Array:
        psi = y[: n * n].reshape(n, n)
        pb = psi @ B_of_t(t)
        return np.concatenate([(-psi @ A_of_t(t)).ravel(), np.outer(pb, pb).ravel()])

    y0 = np.concatenate([np.eye(n).ravel(), np.zeros(n * n)])
    sol = solve_ivp(rhs, (0.0, period), y0, method="DOP853", rtol=1e-10, atol=1e-13)
    W = sol.y[n * n :, -1].reshape(n, n)
    return 0.5 * (W + W.T)
