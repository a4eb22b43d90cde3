"""Mesh labelling from point descriptors (thesis 3.1.6, after Kalogerakis et al. 2010).

A JointBoost classifier learns, on labelled training shapes, the part label of a surface point
from its descriptor (learned or hand-crafted: any ``(n, d)`` array). On a new mesh the
per-point probabilities are carried to the faces (each face averages the samples nearest its
centroid) and a multi-label graph cut (:func:`shapefam.geometry.graphcut.graphcut_faces`)
trades them against the cost of cutting the surface where it is flat:

    seg = DescriptorSegmenter().fit(train_descriptors, train_labels)
    face_labels = seg.segment(mesh, points, descriptors)      # (faces,) int

The thesis samples 256 points per shape and trains on half of each category.
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
from scipy.spatial import cKDTree

from shapefam.errors import InputError, check_array
from shapefam.io.atomic import atomic_open

__all__ = ["SegmenterConfig", "DescriptorSegmenter", "DESCRIPTOR_KINDS", "point_descriptors", "face_probabilities",
           "label_components", "load_segmenter", "shipped_segmenters"]

# What describes a segmenter's points: a learned network, the hand-crafted set (spin images,
# PCA, shape diameter), or both side by side.
DESCRIPTOR_KINDS = ("learned", "hand-crafted", "both")

FILE_KIND = "descriptor-segmenter"
SHIPPED_DIR = Path(__file__).resolve().parent.parent / "data" / "models" / "segmenters"


@dataclass(frozen=True)
class SegmenterConfig:
    """Settings of :class:`DescriptorSegmenter`.

    Attributes
    ----------
    rounds : int
        JointBoost rounds (shared stumps).
    num_thresholds : int
        Candidate thresholds per feature (quantiles of the training data).
    shrinkage : float
        Step applied to every stump, in (0, 1] (JointBoost's loss then never rises).
    smoothness : float
        Weight of the graph cut's boundary term against the unary ``-log p``; 0 gives the
        faces' most probable labels. The default was the best of 1-32 on validation chairs and
        near the best on airplanes (benchmarks/segmentation.py, docs/descriptors.md).
    neighbours : int
        Samples each face averages the probabilities of (inverse-distance weighted).
    """

    rounds: int = 300
    num_thresholds: int = 32
    shrinkage: float = 1.0
    smoothness: float = 8.0
    neighbours: int = 3

    def __post_init__(self):
        for name in ("rounds", "num_thresholds", "neighbours"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise InputError(f"must be a positive integer, got {v!r}", field=name)
        if not 0 < self.shrinkage <= 1:
            raise InputError(f"must lie in (0, 1], got {self.shrinkage!r}", field="shrinkage")
        if not self.smoothness >= 0:
            raise InputError(f"must be >= 0, got {self.smoothness!r}", field="smoothness")


def point_descriptors(kind: str, shape, points, faces=None, *, describer=None, views=None) -> np.ndarray:
    """(n, d) descriptors of surface ``points`` of a mesh ``shape`` for a segmenter of ``kind``
    (:data:`DESCRIPTOR_KINDS`). The learned part needs ``describer`` (a
    :class:`~shapefam.descriptors.describe.PointDescriber`); it reads ``views`` when they are
    already rendered (a view set's), else renders them at ``points`` (on ``faces``)."""
    from shapefam.descriptors.handcrafted import handcrafted_descriptors

    if kind not in DESCRIPTOR_KINDS:
        raise InputError(f"unknown descriptor kind {kind!r}; choose from {DESCRIPTOR_KINDS}", field="kind")
    parts = []
    if kind in ("learned", "both"):
        if describer is None:
            raise InputError(f"{kind!r} descriptors need a describer", field="describer")
        parts.append(describer.describe_views(views) if views is not None
                     else describer.describe(shape.mesh, points, faces))
    if kind in ("hand-crafted", "both"):
        parts.append(handcrafted_descriptors(shape, points))
    return np.concatenate(parts, axis=1)


def face_probabilities(mesh, points, probabilities, *, neighbours: int = 3) -> np.ndarray:
    """(faces, L): each face's label probabilities, the inverse-distance weighted mean of those of
    the ``neighbours`` samples nearest its centroid (the thesis "projects the per-point
    probabilities back to the nearest faces")."""
    pts = check_array("points", points, shape=(None, 3), dtype_kind="fiu", finite=True).astype(np.float64)
    prob = check_array("probabilities", probabilities, ndim=2, dtype_kind="f", finite=True)
    if len(prob) != len(pts):
        raise InputError(f"{len(prob)} rows of probabilities for {len(pts)} points", field="probabilities")
    if len(pts) == 0:
        raise InputError("no sample points", field="points")
    k = min(int(neighbours), len(pts))
    dist, nb = cKDTree(pts).query(np.asarray(mesh.triangles_center), k=k)
    dist, nb = dist.reshape(len(nb), k), nb.reshape(len(nb), k)
    scale = max(float(np.linalg.norm(np.ptp(pts, axis=0))), 1e-12)
    w = 1.0 / (dist / scale + 1e-3)  # the floor keeps a face on top of a sample finite
    w /= w.sum(axis=1, keepdims=True)
    return np.einsum("fk,fkl->fl", w, prob[nb])


def label_components(mesh, labels) -> np.ndarray:
    """(faces,) int segment ids: the connected pieces of equal label (faces joined across their
    shared edges). A labelling names parts ("leg"); a segmentation, as people draw them in the
    Princeton benchmark, cuts each leg out on its own."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    lab = check_array("labels", labels, shape=(len(mesh.faces),), dtype_kind="iu")
    adj = np.asarray(mesh.face_adjacency, dtype=np.int64).reshape(-1, 2)
    same = adj[lab[adj[:, 0]] == lab[adj[:, 1]]]
    n = len(lab)
    graph = coo_matrix((np.ones(len(same)), (same[:, 0], same[:, 1])), shape=(n, n))
    return connected_components(graph, directed=False)[1].astype(np.int64)


class DescriptorSegmenter:
    """Per-point JointBoost on descriptors, then graph cuts on the mesh's faces.

    Parameters
    ----------
    config : SegmenterConfig
    label_names : sequence of str, optional
        Names of labels ``0 .. L-1`` (kept in the saved file).
    descriptor : str, optional
        What made the training descriptors, kept in the saved file so new shapes are described
        the same way; the command line writes ``"<kind>:<model>"`` (kind ``learned``,
        ``hand-crafted`` or ``both``; model a network file or a shipped family name).
    """

    def __init__(self, config: SegmenterConfig = SegmenterConfig(), label_names: Sequence[str] | None = None,
                 descriptor: str | None = None):
        self.config = config
        self.label_names = tuple(label_names) if label_names is not None else None
        self.descriptor = descriptor
        self.boost_ = None
        self.num_labels_ = None
        self.dim_ = None

    # -- training -------------------------------------------------------------------------
    def fit(self, descriptors: Sequence[np.ndarray], labels: Sequence[np.ndarray], *,
            progress: Callable[[int, int], None] | None = None) -> "DescriptorSegmenter":
        """Learn from per-shape ``descriptors`` ``(n_i, d)`` and point ``labels`` ``(n_i,)``
        (``-1``: unlabelled, left out)."""
        from shapefam.descriptors.jointboost import JointBoost

        if len(descriptors) != len(labels) or not len(descriptors):
            raise InputError(f"{len(descriptors)} descriptor arrays for {len(labels)} label arrays",
                             field="labels")
        xs, ys = [], []
        for i, (d, y) in enumerate(zip(descriptors, labels)):
            d = check_array(f"descriptors[{i}]", d, ndim=2, dtype_kind="fiu", finite=True)
            y = check_array(f"labels[{i}]", y, shape=(len(d),), dtype_kind="iu")
            keep = y >= 0
            xs.append(d[keep].astype(np.float32))
            ys.append(y[keep].astype(np.int64))
        dims = {x.shape[1] for x in xs}
        if len(dims) != 1:
            raise InputError(f"descriptor arrays differ in width: {sorted(dims)}", field="descriptors")
        x, y = np.concatenate(xs), np.concatenate(ys)
        if len(np.unique(y)) < 2:
            raise InputError("the training points carry fewer than two labels", field="labels")
        num = int(y.max()) + 1
        if self.label_names is not None:
            if num > len(self.label_names):
                raise InputError(f"label {num - 1} has no name ({len(self.label_names)} names)", field="label_names")
            num = len(self.label_names)
        c = self.config
        self.boost_ = JointBoost(rounds=c.rounds, num_thresholds=c.num_thresholds, shrinkage=c.shrinkage,
                                 progress=progress).fit(x, y)
        self.num_labels_ = num
        self.dim_ = x.shape[1]
        return self

    def _check_fitted(self):
        if self.boost_ is None:
            raise InputError("the segmenter is not trained yet: call fit() or load one", field="segmenter")

    # -- inference ------------------------------------------------------------------------
    def point_probabilities(self, descriptors) -> np.ndarray:
        """(n, L) label probabilities of points; labels never seen in training get 0."""
        self._check_fitted()
        d = check_array("descriptors", descriptors, ndim=2, dtype_kind="fiu", finite=True)
        if d.shape[1] != self.dim_:
            raise InputError(f"descriptors have {d.shape[1]} columns, the segmenter was trained on {self.dim_}",
                             field="descriptors")
        p = self.boost_.predict_proba(d.astype(np.float32))
        out = np.zeros((len(d), self.num_labels_))
        out[:, np.asarray(self.boost_.classes_)] = p
        return out

    def segment(self, mesh, points, descriptors, *, graph_cuts: bool = True) -> np.ndarray:
        """(faces,) int labels of ``mesh`` from the descriptors of its surface ``points``.

        ``graph_cuts=False`` gives each face its most probable label instead (what the cut is
        measured against)."""
        from shapefam.geometry.graphcut import graphcut_faces

        probs = face_probabilities(mesh, points, self.point_probabilities(descriptors),
                                   neighbours=self.config.neighbours)
        if not graph_cuts or self.config.smoothness == 0:
            return np.argmax(probs, axis=1)
        return graphcut_faces(mesh, probs, smoothness=self.config.smoothness)

    # -- files ----------------------------------------------------------------------------
    def save(self, path) -> None:
        """Write the trained segmenter to an ``.npz`` (atomically)."""
        self._check_fitted()
        meta = {"kind": FILE_KIND, "config": asdict(self.config), "num_labels": self.num_labels_,
                "dim": self.dim_, "label_names": list(self.label_names) if self.label_names else None,
                "descriptor": self.descriptor}
        state = {f"boost_{k}": np.asarray(v) for k, v in self.boost_.state_dict().items()}
        with atomic_open(path, "wb") as fh:
            np.savez(fh, meta=np.array(json.dumps(meta)), **state)


def shipped_segmenters() -> dict[str, Path]:
    """Family name -> the segmenter shipped for it (``data/models/segmenters/<family>/segmenter.npz``)."""
    if not SHIPPED_DIR.is_dir():
        return {}
    return {p.parent.name: p for p in sorted(SHIPPED_DIR.glob("*/segmenter.npz"))}


def load_segmenter(path) -> DescriptorSegmenter:
    """Read a file written by :meth:`DescriptorSegmenter.save`, or a family name whose segmenter
    ships with the library (:func:`shipped_segmenters`)."""
    from shapefam.descriptors.jointboost import JointBoost

    shipped = shipped_segmenters()
    if isinstance(path, str) and path in shipped:
        path = shipped[path]

    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            state = {k[len("boost_"):]: z[k] for k in z.files if k.startswith("boost_")}
    except (OSError, KeyError, ValueError) as exc:
        raise InputError(f"not a readable segmenter file ({exc})", path=path) from exc
    if meta.get("kind") != FILE_KIND:
        raise InputError(f"not a segmenter file (kind {meta.get('kind')!r})", path=path, field="kind")
    seg = DescriptorSegmenter(SegmenterConfig(**meta["config"]), meta.get("label_names"), meta.get("descriptor"))
    seg.boost_ = JointBoost.from_state_dict(state)
    seg.num_labels_ = int(meta["num_labels"])
    seg.dim_ = int(meta["dim"])
    return seg
