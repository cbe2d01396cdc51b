"""Campaigns: many closed-loop MuJoCo episodes described by a TOML spec, run in chunks.

A spec names a base scenario and axes; the campaign is every combination of the axes' rows::

    [campaign]
    name = "robustness"
    seed = 2026            # every episode's seed derives from it and the episode's number
    chunk_size = 512       # episodes per chunk (one batched sweep, one result file)

    [base]                 # what every episode shares
    robot = "report"       # a robot preset (butterfly_mj.model.robots)
    vhc = "designed"       # an orbit preset; the controller is designed on the nominal robot
    Q = "1,1,10"
    duration = 5.0         # and any other EpisodeConfig field
    start = "orbit"        # the start unless the axes set it: "orbit" (at phi0) or "rest"
    controller = "lqr"     # the transverse LQR; "smc", "smc-twisting": sliding mode; "none";
    equilibrium = "waist"  # "balance": the balancing LQR here, with start = "equilibrium"

    [[axes]]               # a grid: the product of its columns' values
    kind = "grid"
    "scale.m" = [0.9, 1.0, 1.1]

    [[axes]]               # seeded uniform samples, all columns drawn together
    kind = "random"
    n = 100
    orbit_phi = [0.0, 6.283185307179586]

Columns an axis may set:

* the start: ``theta0``, ``phi0``, ``dtheta0``, ``dphi0`` [rad, rad/s] (absolute; the others come
  from ``base.start``), or ``orbit_phi`` (on the orbit at that ball angle);
* the plant, which the controller does not know: ``scale.NAME`` (a factor on the nominal value)
  or ``param.NAME`` (the value) for any ``--param`` name;
* sensing: ``noise.theta``, ``noise.phi``, ``noise.dtheta``, ``noise.dphi`` (standard deviation
  of white noise on the state the controller reads); or the camera model (the encoder for the
  plates, modelled frames of the ball through the delay-aware estimator, as ``butterfly-mj
  episode --sensor camera-model``): ``camera.rate_hz``, ``camera.delay_s``, ``camera.jitter_s``,
  ``camera.noise_rad``, ``camera.bias_rad``, ``camera.dropout``, over ``[base] camera = {...}``
  (the same names; any camera column or ``[base] sensor = "camera-model"`` selects it);
* actuation: ``torque_limit`` [N m]; ``actuation.delay`` [s] (rounded to whole control
  periods: the torque computed in one period acts that many periods later); ``actuation.quantum``
  [N m] (the motor's torque resolution: the command is rounded to a multiple of it);
* disturbances: ``impulse.ball`` [N s] in the direction ``impulse.ball_angle`` [rad, world
  frame: 0 along +x, pi/2 up; default 0], ``impulse.plates`` [N m s] about the hinge, both at
  ``impulse.time`` [s] (required with either): a force over the first physics step of the control
  period nearest that time, so the contact reacts to it as to a blow.

With the camera model the episodes run one at a time (each its own estimator) on the single
episode's loop, and they take the start, plant and ``torque_limit`` columns only; the other
columns run batched.

Episode ``i`` has the seed ``SeedSequence([seed, i])``; a chunk holds episodes of one plant only
and its result depends on nothing but its episodes (not on the engine, the worker or the other
chunks), so a campaign run in pieces, resumed or on a cluster gives the same dataset.
"""

from __future__ import annotations

import dataclasses
import hashlib
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from butterfly_mj.errors import UserInputError
from butterfly_mj.model.params import RobotParams, is_settable
from butterfly_mj.model.robots import ROBOTS, robot_params
from butterfly_mj.mujoco.episode import EpisodeConfig

__all__ = [
    "SPECS_DIR",
    "START_COLUMNS",
    "NOISE_COLUMNS",
    "ACTUATION_COLUMNS",
    "IMPULSE_COLUMNS",
    "CAMERA_COLUMNS",
    "BASE_KEYS",
    "CampaignSpec",
    "Chunk",
    "load_spec",
    "spec_from_text",
    "with_controller",
    "shipped_spec",
]

