"""Affine alignment of two point clouds without given correspondences (affine ICP).

Thesis 3.2.3 uses "the least-squares affine transformation that maps the exemplar shape to each
shape of its group" to account for anisotropic scale before the deformation model is fitted. The
thesis does not say how that transformation is found when no correspondences are known; we use the
plausible choice of an iterated closest point scheme with an affine (not rigid) solve:

1. start from the per-axis bounding-box map (anisotropic scale plus translation that takes the
   source's axis-aligned bounding box onto the target's);
2. pair every mapped source point with its nearest target point *and* every target point with its
   nearest mapped source point (the symmetric pairing keeps a thin source from collapsing onto a
   part of the target, and a large one from ignoring parts of it), pool both pair sets;
3. solve the affine least squares over all pairs on homogeneous coordinates;
4. repeat until the mean pair distance improves by less than ``tol`` (relative) or the iteration
   budget is spent.

An affine ICP can run away (shear a cloud flat onto a plane of the target, or mirror it), so every
solved map is checked against the bounding-box map it started from (see :func:`affine_icp`).
"""
from __future__ import annotations

import logging
import numbers

import numpy as np
from scipy.spatial import cKDTree

from shapefam.errors import InputError, check_array

log = logging.getLogger(__name__)

__all__ = ["affine_icp", "apply_affine", "bbox_affine"]

# a singular value of a solved map must stay within [_SV_LOW * min, _SV_HIGH * max] of the
# bounding-box map's singular values (its per-axis scales)
_SV_LOW = 0.2
_SV_HIGH = 5.0
# an axis whose extent is below this fraction of the bounding-box diagonal is degenerate
_DEGENERATE = 1e-9
_MIN_POINTS = 4  # an affine map in 3-D needs 4 points in general position


def _check_cloud(name: str, points) -> np.ndarray:
    arr = check_array(name, points, shape=(None, 3), dtype_kind="f", finite=True)
    if len(arr) < _MIN_POINTS:
        raise InputError(f"needs at least {_MIN_POINTS} points for an affine fit, got {len(arr)}",
                         field=name)
    return np.asarray(arr, dtype=np.float64)


