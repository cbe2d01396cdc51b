"""Balancing the ball at an unstable equilibrium in MuJoCo, as ``butterfly-mj balance`` runs it.

:func:`balance_report` takes the balancing LQR (:func:`controllers.balance.design_balance`, on
the analytic linearisation), checks that linearisation against MuJoCo's own (``mjd_transitionFD``,
:func:`butterfly_mj.mujoco.linearize.mujoco_linearization`), estimates its region of attraction
on the analytic model, and runs one MuJoCo episode from the equilibrium plus a perturbation with
the episode's sensor, camera model, torque limit and video.

The verdict: ``balanced`` when the deviation from the equilibrium (the law's three deviation
coordinates, :meth:`controllers.balance.BalanceLQR.transverse`) stayed within ``--tol`` over the
final window and the ball never lost contact; ``not_balanced`` when it did not settle; otherwise
the episode's end reason (``lost_contact``, ``slip``, ``ball_fell``, ``diverged``).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from butterfly_mj.fields import check, setting
from butterfly_mj.io import Progress, Report
from butterfly_mj.model.equilibria import NAMED_EQUILIBRIA, equilibrium_phi
from butterfly_mj.mujoco.episode import EpisodeConfig

__all__ = ["BalanceSettings", "balance_report", "BALANCE_TOL"]

#: The deviation bound of a balanced verdict (the episode's --tol default for ``balance``).
BALANCE_TOL = 0.005


def _equilibrium_name(text: str) -> str:
    equilibrium_phi(text)  # refuses anything but a name or a finite angle, naming the option
    return text


@dataclasses.dataclass(frozen=True)
class BalanceSettings:
    """Which equilibrium, the start's perturbation and the region-of-attraction estimate."""

    equilibrium: str = setting(
        "waist", f"{' or '.join(NAMED_EQUILIBRIA)} (see butterfly_mj.model.equilibria), or a"
        " ball angle phi [rad]", kind=_equilibrium_name,
    )  # fmt: skip
    perturb_theta: float = setting(0.0, "start offset of the plates [rad]", lo=-1, hi=1)
    perturb_phi: float = setting(0.05, "start offset of the ball [rad]", lo=-1, hi=1)
    roa_samples: int = setting(
        2000, "states per level of the region-of-attraction estimate", lo=100, hi=10**6, kind=int
    )

    def __post_init__(self) -> None:
        check(self)


def balance_report(
    law: Any,
    config: EpisodeConfig,
    settings: BalanceSettings | None = None,
    *,
    progress: Progress | None = None,
    **episode: Any,
) -> Report:
    """The ``butterfly-mj balance`` report of the balancing law ``law``, a
    :class:`controllers.balance.BalanceLQR` made by the caller (runs never import controllers),
    on the robot it was designed for; ``episode``:
    keyword arguments of :func:`~butterfly_mj.runs.episode.run_mujoco_episode` (sensor, camera,
    video, timestep).

    Summary keys: ``verdict``, ``contact_drops``, ``max_deviation_rad`` (largest |theta - theta_eq|
    or |phi - phi_eq| after the start), ``final_deviation_rad`` (over the final window),
    ``equilibrium`` (theta, phi, torque, F_n, open-loop eigenvalues), ``linearization``
    (analytic against MuJoCo), ``region_of_attraction`` and the episode's keys.
    """
    from butterfly_mj.mujoco.linearize import mujoco_linearization
    from butterfly_mj.runs.episode import run_mujoco_episode

    settings = settings or BalanceSettings()
    params, eq = law.params, law.equilibrium
    A_mj, B_mj = mujoco_linearization(params, eq.state, eq.torque,
                                      timestep=episode.get("timestep"))  # fmt: skip
    roa = law.region_of_attraction(params, samples=settings.roa_samples, seed=config.seed)
    x0 = eq.state + np.array([settings.perturb_theta, settings.perturb_phi, 0.0, 0.0])
    summary, log = run_mujoco_episode(
        params, None, law, config, start="equilibrium", x0=x0, progress=progress,
        metadata={"controller": law.describe()}, **episode,
    )  # fmt: skip
    angles = np.abs(log.state[:, :2] - eq.state[:2])
    window = log.t >= log.t[-1] - config.judge_window_s if log.t.size else log.t.astype(bool)
    verdict = {"attracted": "balanced", "not_converged": "not_balanced"}.get(
        summary["verdict"], summary["verdict"]
    )
    if verdict == "balanced" and summary["contact_drops"]:
        verdict = "lost_contact"
    summary.update(
        verdict=verdict,
        max_deviation_rad=float(angles.max()) if angles.size else None,
        final_deviation_rad=float(angles[window].max()) if angles.size else None,
        equilibrium=eq.describe(),
        perturbation={"theta": settings.perturb_theta, "phi": settings.perturb_phi,
                      "lyapunov_over_level": float(law.lyapunov(x0) / roa["level"])},
        controller=law.describe(),
        linearization=_agreement(law.A, law.B, A_mj, B_mj),
        region_of_attraction=roa,
    )  # fmt: skip
    summary.pop("transverse_norm_last_period", None)  # no orbit: the deviation keys say it
    return Report("balance", summary, {}, log.save_to)


def _agreement(A: np.ndarray, B: np.ndarray, A_mj: np.ndarray, B_mj: np.ndarray) -> dict:
    """The analytic and MuJoCo linearisations and the worst entry's error (relative where the
    analytic entry exceeds 1e-4, else absolute)."""
    ana, mj = np.c_[A, B], np.c_[A_mj, B_mj]
    big = np.abs(ana) > 1e-4
    rel = np.abs(mj - ana)[big] / np.abs(ana[big])
    return {
        "analytic": {"A": A.tolist(), "B": B.tolist()},
        "mujoco": {"A": A_mj.tolist(), "B": B_mj.tolist()},
        "max_relative_error": float(rel.max()),
        "max_absolute_error_small_entries": float(np.abs(mj - ana)[~big].max(initial=0.0)),
    }
