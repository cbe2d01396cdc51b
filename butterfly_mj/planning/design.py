"""Automated orbit design: the slowest feasible rotation in the VHC families.

The report's aim is a low ball speed for the camera: minimise max phi' over the orbit. For a given
VHC, max phi' grows with the level H of the integral of motion, so the best orbit of a VHC is the
lowest admissible level; it is found in closed form from two margins:

* the separatrix margin ``(H - H_sep) / (H_sep - min J) >= min_margin`` (0 on the separatrix;
  Surov et al.'s orbit has 0.27): slow orbits near the separatrix amplify perturbations;
* a speed floor ``min phi' >= phidot_floor``: on a nearly level track the well is shallow and the
  relative margin alone would let the speed go to zero.

The remaining constraints are checked on that orbit: alpha sign-definite (condition 3.7),
F_n >= ``fn_min_over_mg`` m g everywhere, the friction coefficient the ball's two tilted rim
contacts need (|F_s| cos(beta)/F_n, :mod:`butterfly_mj.model.friction`) <= ``friction_max``.
The search is a grid over each family's parameters (progress bar) followed by a Nelder-Mead
refinement of the best point.

Robust design (``robust_box``): a preset (a family member and an initial speed) is planned on
whatever robot it is used with, so it should stay feasible when the robot differs from the
nominal one. For each candidate the initial speed is raised from the nominal admissible one until
the preset, planned on each corner of the parameter box (default m, R_b, rim_delta2 each +-10 %:
:data:`ROBUST_BOX`), meets every bound; the candidate reports its worst-case margins.

Measured (``design --robust``, 336 candidates, 90 s): over the default box no member of either
family qualifies. The corners with R_b +10 % (a rolling radius 22 % larger) fling the ball off
(min F_n down to -54 m g at max phi' 41 rad/s) or break condition 3.7, while the R_b -10 % corners
need more speed to clear their separatrix; a faster start mends the one and worsens the other.
Over a measurement-error box (m +-2 %, R_b +-0.5 %, rim_delta2 +-2 %) the slowest robust orbit is
the ``designed-robust`` preset (worst case: F_n 0.89 m g, |F_s|/F_n 0.11, margin 0.25, max phi'
1.90 rad/s; nominal max phi' 1.43 against the ``designed`` preset's 1.27).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from scipy.optimize import minimize

from butterfly_mj.errors import UserInputError
from butterfly_mj.fields import check, setting
from butterfly_mj.io import Progress
from butterfly_mj.model.geometry import RimGeometry
from butterfly_mj.model.params import RobotParams
from butterfly_mj.planning.feasibility import orbit_feasibility
from butterfly_mj.planning.orbit import plan_orbit
from butterfly_mj.planning.presets import FAMILIES, make_vhc
from butterfly_mj.planning.reduced import FeasibilityError, ReducedDynamics, ZeroDynamics

__all__ = [
    "DesignSettings",
    "Candidate",
    "ROBUST_BOX",
    "box_corners",
    "corner_labels",
    "parse_box",
    "evaluate_candidate",
    "design_orbit",
    "format_table",
]

TWO_PI = 2.0 * np.pi


@dataclasses.dataclass(frozen=True)
class DesignSettings:
    """Constraints and search options of :func:`design_orbit`."""

    min_margin: float = setting(0.25, "separatrix margin (H - H_sep)/(H_sep - min J)", lo=0, hi=10)
    phidot_floor: float = setting(0.5, "smallest phi' on the orbit [rad/s]", lo=0, hi=20)
    fn_min_over_mg: float = setting(0.5, "bound on F_n [m g]", lo=0, hi=10, flag="--fn-min")
    friction_max: float = setting(
        0.3, "bound on the friction coefficient the two tilted rim contacts need,"
        " |F_s| cos(beta)/F_n (a design margin below the model's mu = 1)", lo=0, hi=10,
    )  # fmt: skip
    families: tuple[str, ...] = FAMILIES
    report_a: tuple[float, float, int] = (-0.8, 0.2, 21)
    report_b: tuple[float, float, int] = (-0.25, 0.1, 15)
    surov_a: tuple[float, float, int] = (-0.1, 0.1, 21)
    n_grid: int = 512
    robust_box: tuple[tuple[str, float], ...] = ()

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
    mu_required_max: float = float("nan")
    u_peak_Nm: float = float("nan")
    separatrix_margin: float = float("nan")
    feasible: bool = False
    reason: str = ""
    worst: dict[str, float] = dataclasses.field(default_factory=dict)
    corners_failing: int = 0

    def row(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


#: The parameter box of ``design --robust``: each parameter varied by this fraction.
ROBUST_BOX = (("m", 0.1), ("R_b", 0.1), ("rim_delta2", 0.1))


def parse_box(text: str) -> tuple[tuple[str, float], ...]:
    """The box of ``--box NAME=FRACTION,...`` (parameter names of ``--param``)."""
    from butterfly_mj.model.params import is_settable

    box = []
    for item in filter(None, (s.strip() for s in text.split(","))):
        name, sep, value = item.partition("=")
        try:
            frac = float(value)
        except ValueError:
            frac = float("nan")
        if not sep or not is_settable(name) or not 0 < frac < 1:
            raise UserInputError(
                f"--box {item!r}: expected NAME=FRACTION with a --param name and 0 < FRACTION < 1"
            )
        box.append((name, frac))
    if not box:
        raise UserInputError("--box: name at least one parameter")
    return tuple(box)


def box_corners(params: RobotParams, box: tuple[tuple[str, float], ...]) -> list[RobotParams]:
    """The 2^k corners of a box of relative changes around ``params`` (the last name varies
    fastest; :func:`corner_labels` names them in the same order)."""
    corners = [params]
    for name, rel in box:
        value = getattr(params, name)
        corners = [c.replace(**{name: value * (1 + s * rel)}) for c in corners for s in (-1, 1)]
    return corners


def corner_labels(box: tuple[tuple[str, float], ...]) -> list[str]:
    """Names of :func:`box_corners`' corners, e.g. ``'m -10%, R_b +10%'``."""
    labels = [""]
    for name, rel in box:
        step = f"{100 * rel:g}%"
        labels = [f"{lab}{', ' if lab else ''}{name} {s}{step}" for lab in labels for s in "-+"]
    return labels


