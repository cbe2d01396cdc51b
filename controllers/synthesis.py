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
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

from butterfly_mj import cache as setup_cache
from butterfly_mj.errors import NoSolution, UserInputError
from butterfly_mj.fields import check, setting
from butterfly_mj.io import to_jsonable
from butterfly_mj.planning.orbit import PeriodicOrbit
from controllers.floquet import FloquetResult, floquet, monodromy
from controllers.gramian import controllability_gramian
from controllers.implemented import ImplementedMultipliers, implemented_multipliers
from controllers.lqr import TransverseLQR
from controllers.lyapunov import LyapunovError, synthesize_lyapunov_gains
from controllers.orbital import ORBITAL, orbital_controller
from controllers.riccati_lmi import LMIError, solve_lmi
from controllers.riccati_reference import (
    PeriodicRiccatiError,
    periodic_splines,
    prde_residual,
    solve_periodic_riccati,
)
from controllers.riccati_sampled import discretize
from controllers.transverse import TransverseModel

__all__ = [
    "StabilizationError",
    "Stabilization",
    "ControlSettings",
    "stabilize",
    "SOLVERS",
]

Array = NDArray[np.float64]
SOLVERS = ("reference", "lmi", "lyapunov")
GAINS = ("sampled", "continuous")


class StabilizationError(NoSolution):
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
        Or the orbital law ``settings.controller`` names on its gains
        (:func:`controllers.orbital.orbital_controller`).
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


def _continuous_gains(solver, t, A, B, A_spline, B_spline, Q, gamma, period, extra, **opts):
    """(t_k, K, X) of a continuous-time solver; ``extra`` collects what it reports."""
    if solver == "lyapunov":
        lyap = synthesize_lyapunov_gains(A_spline, B_spline, period, segments=opts["segments"])
        extra["lifted_multipliers_abs"] = np.abs(lyap.lifted_multipliers).tolist()
        # Compare with the LQR (Appendix A asks for it): its gains on the same grid.
        ref = solve_periodic_riccati(t, A, B, Q, gamma, period)
        K_lqr = -np.einsum("nij,nj->ni", ref.X, B_spline(ref.t)) / gamma
        K_on_grid = CubicSpline(ref.t, K_lqr, bc_type="periodic")(lyap.t)
        extra["lqr_gain_min"] = K_lqr.min(axis=0).tolist()
        extra["lqr_gain_max"] = K_lqr.max(axis=0).tolist()
        extra["gain_rms_difference_to_lqr"] = np.sqrt(
            np.mean((lyap.K - K_on_grid) ** 2, 0)
        ).tolist()
        return lyap.t, lyap.K, None
    if solver == "reference":
        ref = solve_periodic_riccati(t, A, B, Q, gamma, period)
        t_k, X = ref.t, ref.X
    else:
        lmi = solve_lmi(t, A, B, Q, gamma, period, fourier=opts["fourier"], samples=opts["samples"],
                        progress=opts.get("progress"))  # fmt: skip
        t_k = np.linspace(0.0, period, 4001)
        X = lmi.X(t_k)
        X[-1] = X[0]  # periodic to rounding; exactly, for the periodic spline of the gains
        extra["lmi_status"] = lmi.status
        if lmi.status != "Solved":
            # Clarabel's "AlmostSolved" once came with a 95 % error: such gains stand only on
            # the Floquet check of the gains themselves (which every solver's gains pass).
            extra["lmi_accepted_by"] = "the Floquet check of its gains (the solver was inexact)"
        extra["lmi_clarabel_time_s"] = lmi.solver_time_s
        extra["lmi_gap_to_reference"] = _relative_gap(
            X, solve_periodic_riccati(t, A, B, Q, gamma, period).X
        )
    extra["prde_residual_max"] = prde_residual(t_k, X, A_spline(t_k), B_spline(t_k), Q, gamma)
    return t_k, -np.einsum("nij,nj->ni", X, B_spline(t_k)) / gamma, X


