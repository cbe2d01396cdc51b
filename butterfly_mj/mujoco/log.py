"""The log of a closed-loop episode: arrays per logged control step, metadata, the summary.

A log is written as two files beside each other: ``STEM.npz`` (the arrays) and
``STEM.meta.json`` (parameters, orbit, controller, MuJoCo version, seed, settings and the
summary), each atomically. :func:`load_log` reads both back.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from butterfly_mj.errors import UserInputError
from butterfly_mj.io import Outputs
from butterfly_mj.mujoco.termination import Termination
from butterfly_mj.outcome import Outcome, reason_code

__all__ = ["EpisodeLog", "load_log", "log_paths"]

Array = NDArray[np.float64]
TWO_PI = 2.0 * math.pi


def log_paths(stem: str | Path) -> tuple[Path, Path]:
    """(arrays, metadata) files of a log ``stem`` (a trailing .npz is accepted)."""
    stem = Path(stem)
    if stem.suffix == ".npz":
        stem = stem.with_suffix("")
    return stem.with_name(stem.name + ".npz"), stem.with_name(stem.name + ".meta.json")


@dataclasses.dataclass
class EpisodeLog:
    """Per-logged-step record of an episode (arrays of length n) and its metadata.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Times [s].
    state : ndarray, shape (n, 4)
        (theta, phi, theta', phi') [rad, rad/s].
    torque : ndarray, shape (n,)
        Plate torque applied [N m].
    Fn, Fs : ndarray, shape (n, 2)
        MuJoCo's force on the ball from the front and back plate [N], solved at the logged
        state.
    contacts : ndarray, shape (n,)
        Number of ball-plate contacts.
    slip : ndarray, shape (n,)
        Slip speed [m/s].
    ball_z : ndarray, shape (n,)
        The ball's out-of-plane position [m].
    x_perp : ndarray, shape (n, 3)
        Transverse coordinates (NaN if the controller has none).
    Fn_analytic, Fs_analytic : ndarray, shape (n,)
        Lagrange multipliers on the same states and torques [N].
    terminated_reason : str or None
        Why the episode ended early (:data:`~butterfly_mj.outcome.REASONS`).
    wall_time_s, cpu_time_s : float
        Wall-clock and CPU time of the run [s].
    physics_steps : int
        Physics steps simulated.
    contact_drops : int
        Physics steps (after settling) that ended without a ball-plate contact.
    metadata : dict
        Parameters, controller, settings, MuJoCo version, time step, control period, seed.
    period_s : float or None
        The orbit's period [s], for the last-period transverse norm.
    """

    t: Array
    state: Array
    torque: Array
    Fn: Array
    Fs: Array
    contacts: Array
    slip: Array
    ball_z: Array
    x_perp: Array
    Fn_analytic: Array
    Fs_analytic: Array
    terminated_reason: str | None
    wall_time_s: float
    cpu_time_s: float
    physics_steps: int
    contact_drops: int
    metadata: dict[str, Any]
    period_s: float | None = None

    ARRAYS = (
        "t",
        "state",
        "torque",
        "Fn",
        "Fs",
        "contacts",
        "slip",
        "ball_z",
        "x_perp",
        "Fn_analytic",
        "Fs_analytic",
    )

    @property
    def termination(self) -> Termination:
        return Termination(**self.metadata["termination"])

    @property
    def duration_s(self) -> float:
        """Simulated time [s] (to the end of the last physics step)."""
        return self.physics_steps * float(self.metadata["timestep_s"])

    def _transverse_norms_from(self, start_s: float) -> Array | None:
        """``|x_perp|`` at the instants from ``start_s`` on (None without x_perp)."""
        if not self.t.size or not np.all(np.isfinite(self.x_perp)):
            return None
        return np.linalg.norm(self.x_perp[self.t >= start_s - 1e-9], axis=1)

    def transverse_norm_over(self, window_s: float) -> float | None:
        """Largest ``|x_perp|`` over the last ``window_s`` of the episode (None without x_perp)."""
        norms = self._transverse_norms_from(self.duration_s - window_s)
        return float(norms.max()) if norms is not None and norms.size else None

    def transverse_norm_mean_second_half(self) -> float | None:
        """Mean ``|x_perp|`` over the second half of the episode (None without x_perp): a
        noise-driven loop's level, far steadier than the last period's peak (60 s from rest
        with a 0.37 mrad camera model, 8 seeds: peaks 0.044-0.142, means 0.0089-0.0101)."""
        norms = self._transverse_norms_from(0.5 * self.duration_s)
        return float(norms.mean()) if norms is not None and norms.size else None

    def outcome(self) -> Outcome:
        """The episode's verdict and metrics (a one-row :class:`~butterfly_mj.outcome.Outcome`),
        by the same recorder as a batched sweep's."""
        return self.termination.judge(
            self.t, np.linalg.norm(self.x_perp, axis=1), fn=self.Fn.sum(axis=1), slip=self.slip,
            torque=self.torque, reason=reason_code(self.terminated_reason),
            end_s=self.duration_s, control_period=float(self.metadata["control_period_s"]),
        )  # fmt: skip

    def summary(self) -> dict[str, Any]:
        """The JSON summary of ``butterfly-mj episode``."""
        duration = self.duration_s
        row = self.outcome().row()
        laps = (self.state[-1, 1] - self.state[0, 1]) / TWO_PI if self.t.size else 0.0
        wall, cpu = self.wall_time_s, self.cpu_time_s
        out: dict[str, Any] = {
            "duration_s": duration,
            "periods_completed": int(max(0.0, math.floor(laps + 1e-9))),
            "terminated_reason": self.terminated_reason,
            "verdict": row["verdict"],
            "lost_contact": self.contact_drops > 0
            or self.terminated_reason in ("lost_contact", "ball_fell"),
            "contact_drops": self.contact_drops,
            "Fn_min_N": row["Fn_min_N"],
            "transverse_norm_last_period": self.transverse_norm_over(self.period_s or duration),
            "transverse_norm_mean_second_half": self.transverse_norm_mean_second_half(),
            "realtime_factor": duration / wall if wall > 0 else None,
            "steps_per_second": self.physics_steps / wall if wall > 0 else None,
            "cpu_s_per_sim_s": cpu / duration if duration > 0 else None,
            "slip_speed_max": row["slip_max"],
            "torque_peak_Nm": row["torque_peak_Nm"],
            "torque_variation_per_s": row["torque_variation_per_s"],
            "ball_z_max_m": float(np.max(np.abs(self.ball_z))) if self.t.size else None,
        }
        return out

    def save(self, stem: str | Path) -> tuple[Path, Path]:
        """Write ``STEM.npz`` (arrays) and ``STEM.meta.json`` (metadata and summary)."""
        with Outputs() as out:
            self.save_to(out, stem)
            npz, meta = out.commit()
        return npz, meta

    def save_to(self, out: Outputs, stem: str | Path) -> None:
        """Stage the two files of :meth:`save` in ``out`` (published with its other files)."""
        npz, meta = log_paths(stem)
        out.npz(npz, **{name: getattr(self, name) for name in self.ARRAYS})
        out.json(meta, {**self.metadata, "summary": self.summary()})


def load_log(stem: str | Path) -> tuple[dict[str, Array], dict[str, Any]]:
    """Arrays and metadata of a saved episode log."""
    npz, meta = log_paths(stem)
    try:
        with np.load(npz) as data:
            arrays = {k: data[k] for k in data.files}
        return arrays, json.loads(meta.read_text())
    except FileNotFoundError as exc:
        raise UserInputError(f"log {stem}: {exc.filename} not found") from None
