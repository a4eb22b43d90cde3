"""Hand-crafted local shape descriptors: the baselines of thesis section 3.1.5.

The thesis compares its learned point descriptors with "PCA-based descriptors used in
[Kalogerakis 2010, Kim 2013], Shape Diameter Function (SDF), geodesic shape contexts, and Spin
Images", on shapes under random 3D rotations. This module implements three of them (geodesic
shape contexts are not here), all invariant to rotation, translation and, through
:func:`handcrafted_descriptors`, uniform scaling:

- :func:`spin_images` (Johnson & Hebert 1999): per oriented point, a 2-D histogram of the
  surface samples in a cylinder around the normal line.
- :func:`pca_descriptors`: eigenvalue ratios of the local covariance at several radii.
- :func:`shape_diameter` (Shapira, Shamir & Cohen-Or 2008): local thickness from rays cast into
  the volume.

Conventions the functions share, and why:

- **Size.** Scales are fractions of :func:`shape_size`, a rotation-invariant stand-in for the
  bounding-box diagonal: ``sqrt(12 * trace(C))`` with ``C`` the covariance of the (area-uniform)
  surface. The axis-aligned box diagonal itself changes with the pose (by up to ~50 % over
  random rotations of the generated shapes), which would make every scale, and so every
  descriptor, depend on the pose. For a sphere the two agree exactly (``2 sqrt(3) r``); on the
  generated families ``shape_size`` is 0.7 to 1.2 times the unrotated bounding-box diagonal.
- **Normals** at query points (:func:`surface_normals`) are those of the closest face; where the
  closest point lies on an edge or a vertex (feature points of the generated families usually
  do), the normals of all faces touching it are averaged with the angle each face subtends at
  the point (the angle-weighted pseudonormal), because the "closest face" is then an arbitrary
  pick that changes with the pose. Normals are turned **outward**: on a closed, consistently
  wound mesh by the sign of its volume; otherwise per point by ray parity (a ray from just
  outside along the normal crosses the surface an even number of times), which is only a
  heuristic on open meshes.
- **Sign.** With outward query normals the spin images keep the sign of ``beta`` (convex and
  concave neighbourhoods differ); ``signed=False`` uses ``|beta|`` for normals of unknown
  orientation. Surface samples' normals are never used by the spin images (no support angle),
  so their orientation does not matter.
"""
from __future__ import annotations

import inspect
import logging
import math
from typing import Callable, Sequence

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from shapefam.errors import InputError, check_array
from shapefam.shape import Shape

log = logging.getLogger(__name__)

KINDS = ("spin", "pca", "sdf")
DEFAULT_SAMPLES = 4000
DEFAULT_SPIN_RADIUS = 0.1           # fraction of shape_size
DEFAULT_SPIN_BINS = 16
DEFAULT_PCA_RADII = (0.025, 0.05, 0.1, 0.2)
DEFAULT_SDF_RAYS = 30
DEFAULT_SDF_CONE_DEG = 60.0
SDF_LOG_ALPHA = 4.0                 # Shapira et al.'s alpha of the log-normalised SDF
# Pairs (query, sample) are gathered for this many queries at a time, bounding memory.
_QUERY_CHUNK = 1024
# Points whose barycentric coordinate is below this lie on an edge / at a vertex.
_BARY_TOL = 1e-6


# --------------------------------------------------------------------------------------------
# input checks
# --------------------------------------------------------------------------------------------

def _check_mesh(mesh, name: str = "mesh") -> trimesh.Trimesh:
    if not isinstance(mesh, trimesh.Trimesh):
        raise InputError(f"expected a trimesh.Trimesh, got {type(mesh).__name__}", field=name)
    if len(mesh.faces) == 0:
        raise InputError("the mesh has no faces", field=name)
    if not np.isfinite(np.asarray(mesh.vertices)).all():
        raise InputError("the mesh has non-finite vertices", field=name)
    return mesh


