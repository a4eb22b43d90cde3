"""Multi-scale local views around surface points (thesis section 3.1.3).

For each surface point p:

1. **Visibility.** The shape is rendered (face-id and depth buffers) from ``num_directions``
   directions spread uniformly over the sphere (a Fibonacci lattice). The thesis renders in
   perspective; we use orthographic cameras framing the bounding sphere, because then the pixel
   ray through p runs exactly along the line on which step 3 puts the local cameras, so a
   direction that passes the test is a direction whose local cameras see p. p counts as visible
   from a direction when the pixel p projects into shows p's own face, or shows a depth within
   ``depth_tol`` of p's (default half a pixel's width in world units: a neighbouring face of a
   smooth surface, or p's own face when it is smaller than a pixel). Grazing directions may
   fail both tests; that only drops directions nobody would want as a view.
2. **Pruning.** K-medoids (K = ``k``) on the visible directions with the great-circle (angular)
   distance, as in the thesis, k-medoids++ seeding from ``seed``. With fewer than K visible
   directions the visible ones are repeated cyclically; with none, the face normal turned
   towards the outside of the bounding sphere stands in (so a point in a cavity still gets
   views, from where the surface faces).
3. **Cameras.** For each selected direction d and each fraction s in ``distances`` (0.25,
   0.5, 0.75) a perspective camera sits at ``p + s * R * d`` (R = bounding-sphere radius)
   looking at p, up = +Y (or -Z/+Z when d is vertical). The thesis gives no field of view: we
   use ``fov_y_deg = 60`` so each view frames a neighbourhood of half-width ``0.58 * s * R``,
   i.e. proportional to the distance, which makes the three views three scales. The near plane
   is at ``0.01 * s * R``: everything between camera and p is drawn and may occlude (the segment
   from p to the camera lies on the ray along which p was seen from outside the bounding sphere
   in step 1, so p itself is unoccluded there, up to that test's pixel accuracy).
4. **Rotations.** The L = 4 in-plane rotations by 90 degrees are exact rotations of the square
   image about its center (the principal point), so only K*M = 9 images are rendered per point
   and the other 27 are ``np.rot90`` copies: view ``(k, m, l)`` is at index ``(k*M + m)*L + l``
   and is image ``(k, m)`` rotated counter-clockwise by ``l * 90`` degrees.

Rendering is batched over many points: one renderer call draws ``batch * K * M`` views into a
texture atlas and reads them back at once.
"""
from __future__ import annotations

import logging
import math

import numpy as np

from shapefam.errors import InputError, check_array
from shapefam.render.camera import Camera
from shapefam.render.framing import bounding_sphere  # bounding-box center, farthest vertex
from shapefam.render.renderer import MeshRenderer

log = logging.getLogger(__name__)

LOCAL_FOV_Y_DEG = 60.0


def fibonacci_directions(n: int) -> np.ndarray:
    """(n, 3) unit vectors spread uniformly over the sphere (Fibonacci lattice, deterministic)."""
    i = np.arange(n) + 0.5
    y = 1 - 2 * i / n
    r = np.sqrt(np.maximum(0.0, 1 - y * y))
    phi = i * math.pi * (3 - math.sqrt(5))
    return np.stack([r * np.sin(phi), y, r * np.cos(phi)], axis=1)


def _as_renderer(mesh, backend):
    return (mesh, False) if isinstance(mesh, MeshRenderer) else (MeshRenderer(mesh, backend=backend), True)


def _points_and_faces(renderer: MeshRenderer, points, face_ids):
    """Resolve (points, face_ids): ints (1-D) are face ids (points = centroids); (n, 3) floats
    are points, whose faces are found by closest point unless ``face_ids`` is given."""
    v, f = renderer.vertices, renderer.faces
    arr = np.asarray(points)
    if arr.ndim == 1 and arr.dtype.kind in "iu":
        fid = arr.astype(np.int64)
        if len(fid) and (fid.min() < 0 or fid.max() >= len(f)):
            raise InputError(f"face ids must lie in [0, {len(f)})", field="points")
        return v[f[fid]].mean(axis=1), fid
    p = check_array("points", arr, shape=(None, 3), dtype_kind="f", finite=True).astype(float)
    if face_ids is not None:
        fid = check_array("face_ids", face_ids, shape=(len(p),), dtype_kind="iu").astype(np.int64)
        if len(fid) and (fid.min() < 0 or fid.max() >= len(f)):
            raise InputError(f"face ids must lie in [0, {len(f)})", field="face_ids")
        return p, fid
    if len(p) == 0:
        return p, np.zeros(0, np.int64)
    import trimesh

    _, _, fid = trimesh.proximity.closest_point(trimesh.Trimesh(v, f, process=False), p)
    return p, np.asarray(fid, dtype=np.int64)


