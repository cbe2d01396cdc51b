"""What ``butterfly-mj plan`` and ``design`` report: summaries and figures of planning."""

from __future__ import annotations

import dataclasses

from butterfly_mj.io import Report
from butterfly_mj.model.params import RobotParams
from butterfly_mj.planning.design import DesignSettings, design_orbit, format_table
from butterfly_mj.planning.feasibility import orbit_summary
from butterfly_mj.planning.presets import OrbitSpec

__all__ = ["plan_report", "design_report"]


def plan_report(params: RobotParams, spec: OrbitSpec) -> Report:
    """The planned orbit of ``spec`` on ``params``: its numbers and Figures 3.2, 3.3."""
    from butterfly_mj.planning import plots  # pyplot is imported only when a figure is drawn

    orbit = spec.plan(params)
    summary = {"vhc": spec.describe(), "params": params.to_dict(), **orbit_summary(orbit)}
    return Report(f"plan --vhc {spec.vhc}", summary, plots.plan_figures(orbit, spec.describe()))


def design_report(
    params: RobotParams,
    settings: DesignSettings,
    *,
    top: int = 10,
    progress: bool = True,
    refine: bool = True,
) -> Report:
    """The orbit design search: the best candidate and the ``top`` grid candidates."""
    best, table = design_orbit(params, settings, progress=progress, refine=refine)
    print(format_table([best] + table[:top], params.m * params.g))
    summary = {
        "best": best.row(),
        "settings": dataclasses.asdict(settings),
        "params": params.to_dict(),
        "candidates": [c.row() for c in table[:top]],
        "n_candidates": len(table),
        "n_feasible": sum(c.feasible for c in table),
    }
    return Report("design", summary)