Array = NDArray[np.float64]
#: The specs shipped with the package (``quick``, ``roa-report``, ``robustness``, ``disturbances``,
#: ``camera``).
SPECS_DIR = Path(__file__).resolve().parent / "campaigns"
START_COLUMNS = ("theta0", "phi0", "dtheta0", "dphi0")
NOISE_COLUMNS = ("noise.theta", "noise.phi", "noise.dtheta", "noise.dphi")
ACTUATION_COLUMNS = ("actuation.delay", "actuation.quantum")
IMPULSE_COLUMNS = ("impulse.ball", "impulse.ball_angle", "impulse.plates", "impulse.time")
CAMERA_FIELDS = ("rate_hz", "delay_s", "jitter_s", "noise_rad", "bias_rad", "dropout")
CAMERA_COLUMNS = tuple(f"camera.{name}" for name in CAMERA_FIELDS)
_BATCH_ONLY = (*NOISE_COLUMNS, *ACTUATION_COLUMNS, *IMPULSE_COLUMNS)
#: The scenario keys of ``[base]`` (the others are EpisodeConfig fields).
BASE_KEYS = ("robot", "vhc", "Q", "gains", "start", "sensor", "camera", "timestep",
               "controller", "equilibrium")  # fmt: skip

#: The controllers a spec may name in ``[base] controller``: the orbital laws on the transverse
#: LQR's design (``lqr``, the default; ``smc``, ``smc-twisting``, sliding mode; ``none``, no
#: torque; :mod:`controllers.orbital`), the swing-up from rest to the orbit (``swingup``,
#: :mod:`controllers.swingup`) and the balancing LQR at ``[base] equilibrium`` (a name or a ball
#: angle; start "equilibrium").
CONTROLLERS = ("lqr", "smc", "smc-twisting", "none", "swingup", "balance")
_MAX_EPISODES = 10_000_000


def _column_ok(name: str) -> bool:
    if name in (*START_COLUMNS, *_BATCH_ONLY, *CAMERA_COLUMNS, "orbit_phi", "torque_limit"):
        return True
    kind, _, param = name.partition(".")
    return kind in ("scale", "param") and is_settable(param)


def _axis_table(axis: dict[str, Any], where: str, rng: np.random.Generator) -> dict[str, Array]:
    """The rows of one axis as columns of equal length."""
    kind = axis.get("kind", "grid")
    columns = {k: v for k, v in axis.items() if k not in ("kind", "n", "name")}
    if not columns:
        raise UserInputError(f"{where}: an axis needs at least one column")
    for name in columns:
        if not _column_ok(name):
            raise UserInputError(
                f"{where}: unknown column {name!r} (start: {', '.join(START_COLUMNS)}, orbit_phi;"
                " plant: scale.NAME, param.NAME; sensing: noise.theta ..., camera.rate_hz ...;"
                " actuation: torque_limit, actuation.delay, actuation.quantum; disturbances:"
                " impulse.ball, impulse.ball_angle, impulse.plates, impulse.time)"
            )
    if kind == "grid":
        values = []
        for name, v in columns.items():
            arr = np.atleast_1d(np.asarray(v, dtype=float))
            if arr.ndim != 1 or arr.size == 0 or not np.all(np.isfinite(arr)):
                raise UserInputError(f"{where}.{name}: a grid column is a list of finite numbers")
            values.append(arr)
        mesh = [m.ravel() for m in np.meshgrid(*values, indexing="ij")]
        return dict(zip(columns, mesh, strict=True))
    if kind == "random":
        n = axis.get("n")
        if not isinstance(n, int) or isinstance(n, bool) or n < 1:
            raise UserInputError(f"{where}.n: a random axis needs n, a positive integer")
        out = {}
        for name, v in columns.items():
            box = np.asarray(v, dtype=float)
            if box.shape != (2,) or not np.all(np.isfinite(box)) or box[0] > box[1]:
                raise UserInputError(f"{where}.{name}: a random column is [low, high]")
            out[name] = rng.uniform(box[0], box[1], n)
        return out
    raise UserInputError(f"{where}.kind: 'grid' or 'random', got {kind!r}")


