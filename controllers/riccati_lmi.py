"""The report's convex method for the periodic Riccati equation (Sec. 4.2.3).

X(t) is a truncated Fourier series with M harmonics of the period T,

    X(t) = X0 + sum_{k=1}^{M} (C_k cos(k w t) + S_k sin(k w t)),   w = 2 pi / T,

and tr X0 is maximised subject to the LMI (4.18), the Schur form of the Riccati inequality
R(X) >= 0, at N sample times:

    [[X' + A^T X + X A + Q,  X B], [B^T X, Gamma]] >= 0.

Any feasible X is a lower bound of the stabilising solution X+ (it converges slowly in M).

Why the problem is assembled by hand: built constraint by constraint in cvxpy, canonicalisation of
the N small PSD constraints takes minutes at the report's N = 1000, M = 40. The LMI is affine in
the coefficients, so here its matrix is built with a few vectorised numpy operations and handed to
Clarabel as one conic problem (N PSD cones of size 4 in scaled upper-triangular form). When A and B
are T/2-periodic (the plates' symmetry), only even harmonics can appear in X and half the samples
suffice, which :func:`solve_lmi` exploits (``symmetric="auto"``). :func:`solve_lmi_cvxpy` states the
same problem in cvxpy, for small sizes and as a cross-check.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

import clarabel
import numpy as np
from numpy.typing import NDArray
from scipy import sparse
from scipy.interpolate import CubicSpline

from butterfly_mj.errors import UserInputError
from butterfly_mj.io import run_interruptibly

__all__ = ["LMISolution", "LMIError", "solve_lmi", "solve_lmi_cvxpy", "is_half_periodic"]

Array = NDArray[np.float64]


class LMIError(RuntimeError):
    """The convex Riccati problem failed (infeasible or not solved)."""


@dataclasses.dataclass
class LMISolution:
    """Fourier coefficients of X and samples.

    Attributes
    ----------
    coefficients : ndarray, shape (H, k, k)
        X0, then C_1, S_1, C_2, S_2, ... for the harmonics used.
    harmonics : ndarray, shape (H,)
        Harmonic number of each coefficient (0 for X0).
    period : float
    status : str
        Clarabel's status.
    solve_time_s : float
        Assembly plus solve [s].
    solver_time_s : float
        Clarabel alone [s].
    """

    coefficients: Array
    harmonics: Array
    kinds: Array
    period: float
    status: str
    solve_time_s: float
    solver_time_s: float

    def X(self, t: Array) -> Array:
        """X(t), shape (len(t), k, k)."""
        basis, _ = _basis(np.asarray(t, float), self.harmonics, self.kinds, self.period)
        return np.einsum("nh,hij->nij", basis, self.coefficients)


def _basis(t: Array, harmonics: Array, kinds: Array, period: float) -> tuple[Array, Array]:
    """Basis functions and their time derivatives at t: shapes (n, H)."""
    w = 2 * np.pi / period
    arg = np.outer(t, harmonics * w)
    cos, sin = np.cos(arg), np.sin(arg)
    value = np.where(kinds == 1, sin, cos)  # kind 0: cos (1 for k = 0), 1: sin
    deriv = np.where(kinds == 1, cos, -sin) * (harmonics * w)
    return value, deriv


def is_half_periodic(t: Array, A: Array, B: Array, period: float, *, rtol: float = 1e-8) -> bool:
    """True when A(t + T/2) = A(t) and B(t + T/2) = B(t) (checked on the samples)."""
    tt = np.append(t, period)
    a = CubicSpline(tt, np.concatenate([A, A[:1]]), bc_type="periodic")
    b = CubicSpline(tt, np.concatenate([B, B[:1]]), bc_type="periodic")
    probe = np.linspace(0, period / 2, 64, endpoint=False)
    scale = max(np.max(np.abs(A)), np.max(np.abs(B)))
    shifted = probe + period / 2
    return bool(
        np.max(np.abs(a(shifted) - a(probe))) <= rtol * scale
        and np.max(np.abs(b(shifted) - b(probe))) <= rtol * scale
    )


def _fourier_samples(
    t_samples: Array, A: Array, B: Array, period: float, ks: Array, n_lmi: int, span: float
) -> tuple[Array, Array, Array, Array, Array, Array]:
    """Harmonic numbers and kinds (cos 0 / sin 1) of the basis, LMI times, A and B there, and
    the basis values and derivatives at those times."""
    harmonics = np.concatenate([[0], np.repeat(ks[1:], 2)])
    kinds = np.concatenate([[0], np.tile([0, 1], ks.size - 1)])
    t = np.linspace(0.0, span, n_lmi, endpoint=False)
    tt = np.append(t_samples, period)
    At = CubicSpline(tt, np.concatenate([A, A[:1]]), bc_type="periodic")(t)
    Bt = CubicSpline(tt, np.concatenate([B, B[:1]]), bc_type="periodic")(t)
    basis, dbasis = _basis(t, harmonics, kinds, period)
    return harmonics, kinds, At, Bt, basis, dbasis


def _svec_index(n: int) -> tuple[Array, Array, Array]:
    """Rows, columns and scale of Clarabel's scaled upper-triangular (column-major) svec."""
    rows, cols, scale = [], [], []
    for j in range(n):
        for i in range(j + 1):
            rows.append(i)
            cols.append(j)
            scale.append(1.0 if i == j else np.sqrt(2.0))
    return np.array(rows), np.array(cols), np.array(scale)


