"""Shape synthesis by part assembly (thesis 3.3.2, "Shape synthesis").

A generative model gives K consistently indexed points, each with a part label, and which parts
exist. For every existing part "we find parts in the training shapes whose corresponding points
are closest to the sampled point positions based on their average Euclidean distances. Then we
apply the embedded deformation method to preserve the local surface detail of the used mesh parts,
and deform them smoothly and conservatively towards the sampled points." The parts are cut from
the training meshes by their face labels and put together into one mesh; they are not stitched.
"""
from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np
import trimesh

from shapefam.errors import InputError, check_array
from shapefam.geometry.embedded_deformation import embedded_deform

__all__ = ["PartSource", "AssembledShape", "assemble_shape"]


@dataclass
class PartSource:
    """Where one part of a synthesized shape came from."""
    label: int
    shape: int              # index of the training shape the part was taken from
    distance: float         # mean Euclidean distance between its corresponding points and the sample's


@dataclass
class AssembledShape:
    """A synthesized mesh, the part label of each of its faces and where each part came from."""
    mesh: trimesh.Trimesh
    face_labels: np.ndarray   # (F,) int part label per face
    sources: list[PartSource]


def _check_inputs(sample_points, sample_exists, point_labels, train_points, train_exists,
                  meshes, face_labels, exclude):
    pts = check_array("sample_points", sample_points, shape=(None, 3), dtype_kind="f", finite=True)
    K = len(pts)
    exists = check_array("sample_exists", sample_exists, ndim=1, dtype_kind="b")
    L = len(exists)
    labels = check_array("point_labels", point_labels, shape=(K,), dtype_kind="iu")
    if K and (labels.min() < 0 or labels.max() >= L):
        bad = int(np.flatnonzero((labels < 0) | (labels >= L))[0])
        raise InputError(f"point {bad} has label {int(labels[bad])}, outside [0, {L})",
                         field="point_labels")
    train = check_array("train_points", train_points, shape=(None, K, 3), dtype_kind="f",
                        finite=True)
    T = len(train)
    t_exists = check_array("train_exists", train_exists, shape=(T, L), dtype_kind="b")
    if not isinstance(meshes, (list, tuple)) or len(meshes) != T:
        raise InputError(f"expected a list of {T} meshes (one per training shape)", field="meshes")
    if not isinstance(face_labels, (list, tuple)) or len(face_labels) != T:
        raise InputError(f"expected a list of {T} face label arrays", field="face_labels")
    f_labels = []
    for t, (mesh, fl) in enumerate(zip(meshes, face_labels)):
        if not isinstance(mesh, trimesh.Trimesh):
            raise InputError(f"expected a trimesh.Trimesh, got {type(mesh).__name__}",
                             field=f"meshes[{t}]")
        fl = check_array(f"face_labels[{t}]", fl, shape=(len(mesh.faces),), dtype_kind="iu")
        if len(fl) and (fl.min() < -1 or fl.max() >= L):
            raise InputError(f"labels must be -1 (unlabelled) or in [0, {L})",
                             field=f"face_labels[{t}]")
        f_labels.append(np.asarray(fl, dtype=np.int64))
    excluded = set()
    for t in exclude:
        if isinstance(t, bool) or not isinstance(t, numbers.Integral) or not 0 <= t < T:
            raise InputError(f"{t!r} is not a training shape index in [0, {T})", field="exclude")
        excluded.add(int(t))
    return (np.asarray(pts, np.float64), np.asarray(exists, bool), np.asarray(labels, np.int64),
            np.asarray(train, np.float64), np.asarray(t_exists, bool), f_labels, excluded)