def visible_directions(mesh, points, face_ids=None, *, num_directions: int = 150,
                       resolution: int = 256, depth_tol: float | None = None,
                       backend: str | None = None):
    """Which of ``num_directions`` sphere directions each point is visible from.

    Parameters
    ----------
    mesh : trimesh.Trimesh, (vertices, faces) or MeshRenderer
    points : (n, 3) float or (n,) int face ids (points = face centroids)
    face_ids : (n,) int, optional
        The face each point lies on (found by closest point when omitted).
    num_directions : int
    resolution : int
        Side of the face-id buffers.
    depth_tol : float, optional
        Depth tolerance of the visibility test; default half a pixel's world-space width.

    Returns
    -------
    directions : (D, 3) float64
        Unit vectors from the shape's center towards the cameras.
    visible : (n, D) bool
    """
    renderer, own = _as_renderer(mesh, backend)
    try:
        p, fid = _points_and_faces(renderer, points, face_ids)
        center, radius = bounding_sphere(renderer.vertices)
        dirs = fibonacci_directions(num_directions)
        # orthographic cameras: the pixel ray through p runs along -d, the very line on which
        # the local cameras p + s*R*d sit, so "p visible from d" means those cameras see p too
        height = 2.04 * radius
        footprint = height / resolution
        tol = 0.5 * footprint if depth_tol is None else float(depth_tol)
        cams = [Camera.look_at(center + 2 * radius * d, center, width=resolution,
                               height=resolution, projection="orthographic",
                               ortho_height=height, near=0.5 * radius, far=3.5 * radius)
                for d in dirs]
        visible = np.zeros((len(p), len(dirs)), bool)
        for start in range(0, len(cams), 64):
            out = renderer.render(cams[start:start + 64], outputs=("depth", "face_id"))
            for j, cam in enumerate(cams[start:start + 64]):
                xy, depth = cam.project(p)
                px = np.clip(np.floor(xy).astype(int), 0, resolution - 1)
                own_face = out["face_id"][j][px[:, 1], px[:, 0]] == fid
                same_depth = np.abs(out["depth"][j][px[:, 1], px[:, 0]] - depth) <= tol
                visible[:, start + j] = own_face | same_depth
        return dirs, visible
    finally:
        if own:
            renderer.close()


def kmedoids_sphere(directions, k: int, seed=0, max_iter: int = 100) -> np.ndarray:
    """Indices of ``k`` medoids of unit ``directions`` (m, 3) under the angular distance.

    k-medoids++ seeding, then alternating assignment / medoid update until nothing changes.
    Requires ``m >= k``. Deterministic for a given ``seed`` (int or numpy Generator).
    """
    d = np.asarray(directions, dtype=float)
    m = len(d)
    if m < k:
        raise InputError(f"need at least k={k} directions, got {m}", field="directions")
    rng = np.random.default_rng(seed)
    dist = np.arccos(np.clip(d @ d.T, -1.0, 1.0))
    med = [int(rng.integers(m))]
    for _ in range(1, k):
        dmin = dist[:, med].min(axis=1)
        w = dmin ** 2
        med.append(int(rng.choice(m, p=w / w.sum())) if w.sum() > 0 else
                   int(next(i for i in range(m) if i not in med)))
    med = np.array(med)
    for _ in range(max_iter):
        assign = np.argmin(dist[:, med], axis=1)
        new = med.copy()
        for c in range(k):
            members = np.flatnonzero(assign == c)
            if len(members):
                new[c] = members[np.argmin(dist[np.ix_(members, members)].sum(axis=1))]
        if np.array_equal(new, med):
            break
        med = new
    return med


