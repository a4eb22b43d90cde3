"""Input shapes as the deformation model sees them: surface samples, descriptors, neighbourhoods."""
from __future__ import annotations

from typing import Callable

import numpy as np

from shapefam.correspond.meanfield import ShapeSamples, knn_within
from shapefam.errors import InputError
from shapefam.geometry.sampling import points_at, sample_faces
from shapefam.shape import Shape

DEFAULT_POINTS = 5000        # samples per shape (thesis: 5000)
DEFAULT_NEIGHBOURS = 20      # segmentation neighbourhood (thesis: 20)

# describe(shape, points (p, 3), faces (p,)) -> (p, d)
Describe = Callable[[Shape, np.ndarray, np.ndarray], np.ndarray]


def learned_features(describer, *, seed: int = 0) -> Describe:
    """A :data:`Describe` from a :class:`~shapefam.descriptors.describe.PointDescriber`."""
    def describe(shape: Shape, points: np.ndarray, faces: np.ndarray) -> np.ndarray:
        return describer.describe(shape.mesh, points, faces, seed=seed)
    return describe


def handcrafted_features(**settings) -> Describe:
    """A :data:`Describe` of spin images + PCA + SDF (:mod:`shapefam.descriptors.handcrafted`)."""
    from shapefam.descriptors.handcrafted import handcrafted_describer

    inner = handcrafted_describer(**settings)

    def describe(shape: Shape, points: np.ndarray, faces: np.ndarray) -> np.ndarray:
        return inner(shape, points)
    return describe


def sample_shape(shape: Shape, *, points: int = DEFAULT_POINTS, seed: int = 0, describe: Describe | None = None,
                 neighbours: int = DEFAULT_NEIGHBOURS, with_labels: bool = True) -> ShapeSamples:
    """Area-uniform samples of a mesh shape, their descriptors (when ``describe`` is given), their
    ``neighbours`` nearest samples, and the part label of each sample's face where the shape has
    face labels and ``with_labels`` (only an exemplar's are used by the model)."""
    if not isinstance(shape, Shape) or shape.mesh is None:
        raise InputError("needs a Shape with a mesh", field=f"shape {getattr(shape, 'name', '')!r}")
    if points < neighbours + 2:
        raise InputError(f"must exceed the neighbourhood size {neighbours} + 1, got {points}", field="points")
    rng = np.random.default_rng(seed)
    faces, bary = sample_faces(shape.mesh, points, rng)
    x = points_at(shape.mesh, faces, bary)
    feats = None
    if describe is not None:
        feats = np.asarray(describe(shape, x, faces), dtype=np.float64)
        if feats.shape[0] != points or feats.ndim != 2 or not np.isfinite(feats).all():
            raise InputError(f"descriptors must be a finite ({points}, d) array, got {feats.shape}",
                             field=f"shape {shape.name!r} descriptors")
    labels = None
    if with_labels and shape.labels is not None:
        labels = np.asarray(shape.labels)[faces].astype(np.int64)
    lo, hi = x.min(axis=0), x.max(axis=0)
    return ShapeSamples(points=x, features=feats, neighbours=knn_within(x, None, neighbours),
                        scale=float(np.linalg.norm(hi - lo)), faces=faces, bary=bary, labels=labels,
                        name=shape.name)