def _check_points(name: str, value, rows: int | None = None) -> np.ndarray:
    arr = check_array(name, value, ndim=2, shape=(rows, 3), dtype_kind="f", finite=True)
    return arr.astype(np.float64, copy=False)


def _check_normals(name: str, value, rows: int) -> np.ndarray:
    n = _check_points(name, value, rows)
    length = np.linalg.norm(n, axis=1)
    bad = np.flatnonzero(np.abs(length - 1.0) > 1e-3)
    if bad.size:
        raise InputError(f"normals must have unit length (row {int(bad[0])} has length "
                         f"{length[bad[0]]:.4g})", field=name)
    return n


def _positive(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"expected a number, got {value!r}", field=name) from None
    if not np.isfinite(v) or v <= 0:
        raise InputError(f"must be a positive finite number, got {value!r}", field=name)
    return v


def _count(name: str, value, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise InputError(f"must be an integer >= {minimum}, got {value!r}", field=name)
    return int(value)


# --------------------------------------------------------------------------------------------
# shared geometry
# --------------------------------------------------------------------------------------------

def shape_size(mesh) -> float:
    """Rotation-invariant size of a mesh surface: ``sqrt(12 * trace(C))``.

    ``C`` is the covariance of a point uniform on the surface, computed exactly from the
    triangles' second moments. It is invariant to rotation and translation and linear in scale;
    for a sphere it equals the bounding-box diagonal, for a unit cube it is ``sqrt(5)``.

    Parameters
    ----------
    mesh : trimesh.Trimesh

    Returns
    -------
    float
    """
    mesh = _check_mesh(mesh)
    v = np.asarray(mesh.vertices, dtype=np.float64)
    v = v - v.mean(axis=0)                 # centred first: second moments without cancellation
    tri = v[np.asarray(mesh.faces)]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    total = area.sum()
    if not total > 0:
        raise InputError("the mesh has zero surface area", field="mesh")
    w = area / total
    mean = (w[:, None] * tri.mean(axis=1)).sum(axis=0)
    # E|x|^2 over a triangle = (|a|^2 + |b|^2 + |c|^2 + |a + b + c|^2) / 12
    second = ((tri ** 2).sum(axis=(1, 2)) + (tri.sum(axis=1) ** 2).sum(axis=1)) / 12.0
    trace = float((w * second).sum() - mean @ mean)
    return math.sqrt(max(trace, 0.0) * 12.0)


def _surface_centroid(mesh: trimesh.Trimesh) -> np.ndarray:
    tri = np.asarray(mesh.triangles, dtype=np.float64)
    area = np.asarray(mesh.area_faces, dtype=np.float64)
    return (area[:, None] * tri.mean(axis=1)).sum(axis=0) / area.sum()


def sample_surface(mesh, count: int, seed: int | np.random.Generator = 0):
    """Points uniform over the surface's area, with the normals of their faces.

    The same seed on a rotated, translated or scaled copy of a mesh gives the rotated,
    translated or scaled points (faces are drawn by relative area, positions by barycentric
    coordinates).

    Parameters
    ----------
    mesh : trimesh.Trimesh
    count : int
    seed : int or numpy.random.Generator

    Returns
    -------
    points : (count, 3) float64
    normals : (count, 3) float64
        The face normals, oriented as the mesh's winding says (not corrected).
    faces : (count,) int64
    """
    mesh = _check_mesh(mesh)
    count = _count("count", count, 1)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    tri = np.asarray(mesh.triangles, dtype=np.float64)
    area = np.asarray(mesh.area_faces, dtype=np.float64)
    if not area.sum() > 0:
        raise InputError("the mesh has zero surface area", field="mesh")
    face = rng.choice(len(tri), size=count, p=area / area.sum())
    r1, r2 = rng.random(count), rng.random(count)
    s = np.sqrt(r1)  # uniform barycentric sampling (Osada et al. 2002)
    t = tri[face]
    pts = ((1 - s)[:, None] * t[:, 0] + (s * (1 - r2))[:, None] * t[:, 1] + (s * r2)[:, None] * t[:, 2])
    return pts, np.asarray(mesh.face_normals, dtype=np.float64)[face], face.astype(np.int64)


def _angle_weighted_normals(mesh: trimesh.Trimesh, closest: np.ndarray, face: np.ndarray,
                            normals: np.ndarray, tol: float) -> None:
    """In place: replace ``normals`` of points on an edge or at a vertex by the pseudonormal."""
    tri = np.asarray(mesh.triangles, dtype=np.float64)
    bary = trimesh.triangles.points_to_barycentric(tri[face], closest)
    on_boundary = np.flatnonzero((bary < _BARY_TOL).any(axis=1))
    if on_boundary.size == 0:
        return
    verts = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces)
    fnorm = np.asarray(mesh.face_normals, dtype=np.float64)
    # coincident vertex copies count too: parts of generated shapes need not share vertices
    vtree = cKDTree(verts)
    vertex_faces = mesh.vertex_faces
    for i in on_boundary:
        near = vtree.query_ball_point(verts[faces[face[i]]], tol)
        vids = np.unique(np.concatenate([np.asarray(n, dtype=np.int64) for n in near]))
        cand = np.unique(vertex_faces[vids].ravel())
        cand = cand[cand >= 0]
        t = tri[cand]
        p = np.broadcast_to(closest[i], (len(cand), 3))
        cp = trimesh.triangles.closest_point(t, p)
        touch = cand[np.linalg.norm(cp - p, axis=1) <= tol]
        if touch.size < 2:
            continue
        b = trimesh.triangles.points_to_barycentric(tri[touch], np.broadcast_to(closest[i], (len(touch), 3)))
        zero = b < _BARY_TOL
        nz = zero.sum(axis=1)
        # angle the face subtends at the point: its corner angle at a vertex, pi on an edge
        corner = np.asarray(mesh.face_angles, dtype=np.float64)[touch]
        at_vertex = nz >= 2
        weight = np.where(nz == 1, math.pi, 2 * math.pi)
        if at_vertex.any():
            k = np.argmax(b[at_vertex], axis=1)
            weight[at_vertex] = corner[at_vertex][np.arange(k.size), k]
        n = (weight[:, None] * fnorm[touch]).sum(axis=0)
        length = np.linalg.norm(n)
        if length > 1e-9 * weight.sum():   # opposite faces touching (a sheet): keep the closest face's
            normals[i] = n / length