def select_view_directions(mesh, points, face_ids=None, *, num_directions: int = 150, k: int = 3,
                           seed=0, resolution: int = 256, backend: str | None = None, front=None):
    """K representative visible viewing directions per point (thesis 3.1.3 pre-processing).

    Parameters are those of :func:`visible_directions` plus ``k`` and ``seed`` (K-medoids) and
    ``front``: optional (n, 3) normals; directions behind them are not used. A one-sided
    surface, such as a scan drawn as discs, is visible from behind, where a closed mesh would
    hide it.

    Returns
    -------
    (n, k, 3) float64
        Unit vectors from each point towards its cameras (see the module docstring for points
        with fewer than ``k`` visible directions).
    """
    renderer, own = _as_renderer(mesh, backend)
    try:
        p, fid = _points_and_faces(renderer, points, face_ids)
        dirs, vis = visible_directions(renderer, p, fid, num_directions=num_directions,
                                       resolution=resolution)
        if front is not None:
            nrm = check_array("front", front, shape=(len(p), 3), dtype_kind="f", finite=True)
            vis = vis & (nrm @ dirs.T > 0)
        center, _ = bounding_sphere(renderer.vertices)
        rng = np.random.default_rng(seed)
        out = np.empty((len(p), k, 3))
        for i in range(len(p)):
            cand = dirs[vis[i]]
            if len(cand) >= k:
                out[i] = cand[kmedoids_sphere(cand, k, rng)]
            elif len(cand):
                out[i] = cand[np.arange(k) % len(cand)]
            else:
                n = renderer.face_normals[fid[i]]
                if np.dot(n, p[i] - center) < 0:
                    n = -n
                if not np.any(n):
                    n = (p[i] - center) / max(np.linalg.norm(p[i] - center), 1e-12)
                log.debug("point %d is visible from no direction; using its normal", i)
                out[i] = n
        return out
    finally:
        if own:
            renderer.close()


