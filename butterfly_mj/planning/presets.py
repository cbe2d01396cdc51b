"""Named orbits: a VHC of a family and the initial condition of its periodic motion.

:data:`PRESETS`: ``report`` (a = 0.585, b = 0.105, phi0 = 0, phidot0 = 1.9; infeasible with the
physical rolling radius), ``surov2015`` (a = -0.03, phidot0 = 0.975), ``designed`` (the result
of ``butterfly-mj design``, see :mod:`butterfly_mj.planning.design`), ``designed-robust`` (of
``design --robust`` over a measurement-error box) and ``ntnu`` (the VHC the NTNU lab robot runs,
for ``--robot ntnu``).

>>> from butterfly_mj.model.params import RobotParams
>>> orbit = orbit_from_preset(RobotParams(), "surov2015")
>>> round(orbit.period, 3)
4.284
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from butterfly_mj import cache
from butterfly_mj.errors import UserInputError
from butterfly_mj.fields import check, setting
from butterfly_mj.model.geometry import RimGeometry
from butterfly_mj.model.params import RobotParams
from butterfly_mj.planning.orbit import PeriodicOrbit, plan_orbit
from butterfly_mj.planning.reduced import ReducedDynamics
from butterfly_mj.planning.vhc import NTNU_COEFFICIENTS, VHC, ArctanFamily, ReportFamily, Surov2015

__all__ = [
    "Preset", "PRESETS", "FAMILIES", "OrbitSpec", "make_vhc", "orbit_from_preset",
    "EPISODE_Q_DIAG",
]  # fmt: skip

#: The diagonal LQR state weight (y, y', z) of the MuJoCo episodes: every MuJoCo command's
#: ``--Q`` default, a campaign's ``[base] Q`` default and ``controllers.EPISODE_Q``.
EPISODE_Q_DIAG = (1.0, 1.0, 10.0)

#: VHC families a preset or a design candidate can name.
FAMILIES = ("report", "surov2015")


@dataclasses.dataclass(frozen=True)
class Preset:
    """A named VHC with the initial condition of its orbit."""

    name: str
    family: str  # "report", "surov2015" or "arctan" (a: its gain c1)
    a: float
    b: float
    phi0: float
    phidot0: float
    note: str


PRESETS: dict[str, Preset] = {
    "report": Preset(
        "report",
        "report",
        0.585,
        0.105,
        0.0,
        1.9,
        "the report's eq. 3.13-3.14; violates condition 3.7 with the physical rolling radius",
    ),
    "surov2015": Preset(
        "surov2015", "surov2015", -0.03, 0.0, 0.0, 0.975, "Surov et al., ICRA 2015 (eq. 3.10)"
    ),
    # Found by `butterfly-mj design` with its defaults (margin 0.25, floor 0.5 rad/s,
    # F_n >= 0.5 m g, |F_s|/F_n <= 0.3); the report's own family cannot beat surov2015 there.
    "designed": Preset(
        "designed",
        "surov2015",
        -0.0082178,
        0.0,
        0.0,
        0.50002,
        "butterfly-mj design: the slowest rotation meeting the default margins",
    ),
    # `butterfly-mj design --robust --box m=0.02,R_b=0.005,rim_delta2=0.02`: the slowest orbit
    # that meets the default bounds planned on every corner of a measurement-error box (scale
    # 2 %, caliper 0.08 mm on the ball, 2 % on the waist depth). No orbit of either family meets
    # them over the default +-10 % box (design.py's module docstring).
    "designed-robust": Preset(
        "designed-robust",
        "surov2015",
        -0.0076947,
        0.0,
        0.0,
        0.50002,
        "butterfly-mj design --robust over m +-2 %, R_b +-0.5 %, rim_delta2 +-2 %",
    ),
    # The NTNU lab robot's VHC, theta = phi + c1 atan(sum c_k+1 sin 2k phi); its speed is the one
    # whose separatrix margin is design's default 0.25 on `--robot ntnu` (T 4.50 s, phi' 0.77 to
    # 2.59 rad/s, F_n >= 0.81 m g, |F_s|/F_n <= 0.27).
    "ntnu": Preset(
        "ntnu",
        "arctan",
        NTNU_COEFFICIENTS[0],
        0.0,
        0.0,
        2.10896,
        "the NTNU lab robot's VHC (plan it with --robot ntnu)",
    ),
}


def make_vhc(family: str, a: float, b: float, geometry: RimGeometry) -> VHC:
    """Build a VHC of a named family (:data:`FAMILIES`, or ``arctan``: the NTNU robot's
    coefficients with the gain c1 = ``a``)."""
    if family == "report":
        return ReportFamily(a, b)
    if family == "surov2015":
        return Surov2015(a, geometry)
    if family == "arctan":
        return ArctanFamily((a, *NTNU_COEFFICIENTS[1:]))
    raise UserInputError(f"family: expected one of {', '.join(FAMILIES)}, got {family!r}")


@dataclasses.dataclass(frozen=True)
class OrbitSpec:
    """Which orbit to plan: a preset (or ``"family"``, the report's family) and overrides.

    Attributes
    ----------
    vhc : str
        A name of :data:`PRESETS`, or ``"family"`` (theta = phi + a sin 2phi + b sin 4phi, which
        needs ``a`` and ``phidot0``).
    a, b : float or None
        Family parameters overriding the preset's (``b`` belongs to the report family only).
    phi0, phidot0 : float or None
        Initial condition overriding the preset's [rad, rad/s].
    """

    vhc: str = setting(
        "designed",
        "orbit preset; 'family' is theta = phi + a sin2phi + b sin4phi with --a, --b, --phidot0",
        choices=(*PRESETS, "family"),
    )
    a: float | None = setting(
        None, "family parameter a (overrides the preset's)", lo=-10, hi=10, optional=True
    )
    b: float | None = setting(
        None, "family parameter b (report family only)", lo=-10, hi=10, optional=True
    )
    phi0: float | None = setting(None, "initial ball angle [rad]", lo=-100, hi=100, optional=True)
    phidot0: float | None = setting(
        None, "initial ball speed [rad/s]", lo=0, hi=100, open_lo=True, optional=True
    )

    def __post_init__(self) -> None:
        check(self)

    def resolve(self) -> tuple[str, float, float, float, float]:
        """(family, a, b, phi0, phidot0), validated; errors name the CLI flags."""
        if self.vhc == "family":
            if self.a is None or self.phidot0 is None:
                raise UserInputError("--vhc family: needs --a A (and --b B) and --phidot0 V")
            preset = Preset("family", "report", self.a, self.b or 0.0, 0.0, self.phidot0, "")
        elif self.vhc in PRESETS:
            preset = PRESETS[self.vhc]
        else:
            raise UserInputError(
                f"--vhc: unknown orbit {self.vhc!r} (known: {', '.join([*PRESETS, 'family'])})"
            )
        if self.b is not None and preset.family != "report":
            raise UserInputError(
                f"--b: the {preset.family} family has no parameter b (only --a); --b belongs to"
                " the report family"
            )
        values = (
            preset.a if self.a is None else self.a,
            preset.b if self.b is None else self.b,
            preset.phi0 if self.phi0 is None else self.phi0,
            preset.phidot0 if self.phidot0 is None else self.phidot0,
        )
        for flag, value in zip(("--a", "--b", "--phi0", "--phidot0"), values, strict=True):
            if not math.isfinite(value):
                raise UserInputError(f"{flag}: must be finite, got {value}")
        return (preset.family, *values)

    def reduced(self, params: RobotParams) -> tuple[ReducedDynamics, float, float]:
        """The reduced dynamics of the VHC on ``params`` and the initial condition."""
        family, a, b, phi0, phidot0 = self.resolve()
        geometry = RimGeometry.from_params(params)
        return ReducedDynamics(params, make_vhc(family, a, b, geometry), geometry), phi0, phidot0

    def describe(self) -> dict[str, Any]:
        family, a, b, phi0, phidot0 = self.resolve()
        out: dict[str, Any] = {"name": self.vhc, "family": family, "a": a}
        if family == "report":
            out["b"] = b
        return {**out, "phi0": phi0, "phidot0": phidot0}

    def plan(self, params: RobotParams) -> PeriodicOrbit:
        """The periodic orbit on ``params`` (from the set-up cache when it was planned before)."""
        self.resolve()  # validate before any work

        def compute() -> PeriodicOrbit:
            reduced, phi0, phidot0 = self.reduced(params)
            return plan_orbit(reduced, phi0, phidot0)

        inputs = {"params": params.to_dict(), "orbit": self.describe()}
        try:
            return cache.cached("orbit", inputs, compute)
        except UserInputError as exc:
            hint = self._robot_hint(params)
            if not hint:
                raise
            raise type(exc)(f"{exc}{hint}") from None  # the same kind: callers catch it by it

    def _robot_hint(self, params: RobotParams) -> str:
        """A pointer to the robot's own orbit, when ``params`` is a preset robot planned with
        another robot's orbit (the NTNU robot cannot run the report robot's designed orbit)."""
        from butterfly_mj.model.robots import ROBOT_ORBITS, robot_params

        for name, (own, _) in ROBOT_ORBITS.items():
            if robot_params(name) == params and self.vhc != own:
                return f" (the {name} robot's own orbit is --vhc {own})"
        # Else name what was changed: the parameters off the nearest preset robot.
        changed = min(
            ([(k, v, getattr(robot_params(n), k)) for k, v in vars(params).items()
              if k != "rim" and v != getattr(robot_params(n), k)] for n in ROBOT_ORBITS),
            key=len,
        )  # fmt: skip
        if changed and len(changed) <= 3:
            told = ", ".join(f"{k} = {v} (preset {p})" for k, v, p in changed)
            return f" (parameters off the preset robot: {told})"
        return ""


def orbit_from_preset(params: RobotParams, name: str) -> PeriodicOrbit:
    """Plan the orbit of a named preset (:data:`PRESETS`) on the robot ``params``."""
    return OrbitSpec(name).plan(params)
