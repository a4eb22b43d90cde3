"""Grouping a shape collection by deformation dissimilarity (thesis 3.2.3).

The thesis clusters the collection so that each group gets its own template: shapes are compared
by "the amount of deformation required to map the points of one shape towards the corresponding
points of the other shape in terms of their Euclidean distance, and vice versa", and grouped by
affinity propagation, modified "to force it to select an exemplar from the shapes with the largest
number of parts per cluster".

We measure that deformation after the least-squares affine alignment of
:func:`shapefam.correspond.align.affine_icp` (the thesis aligns by an affine map, so anisotropic
scale is not counted as deformation): the symmetric mean nearest-point distance of the aligned
clouds, relative to the target's bounding-box diagonal, averaged over both directions.
"""
from __future__ import annotations

import itertools
import logging
import numbers
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree
from sklearn.cluster import AffinityPropagation
from sklearn.exceptions import ConvergenceWarning

from shapefam.correspond.align import _affine_icp, _check_cloud, _check_settings
from shapefam.errors import InputError, check_array

log = logging.getLogger(__name__)

__all__ = ["Clustering", "deformation_dissimilarity", "dissimilarity_matrix", "cluster_shapes"]

_SYMMETRY_TOL = 1e-9
# Around this many shapes two workers start to pay for their start (benchmarks/dissimilarity.py,
# 1000 points a shape: 12 shapes 3.5 s in one process against 4.5 s, 24 shapes 11.4 against
# 8.2 s, 40 shapes 38.4 against 20.5 s).
MIN_SHAPES_FOR_WORKERS = 24


@dataclass(frozen=True)
class Clustering:
    """Clusters of a shape collection.

    Attributes
    ----------
    labels : (n,) int64
        ``labels[i]`` is the cluster of shape ``i``, in ``0 .. c-1``.
    exemplars : (c,) int64
        ``exemplars[k]`` is the index of the shape that represents cluster ``k``; it is a member of
        cluster ``k``.
    """

    labels: np.ndarray
    exemplars: np.ndarray

    @property
    def n_clusters(self) -> int:
        """The number of clusters ``c``."""
        return len(self.exemplars)


def _diagonal(name: str, points: np.ndarray) -> float:
    diag = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))
    if not diag > 0:
        raise InputError("all points coincide (zero bounding-box diagonal)", field=name)
    return diag


def _directed(source, target, target_tree, target_diag, iterations):
    """Symmetric mean nearest distance of affinely aligned ``source`` and ``target``, over
    ``target_diag``."""
    _, _, d_st, d_ts = _affine_icp(source, target, target_tree, iterations, 1e-6)
    return (float(d_st.mean()) + float(d_ts.mean())) / target_diag


def deformation_dissimilarity(points_a: np.ndarray, points_b: np.ndarray, *, iterations: int = 20) -> float:
    """How far two shapes are from each other after an affine alignment, both ways.

    Parameters
    ----------
    points_a : (n, 3) float
        Points sampled on shape a (n >= 4).
    points_b : (m, 3) float
        Points sampled on shape b (m >= 4).
    iterations : int, optional
        Affine ICP iterations per direction (:func:`~shapefam.correspond.align.affine_icp`).

    Returns
    -------
    float
        ``(d(a -> b) + d(b -> a)) / 2``, where ``d(a -> b)`` aligns a to b with affine ICP and adds
        the mean distance from each mapped a point to its nearest b point and the mean distance
        from each b point to its nearest mapped a point, divided by b's bounding-box diagonal.
        Zero for a cloud and an affine copy of it; symmetric in a and b; dimensionless.
    """
    a = _check_cloud("points_a", points_a)
    b = _check_cloud("points_b", points_b)
    _check_settings(iterations, 0.0, "bbox")
    da, db = _diagonal("points_a", a), _diagonal("points_b", b)
    return 0.5 * (_directed(a, b, cKDTree(b), db, int(iterations))
                  + _directed(b, a, cKDTree(a), da, int(iterations)))


