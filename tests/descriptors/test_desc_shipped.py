"""The shipped descriptor network loads, describes new shapes, and ranks true matches well above chance."""
from __future__ import annotations

import numpy as np
import pytest


def _normalized_ranks(describer, family, seed_a, seed_b, count=128):
    """For each feature point of A present on B: the rank, among B's samples by descriptor
    distance, of the sample nearest the true point or its mirror, over the number of samples."""
    from trimesh.proximity import closest_point

    from shapefam.datasets.families import FAMILIES, make_shape
    from shapefam.geometry.sampling import points_at, sample_faces

    a, b = make_shape(family, seed_a, rotate="so3"), make_shape(family, seed_b, rotate="so3")
    mirror = np.asarray(FAMILIES[family].feature_symmetry)
    both = np.flatnonzero(np.isfinite(a.feature_points).all(1) & np.isfinite(b.feature_points).all(1))
    faces, bary = sample_faces(b.mesh, count, np.random.default_rng(seed_b))
    cand = points_at(b.mesh, faces, bary)
    qa = describer.describe(a.mesh, a.feature_points[both], np.asarray(closest_point(a.mesh, a.feature_points[both])[2]))
    db = describer.describe(b.mesh, cand, faces)
    d = ((qa[:, None] - db[None]) ** 2).sum(-1)
    out = []
    for row, j in enumerate(both):
        hits = [int(np.argmin(np.linalg.norm(cand - b.feature_points[k], axis=1)))
                for k in {j, mirror[j]} if np.isfinite(b.feature_points[k]).all()]
        out.append(int((d[row] < d[row, hits].min()).sum()) / count)
    return out


@pytest.mark.parametrize("family", ["chairs", "airplanes"])
def test_shipped_network_ranks_true_matches_well_above_chance(family):
    from shapefam.descriptors import load_describer
    from shapefam.descriptors.describe import shipped_describers

    assert family in shipped_describers()
    describer = load_describer(family)
    assert describer.dim == 128 and describer.family == family and describer.views["up"] == "centroid"
    ranks = [r for s in (3000, 3002, 3004, 3006) for r in _normalized_ranks(describer, family, s, s + 1)]
    assert len(ranks) >= 8
    # chance puts the hit at the middle of the list (0.5)
    assert np.mean(ranks) < 0.3


def test_unknown_shipped_name_is_a_missing_file():
    from shapefam.descriptors import load_describer
    from shapefam.errors import InputError

    with pytest.raises(InputError, match="not found"):
        load_describer("teapots")
