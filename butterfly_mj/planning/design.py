"""Automated orbit design: the slowest feasible rotation in the VHC families.

The report's aim is a low ball speed for the camera: minimise max phi' over the orbit. For a given
VHC, max phi' grows with the level H of the integral of motion, so the best orbit of a VHC is the
lowest admissible level; it is found in closed form from two margins:

* the separatrix margin ``(H - H_sep) / (H_sep - min J) >= min_margin`` (0 on the separatrix;
  Surov et al.'s orbit has 0.27): slow orbits near the separatrix amplify perturbations;
* a speed floor ``min phi' >= phidot_floor``: on a nearly level track the well is shallow and the
  relative margin alone would let the speed go to zero.

The remaining constraints are checked on that orbit: alpha sign-definite (condition 3.7),
F_n >= ``fn_min_over_mg`` m g everywhere, |F_s|/F_n <= ``friction_max``. The search is a grid over
each family's parameters (progress bar) followed by a Nelder-Mead refinement of the best point.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from scipy.optimize import minimize
from tqdm import tqdm

from butterfly_mj.errors import UserInputError
from butterfly_mj.fields import check, setting
from butterfly_mj.model.geometry import RimGeometry
from butterfly_mj.model.params import RobotParams
from butterfly_mj.planning.feasibility import orbit_feasibility
from butterfly_mj.planning.orbit import plan_orbit
from butterfly_mj.planning.presets import FAMILIES, make_vhc
from butterfly_mj.planning.reduced import FeasibilityError, ReducedDynamics, ZeroDynamics

__all__ = ["DesignSettings", "Candidate", "evaluate_candidate", "design_orbit", "format_table"]

TWO_PI = 2.0 * np.pi


@dataclasses.dataclass(frozen=True)
class DesignSettings:
    """Constraints and search options of :func:`design_orbit`."""

    min_margin: float = setting(0.25, "separatrix margin (H - H_sep)/(H_sep - min J)", lo=0, hi=10)
    phidot_floor: float = setting(0.5, "smallest phi' on the orbit [rad/s]", lo=0, hi=20)
    fn_min_over_mg: float = setting(0.5, "bound on F_n [m g]", lo=0, hi=10, flag="--fn-min")
    friction_max: float = setting(0.3, "bound on |F_s|/F_n", lo=0, hi=10)
    families: tuple[str, ...] = FAMILIES
    report_a: tuple[float, float, int] = (-0.8, 0.2, 21)
    report_b: tuple[float, float, int] = (-0.25, 0.1, 15)
    surov_a: tuple[float, float, int] = (-0.1, 0.1, 21)
    n_grid: int = 512

    def __post_init__(self) -> None:
        check(self)
        if isinstance(self.families, str):
            object.__setattr__(self, "families", tuple(self.families.split(",")))
        for fam in self.families:
            if fam not in FAMILIES:
                raise UserInputError(
                    f"--families: unknown family {fam!r} (known: {', '.join(FAMILIES)})"
                )


@dataclasses.dataclass
class Candidate:
    """One evaluated VHC with its best admissible orbit."""

    family: str
    a: float
    b: float
    phidot0: float = float("nan")
    period_s: float = float("nan")
    phidot_max: float = float("inf")
    phidot_min: float = float("nan")
    Fn_min_N: float = float("nan")
    friction_ratio_max: float = float("nan")
    u_peak_Nm: float = float("nan")
    separatrix_margin: float = float("nan")
    feasible: bool = False
    reason: str = ""

    def row(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def _admissible_level(zero: ZeroDynamics, settings: DesignSettings) -> float:
    lap = np.linspace(0.0, TWO_PI, zero.grid.size)
    j = zero.j(lap)
    h_sep = float(np.max(j))
    level_margin = h_sep + settings.min_margin * (h_sep - float(np.min(j)))
    level_floor = float(np.max(np.exp(zero.psi(lap)) * settings.phidot_floor**2 + j))
    return max(level_margin, level_floor)


def evaluate_candidate(
    params: RobotParams,
    geometry: RimGeometry,
    family: str,
    a: float,
    b: float,
    settings: DesignSettings,
    *,
    n_grid: int | None = None,
) -> Candidate:
    """Best admissible orbit (phi0 = 0) of one VHC and whether it meets the constraints."""
    cand = Candidate(family, float(a), float(b) if family == "report" else 0.0)
    n_grid = n_grid or settings.n_grid
    reduced = ReducedDynamics(params, make_vhc(family, a, b, geometry), geometry)
    try:
        zero = ZeroDynamics(reduced, n_grid=n_grid)
        if not zero.is_symmetric:
            cand.reason = "not every rotation is periodic"
            return cand
        level = _admissible_level(zero, settings)
        phidot0 = float(np.sqrt(zero.velocity_squared(0.0, level)))
        orbit = plan_orbit(reduced, 0.0, phidot0 * (1 + 1e-9), n_grid=n_grid)
    except FeasibilityError as exc:
        cand.reason = str(exc).split(":")[0]
        return cand
    feas = orbit_feasibility(orbit, n=max(301, n_grid // 2))
    mg = params.m * params.g
    cand.phidot0 = orbit.phidot0
    cand.period_s = orbit.period
    cand.phidot_max = orbit.phidot_max
    cand.phidot_min = orbit.phidot_min
    cand.Fn_min_N = feas["Fn_min_N"]
    cand.friction_ratio_max = feas["friction_ratio_max"]
    cand.u_peak_Nm = feas["u_peak_Nm"]
    cand.separatrix_margin = orbit.separatrix_margin
    if feas["Fn_min_N"] < settings.fn_min_over_mg * mg:
        cand.reason = f"F_n < {settings.fn_min_over_mg} m g"
    elif feas["friction_ratio_max"] > settings.friction_max:
        cand.reason = f"|F_s|/F_n > {settings.friction_max}"
    else:
        cand.feasible = True
    return cand


def _grid_points(settings: DesignSettings) -> list[tuple[str, float, float]]:
    points: list[tuple[str, float, float]] = []
    if "report" in settings.families:
        for a in np.linspace(*settings.report_a):
            for b in np.linspace(*settings.report_b):
                points.append(("report", round(float(a), 6), round(float(b), 6)))
    if "surov2015" in settings.families:
        for a in np.linspace(*settings.surov_a):
            points.append(("surov2015", round(float(a), 6), 0.0))
    return points


def design_orbit(
    params: RobotParams,
    settings: DesignSettings | None = None,
    *,
    progress: bool = True,
    refine: bool = True,
) -> tuple[Candidate, list[Candidate]]:
    """Search the families for the feasible orbit with the lowest max phi'.

    Returns
    -------
    best : Candidate
        The refined optimum, re-evaluated on a fine grid.
    table : list of Candidate
        Every grid candidate, best first (feasible before infeasible).
    """
    settings = settings or DesignSettings()
    geometry = RimGeometry.from_params(params)
    table = [
        evaluate_candidate(params, geometry, fam, a, b, settings)
        for fam, a, b in tqdm(_grid_points(settings), desc="design", disable=not progress)
    ]
    table.sort(key=lambda c: (not c.feasible, c.phidot_max))
    feasible = [c for c in table if c.feasible]
    if not feasible:
        raise FeasibilityError(
            "design: no candidate meets the constraints; relax --min-margin, --phidot-floor,"
            " --fn-min or --friction-max"
        )
    best = feasible[0]
    if refine:
        fam = best.family

        def cost(x: np.ndarray) -> float:
            a, b = float(x[0]), float(x[1]) if fam == "report" else 0.0
            c = evaluate_candidate(params, geometry, fam, a, b, settings)
            return c.phidot_max if c.feasible else 1e3

        x0 = [best.a, best.b] if fam == "report" else [best.a]
        step = [0.02, 0.01] if fam == "report" else [0.005]
        simplex = np.vstack([x0] + [np.array(x0) + np.diag(step)[i] for i in range(len(x0))])
        res = minimize(
            cost,
            x0,
            method="Nelder-Mead",
            options={"initial_simplex": simplex, "xatol": 1e-4, "fatol": 1e-4, "maxiter": 80},
        )
        a, b = float(res.x[0]), float(res.x[1]) if fam == "report" else 0.0
        refined = evaluate_candidate(params, geometry, fam, a, b, settings, n_grid=4096)
        if refined.feasible and refined.phidot_max <= best.phidot_max:
            best = refined
    return best, table


def format_table(candidates: list[Candidate], mg: float) -> str:
    """A text table of candidates (the first row is usually the refined optimum)."""
    lines = [
        f"{'family':<10} {'a':>9} {'b':>7} {'phidot0':>8} {'T [s]':>7} {'max':>7} {'min':>6}"
        f" {'Fn/mg':>6} {'|Fs|/Fn':>7}  verdict"
    ]
    for c in candidates:
        verdict = "ok" if c.feasible else c.reason
        lines.append(
            f"{c.family:<10} {c.a:9.5f} {c.b:7.4f} {c.phidot0:8.4f} {c.period_s:7.3f}"
            f" {c.phidot_max:7.4f} {c.phidot_min:6.3f} {c.Fn_min_N / mg:6.3f}"
            f" {c.friction_ratio_max:7.3f}  {verdict}"
        )
    return "\n".join(lines)
