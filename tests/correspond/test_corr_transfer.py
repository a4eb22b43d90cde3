"""Face labels from sample labels, the benchmark predictor, and the pictures."""
import numpy as np
import pytest
import trimesh

from shapefam.correspond.transfer import collection_predictor, face_labels
from shapefam.errors import InputError
from shapefam.shape import Shape


def test_face_labels_take_the_majority_of_nearby_samples():
    mesh = trimesh.creation.box(extents=(2, 1, 1))
    centres = mesh.triangles_center
    labels = (centres[:, 0] > 0).astype(int)
    # samples: the face centres themselves with their labels, plus one outlier near each face with the other label
    pts = np.concatenate([centres, centres + 1e-3])
    lab = np.concatenate([labels, 1 - labels])
    got = face_labels(mesh, np.concatenate([pts, centres - 1e-3]), np.concatenate([lab, labels]), votes=3)
    np.testing.assert_array_equal(got, labels)
    with pytest.raises(InputError):
        face_labels(mesh, pts, lab[:-1])


def test_collection_predictor_refuses_shapes_it_was_not_fitted_on():
    class Stub:
        def match_points(self, a, b, q):
            return q + b

    a, b = Shape(points=np.zeros((3, 3))), Shape(points=np.ones((3, 3)))
    predict = collection_predictor(Stub(), [a, b])
    np.testing.assert_array_equal(predict(a, b, np.zeros((2, 3))), np.ones((2, 3)))
    with pytest.raises(InputError, match="not fitted"):
        predict(a, Shape(points=np.ones((3, 3))), np.zeros((2, 3)))