def dissimilarity_matrix(point_sets, *, iterations: int = 20, progress=None, workers: int = 1) -> np.ndarray:
    """All pairwise :func:`deformation_dissimilarity` values of a collection.

    Parameters
    ----------
    point_sets : sequence of (n_i, 3) float
        One point cloud per shape (n_i >= 4); the sizes may differ.
    iterations : int, optional
        Affine ICP iterations per direction.
    progress : callable, optional
        Wraps the iterable of shape rows, called as ``progress(iterable, total=count)``
        (e.g. ``tqdm.tqdm``).
    workers : int, optional
        Processes computing the rows (the matrix is quadratic in the shapes: 160 shapes are
        12 720 pairs), used from :data:`MIN_SHAPES_FOR_WORKERS` shapes on. Each worker receives
        the clouds once; the values do not depend on it. Workers are spawned, so a script that
        asks for them needs the ``if __name__ == "__main__":`` guard.

    Returns
    -------
    (n, n) float64
        Symmetric, zero on the diagonal.
    """
    if isinstance(point_sets, np.ndarray) and point_sets.ndim == 3:
        point_sets = list(point_sets)
    try:
        sets = list(point_sets)
    except TypeError:
        raise InputError(f"expected a sequence of (n, 3) arrays, got {type(point_sets).__name__}",
                         field="point_sets") from None
    if not sets:
        raise InputError("needs at least one point set", field="point_sets")
    _check_settings(iterations, 0.0, "bbox")
    if isinstance(workers, bool) or not isinstance(workers, numbers.Integral) or workers < 1:
        raise InputError(f"must be a positive integer, got {workers!r}", field="workers")
    clouds = [_check_cloud(f"point_sets[{i}]", p) for i, p in enumerate(sets)]
    for i, p in enumerate(clouds):
        _diagonal(f"point_sets[{i}]", p)
    n = len(clouds)
    rows = range(n - 1)
    D = np.zeros((n, n), dtype=np.float64)
    if workers == 1 or n < MIN_SHAPES_FOR_WORKERS:
        _row_setup(clouds, int(iterations))
        results = map(_row, rows)
        pool = None
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        pool = ProcessPoolExecutor(max_workers=int(workers), mp_context=multiprocessing.get_context("spawn"),
                                   initializer=_row_setup, initargs=(clouds, int(iterations)))
        # row i holds n - 1 - i pairs: handed out in order, the long ones go first and no worker
        # is left with a long one at the end
        results = pool.map(_row, rows, chunksize=1)
    try:
        if progress is not None:
            results = progress(results, total=len(rows))
        for i, values in zip(rows, results):
            D[i, i + 1:] = D[i + 1:, i] = values
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)
        else:
            _ROW_STATE.clear()
    return D


# The clouds of the matrix being computed, in this process (set once per worker).
_ROW_STATE: dict = {}


def _row_setup(clouds, iterations: int) -> None:
    _ROW_STATE.update(clouds=clouds, trees=[cKDTree(p) for p in clouds],
                      diags=[_diagonal("points", p) for p in clouds], iterations=iterations)


def _row(i: int) -> np.ndarray:
    """Dissimilarities of shape ``i`` to every shape after it."""
    c, t, d, it = (_ROW_STATE[k] for k in ("clouds", "trees", "diags", "iterations"))
    return np.array([0.5 * (_directed(c[i], c[j], t[j], d[j], it) + _directed(c[j], c[i], t[i], d[i], it))
                     for j in range(i + 1, len(c))])


def _check_dissimilarity(dissimilarity) -> np.ndarray:
    D = check_array("dissimilarity", dissimilarity, ndim=2, dtype_kind="fiu", finite=True)
    if D.shape[0] != D.shape[1]:
        raise InputError(f"must be a square (n, n) matrix, got shape {D.shape}", field="dissimilarity")
    if D.shape[0] == 0:
        raise InputError("must describe at least one shape, got a (0, 0) matrix", field="dissimilarity")
    D = np.asarray(D, dtype=np.float64)
    asym = float(np.abs(D - D.T).max())
    if asym > _SYMMETRY_TOL:
        i, j = np.unravel_index(int(np.argmax(np.abs(D - D.T))), D.shape)
        raise InputError(f"must be symmetric (within {_SYMMETRY_TOL:g}); entries [{i}, {j}] and "
                         f"[{j}, {i}] differ by {asym:.3g}", field="dissimilarity")
    if (D < 0).any():
        i, j = np.argwhere(D < 0)[0]
        raise InputError(f"must be non-negative; entry [{i}, {j}] is {D[i, j]:.3g}", field="dissimilarity")
    return D


def _medoid(D: np.ndarray, members: np.ndarray) -> int:
    """The member with the smallest summed dissimilarity to the others (the first on ties)."""
    sums = D[np.ix_(members, members)].sum(axis=1)
    return int(members[int(np.argmin(sums))])


