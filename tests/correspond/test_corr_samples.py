"""Input shapes for the deformation model: samples, labels, descriptors, bad input."""
import numpy as np
import pytest
import trimesh

from shapefam.correspond.samples import handcrafted_features, sample_shape
from shapefam.datasets.families import make_shape
from shapefam.errors import InputError
from shapefam.shape import Shape


def test_samples_lie_on_the_mesh_with_their_face_labels_and_neighbours():
    shape = make_shape("tables", 3)
    s = sample_shape(shape, points=300, seed=1, neighbours=8)
    assert s.points.shape == (300, 3) and s.neighbours.shape == (300, 8)
    assert not np.any(s.neighbours == np.arange(300)[:, None])
    np.testing.assert_array_equal(s.labels, shape.labels[s.faces])
    _, dist, _ = trimesh.proximity.closest_point(shape.mesh, s.points[:50])
    assert np.all(dist < 1e-6)
    again = sample_shape(shape, points=300, seed=1, neighbours=8)
    np.testing.assert_array_equal(again.points, s.points)
    assert sample_shape(shape, points=300, seed=1, with_labels=False).labels is None


def test_descriptors_are_attached_and_checked():
    shape = make_shape("tables", 3)
    s = sample_shape(shape, points=60, describe=handcrafted_features(samples=500))
    assert s.features.shape[0] == 60 and np.isfinite(s.features).all()
    with pytest.raises(InputError, match="descriptors"):
        sample_shape(shape, points=60, describe=lambda sh, p, f: np.zeros((59, 4)))
    with pytest.raises(InputError, match="mesh"):
        sample_shape(Shape(points=np.zeros((10, 3))), points=60)
    with pytest.raises(InputError, match="points"):
        sample_shape(shape, points=10)
