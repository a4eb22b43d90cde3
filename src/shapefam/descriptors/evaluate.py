"""Scoring point descriptors on a view set (thesis 3.1.5): CMC and correspondence accuracy.

For every ordered pair (A, B) and every feature point present on both, A's descriptor at the
feature point is the query and B's points are the candidates. CMC ranks the candidates by
descriptor distance (:func:`shapefam.eval.cmc.match_ranks`); correspondence accuracy takes the
nearest candidate as the predicted match and scores its 3D distance to B's true feature point
over the unposed bounding-box diagonal (the Princeton protocol, :mod:`shapefam.eval.correspondence`).
The symmetric variants also accept the mirror feature point.

Two candidate sets (``candidates``):

* ``"samples"`` (default): B's area-uniform surface samples only. The hit is the sample nearest
  to the true point, and any sample within ``hit_radius`` (of B's diagonal) of it. The generated
  families put their feature points on mesh corners and edges, while random samples fall inside
  faces, so a candidate set that holds the exact feature points rewards telling corners from
  faces rather than telling corresponding points apart; samples only removes that shortcut.
* ``"samples+features"``: the samples plus B's exact feature points, the true one the only hit.

Any descriptor works: pass one ``(n + k', d)`` array per shape, rows ordered as
:func:`candidate_points` orders them (samples, then present feature points).
"""
from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy.spatial import cKDTree

from shapefam.errors import InputError
from shapefam.eval.cmc import cmc_from_ranks, match_ranks
from shapefam.eval.correspondence import (correspondence_accuracy, correspondence_errors,
                                          nearest_in_descriptor_space)

__all__ = ["candidate_points", "candidate_views", "feature_index", "score_descriptors", "summary",
           "REPORT_RANKS", "REPORT_THRESHOLDS"]

REPORT_RANKS = (1, 5, 10, 25)
REPORT_THRESHOLDS = (0.05, 0.1, 0.25)


def candidate_points(shape) -> np.ndarray:
    """(n + k', 3): a view-set shape's samples, then its present feature points."""
    return np.concatenate([shape.points, shape.feature_points[shape.feature_valid]], axis=0)


def candidate_views(shape) -> np.ndarray:
    """(n + k', V, S, S) uint8: the views of :func:`candidate_points`, in the same order."""
    return np.concatenate([shape.views, shape.feature_views[shape.feature_valid]], axis=0)


def feature_index(shape) -> np.ndarray:
    """(k,) int: the candidate index of each feature point, -1 where missing."""
    idx = np.full(len(shape.feature_valid), -1, np.int64)
    idx[shape.feature_valid] = len(shape.points) + np.arange(int(shape.feature_valid.sum()))
    return idx


