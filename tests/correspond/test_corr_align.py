"""Affine ICP (shapefam.correspond.align): recovers known affine maps, stays well behaved."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from shapefam.correspond.align import affine_icp, apply_affine, bbox_affine
from shapefam.errors import InputError
from shapefam.geometry.sampling import points_at, sample_faces


def l_shape() -> trimesh.Trimesh:
    """Three boxes in an L with a foot: no symmetry an affine map could confuse."""
    boxes = []
    for size, centre in [((1.0, 0.2, 0.3), (0.5, 0.1, 0.15)), ((0.2, 0.7, 0.3), (0.1, 0.55, 0.15)),
                         ((0.2, 0.2, 0.6), (0.9, 0.1, 0.5))]:
        b = trimesh.creation.box(size)
        b.apply_translation(centre)
        boxes.append(b)
    return trimesh.util.concatenate(boxes)


def sample(mesh, count, seed):
    return points_at(mesh, *sample_faces(mesh, count, np.random.default_rng(seed)))


def random_affine(rng):
    """Mild rotation, anisotropic scale in [0.7, 1.4], shear through a second rotation: condition
    number below ~2, positive determinant."""
    R1 = Rotation.from_rotvec(rng.normal(size=3) * 0.15).as_matrix()
    R2 = Rotation.from_rotvec(rng.normal(size=3) * 0.15).as_matrix()
    return R1 @ np.diag(rng.uniform(0.7, 1.4, 3)) @ R2, rng.normal(size=3)


@pytest.fixture(scope="module")
def cloud():
    return sample(l_shape(), 800, 0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_recovers_a_known_affine_map(cloud, seed):
    A0, b0 = random_affine(np.random.default_rng(seed))
    assert np.linalg.det(A0) > 0 and np.linalg.cond(A0) < 3
    A, b = affine_icp(cloud, cloud @ A0.T + b0)
    assert A.shape == (3, 3) and b.shape == (3,) and A.dtype == np.float64 and b.dtype == np.float64
    np.testing.assert_allclose(A, A0, atol=1e-3)
    np.testing.assert_allclose(b, b0, atol=1e-3)


def test_identity_for_the_same_cloud(cloud):
    A, b = affine_icp(cloud, cloud)
    np.testing.assert_allclose(A, np.eye(3), atol=1e-9)
    np.testing.assert_allclose(b, 0, atol=1e-9)


def test_zero_iterations_give_the_bounding_box_map(cloud):
    target = sample(trimesh.creation.icosphere(2), 500, 1) * (2.0, 0.5, 1.0) + (3, 0, -1)
    A, b = affine_icp(cloud, target, iterations=0)
    A1, b1 = bbox_affine(cloud, target)
    np.testing.assert_array_equal(A, A1)
    np.testing.assert_array_equal(b, b1)
    mapped = apply_affine(cloud, A, b)
    np.testing.assert_allclose(mapped.min(axis=0), target.min(axis=0), atol=1e-12)
    np.testing.assert_allclose(mapped.max(axis=0), target.max(axis=0), atol=1e-12)


def test_map_of_different_shapes_stays_within_the_bounds(cloud):
    """A positive determinant and singular values within [0.2 min, 5 max] of the box map's."""
    target = sample(trimesh.creation.annulus(0.3, 0.5, 0.1), 600, 2)
    A, b = affine_icp(cloud, target, iterations=50)
    scales = np.diag(bbox_affine(cloud, target)[0])
    sv = np.linalg.svd(A, compute_uv=False)
    assert np.linalg.det(A) > 0
    assert sv.min() >= 0.2 * scales.min() and sv.max() <= 5 * scales.max()


def test_flat_clouds_keep_a_regular_map():
    """Planar clouds: the box map guards the zero extent, the rank-deficient solve is rejected."""
    rng = np.random.default_rng(3)
    src = np.c_[rng.random((200, 2)), np.zeros(200)]
    tgt = np.c_[rng.random((300, 2)) * (2, 3), np.full(300, 5.0)]
    A, b = affine_icp(src, tgt)
    assert np.isfinite(A).all() and np.isfinite(b).all() and np.linalg.det(A) > 0
    np.testing.assert_allclose(apply_affine(src, A, b)[:, 2], 5.0, atol=1e-9)


def test_apply_affine_is_the_row_convention(cloud):
    A, b = random_affine(np.random.default_rng(5))
    np.testing.assert_allclose(apply_affine(cloud, A, b), (A @ cloud.T).T + b, atol=1e-12)


@pytest.mark.parametrize("kwargs, field", [
    (dict(source=np.zeros((10, 2))), "source"),
    (dict(source=np.zeros(30)), "source"),
    (dict(target=np.zeros((10, 3), dtype=np.int64)), "target"),
    (dict(target=np.full((10, 3), np.nan)), "target"),
    (dict(source=np.random.default_rng(0).random((3, 3))), "source"),
    (dict(init="pca"), "init"),
    (dict(iterations=-1), "iterations"),
    (dict(iterations=2.5), "iterations"),
    (dict(tol=-1.0), "tol"),
])
def test_bad_input_raises(cloud, kwargs, field):
    args = {"source": cloud, "target": cloud, **kwargs}
    source, target = args.pop("source"), args.pop("target")
    with pytest.raises(InputError) as err:
        affine_icp(source, target, **args)
    assert err.value.field == field


def test_apply_affine_bad_shapes(cloud):
    with pytest.raises(InputError, match="A"):
        apply_affine(cloud, np.eye(2), np.zeros(3))
    with pytest.raises(InputError, match="b"):
        apply_affine(cloud, np.eye(3), np.zeros(2))
