"""Logs of a real (or simulated) robot run: read, cleaned and smoothed for replay and fitting.

Two formats:

``csv``
    A header row naming the columns; ``t`` [s] and ``theta`` [rad] are required, ``phi``,
    ``dtheta``, ``dphi``, ``torque``, ``x``, ``y`` optional. ``phi`` (or ``x, y``) is taken at
    the row's time unless a camera delay is given.
``ntnu``
    The NTNU lab robot's text log: lines ``[inf] t=..,torque=..,theta=..,phi=..,dtheta=..,
    dphi=..,x=..,y=..`` (other lines are ignored). theta is counter-clockwise and phi clockwise
    from the plate's up axis, as here, with phi = theta + atan2(x, y) at the camera's time; the
    camera's values (x, y, phi) are about 8.5 ms older than ``t`` and held between its updates
    (every ~5.5 ms); values are printed to 6 significant digits; timestamps repeat and may step
    back; phi, x and y are 0 until the ball is first found.

Cleaning: rows are put in time order (stable), repeated timestamps keep their first row, rows
before the ball is found are dropped; a camera sample is a row where (x, y) (or phi) changes,
dated ``camera_delay`` before the row; phi is recomputed from x, y with the encoder's theta at
the camera's time when both are logged (6 digits of x and y beat 6 digits of a phi that has
grown to hundreds of radians), and unwrapped.

Smoothing (``scipy.signal.savgol_filter``): theta, resampled on a uniform grid at the encoder's
median rate, gives theta, theta', theta'' (local cubic fits over ``plate_window_s``); phi,
resampled at 1 kHz between camera samples, gives phi and phi' (over ``ball_window_s``).
"""

from __future__ import annotations

import csv
import dataclasses
import math
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from butterfly_mj.errors import UserInputError
from butterfly_mj.fields import setting

__all__ = [
    "RobotLog",
    "LogReading",
    "read_log",
    "read_logs",
    "read_many",
    "FORMATS",
    "write_csv",
    "write_ntnu",
]

Array = NDArray[np.float64]
FORMATS = ("csv", "ntnu")
#: The NTNU camera's age relative to the row's timestamp [s].
NTNU_CAMERA_DELAY = 0.0085
_NTNU_LINE = re.compile(r"^\s*\[inf\]\s*(.*)$")
_COLUMNS = ("t", "theta", "phi", "dtheta", "dphi", "torque", "x", "y")