def score_descriptors(shapes: Sequence, descriptors: Sequence[np.ndarray], *, feature_symmetry=None,
                      candidates: str = "samples", hit_radius: float = 0.02, max_rank: int = 100,
                      thresholds=np.linspace(0.0, 0.25, 26)) -> dict:
    """CMC and correspondence-accuracy curves of descriptors of view-set shapes.

    Parameters
    ----------
    shapes : list of :class:`shapefam.descriptors.views.ShapeViews`
    descriptors : list of (n_i + k'_i, d) float
        Descriptors of each shape's samples and present feature points (:func:`candidate_points` order).
    feature_symmetry : (k,) int, optional
        Mirror index of each feature point; adds the symmetric curves.
    candidates : str
        ``"samples"`` or ``"samples+features"`` (module docstring).
    hit_radius : float
        With ``"samples"``: samples this near the one nearest the truth (over B's diagonal) are hits too.

    Returns
    -------
    dict
        ``cmc`` (max_rank,), ``accuracy`` (t,), ``thresholds``, ``queries`` and, with a symmetry,
        ``cmc_symmetric`` and ``accuracy_symmetric``.
    """
    if candidates not in ("samples", "samples+features"):
        raise InputError(f"must be 'samples' or 'samples+features', got {candidates!r}", field="candidates")
    if len(shapes) != len(descriptors) or len(shapes) < 2:
        raise InputError("need descriptors for the same two or more shapes", field="descriptors")
    fidx = [feature_index(s) for s in shapes]
    descs = []
    for i, (s, d) in enumerate(zip(shapes, descriptors)):
        want = len(s.points) + int(s.feature_valid.sum())
        if np.ndim(d) != 2 or len(d) != want:
            raise InputError(f"expected ({want}, d) descriptors, got {np.shape(d)}", field=f"descriptors[{i}]")
        descs.append(np.asarray(d, np.float64))
    perm = None if feature_symmetry is None else np.asarray(feature_symmetry, np.int64)
    with_features = candidates == "samples+features"
    cands = [candidate_points(s) if with_features else s.points for s in shapes]
    trees = [None if with_features else cKDTree(s.points) for s in shapes]
    ranks, sym_ranks, errs, sym_errs = [], [], [], []
    for a, sa in enumerate(shapes):
        for b, sb in enumerate(shapes):
            if a == b:
                continue
            j = np.flatnonzero(sa.feature_valid & sb.feature_valid)
            if j.size == 0:
                continue
            q = descs[a][fidx[a][j]]
            c = descs[b] if with_features else descs[b][:len(sb.points)]
            truth = sb.feature_points[j]
            mirror = None if perm is None else sb.feature_points[perm[j]]
            if with_features:
                target = fidx[b][j]
                mirror_target = None if perm is None else fidx[b][perm[j]]
                radius, pts = 0.0, None
            else:
                target = trees[b].query(truth)[1]
                mirror_target = None
                if perm is not None:
                    has = np.isfinite(mirror).all(axis=1)
                    mirror_target = np.full(j.size, -1, np.int64)
                    if has.any():
                        mirror_target[has] = trees[b].query(mirror[has])[1]
                radius, pts = hit_radius * sb.diagonal, sb.points
            ranks.append(match_ranks(q, c, target, points_b=pts, radius=radius))
            if perm is not None:
                sym_ranks.append(match_ranks(q, c, target, symmetric_index=mirror_target, points_b=pts,
                                             radius=radius))
            pred = cands[b][nearest_in_descriptor_space(q, c)]
            ok = np.ones(j.size, bool)
            errs.append(correspondence_errors(pred, truth, ok, sb.diagonal))
            if perm is not None:
                sym_errs.append(correspondence_errors(pred, truth, ok, sb.diagonal, symmetric_true_points=mirror))
    if not ranks:
        raise InputError("no feature point is present on both shapes of any pair", field="shapes")
    out = {"thresholds": np.asarray(thresholds, float), "queries": int(sum(len(r) for r in ranks)),
           "candidates": candidates, "hit_radius": hit_radius if not with_features else 0.0}
    out["cmc"] = cmc_from_ranks(np.concatenate(ranks), max_rank)
    out["accuracy"] = correspondence_accuracy(np.concatenate(errs), thresholds)
    if perm is not None:
        out["cmc_symmetric"] = cmc_from_ranks(np.concatenate(sym_ranks), max_rank)
        out["accuracy_symmetric"] = correspondence_accuracy(np.concatenate(sym_errs), thresholds)
    return out


def summary(scores: dict) -> dict:
    """The headline figures of :func:`score_descriptors`: CMC at :data:`REPORT_RANKS` and accuracy at
    :data:`REPORT_THRESHOLDS` (symmetric variants where present), as plain floats."""
    out = {}
    t = scores["thresholds"]
    for suffix in ("", "_symmetric"):
        if "cmc" + suffix not in scores:
            continue
        cmc = scores["cmc" + suffix]
        for r in REPORT_RANKS:
            if r <= len(cmc):
                out[f"cmc{suffix}@{r}"] = float(cmc[r - 1])
        acc = scores["accuracy" + suffix]
        for thr in REPORT_THRESHOLDS:
            i = int(np.argmin(np.abs(t - thr)))
            out[f"accuracy{suffix}@{thr:g}"] = float(acc[i])
    return out
