"""From a planned orbit to a verified transverse controller.

:func:`stabilize` linearises the transverse dynamics along the orbit, computes periodic gains with
one of three solvers, checks the closed loop by Floquet analysis and returns a ready
:class:`~controllers.lqr.TransverseLQR`:

``reference``
    the accurate PRDE solution (:mod:`controllers.riccati_reference`);
``lmi``
    the report's convex Fourier method (:mod:`controllers.riccati_lmi`); the reference is solved
    too, to report the gap;
``lyapunov``
    Appendix A, a periodic Lyapunov synthesis (:mod:`controllers.lyapunov`).

A solver that fails, or gains that do not stabilise the transverse linearisation, raise
:class:`StabilizationError`; NaN gains are never returned.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

from butterfly_mj.planning.orbit import PeriodicOrbit
from controllers.floquet import FloquetResult, floquet, monodromy
from controllers.gramian import controllability_gramian
from controllers.lqr import TransverseLQR
from controllers.lyapunov import LyapunovError, synthesize_lyapunov_gains
from controllers.riccati_lmi import LMIError, solve_lmi
from controllers.riccati_reference import (
    PeriodicRiccatiError,
    periodic_splines,
    prde_residual,
    solve_periodic_riccati,
)
from controllers.transverse import TransverseModel

__all__ = ["StabilizationError", "Stabilization", "stabilize", "SOLVERS"]

Array = NDArray[np.float64]
SOLVERS = ("reference", "lmi", "lyapunov")


class StabilizationError(RuntimeError):
    """No stabilising gain: the solver failed or the closed loop is not stable."""


@dataclasses.dataclass
class Stabilization:
    """Result of :func:`stabilize`.

    Attributes
    ----------
    solver : str
    t : ndarray, shape (n,)
        Times over one period at which K (and X) are sampled [s].
    K : ndarray, shape (n, 3)
    X : ndarray or None, shape (n, 3, 3)
        Riccati solution (None for the Lyapunov solver).
    solve_time_s : float
    prde_residual : float or None
    floquet : FloquetResult
        Closed-loop transverse linearisation with the gains applied continuously.
    gramian_eigenvalues : ndarray, shape (3,)
    lmi_gap_to_reference : float or None
        max over t of ||X_lmi - X_ref|| / ||X_ref|| (Frobenius).
    controller : TransverseLQR
    extra : dict
    """

    solver: str
    t: Array
    K: Array
    X: Array | None
    solve_time_s: float
    prde_residual: float | None
    floquet: FloquetResult
    gramian_eigenvalues: Array
    lmi_gap_to_reference: float | None
    controller: TransverseLQR
    extra: dict[str, Any]

    def summary(self) -> dict[str, Any]:
        """The JSON summary of ``butterfly-mj stabilize``."""
        out = {
            "solver": self.solver,
            "solve_time_s": self.solve_time_s,
            "prde_residual_max": self.prde_residual,
            "floquet_multipliers_abs": np.abs(self.floquet.multipliers).tolist(),
            "floquet_exponents": [
                {"re": float(z.real), "im": float(z.imag)} for z in self.floquet.exponents
            ],
            "floquet_verdict": self.floquet.verdict,
            "gramian_eigenvalues": self.gramian_eigenvalues.tolist(),
            "gain_min": dict(zip(("k_y", "k_dy", "k_z"), self.K.min(axis=0).tolist(), strict=True)),
            "gain_max": dict(zip(("k_y", "k_dy", "k_z"), self.K.max(axis=0).tolist(), strict=True)),
        }
        if self.lmi_gap_to_reference is not None:
            out["lmi_gap_to_reference"] = self.lmi_gap_to_reference
        out.update(self.extra)
        return out


def _relative_gap(X: Array, X_ref: Array) -> float:
    return float(
        np.max(np.linalg.norm(X - X_ref, axis=(1, 2)) / np.linalg.norm(X_ref, axis=(1, 2)))
    )


def stabilize(
    orbit: PeriodicOrbit,
    *,
    solver: str = "reference",
    Q: Array | None = None,
    gamma: float = 1.0,
    fourier: int = 40,
    samples: int = 1000,
    n_time: int = 4000,
    torque_limit: float | None = None,
    lyapunov_segments: int = 200,
) -> Stabilization:
    """Periodic gains for the orbit's transverse linearisation, verified by Floquet analysis.

    Parameters
    ----------
    orbit : PeriodicOrbit
    solver : {"reference", "lmi", "lyapunov"}
    Q : ndarray, shape (3, 3), optional
        State weight of the LQR (default identity); must be positive definite.
    gamma : float
        Input weight (> 0).
    fourier, samples : int
        M and N of the convex method.
    n_time : int
        Samples of A(t), B(t) over the period.
    torque_limit : float, optional
        Saturation of the returned controller [N m].
    """
    if solver not in SOLVERS:
        raise ValueError(f"solver: expected one of {SOLVERS}, got {solver!r}")
    Q = np.eye(3) if Q is None else np.asarray(Q, dtype=float)
    if Q.shape != (3, 3) or not np.all(np.isfinite(Q)) or np.min(np.linalg.eigvalsh(Q)) <= 0:
        raise ValueError("Q: must be a finite, symmetric positive definite 3x3 matrix")
    if not (np.isfinite(gamma) and gamma > 0):
        raise ValueError(f"gamma: must be positive and finite, got {gamma!r}")
    tm = TransverseModel(orbit)
    t, A, B = tm.linearization_in_time(n_time)
    period = orbit.period
    A_spline, B_spline = periodic_splines(t, A, B, period)
    extra: dict[str, Any] = {}
    X = None
    residual = None
    gap = None
    start = time.perf_counter()
    try:
        if solver == "lyapunov":
            lyap = synthesize_lyapunov_gains(A_spline, B_spline, period, segments=lyapunov_segments)
            t_k, K = lyap.t, lyap.K
            extra["lifted_multipliers_abs"] = np.abs(lyap.lifted_multipliers).tolist()
            solve_time = time.perf_counter() - start
            # Compare with the LQR (Appendix A asks for it): its gains on the same grid.
            ref = solve_periodic_riccati(t, A, B, Q, gamma, period)
            K_lqr = -np.einsum("nij,nj->ni", ref.X, B_spline(ref.t)) / gamma
            K_lqr_on_grid = CubicSpline(ref.t, K_lqr, bc_type="periodic")(t_k)
            extra["lqr_gain_min"] = K_lqr.min(axis=0).tolist()
            extra["lqr_gain_max"] = K_lqr.max(axis=0).tolist()
            extra["gain_rms_difference_to_lqr"] = np.sqrt(
                np.mean((K - K_lqr_on_grid) ** 2, axis=0)
            ).tolist()
        else:
            ref = None
            if solver == "reference":
                ref = solve_periodic_riccati(t, A, B, Q, gamma, period)
                solve_time = time.perf_counter() - start
                t_k, X = ref.t, ref.X
            else:
                lmi = solve_lmi(t, A, B, Q, gamma, period, fourier=fourier, samples=samples)
                solve_time = time.perf_counter() - start
                t_k = np.linspace(0.0, period, 4001)
                X = lmi.X(t_k)
                extra["lmi_status"] = lmi.status
                extra["lmi_clarabel_time_s"] = lmi.solver_time_s
                ref = solve_periodic_riccati(t, A, B, Q, gamma, period)
                gap = _relative_gap(X, ref.X)
            residual = prde_residual(t_k, X, A_spline(t_k), B_spline(t_k), Q, gamma)
            K = -np.einsum("nij,nj->ni", X, B_spline(t_k)) / gamma
    except (PeriodicRiccatiError, LMIError, LyapunovError) as exc:
        raise StabilizationError(f"{solver}: {exc}") from None
    if not np.all(np.isfinite(K)):
        raise StabilizationError(f"{solver}: gains are not finite")
    if solver == "lyapunov":
        # Piecewise-constant gains: hold K_i over its segment when applied continuously.
        def K_of_t(s: float) -> Array:
            i = int(np.searchsorted(t_k, s % period, side="right")) - 1
            return K[min(max(i, 0), len(K) - 1)]
    else:
        K_of_t = CubicSpline(t_k, K, bc_type="periodic")
    result = floquet(
        monodromy(lambda s: A_spline(s) + np.outer(B_spline(s), K_of_t(s)), period, 3), period
    )
    if not result.stable:
        raise StabilizationError(f"{solver}: gains do not stabilise the orbit: {result.verdict}")
    W = controllability_gramian(A_spline, B_spline, period, 3)
    controller = TransverseLQR(
        orbit,
        orbit.phi_of_time(t_k if solver != "lyapunov" else t_k + 0.5 * period / len(t_k)),
        K,
        torque_limit,
        {
            "solver": solver,
            "Q_diag": np.diag(Q).tolist(),
            "gamma": gamma,
            **({"fourier": fourier, "samples": samples} if solver == "lmi" else {}),
        },
    )
    return Stabilization(
        solver=solver,
        t=t_k,
        K=K,
        X=X,
        solve_time_s=solve_time,
        prde_residual=residual,
        floquet=result,
        gramian_eigenvalues=np.linalg.eigvalsh(W),
        lmi_gap_to_reference=gap,
        controller=controller,
        extra=extra,
    )
