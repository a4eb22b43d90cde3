"""A whole collection: structural groups, part templates per group, high-level templates per label,
and fuzzy point correspondences between any two shapes (thesis 3.2.2-3.2.3, Fig. 3.17).

``CollectionModel.fit`` clusters the shapes by deformation dissimilarity (affinity propagation),
learns one :class:`~shapefam.correspond.model.DeformationModel` per group from the group's
exemplar, then, for every part label, learns high-level templates by running the same mean-field
procedure on the groups' part templates of that label (segmentation updates omitted, as the
thesis says: the inputs are single parts). A part only one group has is carried to the top level
as it is.

Fuzzy correspondences: ``Q(U_t,p = k)`` is a sparse (samples x template points) matrix per shape.
Two shapes of one group correspond through their shared template points,
``P(a <-> b) = Q_a Q_b^T``; shapes of two groups through the high-level templates,
``P(a <-> b) = (Q_a M_g)(Q_b M_h)^T`` where ``M_g`` is the group templates' own fuzzy
correspondence with the high-level ones. A query point's match is the sample of the other shape
with the largest probability.

Labels: only the exemplars' ``ShapeSamples.labels`` are read (the thesis's manual
initialisation, a person segmenting one exemplar per group); every other shape's labels are
ignored, so they can be used to score the result.
"""
from __future__ import annotations

import logging
from dataclasses import replace
from typing import Callable, Sequence

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from shapefam.correspond import meanfield as mf
from shapefam.correspond.clustering import Clustering, cluster_shapes, dissimilarity_matrix
from shapefam.correspond.model import DeformationConfig, DeformationModel
from shapefam.errors import InputError

log = logging.getLogger(__name__)

CLUSTER_POINTS = 1000   # samples per shape used for the dissimilarity matrix
MAX_SPREAD = 8          # neighbour steps a query's correspondence may spread to meet the other shape's


def correspondence_matrix(state: mf.ShapeState, num_points: int, num_template: int) -> sp.csr_matrix:
    """(p, k) sparse Q(U_t,p = k) of one shape."""
    return sp.csr_matrix((state.corr, (state.pair_p, state.pair_k)), shape=(num_points, num_template))


def neighbour_kernel(neighbours: np.ndarray, offset: int = 0, size: int | None = None) -> sp.csr_matrix:
    """(k, k) sparse 0/1: each template point with itself and its neighbours N(k)."""
    k, n = neighbours.shape
    size = k + offset if size is None else size
    rows = np.repeat(np.arange(k), n + 1) + offset
    cols = np.concatenate([np.arange(k)[:, None], neighbours], axis=1).ravel() + offset
    return sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(size, size))


def _part_samples(templates: mf.Templates, label: int, neighbours: int) -> tuple[mf.ShapeSamples, np.ndarray]:
    """A group template's part ``label`` as an input 'shape' of the high-level step."""
    idx = np.flatnonzero(templates.labels == label)
    pts = templates.points[idx]
    feats = None if templates.features is None else templates.features[idx]
    scale = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))
    smp = mf.ShapeSamples(points=pts, features=feats, neighbours=mf.knn_within(pts, None, min(neighbours, len(idx) - 1)),
                          scale=max(scale, 1e-9), labels=np.full(len(idx), label, dtype=np.int64))
    return smp, idx


