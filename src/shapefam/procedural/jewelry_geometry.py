"""Pure geometry of the jewelry rule set: pendant outlines and closed mesh pieces.

Every mesh function returns ``(vertices (n, 3) float64, faces (m, 3) int64)`` describing one
closed, consistently oriented (outward, counter-clockwise) 2-manifold shell. Outlines are
counter-clockwise closed polylines in the XY plane without a repeated last point.
"""
from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import Polygon

__all__ = ["outline_points", "smooth_resample", "outline_normals", "bevelled_slab", "cap_triangles",
           "circle_profile", "sweep_tube",
           "uv_sphere", "cone_spike", "brilliant_gem", "frame_from_z"]


# --------------------------------------------------------------------------- outlines
def _superellipse(n: int, a: float, b: float, p: float) -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, n, endpoint=False) + np.pi / 2
    c, s = np.cos(t), np.sin(t)
    e = 2.0 / p
    return np.stack([a * np.sign(c) * np.abs(c) ** e, b * np.sign(s) * np.abs(s) ** e], axis=1)


def _heart(n: int, width: float, cleft: float) -> np.ndarray:
    # Classic parametric heart (x = 16 sin^3 t, y = 13 cos t - 5 cos 2t - ...); ``cleft`` scales
    # the terms that pull the top centre down, from a shallow dip to a deep notch.
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    x = 16 * np.sin(t) ** 3
    y = 13 * np.cos(t) - (2 + 6 * cleft) * np.cos(2 * t) - 2 * np.cos(3 * t) - np.cos(4 * t)
    pts = np.stack([-x, y], axis=1)  # -x: counter-clockwise
    pts -= (pts.max(0) + pts.min(0)) / 2
    pts /= (pts[:, 1].max() - pts[:, 1].min())
    pts[:, 0] *= width / (pts[:, 0].max() - pts[:, 0].min())
    return pts


def _drop(n: int, width: float, tip: float) -> np.ndarray:
    # Tear drop, point up: x = -sin t sin^m(t/2), y = cos t (apex at t = 0); m grows with ``tip``
    # from a nearly round drop to a long pointed one.
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    m = 0.3 + 1.7 * tip
    pts = np.stack([-np.sin(t) * np.sin(t / 2) ** m, np.cos(t)], axis=1)
    pts -= (pts.max(0) + pts.min(0)) / 2
    pts /= (pts[:, 1].max() - pts[:, 1].min())
    pts[:, 0] *= width / (pts[:, 0].max() - pts[:, 0].min())
    return pts


def _star(points: int, width: float, depth: float) -> np.ndarray:
    k = np.arange(2 * points)
    ang = np.pi / 2 + k * np.pi / points
    r = np.where(k % 2 == 0, 1.0, depth)
    pts = np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1)
    pts -= (pts.max(0) + pts.min(0)) / 2
    pts /= (pts[:, 1].max() - pts[:, 1].min())
    pts[:, 0] *= width / (pts[:, 0].max() - pts[:, 0].min())
    return pts


def outline_points(kind: str, width: float, shape_param: float, star_points: int = 5) -> np.ndarray:
    """(k, 2) float64: the raw (possibly cornered) outline of height 1 centred at the origin.

    Parameters
    ----------
    kind : {"round", "heart", "drop", "star"}
    width : float
        Width / height ratio.
    shape_param : float in [0, 1] (round: squareness, heart: cleft depth, drop: tip sharpness) or
        the star's inner/outer radius ratio.
    star_points : int
    """
    if kind == "round":
        return _superellipse(256, width / 2, 0.5, 2.0 + 2.5 * shape_param)
    if kind == "heart":
        return _heart(256, width, shape_param)
    if kind == "drop":
        return _drop(256, width, shape_param)
    if kind == "star":
        return _star(star_points, width, shape_param)
    raise ValueError(f"unknown outline {kind!r}")


def _inradius(poly: Polygon, iterations: int = 40) -> float:
    """Radius of the largest disk inside ``poly`` (bisection on the inward buffer)."""
    lo, hi = 0.0, 0.5 * max(poly.bounds[2] - poly.bounds[0], poly.bounds[3] - poly.bounds[1])
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if poly.buffer(-mid).is_empty else (mid, hi)
    return lo