def _orient_outward(mesh: trimesh.Trimesh, points: np.ndarray, normals: np.ndarray, size: float) -> None:
    """In place: turn ``normals`` outward (volume sign on closed meshes, else ray parity)."""
    if mesh.is_watertight and mesh.is_winding_consistent:
        if mesh.volume < 0:
            normals *= -1
        return
    eps = 1e-5 * size
    origins = points + eps * normals
    _, ray, _ = mesh.ray.intersects_location(origins, normals, multiple_hits=True)
    crossings = np.bincount(ray, minlength=len(points))
    inward = crossings % 2 == 1
    log.debug("ray parity flipped %d of %d normals of an open or inconsistently wound mesh",
              int(inward.sum()), len(points))
    normals[inward] *= -1


def surface_normals(mesh, points) -> np.ndarray:
    """Outward unit normals at points on (or near) a mesh's surface.

    The normal of the closest face; where the closest point is on an edge or at a vertex, the
    angle-weighted mean of the normals of every face touching it. Oriented outward by the
    volume's sign on a closed, consistently wound mesh, by ray parity on other meshes (see the
    module docstring).

    Parameters
    ----------
    mesh : trimesh.Trimesh
    points : (n, 3) float

    Returns
    -------
    (n, 3) float64
    """
    mesh = _check_mesh(mesh)
    p = _check_points("points", points)
    if len(p) == 0:
        return np.zeros((0, 3))
    size = shape_size(mesh)
    closest, _, face = trimesh.proximity.closest_point(mesh, p)
    face = np.asarray(face, dtype=np.int64)
    normals = np.array(mesh.face_normals, dtype=np.float64)[face]
    _angle_weighted_normals(mesh, np.asarray(closest, dtype=np.float64), face, normals, 1e-6 * size)
    _orient_outward(mesh, p, normals, size)
    return normals