def apply_affine(points: np.ndarray, A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Map points by ``x -> A x + b``.

    Parameters
    ----------
    points : (n, 3) float
    A : (3, 3) float
    b : (3,) float

    Returns
    -------
    (n, 3) float64
        ``points @ A.T + b``.
    """
    p = check_array("points", points, shape=(None, 3), dtype_kind="f", finite=True)
    A = check_array("A", A, shape=(3, 3), dtype_kind="f", finite=True)
    b = check_array("b", b, shape=(3,), dtype_kind="f", finite=True)
    return np.asarray(p, dtype=np.float64) @ np.asarray(A, dtype=np.float64).T + np.asarray(b, np.float64)


def bbox_affine(source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The per-axis bounding-box map: anisotropic scale and translation taking ``source``'s
    axis-aligned bounding box onto ``target``'s.

    Parameters
    ----------
    source : (n, 3) float
    target : (m, 3) float

    Returns
    -------
    A : (3, 3) float64
        Diagonal, positive.
    b : (3,) float64

    Notes
    -----
    An axis on which either box is flat (extent below 1e-9 of its box diagonal) gets the isotropic
    scale ``diag(target) / diag(source)`` instead of a zero or infinite one; two single-point boxes
    get scale 1. The box centres always map onto each other.
    """
    s = _check_cloud("source", source)
    t = _check_cloud("target", target)
    return _bbox_affine(s, t)


def _bbox_affine(s: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    s_lo, s_hi = s.min(axis=0), s.max(axis=0)
    t_lo, t_hi = t.min(axis=0), t.max(axis=0)
    es, et = s_hi - s_lo, t_hi - t_lo
    ds, dt = float(np.linalg.norm(es)), float(np.linalg.norm(et))
    iso = dt / ds if ds > 0 and dt > 0 else 1.0
    ok = (es > _DEGENERATE * ds) & (et > _DEGENERATE * dt)
    scale = np.where(ok, et / np.where(ok, es, 1.0), iso)
    A = np.diag(scale)
    b = 0.5 * (t_lo + t_hi) - scale * 0.5 * (s_lo + s_hi)
    return A, b


def _pairs(source, target, target_tree, A, b):
    """Symmetric nearest neighbours under ``x -> A x + b``: (source index, target index, distance)
    of the pooled pairs, and the two directions' distances."""
    mapped = source @ A.T + b
    d_st, j = target_tree.query(mapped)
    d_ts, i = cKDTree(mapped).query(target)
    src = np.concatenate([np.arange(len(source)), i])
    tgt = np.concatenate([j, np.arange(len(target))])
    return src, tgt, d_st, d_ts


def _solve(source, target, src, tgt):
    """Least-squares affine over the pairs: minimises sum |A s + b - t|^2."""
    X = np.concatenate([source[src], np.ones((len(src), 1))], axis=1)
    M, *_ = np.linalg.lstsq(X, target[tgt], rcond=None)
    return M[:3].T.copy(), M[3].copy()


def _affine_icp(source, target, target_tree, iterations, tol):
    """The ICP loop on checked float64 clouds; also returns the final (n,) source->target and
    (m,) target->source nearest distances under the returned map."""
    A, b = _bbox_affine(source, target)
    sv0 = np.abs(np.diag(A))
    lo, hi = _SV_LOW * sv0.min(), _SV_HIGH * sv0.max()
    src, tgt, d_st, d_ts = _pairs(source, target, target_tree, A, b)
    err = float(np.concatenate([d_st, d_ts]).mean())
    for it in range(iterations):
        if err == 0.0:
            break
        A_new, b_new = _solve(source, target, src, tgt)
        sv = np.linalg.svd(A_new, compute_uv=False)
        if not np.all(np.isfinite(A_new)) or np.linalg.det(A_new) <= 0 or sv.min() < lo or sv.max() > hi:
            log.debug("affine ICP step %d rejected (det %.3g, singular values %s, allowed [%.3g, %.3g]);"
                      " keeping the previous map", it, np.linalg.det(A_new), sv, lo, hi)
            break
        p_new = _pairs(source, target, target_tree, A_new, b_new)
        err_new = float(np.concatenate([p_new[2], p_new[3]]).mean())
        if err_new > err:  # re-pairing made it worse: keep the better map
            break
        improved = err - err_new
        A, b, (src, tgt, d_st, d_ts) = A_new, b_new, p_new
        if improved < tol * err:
            err = err_new
            break
        err = err_new
    return A, b, d_st, d_ts


def _check_settings(iterations, tol, init):
    if isinstance(iterations, bool) or not isinstance(iterations, numbers.Integral) or iterations < 0:
        raise InputError(f"must be a non-negative integer, got {iterations!r}", field="iterations")
    if (isinstance(tol, bool) or not isinstance(tol, numbers.Real) or not np.isfinite(tol)
            or tol < 0):
        raise InputError(f"must be a finite non-negative number, got {tol!r}", field="tol")
    if init != "bbox":
        raise InputError(f"unknown initialisation {init!r}; the only one is 'bbox'", field="init")


def affine_icp(source: np.ndarray, target: np.ndarray, *, iterations: int = 20, init: str = "bbox",
               tol: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """The least-squares affine map of ``source`` onto ``target``, found without correspondences.

    Parameters
    ----------
    source : (n, 3) float
        The cloud to move (n >= 4).
    target : (m, 3) float
        The cloud to move it onto (m >= 4).
    iterations : int, optional
        At most this many pair-and-solve steps; 0 returns the initial map.
    init : {"bbox"}, optional
        The initial map: the per-axis bounding-box map (:func:`bbox_affine`).
    tol : float, optional
        Stop when the mean pair distance improves by less than ``tol`` times its previous value.

    Returns
    -------
    A : (3, 3) float64
    b : (3,) float64
        ``source @ A.T + b`` is aligned to ``target``.

    Notes
    -----
    Each step pairs every mapped source point with its nearest target point and every target point
    with its nearest mapped source point, pools both sets and solves the affine least squares over
    them. A solved map with a non-positive determinant (a mirror or a collapse), or with a singular
    value below 0.2 times the smallest or above 5 times the largest per-axis scale of the
    bounding-box map, is rejected: the iteration stops and keeps the previous map. A step that
    makes the mean pair distance larger is not taken either.

    Like any ICP this is a local method around the bounding-box start. On an L-shaped cloud of
    1000 points mapped by ``R1 @ diag(s) @ R2 + b`` (s in [0.7, 1.4]), the default 20 iterations
    recovered the map to 1e-3 in 29 of 30 trials with rotations of about 14 degrees each (30 of 30
    with 50 iterations), 24 of 30 at about 27 degrees and 12 of 30 at about 45 degrees.
    """
    s = _check_cloud("source", source)
    t = _check_cloud("target", target)
    _check_settings(iterations, tol, init)
    A, b, _, _ = _affine_icp(s, t, cKDTree(t), int(iterations), float(tol))
    return A, b
