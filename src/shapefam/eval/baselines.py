"""Trivial correspondence methods that set the floor any real method must beat.

Each returns a ``predict(shape_a, shape_b, points_a) -> points_b`` callable for
:func:`shapefam.eval.correspondence.collection_correspondence_errors`.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from shapefam.geometry.sampling import points_at, sample_faces
from shapefam.shape import Shape


def sample_surface(shape: Shape, count: int, rng: np.random.Generator) -> np.ndarray:
    """(count, 3) float: points uniform over a mesh's area, or uniformly chosen cloud points."""
    if not shape.is_mesh:
        return shape.points[rng.integers(0, len(shape.points), size=count)]
    return points_at(shape.mesh, *sample_faces(shape.mesh, count, rng))


def random_surface_predictor(seed: int | np.random.Generator = 0):
    """Predict a uniformly random surface point of B for every query (ignores A)."""
    rng = np.random.default_rng(seed)

    def predict(shape_a: Shape, shape_b: Shape, points_a: np.ndarray) -> np.ndarray:
        return sample_surface(shape_b, len(points_a), rng)

    return predict


def bbox_frame(shape: Shape) -> tuple[np.ndarray, float]:
    """(centre (3,), scale): the axis-aligned bounding box's centre and diagonal length."""
    b = shape.bounds
    diag = float(np.linalg.norm(b[1] - b[0]))
    return 0.5 * (b[0] + b[1]), (diag if diag > 0 else 1.0)


def closest_surface_points(shape: Shape, query: np.ndarray) -> np.ndarray:
    """(q, 3) float: the closest point of a mesh surface (or of a cloud) to each query point."""
    if shape.is_mesh:
        import trimesh.proximity

        closest, _, _ = trimesh.proximity.closest_point(shape.mesh, query)
        return np.asarray(closest, dtype=np.float64)
    _, idx = cKDTree(shape.points).query(query)
    return shape.points[idx]


def bbox_nearest_predictor():
    """Map A's points into B's frame by bounding-box normalisation, then take B's closest point.

    Both shapes are centred at their axis-aligned bounding-box centre and scaled by its diagonal;
    a query is carried from A's normalised frame into B's and snapped to B's surface. This is
    what "no method" gets from shapes that are consistently aligned; under random rotations the
    boxes stop agreeing, which is the point of running it both ways.
    """

    def predict(shape_a: Shape, shape_b: Shape, points_a: np.ndarray) -> np.ndarray:
        ca, sa = bbox_frame(shape_a)
        cb, sb = bbox_frame(shape_b)
        carried = (np.asarray(points_a, dtype=np.float64) - ca) / sa * sb + cb
        return closest_surface_points(shape_b, carried)

    return predict
