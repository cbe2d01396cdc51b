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

__all__ = ["survival_table", "campaign_report", "compare_report", "versus_report", "MAX_VALUES",
           "BINS", "VERSUS_METRICS"]  # fmt: skip

MAX_VALUES = 12
BINS = 6


def _groups(values: np.ndarray, binned: bool) -> list[tuple[dict[str, float], np.ndarray]]:
    """(key, selection) per value of an axis column, or per equal-count bin (``binned``, or
    more than :data:`MAX_VALUES` distinct values)."""
    distinct = np.unique(values)
    if distinct.size <= MAX_VALUES and not binned:
        return [({"value": float(v)}, values == v) for v in distinct]
    bins = min(BINS, distinct.size)
    edges = np.quantile(values, np.linspace(0, 1, bins + 1))
    which = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, bins - 1)
    return [({"low": float(edges[b]), "high": float(edges[b + 1])}, which == b)
            for b in range(bins)]  # fmt: skip


def survival_table(
    values: np.ndarray, attracted: np.ndarray, *, binned: bool = False
) -> list[dict[str, Any]]:
    """Rows ``{value | low, high, n, attracted_fraction}`` of one axis column (``binned``: in
    equal-count bins, as for a random column)."""
    return [{**key, "n": int(sel.sum()), "attracted_fraction": float(attracted[sel].mean())}
            for key, sel in _groups(values, binned) if sel.any()]  # fmt: skip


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


#: What :func:`versus_report` compares per controller, each a median over the group's episodes
#: (the attracted fraction is a mean): survival, the final transverse norm, the chattering
#: (the torque's total variation per second over the judging window) and the peak torque.
VERSUS_METRICS = ("attracted_fraction", "transverse_norm_final", "torque_variation_per_s",
                  "torque_peak_Nm")  # fmt: skip


def _median(values: np.ndarray) -> float | None:
    finite = values[np.isfinite(values)]
    return float(np.median(finite)) if finite.size else None


def _versus_row(columns: dict[str, np.ndarray], sel: np.ndarray) -> dict[str, Any]:
    attracted = columns["verdict"][sel] == "attracted"
    row: dict[str, Any] = {"n": int(sel.sum()), "attracted_fraction": float(np.mean(attracted))}
    row.update({name: _median(columns[name][sel]) for name in VERSUS_METRICS[1:]})
    return row


def versus_report(dirs: list[str | Path]) -> Report:
    """Controllers compared on the same episodes: datasets of one spec run under different
    controllers (``campaign run SPEC --controller NAME``). Per axis column and value (or bin),
    each controller's :data:`VERSUS_METRICS`; which controller survives most per axis; a
    figure per axis.

    Raises
    ------
    UserInputError
        With fewer than two datasets, two of one controller, or datasets of other episodes.
    """
    if len(dirs) < 2:
        raise UserInputError("DIR: give two or more datasets of one spec under other controllers")
    sets = [read_dataset(d) for d in dirs]
    specs = [spec_from_text(m["spec"], m["name"]) for m, _ in sets]
    names = [spec.controller_kind for spec in specs]
    if len(set(names)) < len(names):
        raise UserInputError(f"DIR: two datasets of one controller ({', '.join(names)})")
    first = sets[0][1]
    for (_, columns), where in zip(sets[1:], dirs[1:], strict=True):
        same = [np.array_equal(columns[k], first[k]) for k in ("episode", *specs[0].rows)]
        if not all(same):
            raise UserInputError(f"DIR {where}: holds other episodes than {dirs[0]}")
    randoms = specs[0].random_columns
    by_axis: dict[str, list[dict[str, Any]]] = {}
    winners: dict[str, str] = {}
    for axis in specs[0].rows:
        groups = [(key, sel) for key, sel in _groups(first[axis], axis in randoms) if sel.any()]
        by_axis[axis] = [
            {**key, **{name: _versus_row(c, sel) for name, (_, c) in zip(names, sets, strict=True)}}
            for key, sel in groups
        ]
        mean = {n: np.mean([r[n]["attracted_fraction"] for r in by_axis[axis]]) for n in names}
        best = max(mean.values())
        winners[axis] = " = ".join(n for n in names if mean[n] >= best - 1e-12)
    summary = {
        "controllers": names,
        "episodes": int(first["episode"].size),
        "overall": {
            n: _versus_row(c, np.ones(c["episode"].size, bool))
            for n, (_, c) in zip(names, sets, strict=True)
        },  # fmt: skip
        "survival_winner_by_axis": winners,
        "by_axis": by_axis,
        "datasets": {
            n: {"dir": str(d), "name": m["name"], "spec_sha256": m["spec_sha256"]}
            for n, d, (m, _) in zip(names, dirs, sets, strict=True)
        },  # fmt: skip
    }
    figures = {f"versus_{axis.replace('.', '_')}.png": _versus_figure(axis, rows, names)
               for axis, rows in by_axis.items()}  # fmt: skip
    return Report("campaign versus", summary, figures)


def _versus_figure(axis: str, rows: list[dict[str, Any]], names: list[str]):
    """A deferred figure: the four metrics against the axis, one line per controller."""

    def draw():
        import matplotlib.pyplot as plt

        x = [r.get("value", 0.5 * (r.get("low", 0.0) + r.get("high", 0.0))) for r in rows]
        fig, axes = plt.subplots(1, 4, figsize=(14, 3.3), constrained_layout=True)
        labels = ("attracted fraction", "median |x_perp| final", "median torque TV [N m/s]",
                  "median peak torque [N m]")  # fmt: skip
        for ax, metric, label in zip(axes, VERSUS_METRICS, labels, strict=True):
            for name in names:
                y = [np.nan if r[name][metric] is None else r[name][metric] for r in rows]
                ax.plot(x, y, "o-", label=name)
            ax.set(xlabel=axis, ylabel=label)
            if metric != "attracted_fraction":
                ax.set_yscale("log")
        axes[0].set_ylim(-0.02, 1.02)
        axes[0].legend()
        return fig

    return draw
