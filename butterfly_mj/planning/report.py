"""What ``butterfly-mj plan`` and ``design`` report: summaries and figures of planning."""

from __future__ import annotations

import dataclasses
import sys

from butterfly_mj.io import Progress, Report
from butterfly_mj.model.params import RobotParams
from butterfly_mj.planning.design import DesignSettings, design_orbit, format_table
from butterfly_mj.planning.feasibility import FeasibilityBounds, orbit_summary
from butterfly_mj.planning.presets import OrbitSpec
from butterfly_mj.planning.reduced import FeasibilityError

__all__ = ["plan_report", "design_report"]


def plan_report(
    params: RobotParams,
    spec: OrbitSpec,
    bounds: FeasibilityBounds | None = None,
    *,
    allow_infeasible: bool = False,
) -> Report:
    """The planned orbit of ``spec`` on ``params``: its numbers and Figures 3.2, 3.3. An orbit
    that breaks ``bounds`` raises :class:`FeasibilityError` naming why, unless
    ``allow_infeasible`` (then the summary says ``feasible: false`` with the reasons)."""
    from butterfly_mj.planning import plots  # pyplot is imported only when a figure is drawn

    orbit = spec.plan(params)
    summary = {"vhc": spec.describe(), "params": params.to_dict(), **orbit_summary(orbit, bounds)}
    if not summary["feasible"] and not allow_infeasible:
        raise FeasibilityError(
            f"the orbit of --vhc {spec.vhc} is not feasible: "
            + "; ".join(summary["infeasible_reasons"])
            + " (--allow-infeasible plans it anyway)"
        )
    return Report(f"plan --vhc {spec.vhc}", summary, plots.plan_figures(orbit, spec.describe()))


def design_report(
    params: RobotParams,
    settings: DesignSettings,
    *,
    top: int = 10,
    progress: Progress | None = None,
    refine: bool = True,
) -> Report:
    """The orbit design search: the best candidate and the ``top`` grid candidates."""
    best, table = design_orbit(params, settings, progress=progress, refine=refine)
    print(format_table(([best] if best else []) + table[:top], params.m * params.g))
    if best is None:
        box = ", ".join(f"{name} +-{100 * rel:g}%" for name, rel in settings.robust_box)
        print(f"design --robust: no candidate is feasible on every corner of the box {box};"
              f" closest: {table[0].family} a = {table[0].a:.4g}: {table[0].reason}",
              file=sys.stderr)  # fmt: skip
    summary = {
        "best": best.row() if best else None,
        "robust_feasible": best is not None if settings.robust_box else None,
        "settings": dataclasses.asdict(settings),
        "params": params.to_dict(),
        "candidates": [c.row() for c in table[:top]],
        "n_candidates": len(table),
        "n_feasible": sum(c.feasible for c in table),
    }
    return Report("design", summary, exit_code=0 if best else 1)