def smooth_resample(points: np.ndarray, corner_radius: float, max_segment: float) -> np.ndarray:
    """(n, 2): round the corners of a closed outline (radius ``corner_radius``), densified so no
    edge is longer than ``max_segment``; counter-clockwise, no repeated last point.

    Opening then closing by ``corner_radius`` rounds convex and concave corners alike, which is
    what keeps later normal offsets smaller than the radius (bevels) free of self-intersections.
    Arcs keep shapely's dense corner sampling, so tight corners are well resolved.
    """
    poly = Polygon(points).buffer(0)
    r = corner_radius
    opened = poly.buffer(-r, quad_segs=12)
    if opened.is_empty:
        # No disk of radius r fits (a slim 8-point star under the widest bevel: its inradius
        # is 0.143, the radius up to 0.152): round by the most the outline holds instead of
        # letting it vanish. Every outline this changes failed to build before.
        r = 0.95 * _inradius(poly)
        opened = poly.buffer(-r, quad_segs=12)
    poly = opened.buffer(2 * r, quad_segs=12).buffer(-r, quad_segs=12)
    if poly.geom_type != "Polygon":  # opening split it: keep the largest piece
        poly = max(poly.geoms, key=lambda g: g.area)
    ring = np.asarray(shapely.get_coordinates(poly.exterior))
    if not Polygon(ring).exterior.is_ccw:
        ring = ring[::-1]
    # Resample at equal arc length: even spacing keeps the windowed normals smooth.
    seg = np.linalg.norm(np.diff(ring, axis=0), axis=1)
    s = np.concatenate([[0], np.cumsum(seg)])
    n = max(64, int(np.ceil(s[-1] / max_segment)))
    q = np.arange(n) * s[-1] / n
    return np.stack([np.interp(q, s, ring[:, 0]), np.interp(q, s, ring[:, 1])], axis=1)


def outline_normals(ring: np.ndarray, window: int = 3) -> np.ndarray:
    """(n, 2): outward unit normals of a counter-clockwise closed ring.

    Tangents are chords over ``window`` neighbours each side (smooths the kinks a polygonal arc
    has, which would otherwise fold the bevel's inward offsets).
    """
    t = np.zeros_like(ring)
    for k in range(1, window + 1):
        t += (np.roll(ring, -k, axis=0) - np.roll(ring, k, axis=0)) / k
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    return np.stack([t[:, 1], -t[:, 0]], axis=1)


# --------------------------------------------------------------------------- solids
def _stitch_rings(n_rings: int, n: int, offset: int = 0) -> np.ndarray:
    """Quads (as triangles) between consecutive rings of ``n`` vertices, ring i at i*n."""
    i = np.arange(n)
    j = (i + 1) % n
    faces = []
    for r in range(n_rings - 1):
        a, b = r * n + i, r * n + j
        c, d = (r + 1) * n + j, (r + 1) * n + i
        faces.append(np.stack([a, b, c], 1))
        faces.append(np.stack([a, c, d], 1))
    return np.concatenate(faces) + offset


