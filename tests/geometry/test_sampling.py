"""Area-uniform face samples: on the surface, in proportion to area, reproducible, bad input refused."""
import numpy as np
import pytest
import trimesh

from shapefam.errors import InputError
from shapefam.geometry.sampling import points_at, sample_faces


def test_samples_follow_area_and_lie_on_their_faces():
    # two triangles, the second four times the area of the first
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 1], [4, 0, 1], [2, 2, 1]], float)
    mesh = trimesh.Trimesh(v, [[0, 1, 2], [3, 4, 5]], process=False)
    faces, bary = sample_faces(mesh, 20000, np.random.default_rng(0))
    assert np.isclose(bary.sum(1), 1).all() and (bary >= 0).all()
    assert abs(np.mean(faces == 1) - 0.8) < 0.02
    p = points_at(mesh, faces, bary)
    assert np.allclose(p[faces == 0, 2], 0) and np.allclose(p[faces == 1, 2], 1)
    again = sample_faces(mesh, 20000, np.random.default_rng(0))
    assert np.array_equal(again[0], faces) and np.array_equal(again[1], bary)


def test_a_mesh_without_area_is_refused():
    flat = trimesh.Trimesh(np.zeros((3, 3)), [[0, 1, 2]], process=False)
    with pytest.raises(InputError, match="area"):
        sample_faces(flat, 5, np.random.default_rng(0))
