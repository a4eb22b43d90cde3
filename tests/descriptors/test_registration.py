"""Part-based non-rigid registration (thesis 3.1.4): identities, known maps, exact ground truth, bad input."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from shapefam.datasets.families import make_collection, true_correspondence
from shapefam.descriptors.registration import (PartRegistration, initial_affine, register_parts,
                                               registration_predictor, sample_labelled_surface)
from shapefam.errors import InputError
from shapefam.eval.baselines import bbox_nearest_predictor
from shapefam.eval.correspondence import bbox_diagonal, collection_correspondence_errors
from shapefam.shape import Shape

POINTS = 1500   # fewer than the default: the tests check behaviour, not peak accuracy


@pytest.fixture(scope="module")
def chairs():
    return make_collection("chairs", 4, 0)


def _mapped(shape: Shape, m: np.ndarray, t: np.ndarray) -> Shape:
    mesh = trimesh.Trimesh(np.asarray(shape.mesh.vertices) @ m.T + t, np.asarray(shape.mesh.faces), process=False)
    return Shape(mesh=mesh, labels=shape.labels.copy(), name=shape.name + "_mapped")


def _apply(m4, x):
    return x @ m4[:3, :3].T + m4[:3, 3]


def test_self_registration_is_the_identity(chairs):
    s = chairs[1]
    reg = register_parts(s, s, points=POINTS)
    assert isinstance(reg, PartRegistration)
    assert np.array_equal(reg.points_a, reg.points_b) and np.array_equal(reg.labels_a, reg.labels_b)
    diag = bbox_diagonal(s)
    assert np.abs(reg.offsets_a).max() < 1e-9 * diag and np.abs(reg.offsets_b).max() < 1e-9 * diag
    same = np.arange(len(reg.points_a))
    assert np.array_equal(reg.match_ab, same) and np.array_equal(reg.match_ba, same)
    ia, ib = reg.mutual_pairs()
    assert np.array_equal(ia, same) and np.array_equal(ib, same)
    assert set(reg.labels) == set(np.unique(s.labels).tolist())
    for m in reg.transforms_ab.values():
        assert np.allclose(m, np.eye(4), atol=1e-9)
    fp = s.feature_points[s.feature_mask]
    pred = registration_predictor(points=POINTS)(s, s, fp)
    assert np.linalg.norm(pred - fp, axis=1).max() < 1e-6 * diag


def test_sampling_is_area_uniform_per_part_and_labelled(chairs):
    s = chairs[0]
    pts, labels, faces = sample_labelled_surface(s, 3000, np.random.default_rng(1))
    assert np.array_equal(labels, s.labels[faces])
    # every sample lies on its face
    closest, dist, _ = trimesh.proximity.closest_point(s.mesh, pts[:200])
    assert dist.max() < 1e-9 * bbox_diagonal(s)
    area = s.mesh.area_faces
    for lab in np.unique(s.labels):
        share = area[s.labels == lab].sum() / area.sum()
        assert abs((labels == lab).sum() - max(16, round(3000 * share))) <= 1


def test_pure_scaling_is_recovered_exactly_by_the_initial_affine():
    rng = np.random.default_rng(0)
    # an asymmetric L-shaped cloud, so no flipped or permuted box fits as well
    a = np.concatenate([rng.random((300, 3)) * [1.0, 0.2, 0.3], rng.random((150, 3)) * [0.2, 0.8, 0.3]])
    m = np.eye(4)
    m[:3, :3] = np.diag([2.0, 0.7, 1.5])
    m[:3, 3] = [0.3, -1.0, 2.0]
    ab, ba = initial_affine(a, _apply(m, a))
    assert np.allclose(ab, m, atol=1e-9)
    assert np.allclose(ba @ ab, np.eye(4), atol=1e-9)


def test_a_clearly_better_rotated_fit_wins_and_ties_go_to_the_identity():
    rng = np.random.default_rng(0)
    a = np.concatenate([rng.random((300, 3)) * [1.0, 0.2, 0.3], rng.random((150, 3)) * [0.2, 0.8, 0.3]])
    rot = np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]])   # 90 degrees about +y
    b = a @ rot.T
    for tol in (0.1, 4.0):   # the exact rotated fit beats the unrotated box map by far
        ab, _ = initial_affine(a, b, tie_tolerance=tol)
        assert np.abs(_apply(ab, a) - b).max() < 1e-6
    # when every candidate counts as tied the unrotated (world-box) map is taken
    ab, _ = initial_affine(a, b, tie_tolerance=1e9)
    assert np.allclose(ab[:3, :3], np.diag(np.diag(ab[:3, :3])), atol=1e-12)


def test_affine_copy_is_recovered(chairs):
    a = chairs[1]
    m = np.array([[1.3, 0.1, 0.0], [0.0, 0.8, 0.05], [0.1, 0.0, 1.1]])   # scaling with shear
    t = np.array([0.2, -0.1, 0.3])
    b = _mapped(a, m, t)
    reg = register_parts(a, b, points=POINTS)
    diag = bbox_diagonal(b)
    ok = reg.match_ab >= 0
    assert ok.all()
    err = np.linalg.norm(reg.points_b[reg.match_ab] - (reg.points_a @ m.T + t), axis=1) / diag
    assert err.mean() < 0.03 and np.median(err) < 0.03
    back = np.linalg.norm(reg.points_a[reg.match_ba] - (reg.points_b - t) @ np.linalg.inv(m).T, axis=1)
    assert (back / bbox_diagonal(a)).mean() < 0.04
    fp = a.feature_points[a.feature_mask]
    pred = registration_predictor(points=POINTS)(a, b, fp)
    assert (np.linalg.norm(pred - (fp @ m.T + t), axis=1) / diag).max() < 0.04


def test_beats_the_bounding_box_baseline_on_exact_ground_truth(chairs):
    predict = registration_predictor(points=POINTS)
    reg_err = collection_correspondence_errors(chairs, predict).errors
    box_err = collection_correspondence_errors(chairs, bbox_nearest_predictor()).errors
    assert np.isfinite(reg_err).all() and reg_err.size == box_err.size
    assert reg_err.mean() < 0.5 * box_err.mean()
    assert reg_err.mean() < 0.03 and (reg_err <= 0.1).all()

    # dense truth on one pair: samples of A on parts B also has
    a, b = chairs[0], chairs[3]
    pts, labels, _ = sample_labelled_surface(a, 400, np.random.default_rng(5))
    keep = np.isin(labels, np.unique(b.labels))
    truth, valid = true_correspondence(a, pts[keep], b)
    q = pts[keep][valid]
    diag = bbox_diagonal(b)
    dense = np.linalg.norm(predict(a, b, q) - truth[valid], axis=1) / diag
    dense_box = np.linalg.norm(bbox_nearest_predictor()(a, b, q) - truth[valid], axis=1) / diag
    assert np.isfinite(dense).all() and dense.mean() < dense_box.mean()


def test_deterministic_from_the_seed(chairs):
    r1 = register_parts(chairs[0], chairs[2], points=800, seed=3)
    r2 = register_parts(chairs[0], chairs[2], points=800, seed=np.random.default_rng(3))
    r3 = register_parts(chairs[0], chairs[2], points=800, seed=4)
    # an int seed means numpy.random.default_rng(seed)
    assert np.array_equal(r1.points_a, r2.points_a) and np.array_equal(r1.match_ab, r2.match_ab)
    assert np.array_equal(r1.offsets_b, r2.offsets_b, equal_nan=True)
    assert not np.array_equal(r1.points_a[:10], r3.points_a[:10])


def test_label_on_one_shape_only_gets_no_matches(chairs):
    a = chairs[1]
    labels_b = a.labels.copy()
    moved = int(np.unique(a.labels)[-1])
    labels_b[labels_b == moved] = 7          # a label A does not have
    b = Shape(mesh=a.mesh, labels=labels_b)
    reg = register_parts(a, b, points=POINTS)
    assert moved not in reg.labels and 7 not in reg.labels
    on_a, on_b = reg.labels_a == moved, reg.labels_b == 7
    assert on_a.any() and on_b.any()
    assert (reg.match_ab[on_a] == -1).all() and (reg.match_ba[on_b] == -1).all()
    assert np.isnan(reg.offsets_a[on_a]).all() and np.isfinite(reg.offsets_a[~on_a]).all()
    assert (reg.match_ab[~on_a] >= 0).all()
    ia, ib = reg.mutual_pairs(tolerance=0.01)
    assert not on_a[ia].any() and not on_b[ib].any() and len(ia) > 0
    # a query on the unshared part has no prediction; one elsewhere has
    q = np.stack([reg.points_a[np.flatnonzero(on_a)[0]], reg.points_a[np.flatnonzero(~on_a)[0]]])
    pred = registration_predictor(points=POINTS)(a, b, q)
    assert np.isnan(pred[0]).all() and np.isfinite(pred[1]).all()


def test_degenerate_parts():
    # a flat square (zero extent along z) against a bigger flat rectangle, as labelled meshes
    sq = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]], process=False)
    rect = trimesh.Trimesh([[0, 0, 0], [3, 0, 0], [3, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]], process=False)
    reg = register_parts(Shape(mesh=sq, labels=np.zeros(2, int)), Shape(mesh=rect, labels=np.zeros(2, int)),
                         points=300)
    assert np.isfinite(reg.offsets_a).all() and np.isfinite(reg.transforms_ab[0]).all()
    assert np.abs(reg.deformed_a[:, 2]).max() < 1e-9          # stays in the plane
    assert reg.deformed_a[:, 0].max() > 2.5                    # stretched over the rectangle
    # parts of 1-3 points: centroid translation, finite
    for n in (1, 2, 3):
        pa, pb = np.arange(3 * n, dtype=float).reshape(n, 3), np.ones((n, 3))
        ab, ba = initial_affine(pa, pb)
        assert np.isfinite(ab).all() and np.allclose(_apply(ab, pa).mean(axis=0), 1.0)


def test_bad_input(chairs):
    s = chairs[0]
    cloud = Shape(points=np.random.default_rng(0).random((50, 3)), labels=np.zeros(50, int))
    unlabelled = Shape(mesh=s.mesh)
    with pytest.raises(InputError, match="shape_a.mesh"):
        register_parts(cloud, s)
    with pytest.raises(InputError, match="shape_b.labels"):
        register_parts(s, unlabelled)
    with pytest.raises(InputError, match="points"):
        register_parts(s, s, points=0)
    with pytest.raises(InputError, match="smoothness"):
        register_parts(s, s, smoothness=-1)
    with pytest.raises(InputError, match="seed"):
        register_parts(s, s, seed="x")
    with pytest.raises(InputError, match="settings"):
        registration_predictor(smoothnes=3)
    with pytest.raises(InputError, match="direction"):
        registration_predictor(direction="sideways")
    with pytest.raises(InputError, match="tolerance"):
        register_parts(s, s, points=200).mutual_pairs(tolerance=-1)