#: Peak memory of the LMI's assembly per byte of its dense constraint matrix F: the two einsum
#: terms, their sum, the negated copy and the sparse copy (measured 5.6 GB at M = 200,
#: N = 20000 on the designed orbit, where F takes 0.97 GB).
ASSEMBLY_FACTOR = 5.8
#: The largest assembly :func:`solve_lmi` starts [bytes].
LMI_MEMORY_LIMIT = 4 * 2**30


def lmi_memory_bytes(k: int, n_lmi: int, n_harmonics: int) -> float:
    """The estimated peak memory [bytes] of assembling the LMI of a k-state system at
    ``n_lmi`` sample times with ``n_harmonics`` basis functions."""
    rows = (k + 1) * (k + 2) // 2  # the svec of each (k + 1) x (k + 1) block
    return ASSEMBLY_FACTOR * 8.0 * n_lmi * rows * n_harmonics * (k * (k + 1) // 2)


def solve_lmi(
    t_samples: Array,
    A: Array,
    B: Array,
    Q: Array,
    gamma: float,
    period: float,
    *,
    fourier: int = 40,
    samples: int = 1000,
    symmetric: bool | str = "auto",
    verbose: bool = False,
    progress: Callable[[float], Any] | None = None,
) -> LMISolution:
    """Maximise tr X0 subject to the LMI (4.18) at ``samples`` times (``fourier`` harmonics).

    Parameters
    ----------
    t_samples : ndarray, shape (n,)
        Times over [0, T) at which A, B are given (interpolated by periodic splines).
    A : ndarray, shape (n, k, k)
    B : ndarray, shape (n, k)
    Q : ndarray, shape (k, k)
    gamma : float
    period : float
    fourier : int
        M, harmonics of the period T.
    samples : int
        N, LMI sample times over the period.
    symmetric : bool or "auto"
        Use only even harmonics and the first half-period (valid when A, B are T/2-periodic).
    progress : callable, optional
        Called with the seconds spent in the solver, every 0.1 s (it reports nothing itself).
    """
    start = time.perf_counter()
    if fourier < 0 or samples < 1:
        raise ValueError(f"fourier >= 0 and samples >= 1 required, got {fourier}, {samples}")
    k = A.shape[-1]
    if symmetric == "auto":
        symmetric = is_half_periodic(t_samples, A, B, period)
    ks = np.arange(0, fourier + 1, 2 if symmetric else 1)
    n_lmi = samples // 2 if symmetric else samples
    need = lmi_memory_bytes(k, n_lmi, 1 + 2 * (ks.size - 1))
    if need > LMI_MEMORY_LIMIT:  # refused before the assembly, not after minutes of it
        raise UserInputError(
            f"--fourier {fourier} --samples {samples}: assembling the convex LMI would take"
            f" about {need / 2**30:.1f} GiB (limit {LMI_MEMORY_LIMIT / 2**30:.0f} GiB); use"
            " fewer harmonics or sample times (M = 40, N = 1000 is within 1 % of the reference)"
        )
    span = period / 2 if symmetric else period
    harmonics, kinds, At, Bt, basis, dbasis = _fourier_samples(
        t_samples, A, B, period, ks, n_lmi, span
    )

    # Symmetric basis matrices E_p of the k x k unknowns (upper triangle).
    iu, ju = np.triu_indices(k)
    n_sym = iu.size
    E = np.zeros((n_sym, k, k))
    E[np.arange(n_sym), iu, ju] = 1.0
    E[np.arange(n_sym), ju, iu] = 1.0
    m = k + 1
    # Blocks of S per unknown: U (multiplies the basis value), V (multiplies its derivative).
    U = np.zeros((n_lmi, n_sym, m, m))
    U[:, :, :k, :k] = np.einsum("nji,pjl->npil", At, E) + np.einsum("pij,njl->npil", E, At)
    EB = np.einsum("pij,nj->npi", E, Bt)
    U[:, :, :k, k] = EB
    U[:, :, k, :k] = EB
    V = np.zeros((n_sym, m, m))
    V[:, :k, :k] = E
    r, c, sc = _svec_index(m)
    Uv = U[:, :, r, c] * sc  # (N, P, 10)
    Vv = V[:, r, c] * sc  # (P, 10)
    # Coefficient matrix F[(n, row), (h, p)] = basis[n, h] Uv[n, p, row] + dbasis[n, h] Vv[p, row]
    F = np.einsum("nh,npr->nrhp", basis, Uv) + np.einsum("nh,pr->nrhp", dbasis, Vv)
    n_var = harmonics.size * n_sym
    F = F.reshape(n_lmi * r.size, n_var)
    S0 = np.zeros((m, m))
    S0[:k, :k] = Q
    S0[k, k] = gamma
    b = np.tile(S0[r, c] * sc, n_lmi)
    q = np.zeros(n_var)
    diag = np.flatnonzero(iu == ju)
    q[diag] = -1.0  # maximise tr X0 (harmonic 0 comes first)
    P = sparse.csc_matrix((n_var, n_var))
    settings = clarabel.DefaultSettings()
    settings.verbose = verbose
    solver_start = time.perf_counter()
    solver = clarabel.DefaultSolver(
        P, q, sparse.csc_matrix(-F), b, [clarabel.PSDTriangleConeT(m)] * n_lmi, settings
    )
    sol = run_interruptibly(solver.solve, tick=progress)  # Ctrl-C ends a long solve
    solver_time = time.perf_counter() - solver_start
    status = str(sol.status)
    if "Solved" not in status:
        raise LMIError(
            f"convex Riccati problem (M = {fourier}, N = {samples}) not solved: {status}"
        )
    x = np.asarray(sol.x).reshape(harmonics.size, n_sym)
    coeffs = np.zeros((harmonics.size, k, k))
    coeffs[:, iu, ju] = x
    coeffs[:, ju, iu] = x
    return LMISolution(
        coefficients=coeffs,
        harmonics=harmonics,
        kinds=kinds,
        period=period,
        status=status,
        solve_time_s=time.perf_counter() - start,
        solver_time_s=solver_time,
    )


def solve_lmi_cvxpy(
    t_samples: Array,
    A: Array,
    B: Array,
    Q: Array,
    gamma: float,
    period: float,
    *,
    fourier: int = 4,
    samples: int = 60,
) -> LMISolution:
    """The same problem stated constraint by constraint in cvxpy (slow; small sizes only)."""
    import cvxpy as cp

    start = time.perf_counter()
    k = A.shape[-1]
    harmonics, kinds, At, Bt, basis, dbasis = _fourier_samples(
        t_samples, A, B, period, np.arange(fourier + 1), samples, period
    )
    Xs = [cp.Variable((k, k), symmetric=True) for _ in harmonics]
    constraints = []
    for n in range(samples):
        X = sum(basis[n, h] * Xs[h] for h in range(harmonics.size))
        dX = sum(dbasis[n, h] * Xs[h] for h in range(1, harmonics.size))
        top = dX + At[n].T @ X + X @ At[n] + Q
        XB = cp.reshape(X @ Bt[n], (k, 1), order="C")
        S = cp.bmat([[top, XB], [XB.T, np.array([[gamma]])]])
        constraints.append(0.5 * (S + S.T) >> 0)
    problem = cp.Problem(cp.Maximize(cp.trace(Xs[0])), constraints)
    problem.solve(solver=cp.CLARABEL)
    if problem.status not in ("optimal", "optimal_inaccurate"):
        raise LMIError(f"cvxpy: convex Riccati problem not solved: {problem.status}")
    coeffs = np.array([X.value for X in Xs])
    return LMISolution(
        coeffs,
        harmonics,
        kinds,
        period,
        problem.status,
        time.perf_counter() - start,
        float(problem.solver_stats.solve_time or 0),
    )
