"""What ``butterfly-mj stabilize`` reports: the gains' numbers and Figure 4.3."""

from __future__ import annotations

from butterfly_mj.errors import UserInputError
from butterfly_mj.io import Report
from butterfly_mj.planning.orbit import PeriodicOrbit
from controllers.synthesis import Stabilization

__all__ = ["stabilize_report"]


def stabilize_report(orbit: PeriodicOrbit, result: Stabilization, vhc: dict) -> Report:
    """The summary of a stabilisation and its gains figure (with ``--controller smc`` or
    ``smc-twisting`` the summary adds the sliding surface's Floquet evidence).

    Raises
    ------
    UserInputError
        For ``--controller none``: there is no controller to report.
    """
    if result.extra.get("controller") == "none":
        raise UserInputError(
            "--controller none: stabilize designs a controller; the passive robot runs with"
            " episode, simulate, roa or view --controller none"
        )

    def gains():
        from controllers.plots import plot_gains

        title = f"{result.solver} gains, orbit {vhc.get('name', vhc['family'])}"
        return plot_gains(orbit.phi_of_time(result.t), result.K, result.X, title)

    summary = {"vhc": vhc, **result.summary(), "period_s": orbit.period}
    return Report(
        f"stabilize --solver {result.solver}", summary, {f"gains_{result.solver}.png": gains}
    )
