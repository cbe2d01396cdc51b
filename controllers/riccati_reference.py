"""Accurate reference solver of the periodic Riccati differential equation (PRDE, eq. 4.13).

    -X' = A^T X + X A - X B Gamma^-1 B^T X + Q,     X(t + T) = X(t) > 0.

Method: the stabilising periodic solution is the limit of the Riccati equation integrated
backwards in time (it attracts every positive semi-definite terminal value), so it is
integrated backwards period after period until X(0) repeats. The first terminal value comes from
the stable invariant subspace of the Hamiltonian monodromy, which is already close, so few
periods are needed. A(t), B(t) are interpolated by periodic splines of fine samples so that each
right-hand side costs microseconds.

The PRDE residual is then measured independently of the integrator: X is sampled on a fine grid,
differentiated by a quintic periodic spline, and the relative residual
``max ||X' + A^T X + X A - X B G^-1 B^T X + Q|| / max ||Q + A^T X + X A||`` is reported.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline, make_interp_spline

__all__ = [
    "RiccatiSolution",
    "PeriodicRiccatiError",
    "solve_periodic_riccati",
    "prde_residual",
    "periodic_splines",
]

Array = NDArray[np.float64]


class PeriodicRiccatiError(RuntimeError):
    """The periodic Riccati solver failed (did not converge, or the result is not stabilising)."""


@dataclasses.dataclass
class RiccatiSolution:
    """X(t) on a time grid and the gains K(t) = -Gamma^-1 B^T X.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times over one period [s] (t[0] = 0, t[-1] = T).
    X : ndarray, shape (n, k, k)
    K : ndarray, shape (n, k)
    residual : float
        Relative PRDE residual (see the module docstring).
    periods : int
        Backward periods integrated.
    """

    t: Array
    X: Array
    K: Array
    residual: float
    periods: int


def periodic_splines(
    t_samples: Array, A: Array, B: Array, period: float
) -> tuple[CubicSpline, CubicSpline]:
    """Periodic cubic splines of A(t), B(t) sampled on [0, T)."""
    tt = np.append(t_samples, period)
    return (
        CubicSpline(tt, np.concatenate([A, A[:1]]), bc_type="periodic"),
        CubicSpline(tt, np.concatenate([B, B[:1]]), bc_type="periodic"),
    )


def prde_residual(t: Array, X: Array, At: Array, Bt: Array, Q: Array, gamma: float) -> float:
    """Relative PRDE residual of samples X(t) on a uniform grid t[0] = 0 ... t[-1] = T.

    X' is taken from a quintic periodic spline of the samples, so the measure is independent of
    how X was computed. Returns max ||X' + A^T X + X A - X B B^T X / gamma + Q|| over
    max ||A^T X + X A + Q|| (entrywise maxima).
    """
    dX = make_interp_spline(t, X, k=5, bc_type="periodic").derivative()(t)
    XB = np.einsum("nij,nj->ni", X, Bt)
    lyap = np.swapaxes(At, 1, 2) @ X + X @ At + Q
    res = dX + lyap - np.einsum("ni,nj->nij", XB, XB) / gamma
    return float(np.max(np.abs(res)) / np.max(np.abs(lyap)))


def _stable_subspace_guess(H_of_t, period: float, k: int) -> Array:
    """X(0) from the stable invariant subspace of the Hamiltonian monodromy."""

    def rhs(t: float, y: Array) -> Array:
        return (H_of_t(t) @ y.reshape(2 * k, 2 * k)).ravel()

    sol = solve_ivp(
        rhs, (0.0, period), np.eye(2 * k).ravel(), method="DOP853", rtol=1e-10, atol=1e-12
    )
    mono = sol.y[:, -1].reshape(2 * k, 2 * k)
    w, V = np.linalg.eig(mono)
    stable = V[:, np.argsort(np.abs(w))[:k]]
    X = np.real(stable[k:] @ np.linalg.inv(stable[:k]))
    return 0.5 * (X + X.T)


def solve_periodic_riccati(
    t_samples: Array,
    A: Array,
    B: Array,
    Q: Array,
    gamma: float,
    period: float,
    *,
    tol: float = 1e-9,
    max_periods: int = 60,
    n_out: int = 4001,
) -> RiccatiSolution:
    """Stabilising periodic solution of the PRDE for single-input periodic (A, B).

    Parameters
    ----------
    t_samples : ndarray, shape (n,)
        Times over [0, T) at which A and B are given.
    A : ndarray, shape (n, k, k)
    B : ndarray, shape (n, k)
    Q : ndarray, shape (k, k)
        State weight (positive definite).
    gamma : float
        Input weight (> 0).
    period : float
        T [s].
    """
    k = A.shape[-1]
    A_spline, B_spline = periodic_splines(t_samples, A, B, period)
    inv_gamma = 1.0 / gamma

    def riccati_rhs(t: float, y: Array) -> Array:
        X = y.reshape(k, k)
        a = A_spline(t % period)
        b = B_spline(t % period)
        xb = X @ b
        return -(a.T @ X + X @ a - inv_gamma * np.outer(xb, xb) + Q).ravel()

    def hamiltonian(t: float) -> Array:
        a = A_spline(t % period)
        b = B_spline(t % period)
        return np.block([[a, -inv_gamma * np.outer(b, b)], [-Q, -a.T]])

    def backward_period(X_T: Array, t_eval: Array | None = None):
        """Integrate the PRDE from X(T) = X_T back to t = 0."""
        sol = solve_ivp(
            riccati_rhs,
            (period, 0.0),
            X_T.ravel(),
            method="DOP853",
            rtol=1e-12,
            atol=1e-14 * max(1.0, float(np.max(np.abs(X_T)))),
            t_eval=t_eval,
        )
        if not sol.success:
            raise PeriodicRiccatiError(f"backward Riccati integration failed: {sol.message}")
        return sol

    X_T = _stable_subspace_guess(hamiltonian, period, k)
    if not np.all(np.isfinite(X_T)) or np.min(np.linalg.eigvalsh(X_T)) <= 0:
        X_T = np.eye(k)
    periods_used = 0
    for periods_used in range(1, max_periods + 1):  # noqa: B007 (used after the loop)
        X0 = backward_period(X_T).y[:, -1].reshape(k, k)
        X0 = 0.5 * (X0 + X0.T)
        change = np.max(np.abs(X0 - X_T)) / np.max(np.abs(X0))
        X_T = X0
        if change < tol:
            break
    else:
        raise PeriodicRiccatiError(
            f"periodic Riccati solution did not converge in {max_periods} periods"
            f" (last relative change {change:.2e})"
        )
    t_out = np.linspace(0.0, period, n_out)
    X = backward_period(X_T, t_out[::-1]).y.T[::-1].reshape(-1, k, k)
    X = 0.5 * (X + np.swapaxes(X, 1, 2))
    X[-1] = X[0]
    if not np.all(np.isfinite(X)) or np.min(np.linalg.eigvalsh(X)) <= 0:
        raise PeriodicRiccatiError("periodic Riccati solution is not positive definite")
    Bt = B_spline(t_out)
    K = -inv_gamma * np.einsum("nij,nj->ni", X, Bt)
    residual = prde_residual(t_out, X, A_spline(t_out), Bt, Q, gamma)
    return RiccatiSolution(t=t_out, X=X, K=K, residual=residual, periods=periods_used)
