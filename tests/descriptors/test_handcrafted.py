"""Hand-crafted descriptors: invariances, closed-form cases, discriminative sanity, bad input."""
from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from shapefam.descriptors.handcrafted import (KINDS, handcrafted_describer, handcrafted_descriptors,
                                              pca_descriptors, sample_surface, shape_diameter, shape_size,
                                              spin_images, surface_normals)
from shapefam.errors import InputError
from shapefam.shape import Shape


@pytest.fixture(scope="module")
def chairs():
    from shapefam.datasets.families import make_collection

    return make_collection("chairs", 2, 0)


def queries(shape: Shape, count: int = 150) -> np.ndarray:
    """Random surface points plus the shape's present feature points (on edges and vertices)."""
    p, _, _ = sample_surface(shape.mesh, count, 1)
    return np.vstack([p, shape.feature_points[shape.feature_mask]])


def moved(shape: Shape, rotation=np.eye(3), shift=np.zeros(3), scale=1.0) -> Shape:
    v = scale * np.asarray(shape.mesh.vertices) @ rotation.T + shift
    return Shape(mesh=trimesh.Trimesh(v, shape.mesh.faces, process=False))


@pytest.mark.parametrize("kind", KINDS)
def test_invariant_to_rotation_and_translation(chairs, kind):
    shape = chairs[0]
    R = Rotation.random(random_state=3).as_matrix()
    shift = np.array([0.3, -2.0, 5.0])
    q = queries(shape)
    a = handcrafted_descriptors(shape, q, kinds=(kind,))
    b = handcrafted_descriptors(moved(shape, R, shift), q @ R.T + shift, kinds=(kind,))
    assert np.abs(a).max() > 0
    np.testing.assert_allclose(a, b, atol=1e-4)


def test_invariant_to_uniform_scale(chairs):
    shape = chairs[0]
    q = queries(shape)
    a = handcrafted_descriptors(shape, q)
    b = handcrafted_descriptors(moved(shape, scale=3.7), 3.7 * q)
    assert a.shape == (len(q), 16 * 16 + 3 * 4 + 2) and a.dtype == np.float32
    np.testing.assert_allclose(a, b, atol=1e-4)


def feature(shape: Shape, name: str) -> np.ndarray:
    j = list(shape.metadata["feature_names"]).index(name)
    assert shape.feature_mask[j]
    return shape.feature_points[j:j + 1]


@pytest.mark.parametrize("kind", KINDS)
def test_different_feature_points_differ(chairs, kind):
    shape = chairs[0]
    corner = handcrafted_descriptors(shape, feature(shape, "seat_front_left"), kinds=(kind,))
    tip = handcrafted_descriptors(shape, feature(shape, "leg_front_left_tip"), kinds=(kind,))
    assert np.linalg.norm(corner - tip) > 0.01


@pytest.mark.parametrize("kind", KINDS + ("all",))
def test_same_feature_on_two_chairs_is_nearer_than_random_pairs(chairs, kind):
    kinds = KINDS if kind == "all" else (kind,)
    a, b = chairs
    common = a.feature_mask & b.feature_mask
    assert common.sum() >= 2
    same = np.linalg.norm(handcrafted_descriptors(a, a.feature_points[common], kinds=kinds)
                          - handcrafted_descriptors(b, b.feature_points[common], kinds=kinds), axis=1)
    pa, _, _ = sample_surface(a.mesh, 200, 5)
    pb, _, _ = sample_surface(b.mesh, 200, 6)
    rand = np.linalg.norm(handcrafted_descriptors(a, pa, kinds=kinds)
                          - handcrafted_descriptors(b, pb, kinds=kinds), axis=1)
    assert same.mean() < rand.mean()


def test_shape_size_is_rotation_invariant_and_matches_closed_forms():
    sphere = trimesh.creation.icosphere(4, radius=1.0)
    assert shape_size(sphere) == pytest.approx(2 * math.sqrt(3), rel=1e-3)   # the sphere's bbox diagonal
    cube = trimesh.creation.box((1.0, 1.0, 1.0))
    assert shape_size(cube) == pytest.approx(math.sqrt(5), rel=1e-12)
    R = Rotation.random(random_state=0).as_matrix()
    turned = trimesh.Trimesh(cube.vertices @ R.T + 4.0, cube.faces, process=False)
    assert shape_size(turned) == pytest.approx(math.sqrt(5), rel=1e-12)


