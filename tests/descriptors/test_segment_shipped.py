"""The shipped segmenters load by family name and label held-out generated shapes well."""
from __future__ import annotations

import numpy as np
import pytest


@pytest.mark.parametrize("family,floor", [("airplanes", 0.85), ("chairs", 0.6)])
def test_shipped_segmenter_labels_a_held_out_shape(family, floor):
    from shapefam.datasets.families import make_shape
    from shapefam.descriptors import load_describer
    from shapefam.descriptors.segment import load_segmenter, shipped_segmenters
    from shapefam.eval.labeling import shape_labeling_accuracy
    from shapefam.geometry.sampling import points_at, sample_faces

    assert family in shipped_segmenters()
    seg = load_segmenter(family)
    assert seg.descriptor == f"learned:{family}" and seg.dim_ == 128
    shape = make_shape(family, 3100, rotate="so3")  # seeds 3000-3039 trained it
    assert seg.label_names == shape.label_names
    faces, bary = sample_faces(shape.mesh, 256, np.random.default_rng(0))
    points = points_at(shape.mesh, faces, bary)
    labels = seg.segment(shape.mesh, points, load_describer(family).describe(shape.mesh, points, faces))
    assert shape_labeling_accuracy(shape, labels) > floor
    # better than the most common label everywhere
    majority = np.full(len(labels), np.bincount(shape.labels, weights=shape.mesh.area_faces).argmax())
    assert shape_labeling_accuracy(shape, labels) > shape_labeling_accuracy(shape, majority) + 0.1
