"""Area-uniform samples of a triangle surface, kept as (face, barycentric) pairs.

Kept as faces and barycentric coordinates rather than positions, a sample can be placed on any
mesh with the same faces: a posed and an unposed copy of a shape, a deformed one.
"""
from __future__ import annotations

import numpy as np

from shapefam.errors import InputError

__all__ = ["sample_faces", "points_at"]


def sample_faces(mesh, count: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Area-uniform surface samples as (faces (count,) int64, barycentric (count, 3) float64)."""
    v = np.asarray(mesh.vertices, dtype=np.float64)
    tri = v[np.asarray(mesh.faces)]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    if not area.sum() > 0:
        raise InputError("the mesh has no area to sample", field="mesh")
    faces = rng.choice(len(tri), size=count, p=area / area.sum()).astype(np.int64)
    r1, r2 = rng.random(count), rng.random(count)
    s = np.sqrt(r1)  # uniform in the triangle (Osada et al. 2002)
    bary = np.stack([1 - s, s * (1 - r2), s * r2], axis=1)
    return faces, bary


def points_at(mesh, faces: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """(n, 3) positions of face samples on ``mesh``."""
    tri = np.asarray(mesh.vertices, dtype=np.float64)[np.asarray(mesh.faces)[faces]]
    return np.einsum("ij,ijk->ik", bary, tri)
