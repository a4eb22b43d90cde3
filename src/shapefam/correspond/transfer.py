"""From the model's sample-level answers to what a user scores and keeps: face labels and a
correspondence predictor for the benchmark protocol."""
from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy.spatial import cKDTree

from shapefam.errors import InputError
from shapefam.shape import Shape

DEFAULT_VOTES = 5


def face_labels(mesh, sample_points: np.ndarray, sample_labels: np.ndarray, *, votes: int = DEFAULT_VOTES,
                num_labels: int | None = None) -> np.ndarray:
    """(f,) int: each face takes the majority label of the ``votes`` samples nearest its centroid
    (ties: the nearer samples win, as they are counted with weight 1 + 1e-6 * rank).

    The thesis transfers point labels to faces with graph cuts (as Kim et al.); this plain vote is
    what the labelling accuracies in docs/correspond.md use.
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