def _up_in_view(up: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``up`` made perpendicular to the viewing axis ``u``; +Y (or +Z) where it is too close
    to the axis to give a roll."""
    w = up - (up @ u) * u
    if np.linalg.norm(w) <= 1e-3 * max(np.linalg.norm(up), 1e-12):
        w = np.array([0.0, 1.0, 0.0]) if abs(u[1]) < 0.99 else np.array([0.0, 0.0, 1.0])
        w = w - (w @ u) * u
    return w / np.linalg.norm(w)


def local_view_cameras(points, directions, radius: float, *, distances=(0.25, 0.5, 0.75),
                       resolution: int = 227, fov_y_deg: float = LOCAL_FOV_Y_DEG, up=None) -> list:
    """The K*M local cameras per point, point-major: camera ``(i*K + k)*M + m``.

    Parameters
    ----------
    points : (n, 3) float
    directions : (n, K, 3) float
        Unit vectors from each point towards its cameras (:func:`select_view_directions`).
    radius : float
        Bounding-sphere radius R; camera m sits at ``distances[m] * R`` from the point.
    up : (n, 3) float, optional
        Each point's image "up" direction (projected perpendicular to each viewing axis);
        default world +Y.
    """
    p = check_array("points", points, shape=(None, 3), dtype_kind="f", finite=True)
    d = check_array("directions", directions, shape=(len(p), None, 3), dtype_kind="f",
                    finite=True)
    ups = None if up is None else check_array("up", up, shape=(len(p), 3), dtype_kind="f", finite=True)
    if not radius > 0:
        raise InputError(f"must be positive, got {radius}", field="radius")
    cams = []
    for i in range(len(p)):
        for kk in range(d.shape[1]):
            u = d[i, kk] / np.linalg.norm(d[i, kk])
            roll = {} if ups is None else {"up": _up_in_view(ups[i], u)}
            for s in distances:
                dist = s * radius
                cams.append(Camera.look_at(p[i] + dist * u, p[i], width=resolution,
                                           height=resolution, fov_y_deg=fov_y_deg,
                                           near=0.01 * dist, far=dist + 2.0 * radius, **roll))
    return cams


def surface_centroid(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(3,) area-weighted centroid of a triangle surface (moves with the shape under any
    rigid motion, and does not depend on the tessellation as a vertex mean does)."""
    tri = np.asarray(vertices, dtype=np.float64)[np.asarray(faces)]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    total = area.sum()
    return (tri.mean(axis=1) * area[:, None]).sum(0) / total if total > 0 else tri.reshape(-1, 3).mean(0)


def local_views(mesh, points, face_ids=None, *, resolution: int = 227, num_directions: int = 150,
                k: int = 3, distances=(0.25, 0.5, 0.75), rotations: int = 4, seed=0,
                batch: int = 32, visibility_resolution: int = 256, backend: str | None = None,
                directions=None, return_directions: bool = False, up: str = "world", front=None):
    """Shaded local views around surface points (thesis 3.1.3; see the module docstring).

    Parameters
    ----------
    mesh : trimesh.Trimesh, (vertices, faces) or MeshRenderer
    points : (n, 3) float surface points, or (n,) int face ids (points = face centroids)
    face_ids : (n,) int, optional
        Faces of ``points`` (found by closest point when omitted).
    resolution : int
        Image side (227 in the thesis).
    num_directions, k, distances, rotations, seed
        Thesis settings: 150 directions, K=3 medoids, M=3 distances (fractions of the
        bounding-sphere radius), L=4 in-plane rotations by 90 degrees; ``seed`` drives K-medoids.
    batch : int
        Points rendered per backend call.
    visibility_resolution : int
        Side of the face-id buffers of the visibility test.
    directions : (n, k, 3) float, optional
        Use these viewing directions (unit vectors from each point towards its cameras) instead
        of selecting them (:func:`select_view_directions`).
    return_directions : bool
        Also return the (n, k, 3) directions used.
    front : (n, 3) float, optional
        Normals of the points: directions behind them are not selected (for one-sided
        surfaces such as point clouds drawn as discs; see :func:`select_view_directions`).
    up : str
        The images' "up": ``"world"`` (+Y, the thesis's setting; a rotated shape gives rolled
        views, which the in-plane rotations only partly cover) or ``"centroid"`` (towards the
        shape's surface centroid, which turns with the shape: the roll of each view then no
        longer depends on the shape's pose).

    Returns
    -------
    views : (n, k*M*L, resolution, resolution) float32 in [0, 1]
        Headlight Phong images (white background); view ``(k, m, l)`` at ``(k*M + m)*L + l``.
    """
    if rotations not in (1, 2, 4):
        raise InputError(f"rotations must be 1, 2 or 4 (90-degree steps), got {rotations}",
                         field="rotations")
    for name, value in (("resolution", resolution), ("batch", batch)):
        if not isinstance(value, (int, np.integer)) or value < 1:
            raise InputError(f"must be a positive integer, got {value!r}", field=name)
    if up not in ("world", "centroid"):
        raise InputError(f"must be 'world' or 'centroid', got {up!r}", field="up")
    distances = tuple(float(s) for s in distances)
    if not distances or min(distances) <= 0:
        raise InputError(f"need positive distances, got {distances}", field="distances")
    renderer, own = _as_renderer(mesh, backend)
    try:
        p, fid = _points_and_faces(renderer, points, face_ids)
        n, m = len(p), len(distances)
        if directions is not None:
            dirs = check_array("directions", directions, shape=(n, None, 3), dtype_kind="f",
                               finite=True)
            k = dirs.shape[1]
        elif n:
            dirs = select_view_directions(renderer, p, fid, num_directions=num_directions, k=k,
                                          seed=seed, resolution=visibility_resolution, front=front)
        else:
            dirs = np.zeros((0, k, 3))
        per_point = k * m
        views = np.empty((n, per_point * rotations, resolution, resolution), np.float32)
        _, radius = bounding_sphere(renderer.vertices)
        centre = surface_centroid(renderer.vertices, renderer.faces) if up == "centroid" else None
        for start in range(0, n, batch):
            stop = min(n, start + batch)
            ups = None if up == "world" else centre[None, :] - p[start:stop]
            cams = local_view_cameras(p[start:stop], dirs[start:stop], radius,
                                      distances=distances, resolution=resolution, up=ups)
            # no per-view frustum culling: measured, culling every view cost as much time
            # as it saved (faces outside a frustum are cheap for the rasteriser anyway)
            imgs = renderer.render(cams, outputs=("shaded",))["shaded"]
            imgs = imgs.reshape(stop - start, per_point, resolution, resolution)
            step = 4 // rotations
            for l in range(rotations):
                # rotating the square image == rolling the camera by l*90 degrees (exact)
                views[start:stop, l::rotations] = np.rot90(imgs, k=l * step, axes=(2, 3))
        return (views, dirs) if return_directions else views
    finally:
        if own:
            renderer.close()
