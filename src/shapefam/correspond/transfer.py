"""From the model's sample-level answers to what a user scores and keeps: face labels and a
correspondence predictor for the benchmark protocol."""
from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy.spatial import cKDTree

from shapefam.errors import InputError
from shapefam.shape import Shape

DEFAULT_VOTES = 5
# Chosen on other collections than benchmarks/correspond.py's (benchmarks/correspond_smoothness.py:
# make_collection(F, 12, seed=1), automatic groups): the labelling of chairs / airplanes went from
# 92.4 / 91.6 % (the vote) to 97.0 / 96.4 % at 8 and 97.3 / 97.4 % at 16; 32 or 64 added at most
# 0.1 points.
DEFAULT_SMOOTHNESS = 16.0


def face_labels(mesh, sample_points: np.ndarray, sample_labels: np.ndarray, *, votes: int = DEFAULT_VOTES,
                num_labels: int | None = None) -> np.ndarray:
    """(f,) int: each face takes the majority label of the ``votes`` samples nearest its centroid
    (ties: the nearer samples win, as they are counted with weight 1 + 1e-6 * rank).

    The thesis transfers point labels to faces with graph cuts (as Kim et al.), which
    :func:`graphcut_face_labels` does; this plain vote is the simpler reading beside it.
    """
    pts = np.asarray(sample_points, dtype=np.float64)
    lab = np.asarray(sample_labels)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(lab) != len(pts):
        raise InputError(f"need (p, 3) points and (p,) labels, got {pts.shape} and {lab.shape}",
                         field="sample_points")
    k = min(votes, len(pts))
    _, nb = cKDTree(pts).query(np.asarray(mesh.triangles_center), k=k)
    nb = nb.reshape(len(mesh.faces), k)
    num_l = int(lab.max()) + 1 if num_labels is None else num_labels
    weight = 1.0 + 1e-6 * np.arange(k, 0, -1)
    tally = np.zeros((len(mesh.faces), num_l))
    np.add.at(tally, (np.repeat(np.arange(len(mesh.faces)), k), lab[nb].ravel()), np.tile(weight, len(mesh.faces)))
    return np.argmax(tally, axis=1)


def graphcut_face_labels(mesh, sample_points: np.ndarray, sample_probabilities: np.ndarray, *,
                         smoothness: float = DEFAULT_SMOOTHNESS, neighbours: int = 3) -> np.ndarray:
    """(f,) int: face labels from per-sample label probabilities (e.g. the CRF's Q(S)) by graph
    cuts, as the thesis transfers its point labels to faces (after Kim et al.): each face takes
    the probabilities of its nearest samples (:func:`shapefam.descriptors.segment.face_probabilities`),
    then :func:`shapefam.geometry.graphcut.graphcut_faces` smooths them along the surface."""
    from shapefam.descriptors.segment import face_probabilities
    from shapefam.geometry.graphcut import graphcut_faces

    probs = face_probabilities(mesh, sample_points, sample_probabilities, neighbours=neighbours)
    return graphcut_faces(mesh, probs, smoothness=smoothness)


def collection_predictor(model, shapes: Sequence[Shape]):
    """A ``predict(shape_a, shape_b, points_a) -> points_b`` over a fitted
    :class:`~shapefam.correspond.collection.CollectionModel`, for
    :func:`shapefam.eval.correspondence.collection_correspondence_errors`. ``shapes`` are the
    shapes the model was fitted on, in the same order (looked up by identity)."""
    index = {id(s): i for i, s in enumerate(shapes)}

    def predict(shape_a: Shape, shape_b: Shape, points_a: np.ndarray) -> np.ndarray:
        try:
            a, b = index[id(shape_a)], index[id(shape_b)]
        except KeyError:
            raise InputError("the model was not fitted on this shape", field="shape") from None
        return model.match_points(a, b, points_a)

    return predict
