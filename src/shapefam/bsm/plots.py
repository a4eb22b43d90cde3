"""Pictures of BSM samples: each sampled point cloud coloured by the part its points come from
(thesis Fig. 3.23) above the mesh assembled from it (Fig. 3.26)."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def samples_png(shapes, points, point_labels, path, *, columns: int = 6, cell: float = 2.0, dpi: int = 110) -> Path:
    """``shapes`` (AssembledShape list) with ``points`` (n, K, 3) the samples they came from."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from shapefam.datasets.families.gallery import draw_shape
    from shapefam.shape import Shape

    n = len(shapes)
    columns = max(1, min(columns, n))
    blocks = int(np.ceil(n / columns))
    fig, axes = plt.subplots(2 * blocks, columns, figsize=(cell * columns, 2 * cell * blocks + 0.3), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    labels = np.asarray(point_labels)
    for i, s in enumerate(shapes):
        r, c = divmod(i, columns)
        ok = np.isfinite(points[i][:, 0])
        draw_shape(axes[2 * r, c], Shape(points=points[i][ok], labels=labels[ok], name=f"sample {i}"),
                   title=f"sample {i}: BSM points")
        draw_shape(axes[2 * r + 1, c], Shape(mesh=s.mesh, labels=s.face_labels, name=f"sample {i}"),
                   title="assembled from parts")
    fig.suptitle("Beta Shape Machine samples (colour: part)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return Path(path)