@dataclasses.dataclass(frozen=True)
class RobotLog:
    """A cleaned log: encoder samples (t, theta) and camera samples (camera_t, phi).

    Attributes
    ----------
    t, theta : ndarray, shape (n,)
        Encoder times [s] (increasing) and plate angles [rad].
    camera_t, phi : ndarray, shape (m,)
        Exposure times [s] (increasing) and ball angles [rad], unwrapped.
    torque : ndarray, shape (n,), or None
    source : str
        Where it was read from.
    capture : dict
        For a terminal capture: ``skipped_lines`` (by kind), ``segments`` (runs in the file),
        ``segment`` (this one) and ``observer`` ((k, 5): t and the controller's own estimate
        of theta, phi, theta', phi'); empty for a csv log.
    plate_window_s, ball_window_s : float
        Savitzky-Golay windows for the plate and the ball [s].
    """

    t: Array
    theta: Array
    camera_t: Array
    phi: Array
    torque: Array | None = None
    source: str = ""
    capture: dict[str, Any] = dataclasses.field(default_factory=dict)
    plate_window_s: float = 0.021
    ball_window_s: float = 0.051

    def __post_init__(self) -> None:
        if self.t.size < 10 or self.camera_t.size < 10:
            raise UserInputError(
                f"log {self.source}: needs at least 10 encoder rows and 10 camera samples, got"
                f" {self.t.size} and {self.camera_t.size}"
            )
        object.__setattr__(self, "_plate", _smoothed(self.t, self.theta, self.plate_window_s, 2))
        grid_dt = 1e-3
        object.__setattr__(
            self, "_ball", _smoothed(self.camera_t, self.phi, self.ball_window_s, 1, grid_dt)
        )

    @property
    def span(self) -> tuple[float, float]:
        """The times [s] where both the plates and the ball are known."""
        return max(self.t[0], self.camera_t[0]), min(self.t[-1], self.camera_t[-1])

    def plate_motion(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """(theta, theta', theta'') at ``t`` [rad, rad/s, rad/s^2], smoothed."""
        grid, values = self._plate  # type: ignore[attr-defined]
        return tuple(np.interp(t, grid, v) for v in values)  # type: ignore[return-value]

    def ball(self, t: ArrayLike) -> tuple[Array, Array]:
        """(phi, phi') at ``t`` [rad, rad/s], smoothed."""
        grid, values = self._ball  # type: ignore[attr-defined]
        return tuple(np.interp(t, grid, v) for v in values)  # type: ignore[return-value]

    def describe(self) -> dict[str, Any]:
        lo, hi = self.span
        return {
            "source": self.source,
            "encoder_rows": int(self.t.size),
            "camera_samples": int(self.camera_t.size),
            "span_s": [float(lo), float(hi)],
            "encoder_rate_hz": float(1.0 / np.median(np.diff(self.t))),
            "camera_rate_hz": float(1.0 / np.median(np.diff(self.camera_t))),
            **({"skipped_lines": self.capture["skipped_lines"],
                "segments": self.capture["segments"], "segment": self.capture["segment"],
                "observer_rows": int(len(self.capture["observer"]))}
               if self.capture else {}),
        }  # fmt: skip


def _smoothed(t: Array, y: Array, window_s: float, derivatives: int, dt: float | None = None):
    """(grid, [y, y', ...]): ``y`` resampled on a uniform grid and Savitzky-Golay smoothed."""
    from scipy.signal import savgol_filter

    dt = dt or float(np.median(np.diff(t)))
    grid = np.arange(t[0], t[-1], dt)
    resampled = np.interp(grid, t, y)
    window = max(5, int(round(window_s / dt)) | 1)  # odd, at least a cubic's worth
    window = min(window, grid.size - (1 - grid.size % 2))
    values = [
        savgol_filter(resampled, window, 3, deriv=k, delta=dt, mode="interp")
        for k in range(derivatives + 1)
    ]
    return grid, values


def _columns_from_csv(path: Path) -> dict[str, Array]:
    try:
        with path.open(newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except UnicodeDecodeError as exc:
        raise UserInputError(
            f"log {path}: not UTF-8 text at byte {exc.start} (a csv log is text; is it a"
            " binary file?)"
        ) from None
    if not rows:
        raise UserInputError(f"log {path}: empty")
    header = [h.strip() for h in rows[0]]
    for need in ("t", "theta"):
        if need not in header:
            raise UserInputError(f"log {path}: the header has no {need!r} column ({header})")
    unknown = sorted(set(header) - set(_COLUMNS))
    if unknown:
        raise UserInputError(f"log {path}: unknown columns {unknown}; known: {list(_COLUMNS)}")
    try:
        data = np.array([[float(v) for v in row] for row in rows[1:] if row], dtype=float)
    except ValueError as exc:
        raise UserInputError(f"log {path}: a value is not a number ({exc})") from None
    if data.ndim != 2 or data.shape[1] != len(header):
        raise UserInputError(f"log {path}: rows must have {len(header)} values like the header")
    return {name: data[:, i] for i, name in enumerate(header)}


def _columns_from_ntnu(path: Path, strict: bool) -> list[tuple[dict[str, Array], dict]]:
    """Per run (segment) of an NTNU capture: its columns and what else the file held."""
    from butterfly_mj.sensing.capture import parse_capture

    # Bytes that are not UTF-8 (a terminal recording's locale date) are not in the records.
    text = path.read_text(encoding="utf-8", errors="replace")
    capture = parse_capture(text, strict=strict, where=f"log {path}")
    if not capture.segments:
        raise UserInputError(f"log {path}: no `[inf] t=..,theta=..` lines (is it --format csv?)")
    out = []
    for k, rows in enumerate(capture.segments):
        names = [n for n in _COLUMNS if all(n in r for r in rows)]
        for need in ("t", "theta"):
            if need not in names:
                raise UserInputError(f"log {path}: every [inf] line needs {need}=")
        info = {"skipped_lines": capture.skipped, "segments": len(capture.segments),
                "segment": k, "observer": capture.observer[k]}  # fmt: skip
        out.append(({n: np.array([r[n] for r in rows]) for n in names}, info))
    return out


def read_log(
    path: str | Path,
    fmt: str = "csv",
    *,
    camera_delay: float | None = None,
    segment: int = 0,
    strict: bool = False,
    **smoothing: float,
) -> RobotLog:
    """Read, clean and smooth one run of a log (see the module docstring): run ``segment``
    (from 0) of a capture holding several; :func:`read_logs` gives them all."""
    logs = read_logs(path, fmt, camera_delay=camera_delay, strict=strict, **smoothing)
    if not 0 <= segment < len(logs):
        raise UserInputError(f"--segment {segment}: log {path} holds {len(logs)} run(s), 0 to"
                             f" {len(logs) - 1}")  # fmt: skip
    return logs[segment]


def read_logs(
    path: str | Path,
    fmt: str = "csv",
    *,
    camera_delay: float | None = None,
    strict: bool = False,
    **smoothing: float,
) -> list[RobotLog]:
    """Read, clean and smooth every run of a log (see the module docstring).

    Parameters
    ----------
    path : path
    fmt : {"csv", "ntnu"}
    camera_delay : float, optional
        Age of the camera's values relative to the row's time [s]; default 0 for csv and
        8.5 ms for ntnu.
    strict : bool
        ntnu: refuse any line that is not a whole record (naming it) instead of skipping it.
    **smoothing
        ``plate_window_s``, ``ball_window_s`` of :class:`RobotLog`.
    """
    path = Path(path)
    if fmt not in FORMATS:
        raise UserInputError(f"--format: expected one of {', '.join(FORMATS)}, got {fmt!r}")
    if path.is_dir():
        raise UserInputError(f"log {path}: is a folder, expected a log file")
    if not path.is_file():
        raise UserInputError(f"log {path}: no such file")
    delay = (0.0 if fmt == "csv" else NTNU_CAMERA_DELAY) if camera_delay is None else camera_delay
    if not (math.isfinite(delay) and 0 <= delay < 1):
        raise UserInputError(f"--camera-delay: must lie in [0, 1) s, got {delay}")
    runs = [(_columns_from_csv(path), {})] if fmt == "csv" else _columns_from_ntnu(path, strict)
    return [_clean(path, cols, delay, info, smoothing) for cols, info in runs]


#: Plausible units of a log: the encoder's median sample interval [s], and the fastest typical
#: angle rate [rad/s] (the 90th percentile of |d theta / dt| and of |d phi / dt| between camera
#: samples; the robot's orbits stay below 3 rad/s, a ball rocking on held plates below 5).
SAMPLE_INTERVAL_S = (1e-5, 0.5)
RATE_LIMIT_RAD_S = 30.0


def _check_units(path: Path, t: Array, theta: Array, camera_t: Array, phi: Array) -> None:
    """Refuse a log whose numbers are not seconds and radians, naming the column."""
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    if not SAMPLE_INTERVAL_S[0] <= dt <= SAMPLE_INTERVAL_S[1]:
        raise UserInputError(
            f"log {path}: t: the median sample interval is {dt:g}, expected seconds between"
            f" {SAMPLE_INTERVAL_S[0]:g} and {SAMPLE_INTERVAL_S[1]:g} (a log in milliseconds?)"
        )
    for name, times, angle in (("theta", t, theta), ("phi", camera_t, phi)):
        if angle.size < 3:
            continue
        rate = float(np.percentile(np.abs(np.diff(angle)) / np.diff(times), 90))
        if rate > RATE_LIMIT_RAD_S:
            raise UserInputError(
                f"log {path}: {name}: turns at {rate:.0f} per second (90th percentile), expected"
                f" radians, below {RATE_LIMIT_RAD_S:g} rad/s (a log in degrees?)"
            )


def _clean(path: Path, cols: dict[str, Array], delay: float, info: dict, smoothing) -> RobotLog:
    """The cleaned, smoothed log of one run's columns (see the module docstring)."""
    bad = [n for n, v in cols.items() if not np.all(np.isfinite(v))]
    if bad:
        raise UserInputError(f"log {path}: non-finite values in {bad}")
    # time order (stable), then the first of each repeated timestamp
    order = np.argsort(cols["t"], kind="stable")
    cols = {n: v[order] for n, v in cols.items()}
    keep = np.concatenate([[True], np.diff(cols["t"]) > 0])
    cols = {n: v[keep] for n, v in cols.items()}
    has_xy = "x" in cols and "y" in cols
    if not has_xy and "phi" not in cols:
        raise UserInputError(f"log {path}: no ball columns (phi, or x and y)")
    seen = (cols["x"] != 0) | (cols["y"] != 0) if has_xy else cols["phi"] != 0
    if not np.any(seen):
        raise UserInputError(f"log {path}: the ball is never found (phi, x, y all 0)")
    first = int(np.argmax(seen))
    cols = {n: v[first:] for n, v in cols.items()}
    ball = np.column_stack([cols["x"], cols["y"]]) if has_xy else cols["phi"][:, None]
    fresh = np.concatenate([[True], np.any(np.diff(ball, axis=0) != 0, axis=1)])
    camera_t = cols["t"][fresh] - delay
    if has_xy:
        theta_cam = np.interp(camera_t, cols["t"], cols["theta"])
        phi = theta_cam + np.arctan2(cols["x"][fresh], cols["y"][fresh])
    else:
        phi = cols["phi"][fresh]
    _check_units(path, cols["t"], cols["theta"], camera_t, phi)
    return RobotLog(
        t=cols["t"], theta=cols["theta"], camera_t=camera_t, phi=np.unwrap(phi),
        torque=cols.get("torque"), source=str(path), capture=info, **smoothing,
    )  # fmt: skip


@dataclasses.dataclass(frozen=True)
class LogReading:
    """How the logs are read (the command line's options; each field's range is declared)."""

    format: str = setting("csv", "csv (default) or ntnu", choices=FORMATS)
    camera_delay: float | None = setting(
        None, "camera age [s] (csv 0, ntnu 0.0085)", lo=0, hi=1, optional=True
    )
    segment: int | None = setting(
        None, "ntnu: only run K of a file holding several (from 0; default every run)", lo=0,
        hi=1000, kind=int, optional=True,
    )  # fmt: skip
    strict: bool = setting(False, "ntnu: refuse any line that is not a whole record", kind=bool)


def read_many(
    paths: Sequence[str | Path], reading: LogReading | None = None, *,
    say: Callable[[str], None] | None = None,
) -> list[RobotLog]:  # fmt: skip
    """Every run of every log of ``paths`` (or run ``reading.segment`` of each); ``say`` gets
    one line per capture: the runs used and the lines skipped by kind."""
    from butterfly_mj.sensing.capture import describe_skipped

    r = reading or LogReading()
    options = {"camera_delay": r.camera_delay, "strict": r.strict}
    logs: list[RobotLog] = []
    for path in paths:
        runs = (read_logs(path, r.format, **options) if r.segment is None
                else [read_log(path, r.format, segment=r.segment, **options)])  # fmt: skip
        if say is not None and runs[0].capture:
            skipped = describe_skipped(runs[0].capture["skipped_lines"])
            say(f"log {path}: {len(runs)} run(s) used, {skipped}")
        logs += runs
    return logs


def write_csv(path: str | Path, columns: dict[str, ArrayLike]) -> None:
    """Write a csv log (header from the keys, ``t`` and ``theta`` first), atomically."""
    from butterfly_mj.io import atomic_path

    names = sorted(columns, key=lambda n: _COLUMNS.index(n))
    data = np.column_stack([np.asarray(columns[n], float) for n in names])
    with atomic_path(path) as tmp:
        np.savetxt(tmp, data, delimiter=",", header=",".join(names), comments="", fmt="%.10g")


def write_ntnu(path: str | Path, columns: dict[str, ArrayLike]) -> None:
    """Write an NTNU-format log, values to 6 significant digits, atomically."""
    from butterfly_mj.io import atomic_path

    names = [n for n in ("t", "torque", "theta", "phi", "dtheta", "dphi", "x", "y") if n in columns]
    data = np.column_stack([np.asarray(columns[n], float) for n in names])
    lines = [",".join(f"{n}={v:.6g}" for n, v in zip(names, row, strict=True)) for row in data]
    with atomic_path(path) as tmp:
        Path(tmp).write_text("".join(f"[inf] {line}\n" for line in lines))
