"""Pictures of a fitted collection: the segmentation of every shape by group, and the point
correspondences of one pair."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def segmentation_png(shapes, groups, exemplars, path, *, columns: int = 6, cell: float = 2.0, dpi: int = 110) -> Path:
    """A grid of ``shapes`` (their ``labels`` being the predicted face labels), ordered by group,
    each titled with its name, group and whether it is its group's exemplar."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from shapefam.datasets.families.gallery import draw_shape

    shapes = list(shapes)
    groups = np.asarray(groups)
    order = np.lexsort((np.arange(len(shapes)), groups))
    rows = max(1, int(np.ceil(len(shapes) / columns)))
    fig, axes = plt.subplots(rows, columns, figsize=(cell * columns, cell * rows + 0.3), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, i in zip(axes.ravel(), order):
        s = shapes[i]
        mark = " (exemplar)" if i in exemplars else ""
        draw_shape(ax, s, title=f"{s.name}\ngroup {groups[i]}{mark}")
    fig.suptitle("predicted part labels (exemplars: labels given)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return Path(path)


def matches_png(model, shapes, samples, a: int, b: int, path, *, points: int = 600) -> Path:
    """Shape ``a``'s samples coloured by position and shape ``b``'s coloured by their most probable
    match on ``a`` under the fitted :class:`~shapefam.correspond.collection.CollectionModel`."""
    from shapefam.descriptors.plots import correspondence_png

    rng = np.random.default_rng(0)
    pa = rng.choice(len(samples[a].points), min(points, len(samples[a].points)), replace=False)
    pb = rng.choice(len(samples[b].points), min(points, len(samples[b].points)), replace=False)
    # each of B's samples takes the colour of the A sample it matches best
    from scipy.spatial import cKDTree

    match = model.match_samples(b, a, pb)
    tree_pts = samples[a].points[pa]
    has = match >= 0
    # a match outside A's drawn subset takes the colour of the drawn point nearest to it
    _, match_b = cKDTree(tree_pts).query(samples[a].points[np.maximum(match, 0)])
    same = model.clustering_.labels[a] == model.clustering_.labels[b]
    how = "through their group's templates" if same else "across groups, through the high-level templates"
    title = f"fuzzy correspondences of the CRF deformation model, {how}"
    if not has.all():
        title += "; black: no counterpart part on the left shape"
    correspondence_png(shapes[a], tree_pts, shapes[b], samples[b].points[pb], match_b, path, title=title,
                       unmatched=~has)
    return Path(path)