def test_normals_are_outward_pseudonormals_at_corners_and_edges():
    cube = trimesh.creation.box((2.0, 2.0, 2.0))
    pts = np.array([[1.0, 1.0, 1.0], [1.0, 1.0, 0.0], [0.3, -0.2, -1.0]])
    want = np.array([[1, 1, 1] / np.sqrt(3), [1, 1, 0] / np.sqrt(2), [0, 0, -1]])
    np.testing.assert_allclose(surface_normals(cube, pts), want, atol=1e-9)
    inverted = cube.copy()
    inverted.invert()              # consistently inward winding: turned outward by the volume sign
    np.testing.assert_allclose(surface_normals(inverted, pts), want, atol=1e-9)
    open_box = trimesh.Trimesh(cube.vertices, cube.faces[2:], process=False)   # one side removed
    assert not open_box.is_watertight
    flipped = open_box.copy()
    flipped.invert()               # ray parity turns them outward anyway
    side = np.array([[0.3, -0.2, -1.0], [-1.0, 0.1, 0.4]])
    np.testing.assert_allclose(surface_normals(flipped, side), [[0, 0, -1], [-1, 0, 0]], atol=1e-9)


def sphere_points(radius=2.0):
    sphere = trimesh.creation.icosphere(3, radius=radius)
    p, _, _ = sample_surface(sphere, 200, 0)
    return sphere, p, surface_normals(sphere, p)


def test_sdf_of_a_sphere_is_about_its_diameter():
    sphere, p, n = sphere_points(2.0)
    raw = shape_diameter(sphere, p, n, normalizer=1.0)
    # rays off the axis see shorter chords: 60-degree cone -> ~0.93 of the diameter
    assert raw[:, 0].mean() == pytest.approx(4.0, rel=0.1)
    assert raw[:, 0].std() < 0.01 * 4.0
    rel = shape_diameter(sphere, p, n)
    np.testing.assert_allclose(rel[:, 0], raw[:, 0] / shape_size(sphere), rtol=1e-5)
    np.testing.assert_allclose(rel[:, 1], np.log1p(4 * rel[:, 0]) / np.log(5), rtol=1e-5)


def test_sdf_of_a_thin_box_is_about_its_thickness():
    box = trimesh.creation.box((1.0, 0.05, 0.8))
    p, _, _ = sample_surface(box, 2000, 0)
    n = surface_normals(box, p)
    inner = (np.abs(n[:, 1]) > 0.99) & (np.abs(p[:, 0]) < 0.4) & (np.abs(p[:, 2]) < 0.3)
    sdf = shape_diameter(box, p[inner], n[inner], normalizer=1.0)[:, 0]
    assert sdf.mean() == pytest.approx(0.05, rel=0.1)


def test_sdf_is_zero_where_no_ray_hits():
    plane = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]], process=False)
    sdf = shape_diameter(plane, [[0.5, 0.5, 0.0]], [[0.0, 0.0, 1.0]], normalizer=1.0)
    assert sdf.tolist() == [[0.0, 0.0]]


def plane_samples(count=20000):
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-1, 1, (count, 2)), np.zeros(count)])
    return pts, np.tile([0.0, 0.0, 1.0], (count, 1))


def test_spin_image_of_a_plane_lies_on_the_zero_height_row():
    pts, nrm = plane_samples()
    q, qn = np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]])
    img = spin_images(pts, nrm, q, qn, radius=0.5, bins=16).reshape(16, 16)
    assert np.linalg.norm(img) == pytest.approx(1.0, rel=1e-6)
    # beta = 0 sits on the border of beta bins 7 and 8: bilinear weights split it evenly
    np.testing.assert_allclose(img[:, 7], img[:, 8], rtol=1e-6)
    assert img[:, [0, 1, 2, 3, 4, 5, 6, 9, 10, 11, 12, 13, 14, 15]].max() == 0
    # alpha in [r/2, r] covers three times the area of alpha in [0, r/2]
    assert img[8:, 7].sum() / img[:8, 7].sum() == pytest.approx(3.0, rel=0.15)
    unsigned = spin_images(pts, nrm, q, -qn, radius=0.5, bins=16, signed=False).reshape(16, 16)
    assert unsigned[:, 1:].max() == 0 and unsigned[:, 0].sum() > 0


def test_spin_image_sign_tells_convex_from_concave():
    sphere, p, n = sphere_points(1.0)
    s, sn, _ = sample_surface(sphere, 5000, 1)
    out = spin_images(s, sn, p[:5], n[:5], radius=0.8, bins=8).reshape(5, 8, 8)
    inward = spin_images(s, sn, p[:5], -n[:5], radius=0.8, bins=8).reshape(5, 8, 8)
    # outward normal on a convex surface: the neighbours lie below the tangent plane (beta < 0)
    beta = (np.arange(8) + 0.5) / 8 * 1.6 - 0.8
    mean_beta = (out * beta).sum(axis=(1, 2)) / out.sum(axis=(1, 2))
    assert (mean_beta < -0.1).all()
    np.testing.assert_allclose(inward, out[:, :, ::-1], atol=1e-6)


