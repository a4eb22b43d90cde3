"""Sampling a rule set's parameter space for a training collection (thesis 2.3.2).

Two steps, as in the thesis:

1. **Poisson-disk sampling** of the continuous parameters, separately for each combination of
   discrete values ("we sample the PM continuous parameter space through Poisson disk sampling
   for each combination of PM discrete parameter values"). The space is the unit cube of the
   *applicable* continuous parameters of that combination (:meth:`ParameterSpace.mask`; the others
   stay at their defaults), of dimension up to ~24. Dart throwing with a fixed radius needs the
   radius in advance and stalls in high dimension, so we use Mitchell's *best-candidate* sampler,
   the practical Poisson-disk variant for a target count: each new point is the candidate, out
   of a pool of ``candidates``, farthest from the points taken so far. The result is a
   Poisson-disk set whose radius is its own minimum distance, and every prefix is well spread,
   so truncating the list keeps the spread.

2. **Redundancy removal** in an image-feature space of rendered views. The thesis used AlexNet
   fc7 features; we ship no AlexNet weights, so the features are cheap ones: per canonical view,
   a low-resolution (16 x 16) silhouette and normalized depth image (3D, bounding-sphere framing, so scale
   is factored out but proportions are not) or the shape's own rasterization (2D). The thesis
   "remove[s] shapes whose nearest neighbors based on their image features in any view is smaller
   than a conservative threshold ... (we calculate the average feature distance between all pairs
   of nearest neighboring samples, and set the threshold to 3 times of this distance)". Read
   literally, a threshold of 3x the mean nearest-neighbour distance would remove nearly every
   shape (almost every nearest neighbour is closer than that), which contradicts "conservative".
   We resolve it as: threshold ``tau_v = factor * mean NN distance in view v`` with
   ``factor = 1/3`` by default (a parameter), and a greedy pass in sampling order (earlier
   best-candidate points first) keeps a shape unless, in some view, it lies closer than
   ``tau_v`` to a shape already kept. Removal runs within each discrete combination (shapes of
   different classes are never redundant with each other, and every class keeps its share).

:func:`plan_collection` runs both steps and returns the shapes to generate.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Callable, Iterable, Mapping, Sequence

import numpy as np

from shapefam.errors import InputError, check_array

log = logging.getLogger(__name__)

__all__ = ["best_candidate_sample", "min_distance", "discrete_combinations", "split_counts",
           "sample_parameters", "view_features", "nearest_neighbor_distances", "redundancy_keep_mask",
           "PlannedShape", "plan_collection", "derive_seed"]


# --------------------------------------------------------------------------- Poisson disk
def best_candidate_sample(n: int, dim: int, rng: np.random.Generator | int | None = None, *,
                          candidates: int = 16) -> np.ndarray:
    """``n`` well-spread points in the unit cube ``[0, 1]^dim`` (Mitchell's best candidate).

    A pool of ``candidates`` uniform points is kept with each one's distance to the nearest
    accepted point; each step accepts the pool's farthest candidate and replaces it with a fresh
    one. Cost ``O(n (n + candidates) dim)``.

    Parameters
    ----------
    n : int
    dim : int
        0 gives ``n`` empty rows.
    rng : numpy.random.Generator or int
    candidates : int
        Pool size (more = closer to a maximal Poisson-disk set, slower).

    Returns
    -------
    (n, dim) float64
        In acceptance order: every prefix is itself well spread.
    """
    for name, value, lo in (("n", n, 0), ("dim", dim, 0), ("candidates", candidates, 1)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < lo:
            raise InputError(f"must be an integer >= {lo}, got {value!r}", field=name)
    rng = np.random.default_rng(rng)
    out = np.empty((n, dim), np.float64)
    if n == 0 or dim == 0:
        return out
    pool = rng.random((candidates, dim))
    pool_d = np.full(candidates, np.inf)
    for k in range(n):
        best = int(np.argmax(pool_d))
        p = pool[best].copy()
        out[k] = p
        # update the pool's distances with the new point, then refill the used slot
        pool_d = np.minimum(pool_d, np.sqrt(((pool - p) ** 2).sum(1)))
        fresh = rng.random(dim)
        pool[best] = fresh
        pool_d[best] = np.sqrt(((out[:k + 1] - fresh) ** 2).sum(1)).min()
    return out


def min_distance(points: np.ndarray) -> float:
    """Smallest pairwise Euclidean distance of (n, d) points (inf for fewer than two)."""
    x = check_array("points", points, ndim=2, dtype_kind="fiu", finite=True).astype(np.float64)
    if len(x) < 2:
        return math.inf
    from scipy.spatial import cKDTree

    d, _ = cKDTree(x).query(x, k=2)
    return float(d[:, 1].min())


# --------------------------------------------------------------------------- parameter sets
def discrete_combinations(ruleset) -> list[dict]:
    """The valid discrete combinations of a rule set: ``ruleset.valid_combinations()`` when it
    defines one (jewelry excludes some pairs), else all of :meth:`ParameterSpace.combinations`."""
    fn = getattr(ruleset, "valid_combinations", None)
    combos = list(fn()) if callable(fn) else ruleset.space.combinations()
    return combos or [{}]


def split_counts(total: int, parts: int) -> list[int]:
    """``total`` split into ``parts`` near-equal counts (the first ``total % parts`` get one more)."""
    if parts < 1 or total < 0:
        raise InputError(f"need parts >= 1 and total >= 0, got {parts}, {total}", field="total")
    q, r = divmod(int(total), int(parts))
    return [q + (1 if i < r else 0) for i in range(parts)]


def sample_parameters(ruleset, n: int, seed: int = 0, *, candidates: int = 16) -> list[tuple[dict, int, int]]:
    """Poisson-disk (best-candidate) parameter sets, ``n`` in all, split evenly over combinations.

    Returns
    -------
    list of (params, combination, rank)
        ``params`` a complete valid parameter set; ``combination`` the index into
        :func:`discrete_combinations`; ``rank`` the acceptance order within its combination.
        Sorted by combination, then rank.
    """
    space = ruleset.space
    combos = discrete_combinations(ruleset)
    defaults = space.normalize(space.default())
    out = []
    for ci, (combo, count) in enumerate(zip(combos, split_counts(n, len(combos)))):
        if count == 0:
            continue
        mask = space.mask(combo) if space.discrete else np.ones(space.num_continuous, bool)
        pts = best_candidate_sample(count, int(mask.sum()), np.random.default_rng([int(seed), ci]),
                                    candidates=candidates)
        for rank, row in enumerate(pts):
            vec = defaults.copy()
            vec[mask] = row
            params = space.from_uniform(np.clip(vec, 0.0, 1.0), combo)
            out.append((space.validate(params), ci, rank))
    return out


def derive_seed(base_seed: int, index: int) -> int:
    """A non-negative 31-bit build seed for shape ``index`` of a collection with ``base_seed``."""
    return int(np.random.SeedSequence([int(base_seed), int(index)]).generate_state(1)[0] & 0x7FFFFFFF)


# --------------------------------------------------------------------------- features
def _resize(img: np.ndarray, size: int) -> np.ndarray:
    import cv2

    return cv2.resize(img.astype(np.float32), (size, size), interpolation=cv2.INTER_AREA)


def view_features(ruleset, params: Mapping, seed: int = 0, *, size: int = 16,
                  backend: str | None = None) -> np.ndarray:
    """Cheap image features of a shape in each feature view, for redundancy removal.

    3D rule sets: for each of ``ruleset.canonical_views(None)`` (the views of a non-symmetric
    shape, so all shapes of a rule set have the same views), a ``(size, size)`` silhouette and a
    normalized depth image (0 near, 1 far / background), area-downsampled from ``2 size``, are
    concatenated. 2D rule sets (trees): the shape's own rasterization in its fixed frame.

    Returns
    -------
    (V, F) float32
        One feature row per view.
    """
    if ruleset.dimension == 2:
        from shapefam.procedural.trees import render_tree_image

        img = render_tree_image(params, seed, size=2 * size)
        return (1.0 - _resize(img, size)).reshape(1, -1)
    from shapefam.render.renderer import MeshRenderer

    shape = ruleset.build(params, seed=seed)
    v = np.asarray(shape.mesh.vertices)
    views = ruleset.canonical_views(None)
    cams = [view.camera(v, width=2 * size) for view in views]
    with MeshRenderer(shape.mesh, backend=backend) as r:
        depth = r.render(cams, outputs=("depth",))["depth"]
    center = (v.min(0) + v.max(0)) / 2
    radius = float(np.linalg.norm(v - center, axis=1).max()) or 1.0
    rows = []
    for cam, d in zip(cams, depth):
        hit = np.isfinite(d)
        dist = float(np.linalg.norm(np.asarray(cam.eye, float) - center))
        z = np.where(hit, np.clip((d - (dist - radius)) / (2 * radius), 0.0, 1.0), 1.0)
        rows.append(np.concatenate([_resize(hit.astype(np.float32), size).ravel(),
                                    _resize(z, size).ravel()]))
    return np.stack(rows).astype(np.float32)


# --------------------------------------------------------------------------- redundancy
def nearest_neighbor_distances(features: np.ndarray) -> np.ndarray:
    """(n,) float64: Euclidean distance from each row of (n, F) ``features`` to its nearest other
    row (inf when n < 2)."""
    x = check_array("features", features, ndim=2, dtype_kind="fiu", finite=True).astype(np.float64)
    n = len(x)
    if n < 2:
        return np.full(n, np.inf)
    sq = (x ** 2).sum(1)
    out = np.empty(n)
    step = max(1, int(2 ** 24 // max(n, 1)))
    for a in range(0, n, step):
        d2 = sq[a:a + step, None] + sq[None, :] - 2.0 * x[a:a + step] @ x.T
        d2[np.arange(len(d2)), np.arange(a, a + len(d2))] = np.inf
        out[a:a + step] = np.sqrt(np.maximum(d2.min(1), 0.0))
    return out


def _close_pairs(x: np.ndarray, tau: float) -> list[np.ndarray]:
    """For each row, the indices of the other rows closer than ``tau``."""
    sq = (x ** 2).sum(1)
    n = len(x)
    out: list[np.ndarray] = []
    step = max(1, int(2 ** 24 // max(n, 1)))
    for a in range(0, n, step):
        d2 = sq[a:a + step, None] + sq[None, :] - 2.0 * x[a:a + step] @ x.T
        for i, row in enumerate(d2):
            hits = np.flatnonzero(row < tau * tau)
            out.append(hits[hits != a + i])
    return out


def redundancy_keep_mask(features: np.ndarray, *, factor: float = 1.0 / 3.0,
                         groups: Sequence[int] | None = None) -> np.ndarray:
    """Which shapes to keep after removing near-duplicates (see the module docstring).

    Parameters
    ----------
    features : (n, V, F) float
        Per-shape, per-view features; rows are in priority order (earlier rows are kept first).
    factor : float
        Threshold in each view = ``factor`` x the mean nearest-neighbour distance in that view.
        0 keeps everything.
    groups : (n,) int, optional
        Removal runs within each group (discrete combination) separately.

    Returns
    -------
    (n,) bool
    """
    f = check_array("features", features, ndim=3, dtype_kind="fiu", finite=True)
    if not (math.isfinite(factor) and factor >= 0):
        raise InputError(f"must be a finite number >= 0, got {factor}", field="factor")
    n = len(f)
    g = np.zeros(n, np.int64) if groups is None else np.asarray(groups).reshape(-1)
    if len(g) != n:
        raise InputError(f"expected {n} group labels, got {len(g)}", field="groups")
    keep = np.ones(n, bool)
    if factor == 0:
        return keep
    for label in np.unique(g):
        idx = np.flatnonzero(g == label)
        if len(idx) < 2:
            continue
        neighbours = [set() for _ in idx]
        for v in range(f.shape[1]):
            x = f[idx, v].astype(np.float64)  # per group: the whole array may be large
            tau = factor * float(nearest_neighbor_distances(x).mean())
            if tau <= 0:
                # all identical in this view: everything after the first is redundant
                tau = np.finfo(float).tiny
                close = [np.flatnonzero(((x - x[i]) ** 2).sum(1) <= 0) for i in range(len(x))]
                close = [c[c != i] for i, c in enumerate(close)]
            else:
                close = _close_pairs(x, tau)
            for i, c in enumerate(close):
                neighbours[i].update(int(j) for j in c)
        kept: set[int] = set()
        for i in range(len(idx)):  # priority order
            if neighbours[i] & kept:
                keep[idx[i]] = False
            else:
                kept.add(i)
    return keep


# --------------------------------------------------------------------------- plan
@dataclass(frozen=True)
class PlannedShape:
    """One shape of a collection: its id, parameters, build seed and discrete combination."""

    shape_id: int
    params: dict
    seed: int
    combination: int

    def to_dict(self) -> dict:
        return {"shape_id": self.shape_id, "params": self.params, "seed": self.seed,
                "combination": self.combination}

    @classmethod
    def from_dict(cls, d: Mapping) -> "PlannedShape":
        return cls(int(d["shape_id"]), dict(d["params"]), int(d["seed"]), int(d["combination"]))


def _feature_chunk(task) -> list[np.ndarray]:
    """Worker: features of a list of (params, seed) of one rule set (module level: picklable)."""
    import threading

    from shapefam.procedural.base import get_ruleset

    name, items, size = task
    rs = get_ruleset(name)
    # the process's EGL context only works on its main thread (Dask runs tasks in threads)
    backend = None if threading.current_thread() is threading.main_thread() else "embree"
    return [view_features(rs, p, s, size=size, backend=backend) for p, s in items]


def plan_collection(ruleset, n_shapes: int, seed: int = 0, *, oversample: float = 1.25,
                    redundancy_factor: float = 1.0 / 3.0, candidates: int = 16, feature_size: int = 16,
                    map_fn: Callable[[Callable, list], Iterable] | None = None,
                    chunk_size: int = 16) -> tuple[list[PlannedShape], dict]:
    """Sample, remove redundant shapes, and keep ``n_shapes`` (fewer if removal leaves fewer).

    ``ceil(oversample * n_shapes)`` candidates are Poisson-disk sampled per combination
    (:func:`sample_parameters`), their view features computed (through ``map_fn(fn, tasks)``,
    e.g. a parallel executor's ``map``; serial when None), redundant ones removed
    (:func:`redundancy_keep_mask`), and in each combination the first survivors in sampling order
    are kept up to its share of ``n_shapes``. Shape ids run 0..n-1 grouped by combination; a
    shape's build seed is :func:`derive_seed` ``(seed, candidate index)``.

    Returns
    -------
    shapes : list of PlannedShape
    summary : dict
        ``{"candidates", "redundant", "kept", "per_combination": [...], "oversample",
        "redundancy_factor"}``.
    """
    if isinstance(n_shapes, bool) or not isinstance(n_shapes, (int, np.integer)) or n_shapes < 1:
        raise InputError(f"must be a positive integer, got {n_shapes!r}", field="n_shapes")
    if not oversample >= 1.0:
        raise InputError(f"must be >= 1, got {oversample}", field="oversample")
    combos = discrete_combinations(ruleset)
    n_cand = int(math.ceil(oversample * n_shapes))
    cands = sample_parameters(ruleset, n_cand, seed, candidates=candidates)
    seeds = [derive_seed(seed, i) for i in range(len(cands))]
    if redundancy_factor > 0:
        items = [(p, s) for (p, _, _), s in zip(cands, seeds)]
        tasks = [(ruleset.name, items[a:a + chunk_size], feature_size) for a in range(0, len(items), chunk_size)]
        results = (map_fn or (lambda fn, ts: map(fn, ts)))(_feature_chunk, tasks)
        # float16 halves the memory of a thesis-sized plan (37.5k x 3 views x 512); distances
        # between features in [0, 1] lose nothing that matters at a 1/3-mean-NN threshold
        feats = np.stack([x.astype(np.float16) for chunk in results for x in chunk])
        keep = redundancy_keep_mask(feats, factor=redundancy_factor, groups=[c for _, c, _ in cands])
    else:
        keep = np.ones(len(cands), bool)
    quotas = split_counts(n_shapes, len(combos))
    taken = [0] * len(combos)
    chosen = []
    for i, ((p, c, _), ok) in enumerate(zip(cands, keep)):
        if ok and taken[c] < quotas[c]:
            taken[c] += 1
            chosen.append((i, p, c))
    shapes = [PlannedShape(k, p, seeds[i], c) for k, (i, p, c) in enumerate(chosen)]
    if len(shapes) < n_shapes:
        log.warning("redundancy removal left %d of %d requested shapes (raise oversample)",
                    len(shapes), n_shapes)
    summary = {"candidates": len(cands), "redundant": int((~keep).sum()), "kept": len(shapes),
               "per_combination": taken, "oversample": float(oversample),
               "redundancy_factor": float(redundancy_factor), "num_combinations": len(combos)}
    return shapes, summary