def stabilize(
    orbit: PeriodicOrbit,
    settings: ControlSettings | None = None,
    *,
    cache: bool = False,
    progress: Callable[[float], Any] | None = None,
    **options: Any,
) -> Stabilization:
    """Periodic gains for the orbit's transverse linearisation, verified by Floquet analysis:
    the one synthesis entry.

    The gains are set by ``settings`` (:class:`ControlSettings`, as the command line's
    options), by keyword ``options`` (below), or both (the options override the settings).
    ``cache=True`` takes them from the set-up cache when they were
    solved before with the same robot, orbit and options (:mod:`butterfly_mj.cache`; the
    command line does); by default nothing is written to disk.

    Parameters
    ----------
    orbit : PeriodicOrbit
    settings : ControlSettings, optional
    cache : bool
        Read and write the set-up cache (default False: nothing on disk).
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
    gains : {"sampled", "continuous"}
        ``sampled`` (the default, as on the command line) is the law for a digital loop that
        holds the torque for ``hold`` seconds: the continuous gains evaluated at the state
        predicted half a hold ahead (``TransverseLQR.hold_period``). The prediction, not
        discrete gains, is what removes the hold's O(h) residual: measured one factor at a time
        (designed orbit, 10 ms, analytic: 0.0478 continuous, 0.0500 with the periodic discrete
        Riccati gains of :mod:`controllers.riccati_sampled`, 0.00169 predicted, 0.00172 both;
        MuJoCo at 1 ms: 0.00406, 0.00408, 0.00159, 0.00159), so only the prediction is kept.
        The JSON adds ``sampled_multipliers_abs``, the law's multipliers lifted over the period
        with v held (the check itself is the continuous-time one). ``continuous``: the gains
        at the state read. With either, the JSON's ``implemented_multipliers_abs`` (and
        ``implemented_phase_multiplier_abs``) are those of the loop that runs, the torque held
        for ``hold`` seconds (:mod:`controllers.implemented`).
    hold : float
        The hold (control) period [s]: of ``sampled`` gains, and of the loop whose multipliers
        the JSON reports (``implemented_multipliers_abs``) for either kind of gains.
    progress : callable, optional
        Called with the seconds spent in the convex LMI's solver, every 0.1 s (``lmi`` only;
        not part of the cache key).

    Returns
    -------
    Stabilization
        The gains, the runtime ``controller``, the Floquet analysis (``floquet``) and the
        controllability Gramian.

    Raises
    ------
    StabilizationError
        No stabilising gain was found (the Floquet check failed).

    Examples
    --------
    >>> from butterfly_mj.model.params import RobotParams
    >>> from butterfly_mj.planning.presets import orbit_from_preset
    >>> orbit = orbit_from_preset(RobotParams(), "designed")
    >>> a = stabilize(orbit, ControlSettings(Q=(1.0, 1.0, 10.0)))
    >>> b = stabilize(orbit, Q=np.diag([1.0, 1.0, 10.0]))
    >>> bool(np.array_equal(a.K, b.K))
    True
    """
    kwargs = {} if settings is None else settings.solver_options()
    kwargs.update(options)
    if not cache:
        result = _solve_gains(orbit, progress=progress, **kwargs)
    else:
        inputs = {"params": orbit.reduced.params.to_dict(), "orbit": orbit.describe(),
                  "options": to_jsonable(kwargs)}  # fmt: skip
        solve = lambda: _solve_gains(orbit, progress=progress, **kwargs)  # noqa: E731
        result = setup_cache.cached("gains", inputs, solve)
    kind = "lqr" if settings is None else settings.controller
    if kind == "lqr":
        return result
    law = orbital_controller(result.controller, kind)
    extra = {**result.extra, "controller": kind}
    surface = getattr(law, "surface", None)  # the sliding-mode laws' Floquet evidence
    if surface is not None:
        extra["sliding_surface"] = surface.describe()
    # The loop that runs is the sliding-mode law's: linearise it instead of the LQR beneath.
    # Super-twisting's integral is a state of its own that one hold from a fresh memory does
    # not see, so its loop has no such multipliers here.
    hold = extra["implemented_hold_s"]  # T / N: the same N holds again
    for key in ImplementedMultipliers.KEYS:
        extra.pop(key)
    if kind == "smc":
        extra.update(implemented_multipliers(orbit, law, hold).summary())
    return dataclasses.replace(result, controller=law, extra=extra)