@dataclasses.dataclass(frozen=True)
class Chunk:
    """Episodes ``index`` of one plant: what a worker runs and one result file holds."""

    number: int
    index: NDArray[np.int64]


@dataclasses.dataclass
class CampaignSpec:
    """A parsed campaign spec (see the module docstring).

    Attributes
    ----------
    name, seed, chunk_size : from ``[campaign]``.
    base : dict
        ``[base]`` as written.
    rows : dict of name -> (n,) array
        The axes' columns over all episodes (the product of the axes, first axis slowest).
    random_columns : tuple of str
        The columns of random axes (the others are grid columns).
    text : str
        The spec's TOML text; ``digest`` is its SHA-256 (the dataset's manifest records it).
    """

    name: str
    seed: int
    chunk_size: int
    base: dict[str, Any]
    rows: dict[str, Array]
    text: str
    random_columns: tuple[str, ...] = ()

    @property
    def digest(self) -> str:
        return hashlib.sha256(self.text.encode()).hexdigest()

    @property
    def size(self) -> int:
        return len(next(iter(self.rows.values()))) if self.rows else 1

    def nominal(self) -> RobotParams:
        return robot_params(self.base.get("robot", "report"))

    def timestep(self) -> float | None:
        """MuJoCo's time step [s] from ``[base] timestep`` (None: the model's own, 0.25 ms)."""
        value = self.base.get("timestep")
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value <= 0.01:
            raise UserInputError(f"[base] timestep: seconds in (0, 0.01], got {value!r}")
        return float(value)

    def config(self) -> EpisodeConfig:
        """The episodes' :class:`EpisodeConfig` from ``[base]``."""
        fields = {k: v for k, v in self.base.items() if k not in BASE_KEYS}
        known = {f.name for f in dataclasses.fields(EpisodeConfig)}
        if set(fields) - known:
            raise UserInputError(
                f"[base]: unknown keys {sorted(set(fields) - known)}; known are"
                f" {', '.join(sorted(known | set(BASE_KEYS)))}"
            )
        try:
            return EpisodeConfig(**fields)
        except (UserInputError, TypeError) as exc:
            raise UserInputError(f"[base]: {exc}") from None

    def orbit(self):
        """The orbit the controller is designed for: ``[base] vhc`` (default ``designed``) on
        the nominal robot."""
        from butterfly_mj.planning.presets import OrbitSpec

        return OrbitSpec(self.base.get("vhc", "designed")).plan(self.nominal())

    @property
    def controller_kind(self) -> str:
        """``[base] controller``, one of :data:`CONTROLLERS` (default ``lqr``); the law itself is
        designed by :func:`controllers.choice.design_for_spec` (runs never import controllers)."""
        kind = self.base.get("controller", "lqr")
        if kind not in CONTROLLERS:
            raise UserInputError(
                f"[base] controller: expected one of {', '.join(CONTROLLERS)}, got {kind!r}"
            )
        return kind

    def control_settings(self) -> dict[str, Any]:
        """How the one controller of the campaign is designed on the nominal robot: the
        keyword arguments of ``controllers.ControlSettings``, ``Q`` from ``[base] Q``
        (default :data:`~butterfly_mj.planning.presets.EPISODE_Q_DIAG`, as every MuJoCo
        command), ``gains`` from ``[base] gains`` (default ``sampled``) and the control rate
        of the episodes (so the gains' hold is the episodes' control period)."""
        from butterfly_mj.planning.presets import EPISODE_Q_DIAG

        text = self.base.get("Q", ",".join(f"{q:g}" for q in EPISODE_Q_DIAG))
        try:
            Q = tuple(float(v) for v in str(text).split(","))
        except ValueError:
            Q = ()
        if len(Q) != 3:
            raise UserInputError(f"[base] Q: expected three numbers q1,q2,q3, got {text!r}")
        gains = self.base.get("gains", "sampled")
        return {"Q": Q, "gains": gains, "control_rate": self.config().control_rate}

    @property
    def sensing(self) -> str:
        """``state`` (batched) or ``camera-model`` (episodes one at a time)."""
        if any(name in self.rows for name in CAMERA_COLUMNS):
            return "camera-model"
        return str(self.base.get("sensor", "state"))

    def camera_model(self, i: int, seed: int):
        """The :class:`~butterfly_mj.sensing.camera_model.CameraModel` of episode ``i``:
        ``[base] camera`` with the episode's camera columns, its draws seeded by ``seed``."""
        from butterfly_mj.sensing.camera_model import CameraModel

        numbers = dict(self.base.get("camera", {}))
        for name in CAMERA_FIELDS:
            if f"camera.{name}" in self.rows:
                numbers[name] = float(self.rows[f"camera.{name}"][i])
        try:
            return CameraModel(**numbers, seed=int(seed) % 2**32)
        except (UserInputError, TypeError) as exc:
            raise UserInputError(f"episode {i}: the camera model: {exc}") from None

    def seeds(self, index: Sequence[int] | None = None) -> NDArray[np.int64]:
        """The seeds of episodes ``index`` (default all): ``SeedSequence([seed, i])``'s first
        63 bits, so that any episode can be re-run alone."""
        index = range(self.size) if index is None else index
        words = [np.random.SeedSequence([self.seed, int(i)]).generate_state(1, np.uint64)[0]
                 for i in index]  # fmt: skip
        return (np.array(words, dtype=np.uint64) >> np.uint64(1)).astype(np.int64)

    def plant(self, i: int) -> RobotParams:
        """The simulated robot of episode ``i`` (the nominal one with the plant columns)."""
        nominal = self.nominal()
        changes = {}
        for name, values in self.rows.items():
            kind, _, param = name.partition(".")
            if kind == "scale":
                changes[param] = nominal.value_of(param) * float(values[i])
            elif kind == "param":
                changes[param] = float(values[i])
        try:
            return nominal.replace(**changes) if changes else nominal
        except UserInputError as exc:
            raise UserInputError(f"episode {i}: the plant is not a robot: {exc}") from None

    def chunks(self) -> list[Chunk]:
        """Episodes grouped by plant (in episode order), cut into ``chunk_size`` pieces."""
        plant_cols = [v for k, v in self.rows.items() if k.startswith(("scale.", "param."))]
        keys = np.column_stack(plant_cols) if plant_cols else np.zeros((self.size, 0))
        _, group = np.unique(keys, axis=0, return_inverse=True)
        group = np.asarray(group).reshape(-1)
        out: list[Chunk] = []
        for g in sorted(set(group.tolist()), key=lambda g: int(np.argmax(group == g))):
            members = np.flatnonzero(group == g)
            for start in range(0, members.size, self.chunk_size):
                out.append(Chunk(len(out), members[start : start + self.chunk_size]))
        return out

    def start_states(self, orbit, index: Sequence[int], equilibrium=None) -> Array:
        """Initial states (k, 4) of episodes ``index`` on the nominal ``orbit``, or at the
        balancing law's ``equilibrium`` (``[base] start = "equilibrium"``)."""
        index = np.asarray(index, dtype=int)
        start = self.base.get("start", "orbit")
        if start not in ("orbit", "rest", "equilibrium"):
            raise UserInputError(f"[base].start: 'orbit', 'rest' or 'equilibrium', got {start!r}")
        if (start == "equilibrium") != (equilibrium is not None):
            raise UserInputError(
                "[base].start: 'equilibrium' goes with controller = 'balance' (and only with it)"
            )
        if start == "equilibrium":
            states = np.repeat(equilibrium.state[None], index.size, axis=0)
        elif "orbit_phi" in self.rows:
            states = orbit.state(self.rows["orbit_phi"][index])
        elif start == "orbit":
            states = np.repeat(orbit.state(np.array(orbit.phi0))[None], index.size, axis=0)
        else:
            states = np.zeros((index.size, 4))
        for j, name in enumerate(("theta0", "phi0", "dtheta0", "dphi0")):
            if name in self.rows:
                states[:, j] = self.rows[name][index]
        return states


