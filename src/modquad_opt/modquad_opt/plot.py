"""Figures of a plan: the layout (paper Fig. 5 insets) and the convergence curve (Fig. 5)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import ModquadError
from .files import display_path
from .planner import PlanResult


class PlotFileError(ModquadError):
    """The figure cannot be written (missing directory, no permission, unknown format)."""


def plot_result(result: PlanResult, path: str | Path) -> Path:
    """Draw the layout (a square per module, coloured by mass with a colour bar, ids written in)
    and the best fitness per generation into ``path`` (any format matplotlib writes, e.g. PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from matplotlib.patches import Rectangle

    s = result.structure
    fig, (ax_layout, ax_curve) = plt.subplots(1, 2, figsize=(11, 4.8), gridspec_kw={"width_ratios": [1.1, 1]})
    norm = Normalize(vmin=float(s.masses.min()), vmax=float(max(s.masses.max(), s.masses.min() + 1e-9)))
    cmap = plt.get_cmap("viridis")
    size = s.module_size
    for module, (x, y, _) in zip(s.modules, s.positions, strict=True):
        ax_layout.add_patch(
            Rectangle((x - size / 2, y - size / 2), size, size, facecolor=cmap(norm(module.mass)), edgecolor="black", linewidth=0.8)
        )
        colour = "white" if norm(module.mass) < 0.6 else "black"
        ax_layout.text(x, y, module.id, ha="center", va="center", fontsize=7, color=colour)
    ax_layout.plot(0, 0, marker="+", color="red", markersize=12, mew=2, label="mass centre")
    span = np.abs(s.positions[:, :2]).max() + size
    ax_layout.set_xlim(-span, span)
    ax_layout.set_ylim(-span, span)
    ax_layout.set_aspect("equal")
    ax_layout.set_xlabel("x (m)")
    ax_layout.set_ylabel("y (m)")
    ax_layout.legend(loc="upper right", fontsize=8)
    ax_layout.set_title(
        f"{s.n} modules, {result.settings.method}: fitness {result.fitness:.4g}, cond {result.condition:.3g}"
    )
    fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax_layout, label="module mass (kg)")
    history = np.asarray(result.best_fitness_history, dtype=float)
    finite = np.isfinite(history)
    generations = np.arange(history.size)
    ax_curve.plot(generations[finite], history[finite], marker="o", markersize=3)
    if not finite.all():
        ax_curve.annotate("earlier: -inf (collinear)", xy=(0.02, 0.02), xycoords="axes fraction", fontsize=8)
    ax_curve.set_xlabel("generation")
    ax_curve.set_ylabel("best fitness")
    ax_curve.set_title("convergence")
    ax_curve.grid(True, alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    try:
        fig.savefig(path, dpi=120)
    except OSError as error:
        reason = error.strerror or error
        raise PlotFileError(f"cannot write {display_path(path)}: {reason}") from None
    except ValueError as error:  # e.g. an extension matplotlib has no writer for
        raise PlotFileError(f"cannot write {display_path(path)}: {str(error)[:200]}") from None
    finally:
        plt.close(fig)
    return path