class CollectionModel:
    """Groups, group part templates and high-level part templates of a collection.

    Parameters
    ----------
    config : DeformationConfig, optional
        Settings of every group's deformation model.
    groups : (n,) int, optional
        Fixed group of each shape (skips clustering); the exemplar of each group is then its
        medoid under the deformation dissimilarity.
    preference : float, optional
        Affinity propagation preference (default: the median similarity); lower gives fewer groups.
    part_counts : (n,) int, optional
        Number of parts of each shape under an initial (e.g. automatic co-) segmentation; each
        group's exemplar is then a member with the most parts (the thesis's modified affinity
        propagation). Without it the exemplars are affinity propagation's own.
    top_assignment : {"hard", "fuzzy"}
        How a group template point maps to the high-level templates: to its most probable
        high-level point (default; on 12 generated chairs in their 3 fine classes, feature points
        across groups within 5 % of the diagonal: 72.0 % against 64.6 % fuzzy, the chained fuzzy
        maps blur corners inwards) or by its whole fuzzy correspondence.
    seed : int
    workers : int
        Processes for the shape-to-shape dissimilarity matrix, quadratic in the shapes
        (:func:`~shapefam.correspond.clustering.dissimilarity_matrix`; 40 chairs: 38.4 s in one
        process, 20.5 s with two workers); the results do not depend on it.

    Attributes (after ``fit``)
    --------------------------
    clustering_ : Clustering
    dissimilarity_ : (n, n) float
    group_models_ : list of DeformationModel, one per group
    top_templates_ : dict label -> Templates, the high-level part templates
    top_models_ : dict label -> (DeformationModel, list of group indices): the high-level model of
        each label, fitted on those groups' part templates (its states, in that order)
    group_to_top_ : list of (k_g, K_top) sparse, each group's template points to the high-level ones
    """

    def __init__(self, config: DeformationConfig | None = None, *, groups=None, preference: float | None = None,
                 part_counts=None, top_assignment: str = "hard", seed: int = 0, workers: int = 1):
        self.config = config
        self.workers = workers
        self.part_counts = part_counts
        self.top_assignment = top_assignment
        self.groups = groups
        self.preference = preference
        self.seed = seed

    def fit(self, samples: Sequence[mf.ShapeSamples], label_names: Sequence[str],
            progress: Callable | None = None) -> "CollectionModel":
        """Group the shapes, learn each group's templates from its exemplar and the high-level
        templates; ``samples[i].labels`` is read only where shape i becomes an exemplar (then it
        must be there). ``progress`` wraps the loop over groups."""
        if self.top_assignment not in ("hard", "fuzzy"):
            raise InputError(f"must be 'hard' or 'fuzzy', got {self.top_assignment!r}", field="top_assignment")
        samples = list(samples)
        n = len(samples)
        if n < 1:
            raise InputError("no shapes given", field="samples")
        rng = np.random.default_rng(self.seed)
        sub = [s.points[rng.choice(len(s.points), min(CLUSTER_POINTS, len(s.points)), replace=False)]
               for s in samples]
        self.dissimilarity_ = dissimilarity_matrix(sub, workers=self.workers) if n > 1 else np.zeros((1, 1))
        if self.groups is not None:
            g = np.asarray(self.groups, dtype=np.int64)
            if g.shape != (n,) or g.min() < 0:
                raise InputError(f"must be ({n},) non-negative group indices", field="groups")
            _, g = np.unique(g, return_inverse=True)
            ex = []
            for c in range(g.max() + 1):
                mem = np.flatnonzero(g == c)
                pick = mem
                if self.part_counts is not None:   # the members with the most parts, then the medoid
                    counts = np.asarray(self.part_counts)[mem]
                    pick = mem[counts == counts.max()]
                ex.append(int(pick[np.argmin(self.dissimilarity_[np.ix_(pick, mem)].sum(axis=1))]))
            self.clustering_ = Clustering(labels=g, exemplars=np.asarray(ex, dtype=np.int64))
        elif n == 1:
            self.clustering_ = Clustering(labels=np.zeros(1, dtype=np.int64), exemplars=np.zeros(1, dtype=np.int64))
        else:
            self.clustering_ = cluster_shapes(self.dissimilarity_, part_counts=self.part_counts,
                                              preference=self.preference, seed=self.seed)
        for e in self.clustering_.exemplars:
            if samples[e].labels is None:
                raise InputError("the exemplar of its group needs part labels", field=f"samples[{e}].labels")
        log.info("%d groups, exemplars %s", self.clustering_.n_clusters, self.clustering_.exemplars.tolist())

        self.label_names = tuple(label_names)
        self.group_models_ = []
        self._members = []
        groups = range(self.clustering_.n_clusters)
        for c in (groups if progress is None else progress(groups, total=self.clustering_.n_clusters)):
            mem = np.flatnonzero(self.clustering_.labels == c)
            ex = int(np.flatnonzero(mem == self.clustering_.exemplars[c])[0])
            grp = [s if i == ex else replace(s, labels=None) for i, s in enumerate(samples[j] for j in mem)]
            model = DeformationModel(self.config, seed=self.seed).fit(grp, ex, self.label_names)
            self.group_models_.append(model)
            self._members.append(mem)
        self._fit_top_level()
        self._num_points = [len(s.points) for s in samples]
        self._sample_trees = [cKDTree(s.points) for s in samples]
        self._shape_group = self.clustering_.labels.copy()
        self._index_in_group = np.empty(n, dtype=np.int64)
        for mem in self._members:
            self._index_in_group[mem] = np.arange(len(mem))
        self._samples = samples
        return self

    def _fit_top_level(self):
        cfg = self.config if self.config is not None else DeformationConfig()
        top_cfg = replace(cfg, factors=replace(cfg.factors, segmentation=False))
        self.top_templates_ = {}
        self.top_models_ = {}   # label -> (DeformationModel over the groups' parts, holder groups)
        blocks = {}   # label -> list over groups of (idx in group template, (n_idx, k_top) sparse) or None
        offsets = {}
        total = 0
        for lab in range(len(self.label_names)):
            holders = [g for g, m in enumerate(self.group_models_) if (m.templates_.labels == lab).any()]
            if not holders:
                continue
            parts = [_part_samples(self.group_models_[g].templates_, lab, cfg.template_neighbours) for g in holders]
            # initialise from the group part with the most template points
            first = int(np.argmax([len(p[1]) for p in parts]))
            count = len(parts[first][1])
            part_cfg = replace(top_cfg, template_points=count,
                               template_neighbours=min(cfg.template_neighbours, count - 1),
                               per_point=min(cfg.per_point, count), per_template=min(cfg.per_template, count))
            model = DeformationModel(part_cfg, seed=self.seed).fit([p[0] for p in parts], first, self.label_names)
            self.top_templates_[lab] = model.templates_
            self.top_models_[lab] = (model, holders)
            k_top = len(model.templates_.points)
            offsets[lab] = total
            total += k_top
            blocks[lab] = [(g, parts[i][1], correspondence_matrix(model.states_[i], len(parts[i][1]), k_top))
                           for i, g in enumerate(holders)]
        self.group_to_top_ = []
        for g, m in enumerate(self.group_models_):
            rows, cols, vals = [], [], []
            for lab, items in blocks.items():
                for gg, idx, mat in items:
                    if gg != g:
                        continue
                    coo = mat.tocoo()
                    if self.top_assignment == "hard":
                        best = np.asarray(mat.argmax(axis=1)).ravel()
                        coo = sp.coo_matrix((np.ones(len(best)), (np.arange(len(best)), best)), shape=mat.shape)
                    rows.append(idx[coo.row])
                    cols.append(coo.col + offsets[lab])
                    vals.append(coo.data)
            k_g = len(m.templates_.points)
            self.group_to_top_.append(sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                                                    shape=(k_g, total)))
        self._top_total = total
        kern = sp.csr_matrix((total, total))
        for lab, t in self.top_templates_.items():
            kern = kern + neighbour_kernel(t.neighbours, offsets[lab], total)
        self._top_kernel = kern.tocsr()
        self._group_kernels = [neighbour_kernel(m.templates_.neighbours) for m in self.group_models_]

    # ------------------------------------------------------------------ results
    def state(self, i: int) -> mf.ShapeState:
        g = self._shape_group[i]
        return self.group_models_[g].states_[self._index_in_group[i]]

    def point_label_probabilities(self, i: int) -> np.ndarray:
        """(p, L) float: Q(S), the probability of each part label for each sample of shape ``i``."""
        return np.array(self.state(i).seg, dtype=np.float64)

    def point_labels(self, i: int, method: str = "posterior") -> np.ndarray:
        """(p,) int: a part label for each sample of shape ``i``: the most probable under Q(S)
        (``"posterior"``, the thesis's), or the label of the nearest deformed template point
        (``"nearest"``: sharper at part boundaries where Q(U) is spread over two parts)."""
        if method == "posterior":
            return self.state(i).point_labels()
        if method == "nearest":
            g = self._shape_group[i]
            model = self.group_models_[g]
            d = model.deformed_templates(self._index_in_group[i])
            ok = mf.template_active(self.state(i), model.templates_)
            _, nk = cKDTree(d[ok]).query(self._samples[i].points)
            return model.templates_.labels[np.flatnonzero(ok)[nk]]
        raise InputError(f"must be 'posterior' or 'nearest', got {method!r}", field="method")

    def correspondence(self, i: int, *, top: bool) -> sp.csr_matrix:
        """Shape i's fuzzy correspondence with its group's template points, or (``top``) with the
        high-level template points."""
        g = self._shape_group[i]
        k_g = len(self.group_models_[g].templates_.points)
        q = correspondence_matrix(self.state(i), self._num_points[i], k_g)
        return q @ self.group_to_top_[g] if top else q

    def match_samples(self, a: int, b: int, sample_indices: np.ndarray) -> np.ndarray:
        """(q,) int: for samples of shape ``a``, the most probable corresponding sample of shape ``b``;
        -1 where there is none (the sample's part has no counterpart on ``b``)."""
        top = self._shape_group[a] != self._shape_group[b]
        qa = self.correspondence(a, top=top)[sample_indices]
        qb = self.correspondence(b, top=top)
        score = (qb @ qa.T).toarray()                     # (p_b, q)
        best = np.argmax(score, axis=0)
        # where the two fuzzy correspondences share no template point (sharp Q(U) on both
        # sides), let each query's mass spread to the neighbours of its template points until
        # it meets B's
        kernel = self._top_kernel if top else self._group_kernels[self._shape_group[a]]
        lost = np.flatnonzero(score.max(axis=0) <= 0)
        spread = qa[lost]
        for _ in range(MAX_SPREAD):
            if lost.size == 0:
                break
            spread = spread @ kernel
            s2 = (qb @ spread.T).toarray()
            found = s2.max(axis=0) > 0
            best[lost[found]] = np.argmax(s2[:, found], axis=0)
            lost, spread = lost[~found], spread[np.flatnonzero(~found)]
        best[lost] = -1
        return best

    def match_points(self, a: int, b: int, points_a: np.ndarray) -> np.ndarray:
        """(q, 3): where points on shape ``a`` (snapped to its nearest samples) lie on shape ``b``.
        A point whose part has no counterpart on ``b`` gets ``b``'s sample nearest to it (the
        collection is assumed consistently aligned)."""
        q = np.atleast_2d(np.asarray(points_a, dtype=np.float64))
        _, pa = self._sample_trees[a].query(q)
        m = self.match_samples(a, b, np.atleast_1d(pa))
        none = m < 0
        if none.any():
            m[none] = self._sample_trees[b].query(q[none])[1]
        return self._samples[b].points[m]
