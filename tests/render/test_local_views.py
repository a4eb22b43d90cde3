"""Local views (thesis 3.1.3): direction selection, cameras, and that every view sees its point."""
import gzip

import numpy as np
import pytest
import trimesh

from shapefam.errors import InputError
from shapefam.render import (Camera, MeshRenderer, local_view_cameras, local_views,
                             select_view_directions, visible_directions)
from shapefam.render.localviews import bounding_sphere, fibonacci_directions, kmedoids_sphere


def _shape():
    """A chair-like shape with occlusion: a seat, a back and four legs (closed boxes)."""
    parts = [trimesh.creation.box(extents=(1.0, 0.1, 1.0)),
             trimesh.creation.box(extents=(1.0, 1.0, 0.1),
                                  transform=trimesh.transformations.translation_matrix(
                                      (0, 0.55, -0.45)))]
    for x in (-0.45, 0.45):
        for z in (-0.45, 0.45):
            parts.append(trimesh.creation.box(
                extents=(0.1, 0.8, 0.1),
                transform=trimesh.transformations.translation_matrix((x, -0.45, z))))
    # one closed surface without internal or coincident faces, so visibility is well defined
    m = trimesh.boolean.union(parts, engine="manifold")
    return m.subdivide().subdivide()  # smaller faces so that several fill a local view


@pytest.fixture(scope="module")
def chair():
    return _shape()


@pytest.fixture(scope="module")
def renderer(chair):
    with MeshRenderer(chair) as r:
        yield r


def test_fibonacci_directions_are_unit_and_spread():
    d = fibonacci_directions(150)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1)
    assert np.abs(d.mean(axis=0)).max() < 0.02
    nearest = np.sort(np.arccos(np.clip(d @ d.T, -1, 1)), axis=1)[:, 1]
    assert nearest.min() > 0.5 * nearest.mean()


def test_kmedoids_finds_three_clusters_and_is_seeded():
    rng = np.random.default_rng(3)
    centers = np.eye(3)
    pts = np.concatenate([c + 0.05 * rng.normal(size=(20, 3)) for c in centers])
    pts /= np.linalg.norm(pts, axis=1, keepdims=True)
    med = kmedoids_sphere(pts, 3, seed=0)
    assert sorted(med // 20) == [0, 1, 2]
    np.testing.assert_array_equal(med, kmedoids_sphere(pts, 3, seed=0))
    with pytest.raises(InputError):
        kmedoids_sphere(pts[:2], 3)


def test_visibility_of_seat_points(renderer, chair):
    top = np.flatnonzero(np.isclose(chair.face_normals, [0, 1, 0]).all(axis=1) &
                         (chair.triangles_center[:, 1] > 0.04) &
                         (np.abs(chair.triangles_center[:, 0]) < 0.3) &
                         (chair.triangles_center[:, 2] > 0))[:3]
    dirs, vis = visible_directions(renderer, top)
    assert vis.shape == (3, 150)
    up = dirs[:, 1]
    # a point on top of the seat is seen from (almost) straight above, never from below
    assert vis[:, up > 0.95].all()
    assert not vis[:, up < -0.2].any()


def test_each_local_view_sees_its_point(renderer, chair):
    rng = np.random.default_rng(0)
    fids = rng.choice(len(chair.faces), 8, replace=False)
    pts = chair.triangles_center[fids]
    dirs = select_view_directions(renderer, fids, seed=0)
    assert dirs.shape == (8, 3, 3)
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=2), 1)
    _, radius = bounding_sphere(chair.vertices)
    cams = local_view_cameras(pts, dirs, radius, resolution=65)
    assert len(cams) == 8 * 9
    np.testing.assert_allclose(cams[0].project(pts[:1])[0], [[32.5, 32.5]], atol=1e-9)
    fid = renderer.render(cams, outputs=("face_id",))["face_id"].reshape(8, 9, 65, 65)
    center = fid[:, :, 32, 32]
    # the center pixel shows the point's face, or a face touching it (the point is a centroid,
    # so only a pixel-size slip at a shared edge can hand the center to a neighbour)
    adj = {i: set() for i in fids}
    for i in fids:
        shared = np.isin(chair.faces, chair.faces[i]).any(axis=1)
        adj[i] = set(np.flatnonzero(shared))
    for i, f in enumerate(fids):
        for v in range(9):
            assert center[i, v] in adj[f], (i, v, center[i, v], f)
    assert (center == fids[:, None]).mean() > 0.9


