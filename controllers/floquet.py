"""Floquet analysis of periodic linear systems x' = A(t) x (the report's Sec. 4.3).

The monodromy matrix Phi(T, 0) is integrated with ``scipy.integrate.solve_ivp``; its eigenvalues
are the Floquet multipliers, ``log(mu) / T`` the exponents. The origin is exponentially stable iff
every multiplier lies strictly inside the unit circle.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

__all__ = ["FloquetResult", "monodromy", "floquet"]

Array = NDArray[np.float64]


@dataclasses.dataclass(frozen=True)
class FloquetResult:
    """Monodromy (n, n), multipliers (n,) complex, exponents (n,) complex [1/s], verdict."""

    monodromy: Array
    multipliers: Array
    exponents: Array
    stable: bool

    @property
    def verdict(self) -> str:
        rho = float(np.max(np.abs(self.multipliers)))
        word = "exponentially stable" if self.stable else "not exponentially stable"
        return f"{word}: spectral radius of the monodromy {rho:.3e}"


def monodromy(
    system: Callable[[float], Array],
    period: float,
    n: int,
    *,
    rtol: float = 1e-11,
    atol: float = 1e-13,
) -> Array:
    """Phi(T, 0) of x' = A(t) x for ``system(t) -> A(t)`` of shape (n, n)."""

    def rhs(t: float, y: Array) -> Array:
        return (system(t) @ y.reshape(n, n)).ravel()

    sol = solve_ivp(rhs, (0.0, period), np.eye(n).ravel(), method="DOP853", rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f"monodromy: integration failed: {sol.message}")
    return sol.y[:, -1].reshape(n, n)


def floquet(phi_T: Array, period: float) -> FloquetResult:
    """Multipliers, exponents and the stability verdict of a monodromy matrix."""
    mult = np.linalg.eigvals(phi_T)
    order = np.argsort(-np.abs(mult))
    mult = mult[order]
    exponents = np.log(mult.astype(complex)) / period
    return FloquetResult(phi_T, mult, exponents, bool(np.all(np.abs(mult) < 1.0)))
