"""Sampled-data periodic LQR: the transverse linearisation discretised exactly for a zero-order
hold, and the periodic discrete Riccati equation.

A digital controller computes v from the state at t_i and holds it until t_i + h. Over one hold
interval the transverse linearisation x' = A(t) x + B(t) v is then exactly

    x_{i+1} = Phi_i x_i + G_i v_i,   Phi_i = Phi(t_{i+1}, t_i),   G_i = int Phi(t_{i+1}, s) B(s) ds,

and the continuous cost int x'Q x + gamma v^2 over the interval is exactly the quadratic form
x_i' Qd_i x_i + 2 x_i' Md_i v_i + Rd_i v_i^2 with (``s`` from t_i, Psi(s) = Phi(t_i + s, t_i))

    Qd = int Psi' Q Psi,  Md = int Psi' Q Gs,  Rd = gamma h + int Gs' Q Gs,  Gs(s) = int Psi B.

All of them are integrated together, for every interval of the period at once (one vectorised
classical Runge-Kutta sweep, since the N intervals are independent). The period is cut into
N = round(T/h) equal intervals (h adjusted by at most half a part in N to fit T exactly).

The periodic discrete Riccati equation

    P_i = Qd_i + Phi_i' P_{i+1} Phi_i - (Phi_i' P_{i+1} G_i + Md_i) S_i^-1 (.)',
    S_i = Rd_i + G_i' P_{i+1} G_i,    P_N = P_0,

is solved by backward iteration over periods from a terminal guess (the continuous solution is
already close, so a few periods suffice); K_i = -S_i^-1 (G_i' P_{i+1} Phi_i + Md_i') and the
closed loop's multipliers are the eigenvalues of prod (Phi_i + G_i K_i).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

__all__ = ["SampledRiccati", "SampledRiccatiError", "discretize", "solve_sampled_riccati"]

Array = NDArray[np.float64]


class SampledRiccatiError(RuntimeError):
    """The periodic discrete Riccati iteration did not converge or is not stabilising."""


@dataclasses.dataclass
class SampledRiccati:
    """The sampled-data solution at the sample times t_i (i = 0 .. N-1).

    Attributes
    ----------
    t : (N,) sample times [s];  h : hold period [s];  P : (N, k, k);  K : (N, k) gains;
    multipliers : (k,) eigenvalues of the closed-loop monodromy (complex);  periods : int.
    """

    t: Array
    h: float
    P: Array
    K: Array
    multipliers: Array
    periods: int


def discretize(A_of_t, B_of_t, period: float, hold: float, *, substeps: int = 8, Q=None,
               gamma: float = 1.0) -> dict[str, Array]:  # fmt: skip
    """Exact ZOH discretisation of x' = A x + B v over every hold interval of one period.

    Parameters
    ----------
    A_of_t, B_of_t : callable
        Vectorised A(t) (..., k, k) and B(t) (..., k) (e.g. periodic splines).
    period, hold : float
        T and the hold period h [s].
    substeps : int
        RK4 steps per interval (the data vary on the scale of the orbit, seconds).
    Q, gamma
        The continuous cost, for the discretised cost matrices.

    Returns
    -------
    dict with ``t`` (N,), ``h``, ``Phi`` (N, k, k), ``G`` (N, k), ``Qd`` (N, k, k), ``Md`` (N, k),
    ``Rd`` (N,).
    """
    n = max(1, int(round(period / hold)))
    h = period / n
    t0 = np.arange(n) * h
    k = A_of_t(np.array([0.0])).shape[-1]
    Q = np.eye(k) if Q is None else np.asarray(Q, float)
    eye = np.broadcast_to(np.eye(k), (n, k, k))

    def rhs(s: float, y: tuple[Array, ...]) -> tuple[Array, ...]:
        psi, g, _, _, _ = y
        A, B = A_of_t(t0 + s), B_of_t(t0 + s)
        qpsi = np.einsum("ij,njl->nil", Q, psi)
        return (
            A @ psi,
            np.einsum("nij,nj->ni", A, g) + B,
            np.einsum("nji,njl->nil", psi, qpsi),
            np.einsum("nji,nj->ni", psi, g @ Q.T),
            np.einsum("ni,ij,nj->n", g, Q, g),
        )

    y = (eye.copy(), np.zeros((n, k)), np.zeros((n, k, k)), np.zeros((n, k)), np.zeros(n))
    ds = h / substeps
    for j in range(substeps):  # classical RK4, all intervals at once
        s = j * ds
        k1 = rhs(s, y)
        k2 = rhs(s + ds / 2, tuple(a + ds / 2 * b for a, b in zip(y, k1, strict=True)))
        k3 = rhs(s + ds / 2, tuple(a + ds / 2 * b for a, b in zip(y, k2, strict=True)))
        k4 = rhs(s + ds, tuple(a + ds * b for a, b in zip(y, k3, strict=True)))
        y = tuple(
            a + ds / 6 * (b + 2 * c + 2 * d + e)
            for a, b, c, d, e in zip(y, k1, k2, k3, k4, strict=True)
        )
    Phi, G, Qd, Md, Rd = y
    return {"t": t0, "h": h, "Phi": Phi, "G": G, "Qd": 0.5 * (Qd + np.swapaxes(Qd, 1, 2)),
            "Md": Md, "Rd": Rd + gamma * h}  # fmt: skip


def solve_sampled_riccati(
    data: dict[str, Array], P_terminal: Array, *, tol: float = 1e-10, max_periods: int = 50
) -> SampledRiccati:
    """Stabilising periodic solution of the discrete Riccati equation for :func:`discretize`'s
    ``data``, iterated backwards from ``P_terminal`` (k, k)."""
    Phi, G, Qd, Md, Rd = data["Phi"], data["G"], data["Qd"], data["Md"], data["Rd"]
    n, k = G.shape
    P = np.empty((n, k, k))
    K = np.empty((n, k))
    nxt = 0.5 * (P_terminal + P_terminal.T)
    for periods in range(1, max_periods + 1):  # noqa: B007 (reported after the loop)
        start = nxt.copy()  # nxt is a view into P, overwritten this period
        for i in range(n - 1, -1, -1):  # a recursion: one interval at a time
            PG = nxt @ G[i]
            S = Rd[i] + G[i] @ PG
            cross = Phi[i].T @ PG + Md[i]
            K[i] = -cross / S
            P[i] = Qd[i] + Phi[i].T @ nxt @ Phi[i] - np.outer(cross, cross) / S
            P[i] = 0.5 * (P[i] + P[i].T)
            nxt = P[i]
        change = np.max(np.abs(P[0] - start)) / np.max(np.abs(P[0]))
        if change < tol:
            break
    else:
        raise SampledRiccatiError(
            f"periodic discrete Riccati did not converge in {max_periods} periods"
            f" (last relative change {change:.2e})"
        )
    if not np.all(np.isfinite(P)) or np.min(np.linalg.eigvalsh(P)) <= 0:
        raise SampledRiccatiError("periodic discrete Riccati solution is not positive definite")
    mono = np.eye(k)
    for i in range(n):
        mono = (Phi[i] + np.outer(G[i], K[i])) @ mono
    mult = np.linalg.eigvals(mono)
    return SampledRiccati(data["t"], data["h"], P, K, mult[np.argsort(-np.abs(mult))], periods)