def test_pca_descriptors_of_a_plane_and_a_rod():
    pts, _ = plane_samples()
    d = pca_descriptors(pts, np.zeros((1, 3)), radii=[0.2, 0.5])
    assert d.shape == (1, 6)
    np.testing.assert_allclose(d[0, [1, 4]], 1.0, atol=0.05)       # planarity
    np.testing.assert_allclose(d.reshape(2, 3).sum(axis=1), 1.0, atol=1e-5)
    rod = trimesh.creation.cylinder(radius=0.01, height=2.0)
    s, _, _ = sample_surface(rod, 5000, 0)
    d = pca_descriptors(s, [[0.01, 0.0, 0.0]], radii=[0.3])
    assert d[0, 0] > 0.9                                             # linearity
    # too few neighbours: all zeros
    assert pca_descriptors(s, [[5.0, 5.0, 5.0]], radii=[0.1]).tolist() == [[0.0, 0.0, 0.0]]


def test_describer_matches_the_function(chairs):
    shape = chairs[0]
    q = queries(shape, 20)
    describe = handcrafted_describer(kinds=("pca", "sdf"), samples=1000, seed=4)
    out = describe(shape, q)
    assert out.shape == (len(q), 3 * 4 + 2)
    np.testing.assert_array_equal(out, handcrafted_descriptors(shape, q, kinds=("pca", "sdf"),
                                                               samples=1000, seed=4))
    with pytest.raises(InputError) as e:
        handcrafted_describer(radius=0.1)
    assert e.value.field == "radius"


def field_of(call) -> str:
    with pytest.raises(InputError) as e:
        call()
    return e.value.field


def test_bad_input_names_the_field(chairs):
    shape = chairs[0]
    good = queries(shape, 5)
    cloud = Shape(points=np.zeros((10, 3)))
    nan = good.copy()
    nan[2, 1] = np.nan
    assert field_of(lambda: handcrafted_descriptors(cloud, good)) == "shape.mesh"
    assert field_of(lambda: handcrafted_descriptors(shape.mesh, good)) == "shape"
    assert field_of(lambda: handcrafted_descriptors(shape, good[:, :2])) == "points"
    assert field_of(lambda: handcrafted_descriptors(shape, good[0])) == "points"
    assert field_of(lambda: handcrafted_descriptors(shape, nan)) == "points"
    assert field_of(lambda: handcrafted_descriptors(shape, good.astype(int))) == "points"
    assert field_of(lambda: handcrafted_descriptors(shape, good, kinds=("spin", "gsc"))) == "kinds"
    assert field_of(lambda: handcrafted_descriptors(shape, good, kinds=())) == "kinds"
    assert field_of(lambda: handcrafted_descriptors(shape, good, samples=0)) == "samples"
    assert field_of(lambda: handcrafted_descriptors(shape, good, spin_radius=-1)) == "spin_radius"
    assert field_of(lambda: handcrafted_descriptors(shape, good, pca_radii=[])) == "pca_radii"
    n = surface_normals(shape.mesh, good)
    assert field_of(lambda: spin_images(good, n, good, n[:3], radius=0.1)) == "query_normals"
    assert field_of(lambda: spin_images(good, n, good, 2 * n, radius=0.1)) == "query_normals"
    assert field_of(lambda: spin_images(good, n[:, :2], good, n, radius=0.1)) == "surface_normals"
    assert field_of(lambda: spin_images(good, n, good, n, radius=0.0)) == "radius"
    assert field_of(lambda: spin_images(good, n, good, n, radius=0.1, bins=0)) == "bins"
    assert field_of(lambda: pca_descriptors(good, nan, radii=[0.1])) == "query_points"
    assert field_of(lambda: pca_descriptors(good, good, radii=[0.1, -0.2])) == "radii"
    assert field_of(lambda: shape_diameter(shape.mesh, good, n, cone_deg=180)) == "cone_deg"
    assert field_of(lambda: shape_diameter(shape.mesh, good, n, rays=0)) == "rays"
    assert field_of(lambda: shape_diameter("mesh", good, n)) == "mesh"
    assert field_of(lambda: surface_normals(shape.mesh, nan)) == "points"