def _pairs_within(samples_tree: cKDTree, queries: np.ndarray, radius: float, start: int, stop: int):
    """(query index, sample index) of all pairs within ``radius``, for queries[start:stop]."""
    sub = queries[start:stop]
    lists = samples_tree.query_ball_point(sub, radius, return_sorted=False)
    lengths = np.fromiter((len(x) for x in lists), dtype=np.int64, count=len(lists))
    qi = np.repeat(np.arange(start, stop, dtype=np.int64), lengths)
    sj = (np.concatenate([np.asarray(x, dtype=np.int64) for x in lists if x])
          if lengths.sum() else np.zeros(0, np.int64))
    return qi, sj


# --------------------------------------------------------------------------------------------
# spin images
# --------------------------------------------------------------------------------------------

def spin_images(surface_points, surface_normals, query_points, query_normals, *, radius: float,
                bins: int = DEFAULT_SPIN_BINS, signed: bool = True) -> np.ndarray:
    """Spin images (Johnson & Hebert 1999) of oriented query points.

    For a query point ``p`` with unit normal ``n`` a surface sample ``x`` has ``beta = n . (x - p)``
    (signed height along the normal) and ``alpha = sqrt(|x - p|^2 - beta^2)`` (distance from the
    normal line). Samples with ``alpha < radius`` and ``|beta| < radius`` are accumulated into a
    ``bins x bins`` histogram with bilinear weights (mass falling beyond the outer bin centres
    stays in the outer bins), alpha over ``[0, radius]``, beta over ``[-radius, radius]``
    (``signed``) or ``|beta|`` over ``[0, radius]``. Each image is scaled to unit Euclidean norm,
    so Euclidean distance between images ranks like their correlation and the sample count
    does not matter; an image with no sample in its support is all zeros.

    Parameters
    ----------
    surface_points : (m, 3) float
        Samples of the surface (area-uniform, so the histogram measures area).
    surface_normals : (m, 3) float
        Their normals; checked for shape only (no support angle is applied, so their
        orientation does not matter).
    query_points : (n, 3) float
    query_normals : (n, 3) float
        Unit normals; with ``signed`` they must point consistently (outward).
    radius : float
        Support: the cylinder's radius and half-height, in world units.
    bins : int
        Histogram bins per axis.
    signed : bool
        Keep beta's sign; False uses ``|beta|`` (for normals of unknown orientation).

    Returns
    -------
    (n, bins * bins) float32
        Row-major images ``[alpha bin, beta bin]``; beta bin 0 is the lowest (most negative) beta.
    """
    s = _check_points("surface_points", surface_points)
    check_array("surface_normals", surface_normals, shape=(len(s), 3), dtype_kind="f", finite=True)
    q = _check_points("query_points", query_points)
    qn = _check_normals("query_normals", query_normals, len(q))
    r = _positive("radius", radius)
    bins = _count("bins", bins, 1)
    n = len(q)
    out = np.zeros((n, bins * bins), dtype=np.float64)
    if n == 0 or len(s) == 0:
        return out.astype(np.float32)
    tree = cKDTree(s)
    for start in range(0, n, _QUERY_CHUNK):
        stop = min(n, start + _QUERY_CHUNK)
        # the cylinder alpha < r, |beta| < r fits in the ball of radius r * sqrt(2)
        qi, sj = _pairs_within(tree, q, r * math.sqrt(2.0), start, stop)
        d = s[sj] - q[qi]
        beta = np.einsum("ij,ij->i", d, qn[qi])
        alpha = np.sqrt(np.maximum((d * d).sum(axis=1) - beta * beta, 0.0))
        keep = (alpha < r) & (np.abs(beta) < r)
        qi, alpha, beta = qi[keep], alpha[keep], beta[keep]
        u = alpha / r * bins - 0.5                   # continuous bin coordinates (centres at k)
        v = ((beta + r) / (2 * r) if signed else np.abs(beta) / r) * bins - 0.5
        u0, v0 = np.floor(u), np.floor(v)
        fu, fv = u - u0, v - v0
        u0, v0 = u0.astype(np.int64), v0.astype(np.int64)
        base = (qi - start) * bins * bins
        acc = np.zeros((stop - start) * bins * bins)
        for du, wu in ((0, 1 - fu), (1, fu)):
            iu = np.clip(u0 + du, 0, bins - 1)
            for dv, wv in ((0, 1 - fv), (1, fv)):
                iv = np.clip(v0 + dv, 0, bins - 1)
                acc += np.bincount(base + iu * bins + iv, weights=wu * wv, minlength=acc.size)
        out[start:stop] = acc.reshape(stop - start, bins * bins)
    norm = np.linalg.norm(out, axis=1, keepdims=True)
    empty = norm[:, 0] == 0
    if empty.any():
        log.debug("%d spin images have no sample in their support", int(empty.sum()))
    return (out / np.where(norm > 0, norm, 1.0)).astype(np.float32)


