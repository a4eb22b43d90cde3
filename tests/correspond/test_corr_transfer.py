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


def test_graphcut_face_labels_clean_up_noisy_sample_probabilities():
    from shapefam.correspond.transfer import graphcut_face_labels
    from shapefam.descriptors.segment import face_probabilities

    mesh = trimesh.creation.box(extents=(2, 1, 1)).subdivide().subdivide().subdivide()
    rng = np.random.default_rng(0)
    pts, faces = trimesh.sample.sample_surface(mesh, 600, seed=1)
    truth_pts = (np.asarray(pts)[:, 0] > 0).astype(int)
    p_right = np.clip(0.5 + 0.3 * (2 * truth_pts - 1) + rng.normal(0, 0.35, len(pts)), 0.01, 0.99)
    prob = np.column_stack([1 - p_right, p_right])
    truth = (np.asarray(mesh.triangles_center)[:, 0] > 0).astype(int)
    w = np.asarray(mesh.area_faces)
    vote = face_labels(mesh, pts, np.argmax(prob, 1), votes=1)
    cut = graphcut_face_labels(mesh, pts, prob, smoothness=2.0)
    acc = lambda lab: float(np.sum(w * (lab == truth)) / w.sum())
    assert acc(cut) > acc(vote) and acc(cut) > 0.95
    # no smoothness: each face's most probable label
    np.testing.assert_array_equal(graphcut_face_labels(mesh, pts, prob, smoothness=0.0),
                                  np.argmax(face_probabilities(mesh, pts, prob), 1))