def spec_from_text(text: str, where: str) -> CampaignSpec:
    """Parse a spec from its TOML ``text``; ``where`` names it in errors."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UserInputError(f"{where}: not valid TOML ({exc})") from None
    unknown = set(data) - {"campaign", "base", "axes"}
    if unknown:
        raise UserInputError(f"{where}: unknown tables {sorted(unknown)} (campaign, base, axes)")
    head, base, axes = data.get("campaign", {}), data.get("base", {}), data.get("axes", [])
    seed, chunk = head.get("seed", 0), head.get("chunk_size", 512)
    for key, value, lo in (("seed", seed, 0), ("chunk_size", chunk, 1)):
        if not isinstance(value, int) or isinstance(value, bool) or value < lo:
            raise UserInputError(f"{where}: [campaign].{key} must be an integer >= {lo}")
    if base.get("robot", "report") not in ROBOTS:
        raise UserInputError(f"{where}: [base].robot must be one of {sorted(ROBOTS)}")
    if (
        not isinstance(base, dict)
        or not isinstance(axes, list)
        or not all(isinstance(a, dict) for a in axes)
    ):
        raise UserInputError(f"{where}: [base] is a table and the axes are [[axes]] tables")
    rng = np.random.default_rng(np.random.SeedSequence([seed, 2**31]))  # the random axes' draws
    tables = [_axis_table(a, f"{where}: axes[{i}]", rng) for i, a in enumerate(axes)]
    names = [n for t in tables for n in t]
    if len(set(names)) != len(names):
        raise UserInputError(f"{where}: a column appears in two axes")
    if int(np.prod([len(next(iter(t.values()))) for t in tables])) > _MAX_EPISODES:
        raise UserInputError(f"{where}: more than {_MAX_EPISODES} episodes")
    rows: dict[str, Array] = {}
    if tables:  # every combination of the axes' rows, the first axis slowest
        lengths = [len(next(iter(t.values()))) for t in tables]
        picks = np.indices(lengths).reshape(len(tables), -1)
        for t, pick in zip(tables, picks, strict=True):
            rows.update({name: values[pick] for name, values in t.items()})
    randoms = tuple(n for a, t in zip(axes, tables, strict=True) if a.get("kind") == "random"
                    for n in t)  # fmt: skip
    spec = CampaignSpec(str(head.get("name", where)), seed, chunk, base, rows, text, randoms)
    _check_columns(spec, where)  # the episode settings are checked now, not in a worker
    return spec


def _check_columns(spec: CampaignSpec, where: str) -> None:
    """Refuse values and combinations the runner cannot take, naming them."""
    config, rows = spec.config(), spec.rows
    sensor = spec.base.get("sensor", "state")
    if sensor not in ("state", "camera-model"):
        raise UserInputError(f"{where}: [base].sensor: 'state' or 'camera-model', got {sensor!r}")
    camera = spec.base.get("camera", {})
    if not isinstance(camera, dict) or set(camera) - set(CAMERA_FIELDS):
        raise UserInputError(f"{where}: [base].camera: a table of {', '.join(CAMERA_FIELDS)}")
    if spec.sensing == "camera-model":
        batch_only = sorted(set(rows) & set(_BATCH_ONLY))
        if batch_only:
            raise UserInputError(f"{where}: the camera model runs episodes one at a time and"
                                 f" does not take {', '.join(batch_only)}")  # fmt: skip
        for pick in (np.argmin, np.argmax):  # the extremes of every camera column
            for name in CAMERA_COLUMNS:
                if name in rows:
                    spec.camera_model(int(pick(rows[name])), 0)
        if not rows:
            spec.camera_model(0, 0)
    bounds = {"actuation.delay": (0.0, config.duration), "actuation.quantum": (0.0, np.inf),
              "impulse.time": (0.0, config.duration), "torque_limit": (0.0, np.inf)}  # fmt: skip
    for name, (lo, hi) in bounds.items():
        if name in rows and not (np.all(rows[name] >= lo) and np.all(rows[name] <= hi)):
            raise UserInputError(f"{where}: column {name} must lie in [{lo:g}, {hi:g}]")
    kicks = {"impulse.ball", "impulse.ball_angle", "impulse.plates"} & set(rows)
    if kicks and "impulse.time" not in rows:
        raise UserInputError(f"{where}: {', '.join(sorted(kicks))} need impulse.time")
    if "impulse.time" in rows and not {"impulse.ball", "impulse.plates"} & set(rows):
        raise UserInputError(f"{where}: impulse.time without impulse.ball or impulse.plates")


def with_controller(text: str, kind: str) -> str:
    """The spec ``text`` with ``[base] controller = kind`` (replacing any) and its campaign's
    name suffixed ``-kind``: the same episodes under another controller, a dataset of its own
    whose manifest records the change (a line-based edit of the TOML, so the rest of the text,
    its comments included, stays as written)."""
    if kind not in CONTROLLERS:
        raise UserInputError(
            f"--controller: expected one of {', '.join(CONTROLLERS)}, got {kind!r}"
        )
    out, section = [], None
    for line in text.splitlines():
        stripped = line.strip()
        if stripped.startswith("["):
            section = stripped
            out.append(line)
            if section == "[base]":
                out.append(f'controller = "{kind}"')
            continue
        key = stripped.split("=", 1)[0].strip()
        if section == "[base]" and key == "controller":
            continue
        if section == "[campaign]" and key == "name":
            name = tomllib.loads(stripped)["name"]
            line = f'name = "{name}-{kind}"'
        out.append(line)
    if "[base]" not in (line.strip() for line in out):
        out += ["[base]", f'controller = "{kind}"']
    return "\n".join(out) + "\n"


def load_spec(path: str | Path, *, controller: str | None = None) -> CampaignSpec:
    """Read a spec file, or a shipped spec by name.

    Parameters
    ----------
    path : path or str
        A TOML file, or the name of a spec in :data:`SPECS_DIR` (``quick``, ``robustness``, ...).
    controller : str, optional
        Run it under this controller instead of its own (one of :data:`CONTROLLERS`;
        :func:`with_controller`).

    Returns
    -------
    CampaignSpec

    Raises
    ------
    UserInputError
        No such file or spec, not UTF-8 TOML, or a spec that breaks a rule (named).
    """
    path = Path(path)
    if not path.exists() and (SPECS_DIR / f"{path}.toml").exists():
        path = SPECS_DIR / f"{path}.toml"
    try:
        text = path.read_text()
    except (FileNotFoundError, IsADirectoryError):
        shipped = ", ".join(sorted(p.stem for p in SPECS_DIR.glob("*.toml")))
        raise UserInputError(f"SPEC {path}: no such file (shipped specs: {shipped})") from None
    except UnicodeDecodeError as exc:
        raise UserInputError(f"SPEC {path}: not UTF-8 text at byte {exc.start} (a spec is"
                             " TOML)") from None  # fmt: skip
    if controller is not None:
        spec_from_text(text, str(path))  # the spec as written must be valid first
        text = with_controller(text, controller)
    return spec_from_text(text, str(path))


def shipped_spec(name: str) -> CampaignSpec:
    """A spec shipped with the package."""
    return load_spec(SPECS_DIR / f"{name}.toml")