# --------------------------------------------------------------------------------------------
# PCA descriptors
# --------------------------------------------------------------------------------------------

def pca_descriptors(surface_points, query_points, *, radii: Sequence[float]) -> np.ndarray:
    """Eigenvalue ratios of the local covariance of the surface samples at several radii.

    At each radius the covariance of the samples within that distance of the query point has
    eigenvalues ``l1 >= l2 >= l3 >= 0``; the features are the usual dimensionality ratios
    (Demantke et al. 2011, as in the PCA features of Kalogerakis et al. 2010):
    linearity ``(l1 - l2) / l1``, planarity ``(l2 - l3) / l1`` and scattering ``l3 / l1``. They lie
    in [0, 1] and sum to 1 (two degrees of freedom per radius, kept as three readable numbers).
    Where fewer than 3 samples lie within the radius, or ``l1 == 0``, the three values are 0.

    Parameters
    ----------
    surface_points : (m, 3) float
        Area-uniform samples of the surface.
    query_points : (n, 3) float
    radii : sequence of float
        Ball radii in world units.

    Returns
    -------
    (n, 3 * len(radii)) float32
        ``[lin, plan, scat]`` per radius, in the order of ``radii``.
    """
    s = _check_points("surface_points", surface_points)
    q = _check_points("query_points", query_points)
    radii = check_array("radii", radii, ndim=1, dtype_kind="fiu", finite=True).astype(np.float64)
    if radii.size == 0 or (radii <= 0).any():
        raise InputError(f"need one or more positive radii, got {radii.tolist()}", field="radii")
    n = len(q)
    out = np.zeros((n, 3 * radii.size), dtype=np.float64)
    if n == 0 or len(s) == 0:
        return out.astype(np.float32)
    tree = cKDTree(s)
    iu = np.triu_indices(3)
    degenerate = 0
    for k, r in enumerate(radii):
        for start in range(0, n, _QUERY_CHUNK):
            stop = min(n, start + _QUERY_CHUNK)
            qi, sj = _pairs_within(tree, q, r, start, stop)
            local = qi - start
            m = stop - start
            d = s[sj] - q[qi]                        # relative to the query: no cancellation
            cnt = np.bincount(local, minlength=m).astype(np.float64)
            safe = np.maximum(cnt, 1.0)
            mean = np.stack([np.bincount(local, d[:, a], minlength=m) for a in range(3)], 1) / safe[:, None]
            cov = np.zeros((m, 3, 3))
            for a, b in zip(*iu):
                c = np.bincount(local, d[:, a] * d[:, b], minlength=m) / safe - mean[:, a] * mean[:, b]
                cov[:, a, b] = cov[:, b, a] = c
            lam = np.maximum(np.linalg.eigvalsh(cov)[:, ::-1], 0.0)   # l1 >= l2 >= l3
            ok = (cnt >= 3) & (lam[:, 0] > 0)
            degenerate += int((~ok).sum())
            l1 = np.where(ok, lam[:, 0], 1.0)
            feats = np.stack([(lam[:, 0] - lam[:, 1]) / l1, (lam[:, 1] - lam[:, 2]) / l1, lam[:, 2] / l1], 1)
            out[start:stop, 3 * k:3 * k + 3] = np.where(ok[:, None], feats, 0.0)
    if degenerate:
        log.debug("%d (point, radius) neighbourhoods had fewer than 3 samples or no spread", degenerate)
    return out.astype(np.float32)


