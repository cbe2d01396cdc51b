"""Physical parameters of the Butterfly Robot (the report's Table 2.1).

One immutable, validated object holds everything the models need::

    >>> from butterfly_mj.model.params import RobotParams
    >>> p = RobotParams()                      # the report's values
    >>> round(p.effective_radius * 1e3, 3)     # sqrt(R_b^2 - (d/2)^2), in mm
    10.847
    >>> p2 = p.replace(m=0.004)                # a validated copy

The effective rolling radius is *derived* as ``sqrt(R_b**2 - (d/2)**2)`` (the report prints it
without the minus sign, erratum 1). It may be overridden on purpose, e.g. to reproduce the report's
numbers, which were computed with the typo ``R = R_b * d / 2``::

    >>> p.replace(effective_radius=p.R_b * p.d / 2).effective_radius_is_overridden
    True

Bad values raise :class:`ParameterError`, whose message names the field and the rule it broke.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from butterfly_mj.errors import UserInputError
from butterfly_mj.model import rim

__all__ = ["ParameterError", "RobotParams", "load_params", "parse_param_overrides"]


class ParameterError(UserInputError):
    """A parameter value that breaks a rule; the message names the field and the rule."""


#: Names a user may set; ``effective_radius`` maps to the explicit override.
SETTABLE_NAMES = (
    "m",
    "J_b",
    "J_p",
    "R_b",
    "d",
    "g",
    "rim_delta0",
    "rim_delta2",
    "effective_radius",
)


@dataclasses.dataclass(frozen=True)
class RobotParams:
    """Parameters of the robot, SI units.

    Attributes
    ----------
    m : float
        Ball mass [kg].
    J_b : float
        Ball moment of inertia about its centre [kg m^2]. The report's 5.48e-7 equals
        (2/3) m R_b^2: a hollow shell.
    J_p : float
        Plates' moment of inertia about the hinge [kg m^2].
    R_b : float
        Ball radius [m].
    d : float
        Gap between the two plates [m]; the ball touches each plate's inner edge.
    g : float
        Gravitational acceleration [m s^-2].
    rim_delta0, rim_delta2 : float
        Rim coefficients: delta(vartheta) = rim_delta0 - rim_delta2 cos(2 vartheta) [m].
    effective_radius_override : float or None
        Explicit rolling radius [m]; ``None`` derives it from R_b and d.
    """

    m: float = 3.0e-3
    J_b: float = 5.48e-7
    J_p: float = 1.581e-3
    R_b: float = 16.55e-3
    d: float = 25e-3
    g: float = 9.81
    rim_delta0: float = 0.1095
    rim_delta2: float = 0.0405
    effective_radius_override: float | None = None

    def __post_init__(self) -> None:
        for name in ("m", "J_b", "J_p", "R_b", "d", "g", "rim_delta0", "rim_delta2"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f"{name}: must be a real number, got {value!r}")
            if not math.isfinite(value):
                raise ParameterError(f"{name}: must be finite, got {value!r}")
            object.__setattr__(self, name, float(value))
        for name in ("m", "J_b", "J_p", "R_b", "d", "g", "rim_delta0"):
            if getattr(self, name) <= 0:
                raise ParameterError(f"{name}: must be positive, got {getattr(self, name)!r}")
        if self.d >= 2 * self.R_b:
            raise ParameterError(
                f"d: the plate gap must be smaller than the ball diameter 2 R_b = {2 * self.R_b!r}"
                f" (else the ball falls through), got d = {self.d!r}"
            )
        override = self.effective_radius_override
        if override is not None:
            if isinstance(override, bool) or not isinstance(override, (int, float)):
                raise ParameterError(f"effective_radius: must be a real number, got {override!r}")
            if not (math.isfinite(override) and override > 0):
                raise ParameterError(
                    f"effective_radius: must be positive and finite, got {override!r}"
                )
            object.__setattr__(self, "effective_radius_override", float(override))
        self._check_rim()

    def _check_rim(self) -> None:
        if abs(self.rim_delta2) >= self.rim_delta0:
            raise ParameterError(
                "rim_delta2: |rim_delta2| must be smaller than rim_delta0 so that the rim radius"
                f" delta(vartheta) stays positive (a star-shaped rim), got rim_delta0 ="
                f" {self.rim_delta0!r}, rim_delta2 = {self.rim_delta2!r}"
            )
        vartheta = np.linspace(0.0, 2 * np.pi, 4001)
        curvature = rim.curvature(vartheta, self.rim_delta0, self.rim_delta2)
        R = self.effective_radius
        # The ball centre runs on the offset curve r + R n_out; it has a cusp (self-intersects)
        # where a concave part of the rim is curved more tightly than 1/R.
        if np.min(1.0 + R * curvature) <= 0.0:
            worst = float(vartheta[np.argmin(curvature)])
            raise ParameterError(
                "effective_radius: the ball-centre curve (rim offset by the rolling radius"
                f" {R!r} m) self-intersects: the rim's concave radius of curvature"
                f" {-1.0 / np.min(curvature):.6g} m at vartheta = {worst:.4f} rad is smaller than"
                " the rolling radius"
            )
        centre = rim.offset_point(vartheta, self.rim_delta0, self.rim_delta2, R)
        tangent = rim.offset_tangent(vartheta, self.rim_delta0, self.rim_delta2, R)
        # phi = atan2(rho_x, rho_y) must be monotone in vartheta: the ball-centre curve must be
        # star-shaped about the hinge, i.e. rho x rho' keeps one sign.
        cross = tangent[..., 0] * centre[..., 1] - tangent[..., 1] * centre[..., 0]
        if np.min(cross) <= 0.0:
            raise ParameterError(
                "rim_delta2: the ball-centre curve is not star-shaped about the hinge, so the"
                " ball angle phi would not be monotone along the rim"
            )

    @property
    def effective_radius(self) -> float:
        """Rolling radius R [m]: the override if set, else sqrt(R_b^2 - (d/2)^2)."""
        if self.effective_radius_override is not None:
            return self.effective_radius_override
        return math.sqrt(self.R_b**2 - (self.d / 2) ** 2)

    @property
    def effective_radius_is_overridden(self) -> bool:
        """True when the rolling radius was set explicitly instead of derived."""
        return self.effective_radius_override is not None

    def replace(self, **changes: float | None) -> RobotParams:
        """Return a validated copy with some fields changed.

        ``effective_radius=v`` sets the override (``None`` removes it). Unknown names raise
        :class:`ParameterError`.
        """
        fields = {f.name for f in dataclasses.fields(self)}
        kwargs: dict[str, float | None] = {}
        for name, value in changes.items():
            if name == "effective_radius":
                kwargs["effective_radius_override"] = value
            elif name in fields:
                kwargs[name] = value
            else:
                raise ParameterError(
                    f"{name}: unknown parameter; known names are {', '.join(SETTABLE_NAMES)}"
                )
        return dataclasses.replace(self, **kwargs)

    def to_dict(self) -> dict[str, float | bool]:
        """Plain dictionary for JSON summaries (includes the derived radius)."""
        out: dict[str, float | bool] = {
            name: getattr(self, name)
            for name in ("m", "J_b", "J_p", "R_b", "d", "g", "rim_delta0", "rim_delta2")
        }
        out["effective_radius"] = self.effective_radius
        out["effective_radius_overridden"] = self.effective_radius_is_overridden
        return out


def parse_param_overrides(items: Iterable[str]) -> dict[str, float]:
    """Parse ``name=value`` strings (the CLI's repeatable ``--param``).

    Raises
    ------
    ParameterError
        On a malformed item, an unknown name or a value that is not a number.
    """
    out: dict[str, float] = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ParameterError(f"--param {item!r}: expected name=value")
        if name not in SETTABLE_NAMES:
            raise ParameterError(
                f"{name}: unknown parameter; known names are {', '.join(SETTABLE_NAMES)}"
            )
        try:
            out[name] = float(text)
        except ValueError:
            raise ParameterError(f"{name}: value {text!r} is not a number") from None
    return out


def load_params(
    path: str | Path | None = None, overrides: Mapping[str, float] | None = None
) -> RobotParams:
    """Build parameters from an optional TOML file and per-field overrides.

    The TOML file holds ``name = value`` pairs at top level or in a ``[params]`` table, with the
    names of :data:`SETTABLE_NAMES`. Overrides are applied after the file.
    """
    params = RobotParams()
    if path is not None:
        path = Path(path)
        try:
            with path.open("rb") as fh:
                data = tomllib.load(fh)
        except FileNotFoundError:
            raise ParameterError(f"--params {path}: file not found") from None
        except tomllib.TOMLDecodeError as exc:
            raise ParameterError(f"--params {path}: not valid TOML ({exc})") from None
        table = data.get("params", data)
        if not isinstance(table, dict):
            raise ParameterError(f"--params {path}: [params] must be a table")
        for name, value in table.items():
            if name not in SETTABLE_NAMES:
                raise ParameterError(
                    f"{name} (in {path}): unknown parameter; known names are"
                    f" {', '.join(SETTABLE_NAMES)}"
                )
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f"{name} (in {path}): must be a number, got {value!r}")
        params = params.replace(**table)
    if overrides:
        params = params.replace(**dict(overrides))
    return params