def _corner_check(
    corner: RobotParams, vhc_of, phidot0: float, settings: DesignSettings
) -> dict[str, float] | str:
    """The margins of the preset's orbit planned on a perturbed robot (its VHC built on that
    robot's geometry, as ``plan`` builds it, started at (0, phidot0)), or why it has none."""
    geometry = RimGeometry.from_params(corner)
    try:
        orbit = plan_orbit(
            ReducedDynamics(corner, vhc_of(geometry), geometry), 0.0, phidot0,
            n_grid=settings.n_grid, cross_check=False,
        )  # fmt: skip
    except FeasibilityError as exc:
        return str(exc).split(":")[0]
    feas = orbit_feasibility(orbit, n=max(301, settings.n_grid // 2))
    return {
        "Fn_min_over_mg": feas["Fn_min_N"] / (corner.m * corner.g),
        "friction_ratio_max": feas["friction_ratio_max"],
        "mu_required_max": feas["mu_required_max"],
        "separatrix_margin": orbit.separatrix_margin,
        "phidot_min": orbit.phidot_min,
        "phidot_max": orbit.phidot_max,
    }


def _fault(check: dict[str, float] | str, settings: DesignSettings) -> tuple[str, bool]:
    """The first design bound a corner's orbit breaks ('' if none), and whether a faster start
    can mend it (the separatrix margin and the speed floor grow with phidot0; F_n falls and the
    friction ratio rises with it, and a VHC that breaks condition 3.7 stays broken)."""
    if isinstance(check, str):
        return check, "below the separatrix" in check
    if check["Fn_min_over_mg"] < settings.fn_min_over_mg:
        return f"min F_n {check['Fn_min_over_mg']:.2f} m g < {settings.fn_min_over_mg}", False
    if check["mu_required_max"] > settings.friction_max:
        return f"mu needed {check['mu_required_max']:.2f} > {settings.friction_max}", False
    if check["separatrix_margin"] < settings.min_margin:
        return f"separatrix margin {check['separatrix_margin']:.2f} < {settings.min_margin}", True
    if check["phidot_min"] < settings.phidot_floor:
        return f"min phi' {check['phidot_min']:.2f} < {settings.phidot_floor}", True
    return "", True


def _robust_phidot0(params, vhc_of, phidot0: float, settings: DesignSettings) -> tuple:
    """The least phidot0 (from the nominal admissible one up, by 4 %) at which every corner of
    the box meets the design bounds, with the worst margins there; else (nan, why): the speed
    at which the fewest corners failed and what broke there. The middle item is the number of
    corners failing (0 on success). The search stops at the first speed where a corner breaks
    a bound that more speed cannot mend."""
    corners = box_corners(params, settings.robust_box)
    labels = corner_labels(settings.robust_box)
    closest: tuple[int, float, list[str]] = (len(corners) + 1, phidot0, [])
    for step in range(40):
        v0 = phidot0 * 1.04**step
        checks = [_corner_check(c, vhc_of, v0, settings) for c in corners]
        faults = [(lab, *_fault(c, settings)) for lab, c in zip(labels, checks, strict=True)]
        faults = [(lab, text, fixable) for lab, text, fixable in faults if text]
        if not faults:
            return (
                v0,
                0,
                {
                    "Fn_min_over_mg": min(c["Fn_min_over_mg"] for c in checks),
                    "friction_ratio_max": max(c["friction_ratio_max"] for c in checks),
                    "mu_required_max": max(c["mu_required_max"] for c in checks),
                    "separatrix_margin": min(c["separatrix_margin"] for c in checks),
                    "phidot_min": min(c["phidot_min"] for c in checks),
                    "phidot_max": max(c["phidot_max"] for c in checks),
                },
            )
        if len(faults) < closest[0]:
            closest = (len(faults), v0, [f"{lab}: {text}" for lab, text, _ in faults])
        if not all(fixable for _, _, fixable in faults):
            break
    n, v0, texts = closest
    return (
        float("nan"),
        n,
        (
            f"no phidot0 from {phidot0:.3g} rad/s up fits every corner; closest, {n} of"
            f" {len(corners)} failing at {v0:.3g}: " + "; ".join(texts[:3])
        ),
    )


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
        phidot0 = float(np.sqrt(zero.velocity_squared(0.0, level))) * (1 + 1e-9)
        if settings.robust_box:
            vhc_of = lambda geo: make_vhc(family, a, b, geo)  # noqa: E731
            phidot0, cand.corners_failing, worst = _robust_phidot0(
                params, vhc_of, phidot0, settings
            )
            if not np.isfinite(phidot0):
                cand.reason = worst
                return cand
            cand.worst = worst
        # No time-integration cross-check: nothing below reads it, and it was 85 % of the
        # search's time (the candidate is the quadrature's, identical either way).
        orbit = plan_orbit(reduced, 0.0, phidot0, n_grid=n_grid, zero=zero, cross_check=False)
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
    cand.mu_required_max = feas["mu_required_max"]
    cand.u_peak_Nm = feas["u_peak_Nm"]
    cand.separatrix_margin = orbit.separatrix_margin
    if feas["Fn_min_N"] < settings.fn_min_over_mg * mg:
        cand.reason = f"F_n < {settings.fn_min_over_mg} m g"
    elif feas["mu_required_max"] > settings.friction_max:
        cand.reason = f"mu needed > {settings.friction_max}"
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


def grid_size(settings: DesignSettings | None = None) -> int:
    """Grid candidates the search of ``settings`` evaluates."""
    return len(_grid_points(settings or DesignSettings()))


def design_orbit(
    params: RobotParams,
    settings: DesignSettings | None = None,
    *,
    progress: Progress | None = None,
    refine: bool = True,
) -> tuple[Candidate | None, list[Candidate]]:
    """Search the families for the feasible orbit with the lowest max phi'; ``progress`` is
    called with 1 per grid candidate evaluated (:func:`grid_size` of them).

    Returns
    -------
    best : Candidate or None
        The refined optimum, re-evaluated on a fine grid; None when a robust search finds no
        candidate feasible on every corner (a search without a box raises instead).
    table : list of Candidate
        Every grid candidate, best first (feasible before infeasible).
    """
    settings = settings or DesignSettings()
    geometry = RimGeometry.from_params(params)
    table = []
    for fam, a, b in _grid_points(settings):
        table.append(evaluate_candidate(params, geometry, fam, a, b, settings))
        if progress is not None:
            progress(1)
    # Feasible first (slowest first); then, for a robust search, those failing fewest corners.
    table.sort(key=lambda c: (not c.feasible, c.corners_failing or 99 * (not c.feasible),
                              c.phidot_max))  # fmt: skip
    feasible = [c for c in table if c.feasible]
    if not feasible:
        if settings.robust_box:
            return None, table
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
