"""Renderers bound to one mesh or point cloud: upload once, render many cameras per call."""
from __future__ import annotations

import numpy as np
import trimesh

from shapefam.errors import InputError, check_array
from shapefam.geometry.mesh_ops import mesh_arrays
from shapefam.render.backends import make_backend
from shapefam.render.camera import check_cameras
from shapefam.render.shading import check_outputs

ALL_OUTPUTS = ("shaded", "depth", "normal", "face_id")


def face_normals(vertices, faces) -> np.ndarray:
    """(nf, 3) unit normals by the right-hand rule; degenerate faces get (0, 0, 0)."""
    tri = vertices[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0)


class MeshRenderer:
    """A triangle mesh uploaded to a render backend once, rendered from many cameras.

    Parameters
    ----------
    mesh : trimesh.Trimesh, Shape with a mesh, or (vertices (nv, 3), faces (nf, 3))
    backend : {'egl', 'embree'} or None
        None: ``$SHAPEFAM_RENDER_BACKEND`` if set, else ``'egl'`` when an EGL context can be
        created, else ``'embree'``.

    Notes
    -----
    Faces are flat shaded and two-sided: each face's normal (right-hand rule) is turned towards
    the viewer, so the normal buffer always points at the camera. Use as a context manager or
    call :meth:`close` to free GL memory early.
    """

    def __init__(self, mesh, *, backend: str | None = None):
        v, f = mesh_arrays(mesh, point_cloud_hint="use PointCloudRenderer")
        self.vertices, self.faces = v, f
        self.face_normals = face_normals(v, f)
        self._backend = make_backend(backend, v, f, self.face_normals)
        self.backend = self._backend.name

    def render(self, cameras, outputs=ALL_OUTPUTS, background: float = 1.0, *,
               face_subsets=None) -> dict:
        """Render one camera or a sequence of cameras (all of one image size).

        Parameters
        ----------
        cameras : Camera or sequence of V Camera
        outputs : sequence of {'shaded', 'depth', 'normal', 'face_id'}
        background : float
            Value of background pixels in the shaded image (white by default).
        face_subsets : sequence of V int arrays, optional
            Draw only these faces in each view: a speed hint for callers that know the rest lies
            outside the view. It must be conservative (a face left out cannot occlude); the
            rasteriser honours it, the ray caster ignores it (rays only hit what is in view).

        Returns
        -------
        dict of arrays, row 0 = top of the image:
            ``shaded`` (V, H, W) float32 in [0, 1]: headlight Phong, grey material;
            ``depth`` (V, H, W) float32 view depth, ``inf`` on background;
            ``normal`` (V, H, W, 3) float32 world-space unit normals facing the camera, 0 on
            background; ``face_id`` (V, H, W) int32, -1 on background.
        """
        cams = check_cameras(cameras)
        outs = check_outputs(outputs)
        if face_subsets is not None:
            if len(face_subsets) != len(cams):
                raise InputError(f"need one face subset per camera ({len(cams)}), got "
                                 f"{len(face_subsets)}", field="face_subsets")
        if self._backend is None:
            raise InputError("this renderer is closed", field="renderer")
        return self._backend.render(cams, outs, float(background), face_subsets=face_subsets)

    def close(self):
        if self._backend is not None:
            self._backend.release()
            self._backend = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _icosphere(subdivisions: int):
    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    return np.asarray(s.vertices), np.asarray(s.faces)


def _disc(sides: int):
    ang = np.arange(sides) * 2 * np.pi / sides
    v = np.concatenate([[[0.0, 0.0, 0.0]], np.stack([np.cos(ang), np.sin(ang), 0 * ang], 1)])
    f = np.stack([np.zeros(sides, int), 1 + np.arange(sides), 1 + (np.arange(sides) + 1) % sides], 1)
    return v, f


def splat_geometry(points, normals=None, radius: float | None = None, *, subdivisions: int = 1,
                   disc_sides: int = 8):
    """A proxy mesh for a point cloud: an icosphere per point (no normals) or a disc facing each
    point's normal, of the given ``radius`` (one value or one per point; default 0.5 % of the
    bounding-box diagonal).

    Returns ``vertices (n * v, 3)``, ``faces (n * f, 3)`` and ``f``, the faces per point: face
    ``i`` belongs to point ``i // f``.
    """
    p = check_array("points", points, shape=(None, 3), dtype_kind="fiu", finite=True)
    if len(p) == 0:
        raise InputError("the point cloud is empty", field="points")
    p = p.astype(np.float64)
    if radius is None:
        diag = float(np.linalg.norm(p.max(0) - p.min(0)))
        radius = 0.005 * diag if diag > 0 else 0.01
    r = np.asarray(radius, dtype=np.float64)
    if r.ndim == 1 and len(r) != len(p):
        raise InputError(f"{len(r)} radii for {len(p)} points", field="radius")
    if r.ndim > 1 or not (np.isfinite(r).all() and (r > 0).all()):
        raise InputError(f"must be positive (one value or one per point), got {radius}", field="radius")
    r = r.reshape(-1, 1, 1) if r.ndim else r
    if normals is None:
        pv, pf = _icosphere(subdivisions)
        verts = p[:, None, :] + r * pv[None]
    else:
        nrm = check_array("normals", normals, shape=(len(p), 3), dtype_kind="f", finite=True)
        nrm = nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
        pv, pf = _disc(disc_sides)
        # an orthonormal frame (a, b) in each point's tangent plane
        helper = np.where(np.abs(nrm[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
        a = np.cross(nrm, helper)
        a /= np.linalg.norm(a, axis=1, keepdims=True)
        b = np.cross(nrm, a)
        verts = (p[:, None, :] + r * (pv[None, :, :1] * a[:, None] + pv[None, :, 1:2]
                                      * b[:, None]))
    nv = len(pv)
    faces = (pf[None] + nv * np.arange(len(p))[:, None, None]).reshape(-1, 3)
    return verts.reshape(-1, 3), faces, len(pf)


class PointCloudRenderer:
    """A point cloud drawn as small spheres (no normals) or oriented discs (with normals).

    Every point becomes a proxy mesh (an icosphere of ``subdivisions`` or a ``disc_sides``-gon
    facing its normal) of the given ``radius``; the result has the same outputs as
    :class:`MeshRenderer`, with ``face_id`` holding the *point* index (-1 background).

    Parameters
    ----------
    points : (n, 3) float
    normals : (n, 3) float, optional
    radius : float, optional
        Sphere / disc radius; default 0.5% of the bounding-box diagonal.
    backend : see :class:`MeshRenderer`
    subdivisions : int
        Icosphere subdivisions for spheres (1 = 80 faces per point).
    disc_sides : int
    """

    def __init__(self, points, normals=None, radius: float | None = None, *,
                 backend: str | None = None, subdivisions: int = 1, disc_sides: int = 8):
        verts, faces, self.faces_per_point = splat_geometry(points, normals, radius, subdivisions=subdivisions,
                                                            disc_sides=disc_sides)
        self._mesh = MeshRenderer((verts, faces), backend=backend)
        self.backend = self._mesh.backend
        self.points = np.asarray(points, dtype=np.float64)

    def render(self, cameras, outputs=ALL_OUTPUTS, background: float = 1.0) -> dict:
        """Same as :meth:`MeshRenderer.render`; ``face_id`` holds point indices."""
        out = self._mesh.render(cameras, outputs, background)
        if "face_id" in out:
            fid = out["face_id"]
            out["face_id"] = np.where(fid >= 0, fid // self.faces_per_point, -1).astype(np.int32)
        return out

    def close(self):
        self._mesh.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
