"""Region of attraction of the closed loop in MuJoCo (the report's Sec. 5.2), batched.

The report's grid: phi0 in {-pi/2, -pi/4, 0, pi/4, pi/2} and 11 values each of theta0 in
[-pi, pi], phi0' in [-10, 10] and theta0' in [-10, 10] rad/s (6655 initial states, 10 s each). Every
initial state is simulated in MuJoCo under the controller (batched,
:func:`butterfly_mj.mujoco.sweep.run_sweep`) and judged by the rule of single episodes
(:class:`~butterfly_mj.mujoco.termination.Termination`): *attracted* when it neither diverged,
slipped, lost contact for more than 20 ms nor dropped the ball, and the transverse norm over the
last second stayed below ``tol``.

The initial states are generalized states with the ball in contact and rolling; a state whose
ball must leave the plates at once simply fails.
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np
from numpy.typing import NDArray

from butterfly_mj.control import as_controller
from butterfly_mj.errors import UserInputError
from butterfly_mj.io import Outputs, Progress, Report
from butterfly_mj.mujoco.episode import EpisodeConfig
from butterfly_mj.mujoco.sweep import SweepResult, run_sweep
from butterfly_mj.runs.campaign import CampaignSpec, spec_from_text
from butterfly_mj.runs.campaign_report import plot_start_slices
from butterfly_mj.runs.campaign_run import run_in_memory

__all__ = [
    "ROAResult",
    "report_grid",
    "sweep",
    "roa_spec",
    "campaign_sweep",
    "plot_roa",
    "roa_report",
]

Array = NDArray[np.float64]
REPORT_PHI0 = (-np.pi / 2, -np.pi / 4, 0.0, np.pi / 4, np.pi / 2)


def report_grid(
    points: int = 11,
    phi0: tuple[float, ...] = REPORT_PHI0,
    theta_range: float = np.pi,
    rate_range: float = 10.0,
) -> Array:
    """Initial states (n, 4) on the report's grid (eq. 5.2), ordered phi0-major."""
    if points < 1:
        raise UserInputError(f"--points: must be at least 1, got {points}")
    th = np.linspace(-theta_range, theta_range, points)
    rates = np.linspace(-rate_range, rate_range, points)
    grid = np.array(np.meshgrid(phi0, th, rates, rates, indexing="ij")).reshape(4, -1).T
    # columns of the grid: phi0, theta0, phidot0, thetadot0 -> state order (theta, phi, ...)
    return grid[:, [1, 0, 3, 2]]


@dataclasses.dataclass
class ROAResult:
    """Outcome per initial state: the sweep's verdicts and metrics."""

    sweep: SweepResult

    @property
    def states(self) -> Array:
        return self.sweep.states

    @property
    def attracted(self) -> NDArray[np.bool_]:
        return self.sweep.attracted

    @property
    def transverse_norm_final(self) -> Array:
        return self.sweep.transverse_norm_final

    def summary(self) -> dict:
        phi0 = np.round(self.states[:, 1], 9)
        per_phi0 = {f"{p:.4f}": float(np.mean(self.attracted[phi0 == p])) for p in np.unique(phi0)}
        rest = np.all(np.abs(self.states) < 1e-12, axis=1)
        counts = self.sweep.counts()
        return {
            "n_initial": int(self.states.shape[0]),
            "n_attracted": counts["attracted"],
            "attracted_fraction": float(self.attracted.mean()),
            "attracted_fraction_per_phi0": per_phi0,
            "rest_attracted": bool(self.attracted[rest].all()) if rest.any() else None,
            "n_lost_contact": counts["lost_contact"] + counts["ball_fell"],
            "n_diverged": counts["diverged"],
            "verdicts": counts,
            "episode_steps_simulated": self.sweep.physics_steps,
        }


def sweep(
    params,
    model,
    controller,
    states: Array,
    *,
    config: EpisodeConfig | None = None,
    batch_size: int = 1024,
    progress: Progress | None = None,
) -> ROAResult:
    """Simulate every initial state under ``controller`` (vectorised, with ``transverse``) in
    this process; an episode is attracted by the rule of single episodes with the same
    ``config``."""
    return ROAResult(
        run_sweep(
            params, model, controller, states, config, batch_size=batch_size, progress=progress
        )
    )


