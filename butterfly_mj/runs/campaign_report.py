"""What a finished campaign says: survival per axis, failure reasons, figures; two compared.

``attracted`` is survival. Per axis column the table gives, for each value (or, for columns
with more than :data:`MAX_VALUES` distinct values such as random ones, each of :data:`BINS`
equal-count bins), the number of episodes and the attracted fraction.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from butterfly_mj.errors import UserInputError
from butterfly_mj.io import Report
from butterfly_mj.mujoco.termination import VERDICTS
from butterfly_mj.runs.campaign import START_COLUMNS, spec_from_text
from butterfly_mj.runs.campaign_run import read_dataset

__all__ = ["survival_table", "campaign_report", "compare_report", "MAX_VALUES", "BINS"]

MAX_VALUES = 12
BINS = 6


def survival_table(
    values: np.ndarray, attracted: np.ndarray, *, binned: bool = False
) -> list[dict[str, Any]]:
    """Rows ``{value | low, high, n, attracted_fraction}`` of one axis column (``binned``: in
    equal-count bins, as for a random column)."""
    distinct = np.unique(values)
    if distinct.size <= MAX_VALUES and not binned:
        groups = [({"value": float(v)}, values == v) for v in distinct]
    else:
        bins = min(BINS, distinct.size)
        edges = np.quantile(values, np.linspace(0, 1, bins + 1))
        which = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, bins - 1)
        groups = [({"low": float(edges[b]), "high": float(edges[b + 1])}, which == b)
                  for b in range(bins)]  # fmt: skip
    return [{**key, "n": int(sel.sum()), "attracted_fraction": float(attracted[sel].mean())}
            for key, sel in groups if sel.any()]  # fmt: skip


def _plot_survival(tables: dict[str, list[dict]], counts: dict[str, int]):
    import matplotlib.pyplot as plt

    n = len(tables) + 1
    fig, axes = plt.subplots(1, n, figsize=(3.6 * n, 3.4), constrained_layout=True, squeeze=False)
    for ax, (name, rows) in zip(axes[0], tables.items(), strict=False):
        x = [r.get("value", 0.5 * (r.get("low", 0) + r.get("high", 0))) for r in rows]
        ax.plot(x, [r["attracted_fraction"] for r in rows], "o-")
        ax.set(xlabel=name, ylabel="attracted fraction", ylim=(-0.02, 1.02))
    ax = axes[0][-1]
    ax.barh(list(counts), list(counts.values()))
    ax.set(xlabel="episodes", title="verdicts")
    return fig


def _plot_heatmap(x: np.ndarray, y: np.ndarray, attracted: np.ndarray, names: tuple[str, str]):
    import matplotlib.pyplot as plt

    xs, ys = np.unique(x), np.unique(y)
    grid = np.full((ys.size, xs.size), np.nan)
    for i, yv in enumerate(ys):
        for j, xv in enumerate(xs):
            sel = (x == xv) & (y == yv)
            grid[i, j] = attracted[sel].mean() if sel.any() else np.nan
    fig, ax = plt.subplots(figsize=(5.5, 4.2), constrained_layout=True)
    im = ax.imshow(grid, origin="lower", aspect="auto", vmin=0, vmax=1, cmap="viridis",
                   extent=(-0.5, xs.size - 0.5, -0.5, ys.size - 0.5))  # fmt: skip
    ax.set_xticks(range(xs.size), [f"{v:.3g}" for v in xs], rotation=45)
    ax.set_yticks(range(ys.size), [f"{v:.3g}" for v in ys])
    ax.set(xlabel=names[0], ylabel=names[1], title="attracted fraction")
    fig.colorbar(im, ax=ax)
    return fig


def plot_start_slices(states: np.ndarray, attracted: np.ndarray):
    """Figure 5.2 of the report: attracted (filled) and other (hollow) initial states (n, 4),
    one 3D panel (theta0, phi0', theta0') per phi0."""
    import matplotlib.pyplot as plt

    phi0 = np.round(states[:, 1], 9)
    values = np.unique(phi0)
    fig = plt.figure(figsize=(4 * len(values), 4.2), constrained_layout=True)
    for i, p in enumerate(values):
        ax = fig.add_subplot(1, len(values), i + 1, projection="3d")
        sel = phi0 == p
        x = states[sel]
        ok = attracted[sel]
        ax.scatter(x[~ok, 0], x[~ok, 3], x[~ok, 2], s=3, c="0.8", alpha=0.3)
        ax.scatter(x[ok, 0], x[ok, 3], x[ok, 2], s=12, c="k")
        ax.set(
            xlabel="theta0",
            ylabel="phi0'",
            zlabel="theta0'",
            title=f"phi0 = {p:.3f}: {ok.mean():.1%} attracted",
        )
    return fig


def _start_states(columns: dict[str, np.ndarray]) -> np.ndarray:
    return np.column_stack([columns[f"start_{k}"] for k in ("theta", "phi", "dtheta", "dphi")])


def campaign_report(out: str | Path) -> Report:
    """The ``butterfly-mj campaign report`` report of the dataset folder ``out``."""
    manifest, columns = read_dataset(out)
    verdict = columns["verdict"].astype(str)
    attracted = verdict == "attracted"
    spec = spec_from_text(manifest["spec"], manifest["name"])
    axes, randoms = list(spec.rows), spec.random_columns
    tables = {n: survival_table(columns[n], attracted, binned=n in randoms) for n in axes}
    counts = {v: int(np.sum(verdict == v)) for v in VERDICTS}
    converge = columns["time_to_converge_s"][attracted]
    summary = {
        "name": manifest["name"],
        "timestep_s": spec.timestep(),  # None: the model's own (0.25 ms)
        "episodes": int(verdict.size),
        "attracted_fraction": float(attracted.mean()),
        "verdicts": counts,
        "survival": tables,
        "time_to_converge_median_s": float(np.nanmedian(converge)) if converge.size else None,
        "spec_sha256": manifest["spec_sha256"],
    }
    figures = {"campaign_survival.png": lambda: _plot_survival(tables, counts)}
    grid = [n for n in axes if n not in randoms and np.unique(columns[n]).size > 1]
    if len(grid) >= 2:
        names = (grid[0], grid[1])
        figures["campaign_heatmap.png"] = lambda: _plot_heatmap(
            columns[names[0]], columns[names[1]], attracted, names
        )
    if set(START_COLUMNS) <= set(axes):
        figures["campaign_roa.png"] = lambda: plot_start_slices(_start_states(columns), attracted)
    return Report(f"campaign report {manifest['name']}", summary, figures)


def compare_report(first: str | Path, second: str | Path) -> Report:
    """Agreement of the verdicts of two datasets of the same episodes (e.g. MuJoCo and the
    analytic unilateral loop, or two engines)."""
    (ma, a), (mb, b) = read_dataset(first), read_dataset(second)
    if not np.array_equal(a["episode"], b["episode"]):
        raise UserInputError(f"DIR_B {second}: holds other episodes than DIR_A {first}")
    va, vb = a["verdict"].astype(str), b["verdict"].astype(str)
    same_attracted = (va == "attracted") == (vb == "attracted")
    confusion = {x: {y: int(np.sum((va == x) & (vb == y))) for y in VERDICTS if np.any(vb == y)}
                 for x in VERDICTS if np.any(va == x)}  # fmt: skip
    summary = {
        "episodes": int(va.size),
        "same_spec": ma["spec_sha256"] == mb["spec_sha256"],
        "verdict_agreement": float(np.mean(va == vb)),
        "attracted_agreement": float(np.mean(same_attracted)),
        "confusion": confusion,
        "disagreeing_episodes": a["episode"][~same_attracted][:100].tolist(),
    }
    return Report("campaign compare", summary)
