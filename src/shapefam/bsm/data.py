"""The BSM's training data: corresponding point positions and part existences of a collection.

The thesis builds the BSM on the correspondences of its deformation model (3.3.2, C.3): "For each
deformed point, we find the surface point that is closest to its expected position", and a
point exists where its part template is active on the shape. Our collection model has part
templates per structural group and high-level templates per label across groups (3.2.3); the
BSM's K points are the high-level template points, so that every shape of every group is
described by the same points.

A high-level point k of label l reaches shape t of group g in two steps: its deformed position
in g's part template (from the high-level fit), interpolated between the nearest group template
points by inverse distance, is carried by those points' deformation onto the shape; the point is
then snapped to the shape's nearest surface sample. Coordinates are object-centred (the thesis's
origin at the centre of mass): each shape's sample mean is subtracted and kept in ``centers``.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
from scipy.spatial import cKDTree

from shapefam.correspond import meanfield as mf
from shapefam.errors import InputError

INTERPOLATION_POINTS = 4   # group template points a high-level point is interpolated between


@dataclass
class CorrespondedShapes:
    """``points`` (T, K, 3) object-centred positions of the K corresponding points (NaN where the
    part is absent), ``exists`` (T, L) bool part existence, ``point_labels`` (K,) the part of each
    point, ``centers`` (T, 3) what was subtracted from each shape, ``names`` and ``label_names``."""

    points: np.ndarray
    exists: np.ndarray
    point_labels: np.ndarray
    centers: np.ndarray
    names: tuple
    label_names: tuple

    def __post_init__(self):
        t, k = self.points.shape[:2]
        if self.points.shape != (t, k, 3) or self.exists.shape[0] != t or self.point_labels.shape != (k,) \
                or self.centers.shape != (t, 3) or len(self.names) != t \
                or len(self.label_names) != self.exists.shape[1]:
            raise InputError(f"inconsistent shapes: points {self.points.shape}, exists {self.exists.shape}, "
                             f"point_labels {self.point_labels.shape}, centers {self.centers.shape}, "
                             f"{len(self.names)} names, {len(self.label_names)} label names",
                             field="CorrespondedShapes")

    def __len__(self):
        return len(self.points)

    def subset(self, index) -> "CorrespondedShapes":
        index = np.asarray(index)
        return CorrespondedShapes(self.points[index], self.exists[index], self.point_labels, self.centers[index],
                                  tuple(self.names[i] for i in index), self.label_names)

    def save(self, path) -> Path:
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez(tmp, points=self.points, exists=self.exists, point_labels=self.point_labels,
                 centers=self.centers, names=np.asarray(self.names, dtype=str),
                 label_names=np.asarray(self.label_names, dtype=str))
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path) -> "CorrespondedShapes":
        path = Path(path)
        try:
            z = np.load(path, allow_pickle=False)
            return cls(z["points"], z["exists"].astype(bool), z["point_labels"].astype(np.int64), z["centers"],
                       tuple(str(n) for n in z["names"]), tuple(str(n) for n in z["label_names"]))
        except (OSError, ValueError, KeyError) as exc:
            raise InputError(f"not a corresponded-shapes file: {exc}", field=str(path)) from exc


def _group_template_points(model, group: int, shape_in_group: int, label: int):
    """Group ``group``'s template points of ``label``: their template coordinates and their
    deformed positions on one member shape."""
    gm = model.group_models_[group]
    idx = np.flatnonzero(gm.templates_.labels == label)
    return gm.templates_.points[idx], gm.deformed_templates(shape_in_group)[idx]


def from_collection(model, samples: Sequence[mf.ShapeSamples], names: Sequence[str] | None = None
                    ) -> CorrespondedShapes:
    """The high-level template points on every shape of a fitted
    :class:`~shapefam.correspond.collection.CollectionModel` (``samples`` as given to its fit)."""
    if not hasattr(model, "top_models_"):
        raise InputError("needs a fitted CollectionModel", field="model")
    samples = list(samples)
    labels_sorted = sorted(model.top_templates_)
    point_labels = np.concatenate([np.full(len(model.top_templates_[lab].points), lab) for lab in labels_sorted])
    num_labels = len(model.label_names)
    t_count = len(samples)
    k_count = len(point_labels)
    points = np.full((t_count, k_count, 3), np.nan)
    exists = np.zeros((t_count, num_labels), dtype=bool)
    centers = np.stack([s.points.mean(axis=0) for s in samples])
    offset = 0
    for lab in labels_sorted:
        top_model, holders = model.top_models_[lab]
        k_top = len(model.top_templates_[lab].points)
        cols = slice(offset, offset + k_top)
        offset += k_top
        for h, g in enumerate(holders):
            in_group = top_model.deformed_templates(h)      # high-level points in g's template frame
            for j, t in enumerate(np.flatnonzero(model.clustering_.labels == g)):
                state = model.state(int(t))
                if not state.active[lab]:
                    continue
                tmpl, deformed = _group_template_points(model, g, j, lab)
                n = min(INTERPOLATION_POINTS, len(tmpl))
                dist, nn = cKDTree(tmpl).query(in_group, k=n)
                dist, nn = dist.reshape(k_top, n), nn.reshape(k_top, n)
                w = 1.0 / np.maximum(dist, 1e-9)
                w /= w.sum(axis=1, keepdims=True)
                pos = (deformed[nn] * w[:, :, None]).sum(axis=1)
                _, snap = cKDTree(samples[t].points).query(pos)
                points[t, cols] = samples[t].points[snap] - centers[t]
                exists[t, lab] = True
    names = tuple(names) if names is not None else tuple(s.name or f"shape_{i}" for i, s in enumerate(samples))
    return CorrespondedShapes(points, exists, point_labels.astype(np.int64), centers, names, tuple(model.label_names))