def roa_spec(
    points: int, config: EpisodeConfig, chunks: int = 1, timestep: float | None = None
) -> CampaignSpec:
    """The ``roa-report`` campaign on the report's grid with ``points`` per range (the shipped
    spec for 11) and ``config``'s episode settings, cut into ``chunks`` equal chunks, at MuJoCo
    time step ``timestep`` [s] (None: the model's own)."""
    grid = report_grid(points)
    axes = {name: sorted(set(grid[:, j].tolist()))
            for name, j in (("phi0", 1), ("theta0", 0), ("dphi0", 3), ("dtheta0", 2))}  # fmt: skip
    base = {k: v for k, v in dataclasses.asdict(config).items() if v is not None}
    lines = ["[campaign]", 'name = "roa-report"', f"seed = {config.seed}",
             f"chunk_size = {-(-grid.shape[0] // max(1, chunks))}", "[base]", 'start = "rest"',
             *(f"{k} = {v!r}" for k, v in base.items()),
             *([f"timestep = {timestep!r}"] if timestep is not None else []),
             "[[axes]]", 'kind = "grid"',
             *(f"{k} = {v!r}" for k, v in axes.items())]  # fmt: skip
    return spec_from_text("\n".join(lines) + "\n", "roa")


def campaign_sweep(
    params,
    model,
    controller,
    points: int,
    config: EpisodeConfig,
    *,
    workers: int | None = None,
    progress: Progress | None = None,
) -> ROAResult:
    """The report's grid (``points`` per range) as the ``roa-report`` campaign on the robot
    ``params`` (``model``: its compiled MuJoCo model, for the time step), local engine: one
    chunk per worker process (``workers``, default the CPU count), each one batched sweep of its
    starts on one MuJoCo thread (few, large batches: the Python work of a batched step is shared
    by more episodes), gathered in memory. The same decisions as :func:`sweep` of the grid."""
    workers = workers or os.cpu_count() or 1
    dt = float(model.opt.timestep)
    spec = roa_spec(points, config, chunks=workers, timestep=dt)
    columns = run_in_memory(spec, controller, plant=params, workers=workers, progress=progress)
    states = np.column_stack([columns[f"start_{k}"] for k in ("theta", "phi", "dtheta", "dphi")])
    fields = {f.name for f in dataclasses.fields(SweepResult)} - {"states", "physics_steps"}
    return ROAResult(SweepResult(
        states=states, physics_steps=int(round(np.sum(columns["end_time_s"]) / dt)),
        **{name: np.asarray(columns[name]) for name in fields},
    ))  # fmt: skip


def plot_roa(result: ROAResult):
    """Figure 5.2: attracted (filled) and other (hollow) initial states, one 3D panel per phi0."""
    return plot_start_slices(result.states, result.attracted)


def roa_report(
    params,
    model,
    controller,
    orbit,
    *,
    points: int = 11,
    config: EpisodeConfig | None = None,
    progress: Progress | None = None,
    workers: int | None = None,
) -> Report:
    """The ``butterfly-mj roa`` report on the report's grid with ``points`` per range: the
    ``roa-report`` campaign (:func:`campaign_sweep`) on ``workers`` processes; ``progress`` is
    called with nominal episode-steps as they are done."""
    config = config or EpisodeConfig(duration=10.0)
    if config.duration <= config.judge_window_s:
        raise UserInputError(
            f"--duration: must exceed the judged window of {config.judge_window_s:g} s"
        )
    states = report_grid(points)
    res = campaign_sweep(
        params, model, controller, points, config, workers=workers, progress=progress
    )
    summary = {
        **res.summary(),
        "duration_s": config.duration,
        "tol": config.converge_tol,
        "grid": {"points": points, "phi0": sorted(set(states[:, 1].round(6).tolist()))},
        "orbit": orbit.describe(),
        "gains_source": as_controller(controller).source,
        "timestep_s": float(model.opt.timestep),
    }

    def log(out: Outputs, stem) -> None:
        out.npz(stem.with_name(stem.name + ".npz"), **res.sweep.columns())

    return Report("roa", summary, {"roa.png": lambda: plot_roa(res)}, log)
