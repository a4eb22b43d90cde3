"""Descriptors of point clouds, such as partial depth scans (thesis 3.1.6, Fig. 3.14).

The networks read rendered local views, so a point cloud is first made renderable: each point
becomes a small disc facing its normal, as the thesis renders a scan "with a small ball
centered at each point". Normals a scanner does not give are estimated from the neighbours.
The network is not retrained on scans (neither is the thesis's).

    desc = describe_point_cloud(describer, scan.points)            # (n, 128)
    match = nearest_in_descriptor_space(desc_shape, desc)           # each scan point's match
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from shapefam.errors import InputError, check_array

__all__ = ["estimate_normals", "splat_radius", "splat_mesh", "describe_point_cloud"]


def estimate_normals(points, *, neighbours: int = 12, viewpoint=None) -> np.ndarray:
    """(n, 3) unit normals: the least-variance axis of each point's ``neighbours`` nearest points,
    turned towards ``viewpoint`` (a scanner's eye) or, without one, away from the centroid."""
    p = check_array("points", points, shape=(None, 3), dtype_kind="fiu", finite=True).astype(np.float64)
    if len(p) < 3:
        raise InputError(f"need at least 3 points to estimate normals, got {len(p)}", field="points")
    k = min(int(neighbours), len(p))
    if k < 3:
        raise InputError(f"need at least 3 neighbours, got {neighbours}", field="neighbours")
    _, nb = cKDTree(p).query(p, k=k)
    local = p[nb] - p[nb].mean(axis=1, keepdims=True)
    cov = np.einsum("nki,nkj->nij", local, local)
    _, vecs = np.linalg.eigh(cov)
    n = vecs[:, :, 0]  # eigh sorts ascending: the first axis varies least
    towards = (np.asarray(viewpoint, np.float64)[None] - p) if viewpoint is not None else p - p.mean(0)
    n[np.einsum("ij,ij->i", n, towards) < 0] *= -1
    return n


def splat_radius(points, *, neighbours: int = 6, factor: float = 1.0) -> np.ndarray:
    """(n,) disc radii that close the gaps of a cloud: ``factor`` x each point's distance to its
    ``neighbours``-th nearest neighbour. Per point, because a depth camera samples a surface it
    sees at a grazing angle sparsely in one direction: a radius from the median spacing leaves
    stripes there."""
    p = check_array("points", points, shape=(None, 3), dtype_kind="fiu", finite=True).astype(np.float64)
    k = int(neighbours)
    if k < 1:
        raise InputError(f"must be >= 1, got {neighbours}", field="neighbours")
    if len(p) <= k:
        raise InputError(f"need more than {k} points, got {len(p)}", field="points")
    d, _ = cKDTree(p).query(p, k=k + 1)
    r = factor * d[:, k]
    if not (r > 0).all():
        raise InputError(f"{int((r <= 0).sum())} points have {k} or more others at the same position",
                         field="points")
    return r


def splat_mesh(points, normals=None, *, radius: float | None = None, sides: int = 8):
    """``(trimesh.Trimesh, faces_per_point)``: a disc of ``radius`` (default
    :func:`splat_radius`) facing each point's normal (default :func:`estimate_normals`)."""
    import trimesh

    from shapefam.render.renderer import splat_geometry

    p = check_array("points", points, shape=(None, 3), dtype_kind="fiu", finite=True).astype(np.float64)
    n = estimate_normals(p) if normals is None else normals
    r = splat_radius(p) if radius is None else radius
    verts, faces, per_point = splat_geometry(p, n, r, disc_sides=sides)
    return trimesh.Trimesh(verts, faces, process=False), per_point


def describe_point_cloud(describer, points, normals=None, *, query=None, radius: float | None = None,
                         seed: int = 0) -> np.ndarray:
    """Descriptors of the points of a cloud (or of those at indices ``query``) with a
    :class:`~shapefam.descriptors.describe.PointDescriber` or a hand-crafted
    ``describe(shape, points)`` callable, both reading the disc mesh of :func:`splat_mesh`."""
    from shapefam.shape import Shape

    p = check_array("points", points, shape=(None, 3), dtype_kind="fiu", finite=True).astype(np.float64)
    idx = np.arange(len(p)) if query is None else check_array("query", query, ndim=1, dtype_kind="iu")
    if len(idx) and (idx.min() < 0 or idx.max() >= len(p)):
        raise InputError(f"query indices must lie in [0, {len(p)})", field="query")
    n = estimate_normals(p) if normals is None else check_array("normals", normals, shape=p.shape, dtype_kind="f",
                                                                  finite=True)
    mesh, per_point = splat_mesh(p, n, radius=radius)
    if hasattr(describer, "describe"):
        # the disc's centre vertex is the point itself, and its first face holds it; cameras stay
        # in front of the discs, as a closed surface would hide their backs
        return describer.describe(mesh, p[idx], idx * per_point, seed=seed, front=n[idx])
    return describer(Shape(mesh=mesh, name="point cloud"), p[idx])