def _solve_gains(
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
    gains: str = "sampled",
    hold: float = 1e-3,
    progress: Callable[[float], Any] | None = None,
) -> Stabilization:
    """The gains of :func:`stabilize`, solved (no cache): every option.

    See :func:`stabilize` for the options.
    """
    if solver not in SOLVERS:
        raise UserInputError(f"--solver: expected one of {', '.join(SOLVERS)}, got {solver!r}")
    if gains not in GAINS:
        raise UserInputError(f"--gains: expected one of {', '.join(GAINS)}, got {gains!r}")
    Q = np.eye(3) if Q is None else np.asarray(Q, dtype=float)
    if Q.shape != (3, 3) or not np.all(np.isfinite(Q)) or np.min(np.linalg.eigvalsh(Q)) <= 0:
        raise UserInputError("--Q: must be a finite, symmetric positive definite 3x3 matrix")
    if not (np.isfinite(gamma) and gamma > 0):
        raise UserInputError(f"--gamma: must be positive and finite, got {gamma!r}")
    t, A, B = TransverseModel(orbit).linearization_in_time(n_time)
    period = orbit.period
    A_spline, B_spline = periodic_splines(t, A, B, period)
    extra: dict[str, Any] = {"gains": gains}
    start = time.perf_counter()
    opts = {"fourier": fourier, "samples": samples, "segments": lyapunov_segments,
            "progress": progress}  # fmt: skip
    try:
        t_k, K, X = _continuous_gains(solver, t, A, B, A_spline, B_spline, Q, gamma, period,
                                      extra, **opts)  # fmt: skip
    except (PeriodicRiccatiError, LMIError, LyapunovError) as exc:
        raise StabilizationError(f"{solver}: {exc}") from None
    solve_time = time.perf_counter() - start
    if not np.all(np.isfinite(K)):
        raise StabilizationError(f"{solver}: gains are not finite")
    result = _check(solver, t_k, K, A_spline, B_spline, period)
    if gains == "sampled":
        lifted = _held_multipliers(solver, t_k, K, A_spline, B_spline, period, hold)
        extra["sampled_multipliers_abs"] = np.sort(np.abs(lifted))[::-1].tolist()
        extra["hold_period_s"] = period / round(period / hold)
    # Piecewise-constant gains (Lyapunov segments) act over their segment: tabulate them at its
    # middle.
    shift = 0.5 * period / len(t_k) if solver == "lyapunov" else 0.0
    controller = TransverseLQR(
        orbit,
        orbit.phi_of_time(t_k + shift),
        K,
        torque_limit,
        {"solver": solver, "gains": gains, "Q_diag": np.diag(Q).tolist(), "gamma": gamma,
         **({"fourier": fourier, "samples": samples} if solver == "lmi" else {})},
        hold_period=hold if gains == "sampled" else None,
    )  # fmt: skip
    extra.update(implemented_multipliers(orbit, controller, hold).summary())
    return Stabilization(
        solver=solver,
        t=t_k,
        K=K,
        X=X if gains == "continuous" else None,
        solve_time_s=solve_time,
        prde_residual=extra.pop("prde_residual_max", None),
        floquet=result,
        gramian_eigenvalues=np.linalg.eigvalsh(
            controllability_gramian(A_spline, B_spline, period, 3)
        ),
        lmi_gap_to_reference=extra.pop("lmi_gap_to_reference", None),
        controller=controller,
        extra=extra,
    )


def _gain_of_time(solver: str, t_k: Array, K: Array, period: float):
    """K(t) of the tabulated gains: held over each Lyapunov segment, else a periodic spline."""
    if solver == "lyapunov":

        def K_of_t(s: Any) -> Array:
            i = np.searchsorted(t_k, np.mod(s, period), side="right") - 1
            return K[np.clip(i, 0, len(K) - 1)]

        return K_of_t
    if t_k[-1] < period:  # a grid over [0, T): close it at T
        t_k, K = np.append(t_k, period), np.vstack([K, K[:1]])
    return CubicSpline(t_k, K, bc_type="periodic")


def _check(solver, t_k, K, A_spline, B_spline, period) -> FloquetResult:
    """Floquet check of the gains in continuous time; raises :class:`StabilizationError` if
    they do not stabilise."""
    K_of_t = _gain_of_time(solver, t_k, K, period)
    closed = monodromy(lambda s: A_spline(s) + np.outer(B_spline(s), K_of_t(s)), period, 3)
    result = floquet(closed, period)
    if not result.stable:
        raise StabilizationError(f"{solver}: gains do not stabilise the orbit: {result.verdict}")
    return result


