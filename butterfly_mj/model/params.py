"""Physical parameters of the Butterfly Robot (the report's Table 2.1, or another robot's).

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

The rim is a :class:`~butterfly_mj.model.rim.RimSeries`; the report's two coefficients keep their
names (``rim_delta0``, ``rim_delta2``: delta = rim_delta0 - rim_delta2 cos 2v) and any term can be
set as ``rim_cosK`` / ``rim_sinK``::

    >>> p.replace(rim_cos4=-0.0015).rim.cos
    (0.0, -0.0405, 0.0, -0.0015)

Bad values raise :class:`ParameterError`, whose message names the field and the rule it broke.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from butterfly_mj.errors import UserInputError
from butterfly_mj.model.rim import RimSeries

__all__ = [
    "ParameterError",
    "RobotParams",
    "SETTABLE_NAMES",
    "DISSIPATION",
    "load_params",
    "parse_param_overrides",
    "is_settable",
    "known_names",
]


class ParameterError(UserInputError):
    """A parameter value that breaks a rule; the message names the field and the rule."""


_SCALARS = ("m", "J_b", "J_p", "R_b", "d", "g")
#: The dissipation coefficients: zero (a conservative robot, the report's) or positive.
DISSIPATION = ("ball_damping", "rolling_resistance")
#: Names a user may set (plus rim_cosK, rim_sinK for any K >= 1); ``effective_radius`` maps to
#: the explicit override.
SETTABLE_NAMES = (
    *_SCALARS, *DISSIPATION, "rim_delta0", "rim_delta2", "rim_c0", "effective_radius"
)  # fmt: skip
_RIM_TERM = re.compile(r"^rim_(cos|sin)([1-9][0-9]?)$")


def is_settable(name: str) -> bool:
    """True for the names :meth:`RobotParams.replace` accepts."""
    return name in SETTABLE_NAMES or _RIM_TERM.match(name) is not None


def known_names() -> str:
    """The settable names, for messages and help texts."""
    terms = "rim_cosK and rim_sinK for K = 1, 2, 3, ... (e.g. rim_cos2)"
    return ", ".join(SETTABLE_NAMES) + " and " + terms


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
    rim : RimSeries
        The rim delta(v) [m]; default the report's delta0 - delta2 cos 2v.
    effective_radius_override : float or None
        Explicit rolling radius [m]; ``None`` derives it from R_b and d.
    ball_damping : float
        Viscous damping of the ball's spin [N m s/rad]: a torque -ball_damping * omega_b on
        the ball (air drag and the like); 0 by default.
    rolling_resistance : float
        Rolling-resistance length [m]: a torque of rolling_resistance * F_n (the in-plane
        normal force) on the ball that opposes its rolling relative to the plates; 0 by
        default.
    """

    m: float = 3.0e-3
    J_b: float = 5.48e-7
    J_p: float = 1.581e-3
    R_b: float = 16.55e-3
    d: float = 25e-3
    g: float = 9.81
    rim: RimSeries = RimSeries.report(0.1095, 0.0405)
    effective_radius_override: float | None = None
    ball_damping: float = 0.0
    rolling_resistance: float = 0.0

    def __post_init__(self) -> None:
        for name in _SCALARS:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f"{name}: must be a real number, got {value!r}")
            if not math.isfinite(value):
                raise ParameterError(f"{name}: must be finite, got {value!r}")
            if value <= 0:
                raise ParameterError(f"{name}: must be positive, got {value!r}")
            object.__setattr__(self, name, float(value))
        for name in DISSIPATION:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f"{name}: must be a real number, got {value!r}")
            if not (math.isfinite(value) and value >= 0):
                raise ParameterError(f"{name}: must be zero or positive and finite, got {value!r}")
            object.__setattr__(self, name, float(value))
        if not isinstance(self.rim, RimSeries):
            raise ParameterError(f"rim: must be a RimSeries, got {type(self.rim).__name__}")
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
        v = np.linspace(0.0, 2 * np.pi, 4001)
        delta = self.rim.delta(v)[0]
        if np.min(delta) <= 0.0:
            raise ParameterError(
                "rim: the rim radius delta(v) must stay positive (a rim around the hinge), but"
                f" delta = {np.min(delta):.6g} m at v = {v[np.argmin(delta)]:.4f} rad"
            )
        curvature = self.rim.curvature(v)
        R = self.effective_radius
        # The ball centre runs on the offset curve r + R n_out; it has a cusp (self-intersects)
        # where a concave part of the rim is curved more tightly than 1/R.
        if np.min(1.0 + R * curvature) <= 0.0:
            worst = float(v[np.argmin(curvature)])
            named = "effective_radius" if self.effective_radius_override else "rim (or R_b, d)"
            raise ParameterError(
                f"{named}: the ball-centre curve (rim offset by the rolling radius"
                f" {R!r} m) self-intersects: the rim's concave radius of curvature"
                f" {-1.0 / np.min(curvature):.6g} m at v = {worst:.4f} rad is smaller than"
                " the rolling radius"
            )
        centre = self.rim.offset_point(v, R)
        tangent = self.rim.offset_tangent(v, R)
        # phi = atan2(rho_x, rho_y) must be monotone in v: the ball-centre curve must be
        # star-shaped about the hinge, i.e. rho x rho' keeps one sign.
        cross = tangent[..., 0] * centre[..., 1] - tangent[..., 1] * centre[..., 0]
        if np.min(cross) <= 0.0:
            raise ParameterError(
                "rim: the ball-centre curve is not star-shaped about the hinge near"
                f" v = {v[np.argmin(cross)]:.4f} rad, so the ball angle phi would not be"
                " monotone along the rim"
            )
        clearance = np.hypot(centre[..., 0], centre[..., 1]) - self.R_b
        if np.min(clearance) <= 0.0:
            raise ParameterError(
                "rim: the ball would cover the hinge: its centre comes within"
                f" {np.min(clearance) + self.R_b:.6g} m of the axis (less than R_b) at"
                f" v = {v[np.argmin(clearance)]:.4f} rad"
            )

    # ------------------------------------------------------------------ derived quantities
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

    @property
    def rim_delta0(self) -> float:
        """Mean rim radius c0 [m] (the report's delta0)."""
        return self.rim.c0

    @property
    def rim_delta2(self) -> float:
        """Minus the cos 2v coefficient [m] (the report's delta2)."""
        return -self.rim.cos[1] if len(self.rim.cos) > 1 else 0.0

    @property
    def dissipative(self) -> bool:
        """True when any dissipation coefficient is nonzero."""
        return self.ball_damping > 0 or self.rolling_resistance > 0

    def conservative(self) -> RobotParams:
        """These parameters without dissipation (what the motion planning assumes)."""
        return dataclasses.replace(self, ball_damping=0.0, rolling_resistance=0.0)

    # ------------------------------------------------------------------ copies
    def replace(self, **changes: Any) -> RobotParams:
        """Return a validated copy with some fields changed.

        ``effective_radius=v`` sets the override (``None`` removes it); ``rim_delta0``,
        ``rim_delta2``, ``rim_c0``, ``rim_cosK``, ``rim_sinK`` change one rim coefficient and
        ``rim=RimSeries(...)`` the whole rim. Unknown names raise :class:`ParameterError`.
        """
        fields = {f.name for f in dataclasses.fields(self)}
        kwargs: dict[str, Any] = {}
        c0, cos, sin = self.rim.c0, list(self.rim.cos), list(self.rim.sin)
        rim_changed = False
        for name, value in changes.items():
            match = _RIM_TERM.match(name)
            if name == "effective_radius":
                kwargs["effective_radius_override"] = value
            elif name in ("rim_delta0", "rim_c0"):
                c0, rim_changed = value, True
            elif name == "rim_delta2" or match:
                kind, k = ("cos", 2) if match is None else (match[1], int(match[2]))
                target = cos if kind == "cos" else sin
                target.extend([0.0] * (k - len(target)))
                target[k - 1] = -value if name == "rim_delta2" else value
                rim_changed = True
            elif name in fields:
                kwargs[name] = value
            else:
                raise ParameterError(f"{name}: unknown parameter; known names are {known_names()}")
        if rim_changed:
            if "rim" in kwargs:
                raise ParameterError("rim: give either rim or single rim coefficients, not both")
            try:
                kwargs["rim"] = RimSeries(c0, tuple(cos), tuple(sin))
            except UserInputError as exc:
                raise ParameterError(str(exc)) from None
        return dataclasses.replace(self, **kwargs)

    def value_of(self, name: str) -> float:
        """The value of a settable name (:data:`SETTABLE_NAMES`, ``rim_cosK``, ``rim_sinK``)."""
        match = _RIM_TERM.match(name)
        if match:
            terms = self.rim.cos if match[1] == "cos" else self.rim.sin
            k = int(match[2])
            return float(terms[k - 1]) if k <= len(terms) else 0.0
        if name == "rim_c0":
            return self.rim.c0
        if name == "effective_radius":
            return self.effective_radius
        if name in _SCALARS or name in DISSIPATION or name in ("rim_delta0", "rim_delta2"):
            return float(getattr(self, name))
        raise ParameterError(f"{name}: unknown parameter; known names are {known_names()}")

    def to_toml(self, comment: str = "") -> str:
        """The parameters as a TOML file that :func:`load_params` reads back (``comment`` on
        top). Written here: the standard library reads TOML but does not write it, and floats
        in two tables need no more."""
        lines = [f"# {line}" for line in comment.splitlines()] + ["[params]"]
        lines += [f"{name} = {getattr(self, name)!r}" for name in _SCALARS]
        if self.effective_radius_is_overridden:
            lines.append(f"effective_radius = {self.effective_radius!r}")
        lines += [f"{n} = {getattr(self, n)!r}" for n in DISSIPATION if getattr(self, n)]
        rim = self.rim.to_dict()
        lines += ["", "[params.rim]", f"c0 = {rim['c0']!r}", f"cos = {rim['cos']!r}"]
        lines.append(f"sin = {rim['sin']!r}")
        return "\n".join(lines) + "\n"

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary for JSON summaries (includes the derived radius)."""
        out: dict[str, Any] = {name: getattr(self, name) for name in _SCALARS}
        out["rim_delta0"] = self.rim_delta0
        out["rim_delta2"] = self.rim_delta2
        out["rim"] = self.rim.to_dict()
        out["effective_radius"] = self.effective_radius
        out["effective_radius_overridden"] = self.effective_radius_is_overridden
        out.update({name: getattr(self, name) for name in DISSIPATION})
        return out


def _number(name: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ParameterError(f"{name}: value {text!r} is not a number") from None
    if not math.isfinite(value):
        raise ParameterError(f"{name}: must be finite, got {text!r}")
    return value


def parse_param_overrides(items: Iterable[str]) -> dict[str, float]:
    """Parse ``name=value`` strings (the CLI's repeatable ``--param``).

    Raises
    ------
    ParameterError
        On a malformed item, an unknown name or a value that is not a finite number.
    """
    out: dict[str, float] = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ParameterError(f"--param {item!r}: expected name=value")
        if not is_settable(name):
            raise ParameterError(f"{name}: unknown parameter; known names are {known_names()}")
        out[name] = _number(name, text)
    return out


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ParameterError(f"--params {path}: file not found") from None
    except IsADirectoryError:
        raise ParameterError(f"--params {path}: is a directory, expected a TOML file") from None
    except PermissionError:
        raise ParameterError(f"--params {path}: not readable (permission denied)") from None
    except UnicodeDecodeError:
        raise ParameterError(f"--params {path}: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"--params {path}: not valid TOML ({exc})") from None


def params_from_table(table: Mapping[str, Any], source: str, base: RobotParams) -> RobotParams:
    """Apply a parsed ``[params]`` table (names of :data:`SETTABLE_NAMES`, and an optional
    ``rim = {c0 = .., cos = [..], sin = [..]}`` table) to ``base``."""
    changes: dict[str, Any] = {}
    for name, value in table.items():
        if name == "rim":
            if not isinstance(value, Mapping) or not set(value) <= {"c0", "cos", "sin"}:
                raise ParameterError(f"rim (in {source}): expected a table with c0, cos, sin")
            try:
                changes["rim"] = RimSeries(
                    value.get("c0", base.rim.c0), value.get("cos", ()), value.get("sin", ())
                )
            except UserInputError as exc:
                raise ParameterError(f"{exc} (in {source})") from None
            continue
        if not is_settable(name):
            raise ParameterError(
                f"{name} (in {source}): unknown parameter; known names are {known_names()}"
            )
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f"{name} (in {source}): must be a number, got {value!r}")
        changes[name] = value
    return base.replace(**changes)


def load_params(
    path: str | Path | None = None,
    overrides: Mapping[str, float] | None = None,
    *,
    base: RobotParams | None = None,
) -> RobotParams:
    """Build parameters from ``base`` (default Table 2.1), an optional TOML file and overrides.

    The TOML file holds ``name = value`` pairs at top level or in a ``[params]`` table, with the
    names of :data:`SETTABLE_NAMES` (and ``rim_cosK``/``rim_sinK``, or a ``rim`` table).
    Overrides are applied after the file.
    """
    params = base or RobotParams()
    if path is not None:
        path = Path(path)
        data = _read_toml(path)
        table = data.get("params", data)
        if not isinstance(table, dict):
            raise ParameterError(f"--params {path}: [params] must be a table")
        params = params_from_table(table, str(path), params)
    if overrides:
        params = params.replace(**dict(overrides))
    return params


def params_from_options(
    robot: RobotParams, path: str | Path | None, items: Iterable[str]
) -> RobotParams:
    """The command line's parameters: the ``robot`` preset, then the TOML file ``path``
    (``--params``), then each ``name=value`` of ``items`` (``--param``); every error names its
    flag."""

    def flagged(exc: UserInputError) -> ParameterError:
        text = str(exc)
        return ParameterError(text if text.startswith("--param") else f"--param {text}")

    try:
        overrides = parse_param_overrides(items)
    except UserInputError as exc:
        raise flagged(exc) from None
    params = load_params(path, base=robot)
    try:
        return params.replace(**overrides)
    except UserInputError as exc:
        raise flagged(exc) from None
