"""The one layout drawing (modquad_opt.plot.draw_layout): squares, colours, view."""

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from modquad_opt.plot import draw_layout, mass_scale, PLAIN_FACE, pyplot  # noqa: E402

PLUS = np.array([[0, 1], [1, 0], [1, 1], [1, 2], [2, 1]])


@pytest.fixture
def ax():
    plt = pyplot()
    fig, ax = plt.subplots()
    yield ax
    plt.close(fig)


def squares(ax):
    return sorted(
        ((p.get_x(), p.get_y(), p.get_width(), p.get_height()) for p in ax.patches),
    )


def test_one_square_of_the_module_size_per_module_centred_on_it(ax):
    size = 0.4
    draw_layout(ax, PLUS * size, size=size)
    expected = sorted((x - 0.2, y - 0.2, size, size) for x, y in PLUS * size)
    np.testing.assert_allclose(squares(ax), expected)
    faces = {tuple(p.get_facecolor()) for p in ax.patches}
    assert len(faces) == 1 and np.allclose(list(faces)[0], _rgba(PLAIN_FACE))


def test_default_view_is_the_square_around_the_layout_with_one_module_of_margin(ax):
    cells = np.array([[0, 0], [1, 0], [2, 0], [3, 0]])  # 4 x 1: the square is set by x
    draw_layout(ax, cells)
    assert ax.get_xlim() == pytest.approx((-1.0, 4.0))
    assert ax.get_ylim() == pytest.approx((-2.5, 2.5))
    assert list(ax.get_xticks()) == [] and list(ax.get_yticks()) == []


def test_positions_in_three_dimensions_use_x_and_y_and_explicit_limits_are_kept(ax):
    positions = np.array([[0.0, 0.0, 5.0], [1.0, 0.0, -5.0]])
    draw_layout(ax, positions, limits=((-3.0, 3.0), (-2.0, 2.0)), ticks=True)
    assert ax.get_xlim() == (-3.0, 3.0) and ax.get_ylim() == (-2.0, 2.0)
    assert len(ax.patches) == 2 and len(ax.get_xticks()) > 0


def test_per_module_faces_edges_and_widths_follow_the_module_order(ax):
    masses = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    norm, cmap = mass_scale(masses)
    edges = ["black", "red", "black", "black", "black"]
    draw_layout(ax, PLUS, cmap(norm(masses)), edges=edges, widths=[0.5, 2.0, 0.5, 0.5, 0.5])
    for patch, mass, edge in zip(ax.patches, masses, edges, strict=True):
        np.testing.assert_allclose(patch.get_facecolor(), cmap(norm(mass)))
        np.testing.assert_allclose(patch.get_edgecolor(), _rgba(edge))
    assert [p.get_linewidth() for p in ax.patches] == [0.5, 2.0, 0.5, 0.5, 0.5]
    # the scale spans the masses: lightest at 0, heaviest at 1
    assert norm(1.0) == 0.0 and norm(5.0) == 1.0


def test_equal_masses_still_give_a_defined_scale():
    norm, _ = mass_scale([2.0, 2.0, 2.0])
    assert np.isfinite(norm(2.0))


def test_a_colour_list_of_the_wrong_length_is_refused(ax):
    with pytest.raises(ValueError, match="2 values for 5 modules"):
        draw_layout(ax, PLUS, ["red", "blue"])


def _rgba(name):
    from matplotlib.colors import to_rgba

    return to_rgba(name)