def _held_multipliers(solver, t_k, K, A_spline, B_spline, period, hold) -> Array:
    """Multipliers of the digital law lifted over one period, the input v held over each hold
    (the exact zero-order-hold discretisation of the transverse linearisation): at each hold's
    start t_i the law evaluates the gains at the state predicted half a hold ahead,
    v_i = K(t_i + h/2) (I + (h/2)(A + B K)(t_i)) x_i. (The torque, not v, is what the motor
    holds; the difference is of order h and not in this lifting.)"""
    data = discretize(A_spline, B_spline, period, hold)
    h, t0 = data["h"], data["t"]
    K_of_t = _gain_of_time(solver, t_k, K, period)
    A0, B0, K0, Kmid = A_spline(t0), B_spline(t0), K_of_t(t0), K_of_t(t0 + 0.5 * h)
    predict = np.eye(3) + 0.5 * h * (A0 + np.einsum("ni,nj->nij", B0, K0))
    closed = data["Phi"] + np.einsum(
        "ni,nj->nij", data["G"], np.einsum("nj,njk->nk", Kmid, predict)
    )
    M = np.eye(3)
    for step in closed:  # a product of matrices in order: no library call does it
        M = step @ M
    return np.linalg.eigvals(M)


@dataclasses.dataclass(frozen=True)
class ControlSettings:
    """How to compute the gains (see :func:`stabilize`); each field's range is declared.

    Parameters
    ----------
    Q : tuple of 3 floats
        The diagonal of the LQR's state weight on (y, y', z) (``--Q 1,1,10``; each > 0).
    """

    solver: str = setting(
        "reference",
        "gain synthesis: accurate periodic Riccati, the report's convex Fourier LMI, or the"
        " Appendix A periodic Lyapunov synthesis",
        choices=SOLVERS,
    )
    Q: tuple[float, float, float] = (1.0, 1.0, 1.0)
    gamma: float = setting(1.0, "LQR input weight", lo=0, hi=1e6, open_lo=True)
    fourier: int = setting(40, "LMI: Fourier harmonics M", lo=1, hi=200, kind=int)
    samples: int = setting(1000, "LMI: sample times N", lo=3, hi=20000, kind=int)
    torque_limit: float | None = setting(
        None, "saturate the plate torque [N m]", lo=0, hi=10, open_lo=True, optional=True
    )
    controller: str = setting(
        "lqr", "orbital law on the gains: lqr; smc, smc-twisting (sliding mode on the LQR loop's"
        " slow Floquet subspace: boundary layer, super-twisting); none (no torque)",
        choices=ORBITAL,
    )  # fmt: skip
    gains: str = setting(
        "sampled",
        "sampled: for the torque held over each control period, the law evaluated at the state"
        " predicted half a period ahead (what removes the hold's residual); continuous: the"
        " law at the state read",
        choices=GAINS,
    )
    control_rate: float = setting(1000.0, "controller calls per second [Hz]", lo=1, hi=10000)

    def __post_init__(self) -> None:
        check(self)
        if len(self.Q) != 3 or not all(np.isfinite(q) and q > 0 for q in self.Q):
            raise UserInputError(f"--Q: expected three positive numbers q1,q2,q3, got {self.Q}")
        if self.samples < 2 * self.fourier + 1:
            raise UserInputError(
                f"--fourier/--samples: need N >= 2M + 1, got M = {self.fourier}, N = {self.samples}"
            )

    def solver_options(self) -> dict[str, Any]:
        """These settings as the keyword options of :func:`stabilize`."""
        return {"solver": self.solver, "Q": np.diag(self.Q), "gamma": self.gamma,
                "fourier": self.fourier, "samples": self.samples,
                "torque_limit": self.torque_limit, "gains": self.gains,
                "hold": 1.0 / self.control_rate}  # fmt: skip

    @classmethod
    def parse_Q(cls, text: str) -> tuple[float, float, float]:
        """Q from "q1,q2,q3"."""
        try:
            values = tuple(float(v) for v in text.split(","))
        except ValueError:
            raise UserInputError(f"--Q {text!r}: expected three numbers q1,q2,q3") from None
        if len(values) != 3:
            raise UserInputError(f"--Q {text!r}: expected three numbers q1,q2,q3")
        return values  # type: ignore[return-value]
