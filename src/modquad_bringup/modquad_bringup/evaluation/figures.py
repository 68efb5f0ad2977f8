"""PNG figures of ``docs/results.md`` (matplotlib, Agg backend): every figure is drawn from the
data of one reproduce run, never from stored numbers.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from modquad_common.structure import FlightStructure
from modquad_opt.plot import draw_layout, mass_scale, pyplot

from .study import (
    ConvergenceCase,
    LargeRow,
    OptimalityRow,
    padded_histories,
    RankedLayout,
    RegimeResult,
    SampledStructure,
)


def fig3(layouts: Sequence[RankedLayout], path: Path) -> Path:
    plt = pyplot()
    columns = 4
    rows = int(np.ceil(len(layouts) / columns))
    fig, axes = plt.subplots(rows, columns, figsize=(2.2 * columns, 2.3 * rows))
    for ax in axes.ravel():
        ax.axis("off")
    for rank, (ax, layout) in enumerate(zip(axes.ravel(), layouts, strict=False), start=1):
        ax.axis("on")
        draw_layout(ax, layout.cells)
        value = "-inf (collinear)" if not np.isfinite(layout.fitness) else f"{layout.fitness:.3f}"
        ax.set_title(f"#{rank}: {value}", fontsize=9)
    fig.suptitle("Fig. 3: every layout of five equal 2 kg modules, ranked by fitness", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def fig5(cases: Sequence[ConvergenceCase], layout_generations: Sequence[int], path: Path) -> Path:
    """Per case: GA1 / GA2 median and range per generation; the default optimizer's best
    fitness against wall time (with the GA finals at their wall times); GA1 (first seed)
    layouts at ``layout_generations`` and the last.
    """
    from matplotlib.cm import ScalarMappable

    plt = pyplot()

    panels = len(layout_generations) + 1
    fig = plt.figure(figsize=(3.2 * panels, 7.0 * len(cases)))
    grid = fig.add_gridspec(
        2 * len(cases), 2 * panels, height_ratios=[1.3, 1.0] * len(cases), hspace=0.45, wspace=0.6
    )
    for c, case in enumerate(cases):
        runs = case.runs
        ga_values = {m: padded_histories(runs[m]) for m in ("ga1", "ga2")}
        best_default = float(np.median([r.result.fitness for r in runs["default"]]))
        ax = fig.add_subplot(grid[2 * c, :panels])
        for method, colour in (("ga1", "tab:blue"), ("ga2", "tab:orange")):
            values = ga_values[method]
            generations = np.arange(values.shape[1])
            finite = np.all(np.isfinite(values), axis=0)
            ax.plot(
                generations[finite],
                np.median(values[:, finite], axis=0),
                color=colour,
                label=f"{method.upper()} median of {values.shape[0]} seeds",
            )
            ax.fill_between(
                generations[finite],
                values[:, finite].min(axis=0),
                values[:, finite].max(axis=0),
                color=colour,
                alpha=0.25,
                label=f"{method.upper()} range",
            )
        ax.axhline(
            best_default,
            color="tab:green",
            linestyle="--",
            label="default optimizer, median final",
        )
        ax.set_xlabel("generation")
        ax.set_ylabel("best fitness")
        ax.set_title(
            f"{case.inventory} (n = {case.n}): best fitness per generation",
            fontsize=10,
        )
        ax.set_ylim(2.5 * best_default, best_default + 0.05 * abs(best_default))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
        ax_time = fig.add_subplot(grid[2 * c, panels + 1 :])
        lowest = best_default
        for run in runs["default"]:
            timeline = np.array(run.timeline)
            finite = np.isfinite(timeline[:, 1])
            ax_time.step(
                timeline[finite, 0],
                timeline[finite, 1],
                where="post",
                color="tab:green",
                alpha=0.7,
            )
            lowest = min(lowest, float(timeline[finite, 1].min()))
        ax_time.plot([], [], color="tab:green", label=f"default, {len(runs['default'])} seeds")
        for method, colour in (("ga1", "tab:blue"), ("ga2", "tab:orange")):
            finals = [r.result.fitness for r in runs[method]]
            lowest = min(lowest, min(finals))
            ax_time.scatter(
                [r.wall_time for r in runs[method]],
                finals,
                color=colour,
                s=16,
                label=f"{method.upper()} final at its wall time",
            )
        ax_time.set_xscale("log")
        ax_time.set_xlabel("wall time (s)")
        ax_time.set_ylabel("best fitness")
        ax_time.set_title("best fitness vs wall time", fontsize=10)
        margin = 0.05 * (best_default - lowest) + 1e-9
        ax_time.set_ylim(lowest - margin, best_default + margin)
        ax_time.grid(alpha=0.3)
        ax_time.legend(fontsize=7, loc="lower right")
        first = runs["ga1"][0].result
        masses = first.structure.masses
        norm, cmap = mass_scale(masses)
        last = len(first.best_cells_history) - 1
        shown = [g for g in layout_generations if g < last] + [last]
        layout_axes = []
        for p, g in enumerate(shown):
            ax_layout = fig.add_subplot(grid[2 * c + 1, 2 * p : 2 * p + 2])
            draw_layout(ax_layout, first.best_cells_history[g], cmap(norm(masses)))
            ax_layout.set_title(
                f"GA1 seed {runs['ga1'][0].seed}, G({g}): {first.best_fitness_history[g]:.2f}",
                fontsize=8,
            )
            layout_axes.append(ax_layout)
        fig.colorbar(
            ScalarMappable(norm=norm, cmap=cmap),
            ax=layout_axes,
            label="module mass (kg)",
            fraction=0.02,
            pad=0.01,
        )
    fig.suptitle("Fig. 5: convergence on case1 and case2", fontsize=12)
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path


def fig6(result: RegimeResult, structures: Sequence[SampledStructure], path: Path) -> Path:
    """Position error, attitude error and cumulative energy above hover against time for the
    traced structures of one regime (first seed).
    """
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(9, 8.5), sharex=True)
    for s, traces in sorted(result.traces.items()):
        label = f"{structures[s].label} ({structures[s].fitness:.1f})"
        axes[0].plot(traces.times, traces.position_error, label=label, linewidth=0.9)
        axes[1].plot(traces.times, np.degrees(traces.attitude_error), label=label, linewidth=0.9)
        axes[2].plot(traces.times, traces.energy_above_hover / 1e3, label=label, linewidth=0.9)
    axes[0].set_ylabel("position error (m)")
    axes[0].set_yscale("log")
    axes[1].set_ylabel("attitude error (deg)")
    axes[2].set_ylabel("energy above hover\n(1e3 N^2 s, from take-off end)")
    axes[2].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.axvline(result.figures[0][0].takeoff, color="grey", linestyle=":", linewidth=0.8)
    axes[0].legend(fontsize=8, title="structure (fitness)")
    fig.suptitle(
        f"Fig. 6: regime {result.regime.key} -- {result.regime.title}; noise seed "
        f"{result.seeds[0]}",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def fig_fitness_vs_energy(
    results: Sequence[RegimeResult], structures: Sequence[SampledStructure], path: Path
) -> Path:
    """Per regime: median rest-of-energy and attitude RMS against fitness (one point per
    structure).
    """
    plt = pyplot()
    fig, axes = plt.subplots(2, len(results), figsize=(3.6 * len(results), 6.4), squeeze=False)
    fitness = np.array([s.fitness for s in structures])
    for r, result in enumerate(results):
        rest = np.array([[f.energy.rest_integral for f in row] for row in result.figures])
        attitude = np.array([[f.attitude_rms for f in row] for row in result.figures])
        for ax, values, name in (
            (axes[0, r], rest, "energy above hover (N^2 s)"),
            (axes[1, r], np.degrees(attitude), "attitude RMS (deg)"),
        ):
            ax.errorbar(
                fitness,
                np.median(values, axis=1),
                yerr=[
                    np.median(values, axis=1) - values.min(axis=1),
                    values.max(axis=1) - np.median(values, axis=1),
                ],
                fmt="o",
                markersize=4,
                capsize=2,
            )
            ax.set_xlabel("fitness")
            ax.set_ylabel(name)
            ax.grid(alpha=0.3)
        axes[0, r].set_title(f"regime {result.regime.key}", fontsize=10)
    fig.suptitle(
        "Table I structures: flight figures against fitness (median, seed range)", fontsize=11
    )
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def fig7(rows: Sequence[OptimalityRow], large: Sequence[LargeRow], path: Path) -> Path:
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4))
    sizes = sorted({r.n for r in rows})
    styles = {
        "ga1": "tab:blue",
        "ga2": "tab:orange",
        "default": "tab:green",
        "exhaustive": "black",
    }
    for method, colour in styles.items():
        medians = [np.median([r.times[method] for r in rows if r.n == n]) for n in sizes]
        lows = [np.min([r.times[method] for r in rows if r.n == n]) for n in sizes]
        highs = [np.max([r.times[method] for r in rows if r.n == n]) for n in sizes]
        axes[0].plot(sizes, medians, marker="o", color=colour, label=method)
        axes[0].fill_between(sizes, lows, highs, color=colour, alpha=0.15)
    axes[0].set_yscale("log")
    axes[0].set_xlabel("n (modules)")
    axes[0].set_ylabel("wall time (s)")
    axes[0].set_title("planning time (median, range)")
    for method in ("ga1", "ga2", "default"):
        medians = [np.median([r.gaps[method] for r in rows if r.n == n]) for n in sizes]
        worst = [np.max([r.gaps[method] for r in rows if r.n == n]) for n in sizes]
        axes[1].plot(
            sizes,
            np.array(medians) * 100,
            marker="o",
            color=styles[method],
            label=f"{method} median",
        )
        axes[1].plot(
            sizes,
            np.array(worst) * 100,
            marker="x",
            linestyle="--",
            color=styles[method],
            label=f"{method} worst",
        )
    axes[1].set_xlabel("n (modules)")
    axes[1].set_ylabel("gap to exhaustive optimum (%)")
    axes[1].set_title("optimality")
    big = [row.n for row in large]
    for method in ("ga1", "ga2", "default"):
        axes[2].plot(
            big,
            [np.median(row.times[method]) for row in large],
            marker="o",
            color=styles[method],
            label=method,
        )
    axes[2].set_yscale("log")
    axes[2].set_xlabel("n (modules)")
    axes[2].set_ylabel("wall time (s)")
    axes[2].set_title("large n (median over seeds)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Fig. 7: time and optimality by n (heterogeneous inventories)", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def structures_overview(structures: Sequence[SampledStructure], path: Path) -> Path:
    """The Table I layouts drawn side by side, coloured by module mass."""
    plt = pyplot()
    norm, cmap = mass_scale(structures[0].structure.masses)
    columns = min(len(structures), 5)
    rows = int(np.ceil(len(structures) / columns))
    fig, axes = plt.subplots(rows, columns, figsize=(2.6 * columns, 2.8 * rows), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, sampled in zip(axes.ravel(), structures, strict=False):
        ax.axis("on")
        s: FlightStructure = sampled.structure
        draw_layout(ax, s.cells, cmap(norm(s.masses)))
        ax.set_title(f"{sampled.label}\n{sampled.fitness:.2f}", fontsize=8)
    fig.suptitle("Table I structures (case1), coloured by module mass", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
