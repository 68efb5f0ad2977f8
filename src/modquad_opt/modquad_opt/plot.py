"""Figures of a plan: the layout (paper Fig. 5 insets) and the convergence curve (Fig. 5)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from modquad_common.bounded_reader import display_path
from modquad_common.errors import ModquadError

from .planner import PlanResult

if TYPE_CHECKING:
    from modquad_opt.reconfigure.replan import Reconfiguration


class PlotFileError(ModquadError):
    """The figure cannot be written (missing directory, no permission, unknown format)."""


def plot_result(result: PlanResult, path: str | Path) -> Path:
    """Draw the layout (a square per module, coloured by mass with a colour bar, ids written in)
    and the best fitness per generation into ``path`` (any format matplotlib writes, e.g. PNG).
    """
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from matplotlib.patches import Rectangle
    import matplotlib.pyplot as plt

    s = result.structure
    fig, (ax_layout, ax_curve) = plt.subplots(
        1, 2, figsize=(11, 4.8), gridspec_kw={"width_ratios": [1.1, 1]}
    )
    norm = Normalize(
        vmin=float(s.masses.min()), vmax=float(max(s.masses.max(), s.masses.min() + 1e-9))
    )
    cmap = plt.get_cmap("viridis")
    size = s.module_size
    for module, (x, y, _) in zip(s.modules, s.positions, strict=True):
        ax_layout.add_patch(
            Rectangle(
                (x - size / 2, y - size / 2),
                size,
                size,
                facecolor=cmap(norm(module.mass)),
                edgecolor="black",
                linewidth=0.8,
            )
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
        f"{s.n} modules, {result.settings.method}: fitness {result.fitness:.4g}, cond "
        f"{result.condition:.3g}"
    )
    fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax_layout, label="module mass (kg)")
    history = np.asarray(result.best_fitness_history, dtype=float)
    finite = np.isfinite(history)
    generations = np.arange(history.size)
    ax_curve.plot(generations[finite], history[finite], marker="o", markersize=3)
    if not finite.all():
        ax_curve.annotate(
            "earlier: -inf (collinear)", xy=(0.02, 0.02), xycoords="axes fraction", fontsize=8
        )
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


#: Most panels drawn in a docking-sequence strip (longer sequences show evenly spaced steps).
STRIP_MAX_PANELS = 16


def plot_sequence(result: Reconfiguration, path: str | Path) -> Path:
    """Draw a re-plan's docking sequence as a strip of small layouts into ``path``.

    ``result`` is a :class:`~modquad_opt.reconfigure.replan.Reconfiguration`. Panel 0 is the
    current layout, panel k the structure after step k (the module of the step outlined in red,
    passive modules grey, the rest coloured by mass), titled with the step and its hover margin
    (N).
    """
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.colors import Normalize
    from matplotlib.patches import Rectangle
    import matplotlib.pyplot as plt

    specs = {m.id: m for m in result.current.modules} | {m.id: m for m in result.modules}
    current = result.current
    placed: dict[str, tuple[int, ...]] = {
        m.id: tuple(c) for m, c in zip(current.modules, current.cells.tolist(), strict=True)
    }
    frames: list[tuple[dict[str, tuple[int, ...]], str | None, str]] = [
        (dict(placed), None, "current")
    ]
    for k, step in enumerate(result.sequence.steps, start=1):
        if step.kind == "drop":
            placed.pop(step.module_id)
        else:
            assert step.to_cell is not None  # only a drop has no target cell
            placed[step.module_id] = step.to_cell
        title = f"{k}: {step.kind} {step.module_id}\n{step.hover_margin:.1f} N"
        frames.append((dict(placed), step.module_id, title))
    if len(frames) > STRIP_MAX_PANELS:
        keep = np.unique(np.linspace(0, len(frames) - 1, STRIP_MAX_PANELS).round().astype(int))
        frames = [frames[k] for k in keep]
    every = np.array([c for layout, _, _ in frames for c in layout.values()])
    low, high = every.min(axis=0) - 1, every.max(axis=0) + 1
    masses = [m.mass for m in specs.values()]
    norm = Normalize(vmin=min(masses), vmax=max(max(masses), min(masses) + 1e-9))
    cmap = plt.get_cmap("viridis")
    fig, axes = plt.subplots(1, len(frames), figsize=(1.8 * len(frames), 2.4), squeeze=False)
    for ax, (layout, mover, title) in zip(axes[0], frames, strict=True):
        for module_id, (x, y) in layout.items():
            spec = specs[module_id]
            face = "lightgrey" if spec.max_thrust == 0.0 else cmap(norm(spec.mass))
            edge, width = ("red", 2.0) if module_id == mover else ("black", 0.5)
            square = Rectangle((x - 0.5, y - 0.5), 1, 1, facecolor=face, edgecolor=edge, lw=width)
            ax.add_patch(square)
        ax.set_xlim(low[0] - 0.5, high[0] + 0.5)
        ax.set_ylim(low[1] - 0.5, high[1] + 0.5)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(title, fontsize=7)
    fig.suptitle(
        f"docking sequence: {len(result.sequence.steps)} steps, worst hover margin "
        f"{result.sequence.worst_margin:.1f} N",
        fontsize=9,
    )
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