def _most_parts(D: np.ndarray, members: np.ndarray, part_counts: np.ndarray) -> int:
    """The member with the most parts; ties go to the smallest summed dissimilarity to all members."""
    top = members[part_counts[members] == part_counts[members].max()]
    sums = D[np.ix_(top, members)].sum(axis=1)
    return int(top[int(np.argmin(sums))])


def _check_seed(seed) -> int:
    if isinstance(seed, np.random.Generator):
        return int(seed.integers(2**31 - 1))
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or not 0 <= seed < 2**32:
        raise InputError(f"must be an integer in [0, 2**32) or a numpy.random.Generator, got {seed!r}",
                         field="seed")
    return int(seed)


def cluster_shapes(dissimilarity: np.ndarray, *, part_counts=None, preference: float | None = None,
                   seed=0) -> Clustering:
    """Affinity propagation clusters of a collection, with exemplars preferring many parts.

    Parameters
    ----------
    dissimilarity : (n, n) float
        Pairwise dissimilarities (e.g. :func:`dissimilarity_matrix`): finite, non-negative and
        symmetric within 1e-9. The diagonal is not used.
    part_counts : (n,) int, optional
        The number of parts of each shape under an initial segmentation. When given, each
        cluster's exemplar becomes its member with the most parts, ties broken by the smallest
        summed dissimilarity to the cluster's members (thesis 3.2.3).
    preference : float, optional
        Affinity propagation's preference (self-similarity; higher gives more clusters). Default:
        the median of the off-diagonal similarities ``-dissimilarity``.
    seed : int or numpy.random.Generator, optional
        Seeds the tiny noise affinity propagation adds to break ties.

    Returns
    -------
    Clustering
        ``labels`` (n,) in ``0 .. c-1`` and ``exemplars`` (c,) shape indices.

    Notes
    -----
    Runs ``sklearn.cluster.AffinityPropagation(affinity="precomputed")`` on the similarities
    ``-dissimilarity``. If it does not converge (a ``ConvergenceWarning``, no exemplars, or
    unassigned shapes), the result is one cluster of all shapes whose exemplar is the medoid
    (or, with ``part_counts``, the rule above), and a warning is logged. One shape gives one
    cluster.
    """
    D = _check_dissimilarity(dissimilarity)
    n = D.shape[0]
    counts = None
    if part_counts is not None:
        counts = check_array("part_counts", part_counts, shape=(n,), dtype_kind="iu")
        counts = np.asarray(counts, dtype=np.int64)
        if (counts < 0).any():
            raise InputError(f"must be non-negative; part_counts[{int(np.argmax(counts < 0))}] is "
                             f"{int(counts[counts < 0][0])}", field="part_counts")
    if preference is not None and (isinstance(preference, bool) or not isinstance(preference, numbers.Real)
                                   or not np.isfinite(preference)):
        raise InputError(f"must be a finite number or None, got {preference!r}", field="preference")
    random_state = _check_seed(seed)

    if n == 1:
        return Clustering(np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64))

    S = -D
    if preference is None:
        preference = float(np.median(S[~np.eye(n, dtype=bool)]))
    ap = AffinityPropagation(affinity="precomputed", preference=float(preference), random_state=random_state)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ap.fit(S)
    converged = True
    for w in caught:
        if issubclass(w.category, ConvergenceWarning):
            converged = False
        else:
            log.info("affinity propagation: %s", w.message)
    centres = getattr(ap, "cluster_centers_indices_", None)
    centres = np.asarray([] if centres is None else centres, dtype=np.int64).reshape(-1)
    labels = np.asarray(getattr(ap, "labels_", np.full(n, -1)), dtype=np.int64)
    if (not converged or centres.size == 0 or labels.shape != (n,) or (labels < 0).any()
            or (labels >= centres.size).any()):
        log.warning("affinity propagation did not converge on %d shapes; using one cluster with the "
                    "medoid as exemplar", n)
        labels = np.zeros(n, dtype=np.int64)
        centres = np.array([_medoid(D, np.arange(n))], dtype=np.int64)

    exemplars = centres.copy()
    if counts is not None:
        for k in range(len(exemplars)):
            exemplars[k] = _most_parts(D, np.flatnonzero(labels == k), counts)
    return Clustering(labels, exemplars)