def test_local_views_shapes_rotations_and_determinism(renderer, chair, artifacts):
    fids = np.array([10, 500, 1000])
    views, dirs = local_views(renderer, fids, resolution=48, seed=1, return_directions=True)
    assert views.shape == (3, 36, 48, 48) and views.dtype == np.float32
    assert views.min() >= 0 and views.max() <= 1
    # view (k, m, l) is image (k, m) rotated by l * 90 degrees
    for l in range(4):
        np.testing.assert_array_equal(views[:, l::4], np.rot90(views[:, 0::4], l, axes=(2, 3)))
    # each (k, m) image differs from the others and shows surface at its center
    assert (views[:, 0::4, 24, 24] < 1.0).all()
    again = local_views(renderer, fids, resolution=48, seed=1)
    np.testing.assert_array_equal(views, again)
    # through the embree renderer: visibility agrees almost everywhere (a flip at a pixel edge
    # may move a medoid), and with the same directions the images agree too
    with MeshRenderer(chair, backend="embree") as emb:
        vis_a = visible_directions(renderer, fids)[1]
        vis_b = visible_directions(emb, fids)[1]
        assert (vis_a == vis_b).mean() > 0.98
        same = local_views(emb, fids, resolution=48, directions=dirs)
    assert (np.abs(same - views) < 1e-3).mean() > 0.99

    from PIL import Image

    big = local_views(renderer, fids[1:2], resolution=96, seed=0)[0]
    sheet = big.reshape(9, 4, 96, 96).transpose(0, 2, 1, 3).reshape(9 * 96, 4 * 96)
    Image.fromarray((sheet * 255).astype(np.uint8)).save(artifacts / "render_local_views.png")


def test_local_views_accepts_points_and_batches(renderer, chair):
    fids = np.array([7, 300, 600, 900, 1200])
    pts = chair.triangles_center[fids]
    a = local_views(renderer, pts, resolution=24, batch=2)
    b = local_views(renderer, fids, resolution=24, batch=5)
    c = local_views(renderer, fids, resolution=24, batch=2)
    # batching only moves views between atlas tiles: last-bit differences, rare edge pixels
    assert (np.abs(b - c) > 1e-5).mean() < 1e-3
    # centroids computed two ways differ in the last float bits, which may flip an edge pixel
    assert (np.abs(a - b) > 1e-5).mean() < 1e-3


def test_point_without_visible_direction_falls_back_to_normal():
    # a small box inside a bigger closed box: the inner box is visible from nowhere
    outer = trimesh.creation.box(extents=(2, 2, 2))
    inner = trimesh.creation.box(extents=(0.2, 0.2, 0.2))
    mesh = trimesh.util.concatenate([outer, inner])
    fid = len(outer.faces) + int(np.flatnonzero(np.isclose(inner.face_normals, [1, 0, 0]).all(axis=1))[0])
    with MeshRenderer(mesh) as r:
        _, vis = visible_directions(r, np.array([fid]))
        assert not vis.any()
        d = select_view_directions(r, np.array([fid]))
    np.testing.assert_allclose(d[0], np.tile([1.0, 0, 0], (3, 1)), atol=1e-9)


def test_bad_local_view_inputs(renderer):
    with pytest.raises(InputError, match="points"):
        local_views(renderer, np.zeros((3, 2)))
    with pytest.raises(InputError, match="face ids"):
        local_views(renderer, np.array([10 ** 7]))
    with pytest.raises(InputError, match="rotations"):
        local_views(renderer, np.array([0]), rotations=3)
    with pytest.raises(InputError, match="resolution"):
        local_views(renderer, np.array([0]), resolution=0)
    assert local_views(renderer, np.zeros((0, 3)), resolution=8).shape == (0, 36, 8, 8)


def _read_off_gz(path):
    tok = gzip.open(path, "rt").read().split()
    nv, nf = int(tok[1]), int(tok[2])
    v = np.array(tok[4:4 + 3 * nv], float).reshape(nv, 3)
    f = np.array(tok[4 + 3 * nv:4 + 3 * nv + 4 * nf], int).reshape(nf, 4)[:, 1:]
    return trimesh.Trimesh(v, f, process=False)


def test_backends_agree_on_a_real_mesh(shared_data):
    path = shared_data / "psb" / "off" / "381.off.gz"
    if not path.exists():
        pytest.skip(f"{path} missing")
    mesh = _read_off_gz(path)
    c, r = bounding_sphere(mesh.vertices)
    cams = [Camera.look_at(c + 3 * r * d, c, width=128, height=128, fov_y_deg=40)
            for d in fibonacci_directions(6)]
    with MeshRenderer(mesh, backend="egl") as a, MeshRenderer(mesh, backend="embree") as b:
        fa, fb = a.render(cams, outputs=("face_id",)), b.render(cams, outputs=("face_id",))
    assert (fa["face_id"] == fb["face_id"]).mean() >= 0.99
    assert (fa["face_id"] >= 0).mean() > 0.05


def test_centroid_up_makes_views_independent_of_the_pose():
    from shapefam.datasets.families import make_shape

    shape = make_shape("chairs", 3)
    posed = make_shape("chairs", 3, rotate="so3")
    R = np.asarray(posed.metadata["rotation"])
    fids = np.arange(0, len(shape.mesh.faces), max(1, len(shape.mesh.faces) // 6))[:6]
    views, dirs = local_views(shape.mesh, fids, resolution=48, up="centroid", return_directions=True)
    turned = local_views(posed.mesh, fids, resolution=48, up="centroid", directions=dirs @ R.T)
    world = local_views(posed.mesh, fids, resolution=48, up="world", directions=dirs @ R.T)
    # the same cameras turned with the shape: equal images up to rasterization at the edges
    assert np.abs(turned - views).mean() < 0.01
    assert np.abs(world - views).mean() > 5 * np.abs(turned - views).mean()
    with pytest.raises(InputError, match="up"):
        local_views(shape.mesh, fids[:1], resolution=16, up="north")