def bevelled_slab(ring: np.ndarray, half_thickness: float, bevel: float, steps: int = 4):
    """A closed slab: ``ring`` extruded to z in [-h, h] with rounded (quarter-circle) edges.

    Parameters
    ----------
    ring : (n, 2) float, counter-clockwise
    half_thickness : float
    bevel : float
        Bevel radius, ``0 < bevel <= half_thickness``; must stay below the outline's smallest
        convex radius of curvature so the inward offsets do not cross.
    """
    normals = outline_normals(ring)
    h, b = half_thickness, bevel
    phis = np.concatenate([np.linspace(-np.pi / 2, 0, steps + 1), np.linspace(0, np.pi / 2, steps + 1)])
    zs = np.concatenate([np.full(steps + 1, -(h - b)), np.full(steps + 1, h - b)]) + b * np.sin(phis)
    inset = b * (1 - np.cos(phis))
    n = len(ring)
    rings = [np.column_stack([ring - d * normals, np.full(n, z)]) for d, z in zip(inset, zs)]
    verts = np.concatenate(rings)
    # Ring order goes bottom -> top; with a CCW ring this winding faces outward.
    side = _stitch_rings(len(rings), n)
    inner = rings[-1][:, :2]
    tri = cap_triangles(inner)
    # Make the top cap face +z whatever the triangulator's winding.
    a, bb, c = inner[tri[:, 0]], inner[tri[:, 1]], inner[tri[:, 2]]
    cross = (bb[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (bb[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    tri = np.where((cross < 0)[:, None], tri[:, ::-1], tri)
    top = tri + (len(rings) - 1) * n
    bottom = tri[:, ::-1]
    return verts, np.concatenate([side, top, bottom]).astype(np.int64)


def cap_triangles(ring: np.ndarray) -> np.ndarray:
    """(n - 2, 3) int64: a triangulation of a simple polygon using exactly its vertices.

    A constrained Delaunay triangulation (GEOS): unlike ear clipping it never emits zero-area
    triangles on runs of collinear boundary points (straight edges sampled densely).
    """
    tris = shapely.constrained_delaunay_triangles(Polygon(ring))
    coords = shapely.get_coordinates(shapely.get_exterior_ring(shapely.get_parts(tris)))
    coords = coords.reshape(-1, 4, 2)[:, :3]
    index = {(float(x), float(y)): i for i, (x, y) in enumerate(ring)}
    try:
        out = np.array([[index[(float(x), float(y))] for x, y in t] for t in coords], dtype=np.int64)
    except KeyError:
        raise ValueError("triangulation introduced a vertex; the outline is not simple") from None
    if len(out) != len(ring) - 2:
        raise ValueError(f"triangulation has {len(out)} triangles for {len(ring)} vertices; "
                         "the outline is not simple")
    return out


def frame_from_z(path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-point (normal, binormal) of a closed 3D path, built from its tangent and +z."""
    t = np.roll(path, -1, axis=0) - np.roll(path, 1, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    ref = np.tile([0.0, 0.0, 1.0], (len(path), 1))
    near = np.abs(t[:, 2]) > 0.9
    ref[near] = [1.0, 0.0, 0.0]
    b = np.cross(t, ref)
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    nrm = np.cross(b, t)
    return nrm, b


def sweep_tube(path: np.ndarray, profile: np.ndarray, normals: np.ndarray | None = None,
               binormals: np.ndarray | None = None):
    """A closed tube: the closed 2D ``profile`` (p, 2), counter-clockwise, swept along the closed
    3D ``path`` (m, 3). Torus topology, so the shell is watertight without caps.

    ``normals``/``binormals`` (m, 3) give the frame in which profile (u, v) = u*N + v*B; by default
    :func:`frame_from_z`.
    """
    if normals is None:
        normals, binormals = frame_from_z(path)
    m, p = len(path), len(profile)
    verts = (path[:, None, :] + profile[None, :, 0:1] * normals[:, None, :]
             + profile[None, :, 1:2] * binormals[:, None, :]).reshape(-1, 3)
    i = np.arange(m)[:, None]
    j = np.arange(p)[None, :]
    i2, j2 = (i + 1) % m, (j + 1) % p
    a, b, c, d = i * p + j, i2 * p + j, i2 * p + j2, i * p + j2
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    # Orientation: the sweep direction x profile direction decides inward/outward; check with the
    # signed volume of one test tube once and flip if needed (deterministic, not a repair).
    if _signed_volume(verts, faces) < 0:
        faces = faces[:, ::-1]
    return verts, faces.astype(np.int64)


def _signed_volume(v: np.ndarray, f: np.ndarray) -> float:
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def circle_profile(radius: float, k: int) -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, k, endpoint=False)
    return radius * np.stack([np.cos(t), np.sin(t)], axis=1)


def uv_sphere(center, radius: float, n_lat: int = 8, n_lon: int = 14):
    """A closed UV sphere with poles on +-z."""
    th = np.linspace(0, np.pi, n_lat + 1)[1:-1]
    ph = np.linspace(0, 2 * np.pi, n_lon, endpoint=False)
    ring = np.stack([np.sin(th)[:, None] * np.cos(ph), np.sin(th)[:, None] * np.sin(ph),
                     np.repeat(np.cos(th)[:, None], n_lon, 1)], -1).reshape(-1, 3)
    verts = np.concatenate([[[0, 0, 1.0]], ring, [[0, 0, -1.0]]]) * radius + np.asarray(center)
    nr = n_lat - 1
    j = np.arange(n_lon)
    j2 = (j + 1) % n_lon
    faces = [np.stack([np.zeros(n_lon, int), 1 + j, 1 + j2], 1)]
    for r in range(nr - 1):
        a, b = 1 + r * n_lon + j, 1 + r * n_lon + j2
        c, d = 1 + (r + 1) * n_lon + j2, 1 + (r + 1) * n_lon + j
        faces += [np.stack([a, d, c], 1), np.stack([a, c, b], 1)]
    last = 1 + nr * n_lon
    base = 1 + (nr - 1) * n_lon
    faces.append(np.stack([np.full(n_lon, last), base + j2, base + j], 1))
    return verts, np.concatenate(faces).astype(np.int64)


def _orient(verts, faces):
    return (verts, faces[:, ::-1].copy()) if _signed_volume(verts, faces) < 0 else (verts, faces)


def cone_spike(base_center, direction, length: float, radius: float, sections: int = 10):
    """A closed cone from a disc of ``radius`` at ``base_center`` to a tip ``length`` along
    ``direction`` (unit 3-vector)."""
    d = np.asarray(direction, float)
    d /= np.linalg.norm(d)
    u = np.cross(d, [0, 0, 1.0]) if abs(d[2]) < 0.9 else np.cross(d, [1.0, 0, 0])
    u /= np.linalg.norm(u)
    w = np.cross(d, u)
    t = np.linspace(0, 2 * np.pi, sections, endpoint=False)
    ring = np.asarray(base_center) + radius * (np.cos(t)[:, None] * u + np.sin(t)[:, None] * w)
    tip = np.asarray(base_center) + length * d
    verts = np.concatenate([ring, [tip], [np.asarray(base_center, float)]])
    j = np.arange(sections)
    j2 = (j + 1) % sections
    faces = np.concatenate([np.stack([j, j2, np.full(sections, sections)], 1),
                            np.stack([j2, j, np.full(sections, sections + 1)], 1)])
    return _orient(verts, faces.astype(np.int64))


def brilliant_gem(center, radius: float, facets: int = 16):
    """A round brilliant-like stone lying on the XY plane, table facing +z: girdle, crown to an
    octagonal-ish table, pavilion to a culet. ``center`` is the girdle centre."""
    c = np.asarray(center, float)
    t = np.linspace(0, 2 * np.pi, facets, endpoint=False)
    girdle_lo = np.stack([radius * np.cos(t), radius * np.sin(t), np.full(facets, -0.03 * radius)], 1)
    girdle_hi = np.stack([radius * np.cos(t), radius * np.sin(t), np.full(facets, 0.03 * radius)], 1)
    t2 = t + np.pi / facets
    table = np.stack([0.55 * radius * np.cos(t2), 0.55 * radius * np.sin(t2), np.full(facets, 0.32 * radius)], 1)
    verts = np.concatenate([girdle_lo, girdle_hi, table, [[0, 0, 0.32 * radius]], [[0, 0, -0.45 * radius]]]) + c
    j = np.arange(facets)
    j2 = (j + 1) % facets
    lo, hi, tb = 0, facets, 2 * facets
    top, culet = 3 * facets, 3 * facets + 1
    faces = np.concatenate([
        np.stack([lo + j, lo + j2, hi + j2], 1), np.stack([lo + j, hi + j2, hi + j], 1),  # girdle band
        np.stack([hi + j, hi + j2, tb + j], 1), np.stack([hi + j2, tb + j2, tb + j], 1),  # crown
        np.stack([tb + j, tb + j2, np.full(facets, top)], 1),  # table (fan)
        np.stack([lo + j2, lo + j, np.full(facets, culet)], 1),  # pavilion
    ])
    return _orient(verts, faces.astype(np.int64))
