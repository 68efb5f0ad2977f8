"""Figures of a plan: the layout (paper Fig. 5 insets) and the convergence curve (Fig. 5), a
re-plan's docking sequence, and the one layout drawing (:func:`draw_layout`) that every layout
in a modquad figure is drawn with (modquad_bringup's evaluation figures included).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from modquad_common.bounded_reader import display_path
from modquad_common.errors import ModquadError

from .planner import PlanResult

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.colors import Colormap, Normalize

    from modquad_opt.reconfigure.replan import Reconfiguration

#: Face of a module drawn without a mass colour (light blue).
PLAIN_FACE = "#8fb3d9"
#: Face of a passive module (max thrust 0) in a docking sequence.
PASSIVE_FACE = "lightgrey"


class PlotFileError(ModquadError):
    """The figure cannot be written (missing directory, no permission, unknown format)."""


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the Agg backend (files only, no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def mass_scale(masses: npt.ArrayLike) -> tuple[Normalize, Colormap]:
    """The colour scale of module masses (kg): viridis over [min, max] (a tiny span when all
    masses are equal, so the scale stays defined).
    """
    from matplotlib import colormaps
    from matplotlib.colors import Normalize

    masses = np.asarray(masses, dtype=float)
    low, high = float(masses.min()), float(masses.max())
    return Normalize(vmin=low, vmax=max(high, low + 1e-9)), colormaps["viridis"]


def draw_layout(
    ax: Axes,
    centres: npt.ArrayLike,
    faces: Any = PLAIN_FACE,
    *,
    size: float = 1.0,
    edges: Any = "black",
    widths: float | Sequence[float] = 0.5,
    limits: tuple[tuple[float, float], tuple[float, float]] | None = None,
    ticks: bool = False,
) -> None:
    """Draw a layout into ``ax``: one square of side ``size`` per module, seen from above.

    Parameters
    ----------
    ax : matplotlib Axes.
    centres : (n, 2) or (n, 3) module centres in the units of ``size`` (m for positions, 1 for
        cells); only x and y are used.
    faces, edges : one matplotlib colour name for every module, or a sequence of n colours
        (e.g. the rows of ``cmap(norm(masses))`` of :func:`mass_scale`).
    size : square side (m, or 1 for cells).
    widths : edge line width (points), one for all or n.
    limits : ((x_min, x_max), (y_min, y_max)) of the view; None = the smallest square around
        the layout with one module of margin on each side.
    ticks : keep the axis ticks (otherwise the axes show the layout only).
    """
    from matplotlib.patches import Rectangle

    xy = np.asarray(centres, dtype=float)
    xy = xy.reshape(0, 2) if xy.size == 0 else xy[:, :2]
    count = len(xy)
    faces, edges, widths = (_per_module(v, count) for v in (faces, edges, widths))
    for (x, y), face, edge, width in zip(xy, faces, edges, widths, strict=True):
        ax.add_patch(
            Rectangle(
                (x - size / 2, y - size / 2),
                size,
                size,
                facecolor=face,
                edgecolor=edge,
                linewidth=width,
            )
        )
    if limits is None:
        low, high = xy.min(axis=0) - size, xy.max(axis=0) + size
        centre, half = 0.5 * (low + high), 0.5 * float(np.max(high - low))
        limits = ((centre[0] - half, centre[0] + half), (centre[1] - half, centre[1] + half))
    ax.set_xlim(*limits[0])
    ax.set_ylim(*limits[1])
    ax.set_aspect("equal")
    if not ticks:
        ax.set_xticks([])
        ax.set_yticks([])


def _per_module(value: Any, count: int) -> list[Any]:
    """``value`` repeated ``count`` times when it is one colour / width, else as a list."""
    if isinstance(value, str | float | int):
        return [value] * count
    values = list(value)
    if len(values) != count:
        raise ValueError(f"{len(values)} values for {count} modules")
    return values


def plot_result(result: PlanResult, path: str | Path) -> Path:
    """Draw the layout (a square per module, coloured by mass with a colour bar, ids written in)
    and the best fitness per generation into ``path`` (any format matplotlib writes, e.g. PNG).
    """
    from matplotlib.cm import ScalarMappable

    plt = pyplot()
    s = result.structure
    fig, (ax_layout, ax_curve) = plt.subplots(
        1, 2, figsize=(11, 4.8), gridspec_kw={"width_ratios": [1.1, 1]}
    )
    norm, cmap = mass_scale(s.masses)
    size = s.module_size
    span = float(np.abs(s.positions[:, :2]).max() + size)
    draw_layout(
        ax_layout,
        s.positions,
        cmap(norm(s.masses)),
        size=size,
        widths=0.8,
        limits=((-span, span), (-span, span)),
        ticks=True,
    )
    for module, (x, y, _) in zip(s.modules, s.positions, strict=True):
        colour = "white" if norm(module.mass) < 0.6 else "black"
        ax_layout.text(x, y, module.id, ha="center", va="center", fontsize=7, color=colour)
    ax_layout.plot(0, 0, marker="+", color="red", markersize=12, mew=2, label="mass centre")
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
    plt = pyplot()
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
    norm, cmap = mass_scale([m.mass for m in specs.values()])
    limits = ((low[0] - 0.5, high[0] + 0.5), (low[1] - 0.5, high[1] + 0.5))
    fig, axes = plt.subplots(1, len(frames), figsize=(1.8 * len(frames), 2.4), squeeze=False)
    for ax, (layout, mover, title) in zip(axes[0], frames, strict=True):
        modules = [specs[module_id] for module_id in layout]
        draw_layout(
            ax,
            list(layout.values()),
            [PASSIVE_FACE if m.max_thrust == 0.0 else cmap(norm(m.mass)) for m in modules],
            edges=["red" if m.id == mover else "black" for m in modules],
            widths=[2.0 if m.id == mover else 0.5 for m in modules],
            limits=limits,
        )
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
