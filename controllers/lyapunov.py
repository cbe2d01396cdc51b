"""Appendix A finished: a stabilising periodic gain from a periodic quadratic Lyapunov function.

The report's attempt required V = x^T P(t) x to decrease at every instant, and its LMI (A.2) was
numerically infeasible; the relaxation it names is that V need only decrease over a period. Here V
must decrease only from one sample time to the next: the period is cut into N segments, and the
transverse linearisation is lifted to the periodic discrete-time system

    x_{i+1} = Phi_i x_i + G_i v_i,   Phi_i = Phi(t_{i+1}, t_i),  G_i = int Phi(t_{i+1}, s) B(s) ds

(v held over each segment). With V_i(x) = x^T P_i^{-1} x and K_i = Y_i P_i^{-1}, the decrease
V_{i+1}(x_{i+1}) <= rho^2 V_i(x_i) is the LMI (convex in P_i, Y_i; P_N = P_0)

    [[P_{i+1}, Phi_i P_i + G_i Y_i], [(Phi_i P_i + G_i Y_i)^T, rho^2 P_i]] >= 0,

solved with cvxpy and Clarabel. Between samples V may grow: only its decrease over each segment,
and hence over the period, is required. The gains stabilise the lifted (sampled-data) loop by
construction, with multipliers of modulus at most rho^N; applied continuously, they are checked by
Floquet analysis like the LQR's.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

__all__ = ["LyapunovGains", "LyapunovError", "lift", "synthesize_lyapunov_gains"]

Array = NDArray[np.float64]


class LyapunovError(RuntimeError):
    """The periodic Lyapunov LMI is infeasible or was not solved."""


@dataclasses.dataclass
class LyapunovGains:
    """Piecewise-constant gains K_i on segments starting at t_i.

    Attributes
    ----------
    t : ndarray, shape (N,)
    K : ndarray, shape (N, k)
    P : ndarray, shape (N, k, k)
        Lyapunov matrices (V_i = x^T P_i^{-1} x).
    lifted_multipliers : ndarray, shape (k,)
        Eigenvalues of the lifted closed-loop monodromy prod (Phi_i + G_i K_i).
    solve_time_s : float
    """

    t: Array
    K: Array
    P: Array
    lifted_multipliers: Array
    solve_time_s: float


def lift(A_of_t, B_of_t, period: float, segments: int, k: int) -> tuple[Array, Array, Array]:
    """Segment times, transition matrices Phi_i (N, k, k) and input matrices G_i (N, k)."""
    edges = np.linspace(0.0, period, segments + 1)
    Phi = np.empty((segments, k, k))
    G = np.empty((segments, k))

    def rhs(t: float, y: Array) -> Array:
        a = A_of_t(t)
        phi = y[: k * k].reshape(k, k)
        g = y[k * k :]
        return np.concatenate([(a @ phi).ravel(), a @ g + B_of_t(t)])

    y0 = np.concatenate([np.eye(k).ravel(), np.zeros(k)])
    for i in range(segments):
        sol = solve_ivp(rhs, (edges[i], edges[i + 1]), y0, method="DOP853", rtol=1e-11, atol=1e-13)
        Phi[i] = sol.y[: k * k, -1].reshape(k, k)
        G[i] = sol.y[k * k :, -1]
    return edges[:-1], Phi, G


def synthesize_lyapunov_gains(
    A_of_t, B_of_t, period: float, *, k: int = 3, segments: int = 200, rho: float = 0.97
) -> LyapunovGains:
    """Solve the periodic Lyapunov LMI for gains that stabilise the transverse linearisation.

    Parameters
    ----------
    A_of_t, B_of_t : callable
        A(t) of shape (k, k) and B(t) of shape (k,).
    period : float
    segments : int
        N, samples per period.
    rho : float
        Required contraction of V per segment (rho^N per period).
    """
    import cvxpy as cp

    if not 0 < rho < 1:
        raise ValueError(f"rho: must lie in (0, 1), got {rho!r}")
    start = time.perf_counter()
    t, Phi, G = lift(A_of_t, B_of_t, period, segments, k)
    P = [cp.Variable((k, k), symmetric=True) for _ in range(segments)]
    Y = [cp.Variable((1, k)) for _ in range(segments)]
    cons = []
    for i in range(segments):
        nxt = P[(i + 1) % segments]
        off = Phi[i] @ P[i] + G[i][:, None] @ Y[i]
        block = cp.bmat([[nxt, off], [off.T, rho**2 * P[i]]])
        cons += [0.5 * (block + block.T) >> 0, P[i] >> np.eye(k)]
    # Among the feasible Lyapunov functions prefer small gains: |Y_i| bounded by a common t.
    bound = cp.Variable()
    cons += [cp.norm(Y[i], 2) <= bound for i in range(segments)]
    problem = cp.Problem(cp.Minimize(bound + 1e-3 * sum(cp.trace(p) for p in P)), cons)
    problem.solve(solver=cp.CLARABEL)
    if problem.status not in ("optimal", "optimal_inaccurate"):
        raise LyapunovError(f"periodic Lyapunov LMI not solved: {problem.status}")
    Pv = np.array([p.value for p in P])
    K = np.array([(y.value @ np.linalg.inv(p))[0] for y, p in zip(Y, Pv, strict=True)])
    mono = np.eye(k)
    for i in range(segments):
        mono = (Phi[i] + np.outer(G[i], K[i])) @ mono
    mult = np.linalg.eigvals(mono)
    return LyapunovGains(t, K, Pv, mult[np.argsort(-np.abs(mult))], time.perf_counter() - start)
