"""Point clouds made describable: normals, disc radii, disc meshes, cameras kept in front."""
from __future__ import annotations

import numpy as np
import pytest

from shapefam.descriptors.scans import describe_point_cloud, estimate_normals, splat_mesh, splat_radius
from shapefam.errors import InputError


def _grid(n=20, h=0.05):
    x, z = np.meshgrid(np.arange(n) * h, np.arange(n) * h)
    return np.column_stack([x.ravel(), np.zeros(n * n), z.ravel()])


def test_normals_of_a_plane_face_the_viewpoint_or_away_from_the_centroid():
    pts = _grid()
    up = estimate_normals(pts, viewpoint=(0.5, 3.0, 0.5))
    assert np.allclose(up, [0, 1, 0], atol=1e-9)
    down = estimate_normals(pts, viewpoint=(0.5, -3.0, 0.5))
    assert np.allclose(down, [0, -1, 0], atol=1e-9)
    sphere = np.random.default_rng(0).normal(size=(500, 3))
    sphere /= np.linalg.norm(sphere, axis=1, keepdims=True)
    n = estimate_normals(sphere)
    assert np.mean(np.sum(n * sphere, 1)) > 0.95  # outward


def test_radius_closes_the_gaps_of_a_grid_and_adapts_to_sparse_rows():
    h = 0.05
    r = splat_radius(_grid(h=h))
    # a grid point's 6th neighbour is a diagonal one (4 at h, then 4 at h * sqrt 2)
    interior = np.median(r)
    assert interior == pytest.approx(h * np.sqrt(2))
    stretched = _grid(h=h) * [1.0, 1.0, 3.0]  # rows 3 h apart
    assert np.median(splat_radius(stretched)) >= 3 * h - 1e-12


def test_splat_mesh_has_one_disc_per_point_centred_on_it():
    pts = _grid(6)
    mesh, per = splat_mesh(pts, sides=8)
    assert per == 8 and len(mesh.faces) == 8 * len(pts)
    # each disc's first face holds its point (the centre vertex)
    centres = np.asarray(mesh.vertices)[np.asarray(mesh.faces)[::per, 0]]
    np.testing.assert_allclose(centres, pts)
    assert np.allclose(np.asarray(mesh.face_normals)[:, 1] ** 2, 1)


def test_cameras_stay_in_front_of_one_sided_discs():
    from shapefam.render.localviews import select_view_directions

    pts = _grid(12)
    normals = estimate_normals(pts, viewpoint=(0.3, 2.0, 0.3))
    mesh, per = splat_mesh(pts, normals)
    q = np.arange(0, len(pts), 17)
    both = select_view_directions(mesh, pts[q], q * per, num_directions=60, k=3)
    front = select_view_directions(mesh, pts[q], q * per, num_directions=60, k=3, front=normals[q])
    assert np.all(front[..., 1] > 0)
    assert np.any(both[..., 1] < 0)  # a lone sheet of discs is seen from behind too


def test_describe_point_cloud_with_a_handcrafted_callable_and_with_the_shipped_network():
    from shapefam.datasets.families import make_shape
    from shapefam.datasets.families.scan import partial_scan
    from shapefam.descriptors import load_describer
    from shapefam.descriptors.handcrafted import DEFAULT_PCA_RADII, handcrafted_describer

    scan = partial_scan(make_shape("chairs", 3001), 1, resolution=48)
    q = np.arange(0, len(scan.points), max(1, len(scan.points) // 6))[:6]
    hand = describe_point_cloud(handcrafted_describer(kinds=("pca",)), scan.points, scan.normals, query=q)
    assert hand.shape == (len(q), 3 * len(DEFAULT_PCA_RADII)) and np.isfinite(hand).all()
    learned = describe_point_cloud(load_describer("chairs"), scan.points, query=q)
    assert learned.shape == (len(q), 128) and np.isfinite(learned).all()
    assert np.linalg.norm(learned[0] - learned[-1]) > 1e-3


def test_bad_input_is_refused_with_the_field_named():
    with pytest.raises(InputError, match="points"):
        estimate_normals(np.zeros((2, 3)))
    with pytest.raises(InputError, match="points"):
        splat_radius(np.zeros((20, 3)))
    with pytest.raises(InputError, match="query"):
        describe_point_cloud(lambda shape, pts: pts, _grid(5), query=[0, 99])
    with pytest.raises(InputError, match="radius"):
        splat_mesh(_grid(5), radius=np.ones(3))


def test_each_disc_takes_its_own_radius():
    pts = _grid(4)
    radii = np.linspace(0.01, 0.04, len(pts))
    mesh, per = splat_mesh(pts, radius=radii, sides=6)
    rim = np.asarray(mesh.vertices).reshape(len(pts), 7, 3)  # centre + 6 rim vertices per disc
    np.testing.assert_allclose(np.linalg.norm(rim[:, 1:] - rim[:, :1], axis=2), radii[:, None] * np.ones(6))