# --------------------------------------------------------------------------------------------
# shape diameter function
# --------------------------------------------------------------------------------------------

def _cone_pattern(rays: int, cone_deg: float) -> np.ndarray:
    """(rays, 3) unit directions in a local frame (z = cone axis), spread evenly over the cap."""
    half = math.radians(cone_deg) / 2
    k = np.arange(rays) + 0.5
    cos_t = 1 - k / rays * (1 - math.cos(half))        # equal solid angle per ray
    sin_t = np.sqrt(np.maximum(0.0, 1 - cos_t ** 2))
    phi = np.arange(rays) * math.pi * (3 - math.sqrt(5))  # golden-angle spiral
    return np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t], axis=1)


def _tangents(points: np.ndarray, normals: np.ndarray, centroid: np.ndarray, size: float) -> np.ndarray:
    """A unit tangent per point that rotates with the shape: towards the surface centroid.

    Where the centroid lies (almost) on the normal line (the sphere, centres of a box's faces)
    a fixed world axis stands in; there the shape is near-symmetric about the normal, so the
    rays' azimuth matters little.
    """
    to_c = centroid - points
    t = to_c - np.einsum("ij,ij->i", to_c, normals)[:, None] * normals
    length = np.linalg.norm(t, axis=1)
    bad = length < 1e-6 * size
    if bad.any():
        axis = np.eye(3)[np.argmin(np.abs(normals[bad]), axis=1)]
        t[bad] = np.cross(normals[bad], axis)
        length[bad] = np.linalg.norm(t[bad], axis=1)
    return t / length[:, None]