def _submesh(mesh: trimesh.Trimesh, faces_mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces of the masked faces, keeping only the vertices they use (in order)."""
    faces = np.asarray(mesh.faces)[faces_mask]
    used, inverse = np.unique(faces, return_inverse=True)
    return np.asarray(mesh.vertices, np.float64)[used], inverse.reshape(faces.shape)


def drop_fragments(vertices: np.ndarray, faces: np.ndarray, min_fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """The part without its edge-connected pieces smaller than ``min_fraction`` of its area: the
    stray faces a segmentation gives a label at another part's boundary."""
    if min_fraction <= 0 or len(faces) == 0:
        return vertices, faces
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    adj = mesh.face_adjacency
    graph = coo_matrix((np.ones(len(adj)), (adj[:, 0], adj[:, 1])), shape=(len(faces), len(faces)))
    _, comp = connected_components(graph, directed=False)
    area = np.bincount(comp, weights=mesh.area_faces)
    keep = area[comp] >= min_fraction * area.sum()
    used, inverse = np.unique(faces[keep], return_inverse=True)
    return vertices[used], inverse.reshape(-1, 3)


def assemble_shape(sample_points, sample_exists, point_labels, train_points, train_exists,
                   meshes, face_labels, *, exclude=(), deform=True, num_nodes=100,
                   neighbours=20, min_fragment: float = 0.03) -> AssembledShape:
    """Assemble a mesh for a sampled point cloud from the closest training parts.

    Parameters
    ----------
    sample_points : (K, 3) float
        The sampled point positions.
    sample_exists : (L,) bool
        Which part labels exist in the sample.
    point_labels : (K,) int
        The part label in [0, L) of each point.
    train_points : (T, K, 3) float
        The same K points on each training shape, in its mesh's coordinates.
    train_exists : (T, L) bool
        Which parts each training shape has.
    meshes : list of T trimesh.Trimesh
    face_labels : list of T (F_t,) int
        Part label of each face; -1 (unlabelled) faces are never used.
    exclude : iterable of int, optional
        Training shapes not to take parts from (e.g. flawed segmentations).
    deform : bool, optional
        Move each part onto the sampled points by embedded deformation (thesis); False keeps the
        training parts as they are.
    num_nodes, neighbours : int, optional
        Deformation graph size and node neighbourhood (thesis: 100 and 20).
    min_fragment : float, optional
        Pieces of a cut part (edge-connected) with less than this fraction of its area are left
        out (:func:`drop_fragments`); the thesis removed shapes with flawed boundaries by hand.

    Returns
    -------
    AssembledShape
        Parts in increasing label order; ``sources`` says which training shape gave each part.

    Notes
    -----
    For an existing label ``l`` the candidates are the training shapes, not excluded, that have
    part ``l`` (``train_exists``) and at least one face labelled ``l``; the one with the smallest
    mean distance ``|train_points[t, k] - sample_points[k]|`` over the points ``k`` of label ``l``
    gives the part (the first such shape on a tie). Its faces of label ``l`` are deformed with
    ``sources = train_points[t, part points]`` and ``targets = sample_points[part points]``.
    """
    pts, exists, labels, train, t_exists, f_labels, excluded = _check_inputs(
        sample_points, sample_exists, point_labels, train_points, train_exists, meshes,
        face_labels, exclude)
    wanted = np.flatnonzero(exists)
    if len(wanted) == 0:
        raise InputError("no part exists in the sample", field="sample_exists")
    verts, faces, out_labels, sources = [], [], [], []
    offset = 0
    for label in wanted:
        label = int(label)
        part = np.flatnonzero(labels == label)
        if len(part) == 0:
            raise InputError(f"part {label} exists but no point has its label",
                             field="point_labels")
        candidates = [t for t in range(len(train)) if t not in excluded and t_exists[t, label]
                      and np.any(f_labels[t] == label)]
        if not candidates:
            raise InputError(f"part {label} exists in the sample but no training shape (not "
                             f"excluded) has faces with that label", field=f"label {label}")
        dist = [float(np.linalg.norm(train[t, part] - pts[part], axis=1).mean()) for t in candidates]
        best = int(np.argmin(dist))
        shape = candidates[best]
        v, f = drop_fragments(*_submesh(meshes[shape], f_labels[shape] == label), min_fragment)
        if deform:
            v = embedded_deform(v, train[shape, part], pts[part], num_nodes=num_nodes,
                                neighbours=neighbours)
        verts.append(v)
        faces.append(f + offset)
        offset += len(v)
        out_labels.append(np.full(len(f), label, dtype=np.int64))
        sources.append(PartSource(label=label, shape=shape, distance=dist[best]))
    mesh = trimesh.Trimesh(np.concatenate(verts), np.concatenate(faces), process=False)
    return AssembledShape(mesh, np.concatenate(out_labels), sources)
