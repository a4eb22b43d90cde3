"""New shapes from a generative model of corresponded points: sample, then assemble training parts.

``synthesize`` samples point clouds and part existences from any model with the
``sample(n, seed=)`` interface of :class:`~shapefam.bsm.model.BetaShapeMachine` (or the baselines
in :mod:`shapefam.bsm.baselines`) and turns each into a mesh by part assembly with embedded
deformation (:func:`shapefam.bsm.assemble.assemble_shape`), the thesis's synthesis procedure.
"""
from __future__ import annotations

from typing import Callable, Sequence

import numpy as np
import trimesh

from shapefam.bsm.assemble import AssembledShape, assemble_shape
from shapefam.bsm.data import CorrespondedShapes
from shapefam.errors import InputError


def centred_meshes(meshes: Sequence[trimesh.Trimesh], data: CorrespondedShapes) -> list[trimesh.Trimesh]:
    """The training meshes moved into the data's object-centred coordinates."""
    if len(meshes) != len(data):
        raise InputError(f"expected {len(data)} meshes, got {len(meshes)}", field="meshes")
    return [trimesh.Trimesh(np.asarray(m.vertices) - c, np.asarray(m.faces), process=False)
            for m, c in zip(meshes, data.centers)]


def assemble_samples(points, exists, data: CorrespondedShapes, meshes, face_labels, *, exclude=(),
                     deform: bool = True, progress: Callable | None = None) -> list[AssembledShape]:
    """A mesh for each sampled point cloud ``points`` (n, K, 3) with ``exists`` (n, L); ``meshes``
    are the training shapes' meshes in their own coordinates, ``face_labels`` their part labels."""
    moved = centred_meshes(meshes, data)
    train = np.nan_to_num(data.points)
    labels = [np.asarray(f, dtype=np.int64) for f in face_labels]
    items = range(len(points))
    out = []
    for i in (items if progress is None else progress(items, total=len(points), desc="assemble")):
        out.append(assemble_shape(np.nan_to_num(points[i]), np.asarray(exists[i], bool), data.point_labels, train,
                                  data.exists, moved, labels, exclude=exclude, deform=deform))
    return out


def synthesize(model, data: CorrespondedShapes, meshes, face_labels, n: int, *, seed=0, deform: bool = True,
               exclude=(), progress: Callable | None = None, **sample_options):
    """``n`` new meshes: ``model.sample(n, seed=seed, **sample_options)`` then part assembly.
    Returns ``(assembled shapes, sampled points (n, K, 3), sampled existences (n, L))``."""
    points, exists = model.sample(n, seed=seed, **sample_options)
    return assemble_samples(points, exists, data, meshes, face_labels, exclude=exclude, deform=deform,
                            progress=progress), points, exists
