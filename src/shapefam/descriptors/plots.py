"""Pictures of point correspondences (thesis Fig. 3.4): matched points share a colour.

Shape A's points are coloured by where they lie (their position in A's bounding box as RGB);
each point of B takes the colour of the point of A it is matched to. A good descriptor paints B
with the same smooth colour field as A; noise shows as speckle.
"""
from __future__ import annotations

import numpy as np

__all__ = ["position_colours", "correspondence_png"]


def position_colours(points: np.ndarray) -> np.ndarray:
    """(n, 3) RGB in [0.1, 0.9] from each point's position in the points' bounding box."""
    p = np.asarray(points, dtype=np.float64)
    lo, hi = p.min(0), p.max(0)
    return 0.1 + 0.8 * (p - lo) / np.maximum(hi - lo, 1e-12)


def _panel(ax, shape, points, colours, title, azimuth, elevation):
    from shapefam.datasets.families.gallery import _view, draw_shape

    draw_shape(ax, type(shape)(mesh=shape.mesh, points=shape.points, name=shape.name), azimuth=azimuth,
               elevation=elevation)
    for coll in ax.collections:  # one light grey under the points, so their colours read
        coll.set_facecolor((0.86, 0.86, 0.86))
        coll.set_edgecolor((0.80, 0.80, 0.80))
    V = _view(azimuth, elevation)
    q = np.asarray(points) @ V.T
    order = np.argsort(q[:, 2])
    ax.scatter(q[order, 0], q[order, 1], s=9, c=colours[order], linewidths=0, zorder=4)
    ax.set_title(title, fontsize=8)


def correspondence_png(shape_a, points_a, shape_b, points_b, match_b, path, *, azimuth=35.0,
                       elevation=20.0, title: str | None = None, dpi=120, unmatched=None) -> None:
    """Write a two-panel PNG: A's points coloured by position, B's by their matched A point.

    Parameters
    ----------
    shape_a, shape_b : Shape
        Meshes (drawn faded under the points), in the pose the points are given in.
    points_a : (n, 3) float and points_b : (m, 3) float
    match_b : (m,) int
        Index into ``points_a`` of each point of B's match.
    unmatched : (m,) bool, optional
        B's points without a match, drawn black.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = position_colours(points_a)
    fig, axes = plt.subplots(1, 2, figsize=(7, 3.6))
    _panel(axes[0], shape_a, points_a, colours, f"{shape_a.name} (colour = position)", azimuth, elevation)
    colours_b = colours[np.asarray(match_b)]
    if unmatched is not None:
        colours_b[np.asarray(unmatched, dtype=bool)] = 0.0
    _panel(axes[1], shape_b, points_b, colours_b, f"{shape_b.name} (colour of its match)", azimuth, elevation)
    if title:
        import textwrap

        fig.suptitle(textwrap.fill(title, 100), fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def labelled_shapes_png(columns: dict, path, *, title: str | None = None, cell: float = 2.3, dpi=100) -> None:
    """A grid of labelled meshes: one column per entry of ``columns`` (its name over the first
    row, e.g. "truth", "learned"), one row per shape; each value is a list of Shapes whose
    ``labels`` colour their faces (the same part, the same colour)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from shapefam.datasets.families.gallery import draw_shape

    names = list(columns)
    rows = max(len(v) for v in columns.values())
    fig, axes = plt.subplots(rows, len(names), figsize=(cell * len(names), cell * rows), squeeze=False)
    for col, name in enumerate(names):
        for row in range(rows):
            ax = axes[row, col]
            ax.axis("off")
            if row < len(columns[name]):
                s = columns[name][row]
                draw_shape(ax, s, title=f"{s.name}\n{name}" if row == 0 else s.name)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
