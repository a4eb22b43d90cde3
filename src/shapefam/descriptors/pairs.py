"""Training correspondences between the sampled points of a view set (thesis 3.1.4).

For random ordered pairs of training shapes (A, B), every sample of A is carried to B by a
correspondence method and paired with B's nearest sample, when one lies within ``tolerance`` of
the carried position (a fraction of B's bounding-box diagonal; beyond it the match has no view to
train on). Methods:

* ``"registration"`` (the thesis): part-based non-rigid registration of the consistently aligned
  (unposed) shapes (:mod:`shapefam.descriptors.registration`), so training needs only part labels;
* ``"truth"``: the generators' exact correspondence
  (:func:`shapefam.datasets.families.correspondence.true_correspondence`), an upper bound that
  measures what registration noise costs (the thesis has no such ground truth on ShapeNet).

The positions are on the unposed shapes (same faces and barycentric coordinates as the posed
samples), so the pose of the rendered views never enters the pairing.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from scipy.spatial import cKDTree

from shapefam.errors import InputError

log = logging.getLogger(__name__)

__all__ = ["PairSet", "correspondence_pairs", "METHODS"]

METHODS = ("registration", "truth")


@dataclass(frozen=True)
class PairSet:
    """Corresponding samples: row r pairs sample ``index_a[r]`` of shape ``shape_a[r]`` with sample
    ``index_b[r]`` of shape ``shape_b[r]`` (indices into the view-set shape list)."""

    shape_a: np.ndarray
    index_a: np.ndarray
    shape_b: np.ndarray
    index_b: np.ndarray

    def __len__(self) -> int:
        return len(self.shape_a)


def _unposed(family: str, shape_views, cache: dict):
    from shapefam.datasets.families import make_shape

    if shape_views.seed not in cache:
        cache[shape_views.seed] = make_shape(family, shape_views.seed)
    return cache[shape_views.seed]


def correspondence_pairs(family: str, shapes: Sequence, *, shape_pairs: int, method: str = "registration",
                         tolerance: float = 0.03, seed=0, registration: dict | None = None,
                         progress: Callable | None = None) -> PairSet:
    """Pairs of corresponding samples for ``shape_pairs`` random ordered pairs of ``shapes``.

    Parameters
    ----------
    family : str
        The view set's family (shapes are rebuilt unposed from their seeds).
    shapes : list of :class:`shapefam.descriptors.views.ShapeViews`
    shape_pairs : int
        Ordered shape pairs to match (distinct pairs while they last).
    method : str
        ``"registration"`` or ``"truth"`` (module docstring).
    tolerance : float
        Largest distance from the carried position to B's nearest sample, over B's diagonal.
    registration : dict, optional
        Settings passed to :func:`shapefam.descriptors.registration.registration_predictor`.
    """
    from shapefam.geometry.sampling import points_at

    if method not in METHODS:
        raise InputError(f"must be one of {METHODS}, got {method!r}", field="method")
    n = len(shapes)
    if n < 2:
        raise InputError(f"need at least two shapes, got {n}", field="shapes")
    if not isinstance(shape_pairs, int) or shape_pairs < 1:
        raise InputError(f"must be a positive integer, got {shape_pairs!r}", field="shape_pairs")
    rng = np.random.default_rng(seed)
    all_pairs = [(a, b) for a in range(n) for b in range(n) if a != b]
    order = rng.permutation(len(all_pairs))[:shape_pairs]
    chosen = [all_pairs[i] for i in order]
    if method == "registration":
        from shapefam.descriptors.registration import registration_predictor

        carry = registration_predictor(**(registration or {}))
    else:
        from shapefam.datasets.families.correspondence import true_correspondence

        def carry(sa, sb, pts):
            return true_correspondence(sa, pts, sb)[0]
    cache: dict = {}
    rows = ([], [], [], [])
    t0 = time.perf_counter()
    it = progress(chosen, total=len(chosen), desc="pairs", unit="pair") if progress else chosen
    for a, b in it:
        ua, ub = _unposed(family, shapes[a], cache), _unposed(family, shapes[b], cache)
        pa = points_at(ua.mesh, shapes[a].faces, shapes[a].bary)
        pb = points_at(ub.mesh, shapes[b].faces, shapes[b].bary)
        carried = np.asarray(carry(ua, ub, pa), dtype=np.float64)
        ok = np.isfinite(carried).all(axis=1)
        dist = np.full(len(pa), np.inf)
        nearest = np.zeros(len(pa), np.int64)
        if ok.any():
            dist[ok], nearest[ok] = cKDTree(pb).query(carried[ok])
        diag = float(np.linalg.norm(np.ptp(np.asarray(ub.mesh.vertices), axis=0)))
        keep = np.flatnonzero(dist <= tolerance * diag)
        rows[0].append(np.full(keep.size, a))
        rows[1].append(keep)
        rows[2].append(np.full(keep.size, b))
        rows[3].append(nearest[keep])
    cat = [np.concatenate(r).astype(np.int64) for r in rows]
    log.info("%d corresponding sample pairs from %d shape pairs (%s, %.0f s)", len(cat[0]), len(chosen), method,
             time.perf_counter() - t0)
    if len(cat[0]) == 0:
        raise InputError("no corresponding samples within the tolerance; sample more points per shape "
                         "or raise the tolerance", field="tolerance")
    return PairSet(*cat)