def shape_diameter(mesh, query_points, query_normals, *, rays: int = DEFAULT_SDF_RAYS,
                   cone_deg: float = DEFAULT_SDF_CONE_DEG, normalizer: float | None = None) -> np.ndarray:
    """The Shape Diameter Function (Shapira et al. 2008) at surface points.

    From each point, ``rays`` rays are cast into a cone of full opening angle ``cone_deg``
    around the inward normal ``-n`` (Shapira et al. and CGAL use 120 degrees; the narrower
    default biases the value less: a slab of thickness ``t`` gives about ``1.07 t``, a sphere
    about ``0.93`` of its diameter). The cone's rays are a fixed pattern in a frame built from
    ``n`` and the direction towards the surface centroid, so they rotate with the shape. Of the
    hit distances, those within one standard deviation of their median are averaged (an
    unweighted version of Shapira et al.'s outlier rejection). A point none of whose rays hits
    the mesh (an open sheet, a normal pointing outward from a wrongly wound mesh) gets SDF 0:
    no thickness was found.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    query_points : (n, 3) float
        Points on the surface.
    query_normals : (n, 3) float
        Unit **outward** normals (see :func:`surface_normals`).
    rays : int
    cone_deg : float
        Full opening angle of the cone, in (0, 180).
    normalizer : float, optional
        Length the SDF is divided by; default :func:`shape_size` of ``mesh``.

    Returns
    -------
    (n, 2) float32
        Column 0: ``sdf / normalizer``. Column 1: the log-normalised SDF
        ``log(1 + a x) / log(1 + a)`` with ``x = sdf / normalizer`` and ``a = 4`` (Shapira et al.
        map ``x`` to [0, 1] by the minimum and maximum over the mesh first; we do not, so a
        point's value does not depend on which other points are queried).
    """
    mesh = _check_mesh(mesh)
    q = _check_points("query_points", query_points)
    qn = _check_normals("query_normals", query_normals, len(q))
    rays = _count("rays", rays, 1)
    cone = _positive("cone_deg", cone_deg)
    if cone >= 180:
        raise InputError(f"must be below 180 degrees, got {cone_deg!r}", field="cone_deg")
    size = shape_size(mesh)
    norm = size if normalizer is None else _positive("normalizer", normalizer)
    n = len(q)
    if n == 0:
        return np.zeros((0, 2), dtype=np.float32)
    inward = -qn
    t1 = _tangents(q, inward, _surface_centroid(mesh), size)
    t2 = np.cross(inward, t1)
    pat = _cone_pattern(rays, cone)
    dirs = (pat[None, :, 0, None] * t1[:, None] + pat[None, :, 1, None] * t2[:, None]
            + pat[None, :, 2, None] * inward[:, None]).reshape(-1, 3)
    # start a little inside so a ray does not hit the face its point lies on
    eps = 1e-5 * size
    origins = np.repeat(q + eps * inward, rays, axis=0)
    loc, ray, _ = mesh.ray.intersects_location(origins, dirs, multiple_hits=False)
    dist = np.full(n * rays, np.nan)
    dist[ray] = np.linalg.norm(loc - q[ray // rays], axis=1)
    dist = dist.reshape(n, rays)
    hit = np.isfinite(dist)
    some = hit.any(axis=1)
    sdf = np.zeros(n)
    if some.any():
        d = dist[some]
        med = np.nanmedian(d, axis=1, keepdims=True)
        std = np.nanstd(d, axis=1, keepdims=True)
        keep = np.abs(d - med) <= std * (1 + 1e-9) + 1e-12 * size
        sdf[some] = np.where(keep, d, 0.0).sum(axis=1) / keep.sum(axis=1)
    if not some.all():
        log.debug("%d of %d points: no SDF ray hit the mesh (SDF 0)", int((~some).sum()), n)
    x = sdf / norm
    return np.stack([x, np.log1p(SDF_LOG_ALPHA * x) / math.log1p(SDF_LOG_ALPHA)], axis=1).astype(np.float32)


# --------------------------------------------------------------------------------------------
# combined
# --------------------------------------------------------------------------------------------

def _check_kinds(kinds) -> tuple[str, ...]:
    if isinstance(kinds, str):
        kinds = (kinds,)
    try:
        kinds = tuple(kinds)
    except TypeError:
        raise InputError(f"expected a sequence of kinds, got {kinds!r}", field="kinds") from None
    if not kinds:
        raise InputError("need at least one kind", field="kinds")
    for k in kinds:
        if k not in KINDS:
            raise InputError(f"unknown kind {k!r}; choose from {KINDS}", field="kinds")
    if len(set(kinds)) != len(kinds):
        raise InputError(f"kinds repeat: {kinds}", field="kinds")
    return kinds


def handcrafted_descriptors(shape: Shape, points, *, kinds: Sequence[str] = KINDS,
                            samples: int = DEFAULT_SAMPLES, seed: int = 0,
                            spin_radius: float = DEFAULT_SPIN_RADIUS, spin_bins: int = DEFAULT_SPIN_BINS,
                            pca_radii: Sequence[float] = DEFAULT_PCA_RADII, sdf_rays: int = DEFAULT_SDF_RAYS,
                            sdf_cone_deg: float = DEFAULT_SDF_CONE_DEG) -> np.ndarray:
    """Hand-crafted descriptors of surface points of a mesh shape, one block per kind.

    The surface is sampled (``samples`` area-uniform points from ``seed``); radii are fractions
    of :func:`shape_size`, so the result is invariant to rotation, translation and uniform
    scaling of the shape. Query normals come from :func:`surface_normals` (outward).

    Blocks, in the order of ``kinds``, each scaled by a fixed rule so that the largest distance
    two points can have in each block is about ``sqrt(2)`` (no kind dominates by its units):

    - ``"spin"``: :func:`spin_images` at ``spin_radius``, signed; unit-norm images already
      (``spin_bins ** 2`` values).
    - ``"pca"``: :func:`pca_descriptors` at ``pca_radii``, divided by ``sqrt(len(pca_radii))``
      (each radius's triple lies on the unit simplex).
    - ``"sdf"``: :func:`shape_diameter`'s two columns (relative SDF, log-normalised SDF), each in
      about [0, 1].

    Parameters
    ----------
    shape : Shape
        A mesh shape.
    points : (k, 3) float
        Points on its surface (not snapped; their closest face gives the normal).
    kinds : sequence of {'spin', 'pca', 'sdf'}
    samples : int
        Surface samples the spin images and PCA descriptors are computed from.
    seed : int
        Seed of the surface sampling.
    spin_radius : float
        Spin-image support, as a fraction of the shape size.
    spin_bins : int
    pca_radii : sequence of float
        PCA radii, as fractions of the shape size.
    sdf_rays : int
    sdf_cone_deg : float
        See :func:`shape_diameter`.

    Returns
    -------
    (k, d) float32
        ``d = spin_bins**2 + 3 * len(pca_radii) + 2`` with all kinds.
    """
    if not isinstance(shape, Shape):
        raise InputError(f"expected a Shape, got {type(shape).__name__}", field="shape")
    if shape.mesh is None:
        raise InputError("handcrafted descriptors need a mesh (ray casting, face normals); "
                         "this shape is a point cloud", field="shape.mesh")
    mesh = _check_mesh(shape.mesh, "shape.mesh")
    p = _check_points("points", points)
    kinds = _check_kinds(kinds)
    samples = _count("samples", samples, 3)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise InputError(f"expected an integer seed, got {seed!r}", field="seed")
    spin_radius = _positive("spin_radius", spin_radius)
    radii = check_array("pca_radii", pca_radii, ndim=1, dtype_kind="fiu", finite=True).astype(np.float64)
    if radii.size == 0 or (radii <= 0).any():
        raise InputError(f"need one or more positive radii, got {radii.tolist()}", field="pca_radii")

    size = shape_size(mesh)
    normals = surface_normals(mesh, p)
    need_samples = "spin" in kinds or "pca" in kinds
    if need_samples:
        sp, sn, _ = sample_surface(mesh, samples, int(seed))
    blocks = []
    for kind in kinds:
        if kind == "spin":
            blocks.append(spin_images(sp, sn, p, normals, radius=spin_radius * size, bins=spin_bins))
        elif kind == "pca":
            blocks.append(pca_descriptors(sp, p, radii=radii * size) / math.sqrt(radii.size))
        else:
            blocks.append(shape_diameter(mesh, p, normals, rays=sdf_rays, cone_deg=sdf_cone_deg,
                                         normalizer=size))
    return np.concatenate(blocks, axis=1).astype(np.float32)


_SETTINGS = tuple(inspect.signature(handcrafted_descriptors).parameters)[2:]


def handcrafted_describer(**settings) -> Callable[[Shape, np.ndarray], np.ndarray]:
    """A ``describe(shape, points) -> (k, d) float32`` callable with fixed settings.

    Parameters
    ----------
    **settings
        Keyword arguments of :func:`handcrafted_descriptors` (``kinds``, ``samples``, ``seed``, ...);
        unknown names raise :class:`~shapefam.errors.InputError` here rather than at first use.
    """
    for name in settings:
        if name not in _SETTINGS:
            raise InputError(f"unknown setting; choose from {_SETTINGS}", field=name)
    if "kinds" in settings:
        settings["kinds"] = _check_kinds(settings["kinds"])

    def describe(shape: Shape, points) -> np.ndarray:
        return handcrafted_descriptors(shape, points, **settings)

    describe.settings = dict(settings)
    return describe
