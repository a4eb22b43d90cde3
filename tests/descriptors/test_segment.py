"""Mesh labelling from point descriptors: JointBoost on the points, graph cuts on the faces."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from shapefam.descriptors.segment import (DescriptorSegmenter, SegmenterConfig, face_probabilities,
                                          load_segmenter)
from shapefam.errors import InputError


def _two_box_tower(height_b=1.0, seed=0):
    """Two boxes stacked along y (finely subdivided), face labels 0 (bottom) and 1 (top)."""
    lo = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    hi = trimesh.creation.box(extents=(0.6, height_b, 0.6))
    hi.apply_translation((0, 0.5 + height_b / 2, 0))
    lo, hi = lo.subdivide().subdivide().subdivide(), hi.subdivide().subdivide().subdivide()
    mesh = trimesh.util.concatenate([lo, hi])
    labels = np.r_[np.zeros(len(lo.faces), int), np.ones(len(hi.faces), int)]
    rng = np.random.default_rng(seed)
    pts, faces = trimesh.sample.sample_surface(mesh, 256, seed=seed)
    return mesh, labels, np.asarray(pts), labels[faces], rng


def _features(points, rng, noise=0.08):
    """A toy descriptor: height and distance from the axis, with noise (so points err)."""
    f = np.column_stack([points[:, 1], np.hypot(points[:, 0], points[:, 2])])
    return f + rng.normal(0, noise, f.shape)


def test_segmenter_labels_a_new_mesh_and_graph_cuts_clean_up_noisy_points():
    mesh_a, _, pts_a, lab_a, rng = _two_box_tower(1.0, seed=1)
    mesh_b, truth_b, pts_b, lab_b, rng_b = _two_box_tower(1.3, seed=2)
    seg = DescriptorSegmenter(SegmenterConfig(rounds=60, smoothness=2.0)).fit([_features(pts_a, rng)], [lab_a])
    d_b = _features(pts_b, rng_b, noise=0.15)
    prob = seg.point_probabilities(d_b)
    assert prob.shape == (256, 2) and np.allclose(prob.sum(1), 1)
    w = np.asarray(mesh_b.area_faces)
    acc_argmax = np.sum(w * (seg.segment(mesh_b, pts_b, d_b, graph_cuts=False) == truth_b)) / w.sum()
    acc_cut = np.sum(w * (seg.segment(mesh_b, pts_b, d_b) == truth_b)) / w.sum()
    assert acc_cut > 0.9
    assert acc_cut > acc_argmax


def test_labels_unseen_in_training_get_zero_probability_and_names_are_kept(tmp_path):
    mesh, _, pts, lab, rng = _two_box_tower()
    seg = DescriptorSegmenter(SegmenterConfig(rounds=10), label_names=("base", "spare", "tower"))
    seg.fit([_features(pts, rng)], [np.where(lab == 1, 2, 0)])
    prob = seg.point_probabilities(_features(pts, rng))
    assert prob.shape == (256, 3) and np.all(prob[:, 1] == 0)
    path = tmp_path / "seg.npz"
    seg.save(path)
    back = load_segmenter(path)
    assert back.label_names == ("base", "spare", "tower") and back.config == seg.config
    d = _features(pts, rng)
    np.testing.assert_array_equal(back.point_probabilities(d), seg.point_probabilities(d))
    np.testing.assert_array_equal(back.segment(mesh, pts, d), seg.segment(mesh, pts, d))


def test_unlabelled_points_are_left_out_of_training():
    mesh, _, pts, lab, rng = _two_box_tower()
    lab = lab.copy()
    lab[:100] = -1
    seg = DescriptorSegmenter(SegmenterConfig(rounds=5)).fit([_features(pts, rng)], [lab])
    assert list(seg.boost_.classes_) == [0, 1]


def test_face_probabilities_follow_the_nearest_samples():
    mesh = trimesh.creation.box().subdivide()
    pts = np.array([[0, 0.5, 0], [0, -0.5, 0.0]])
    prob = np.array([[1.0, 0.0], [0.0, 1.0]])
    fp = face_probabilities(mesh, pts, prob, neighbours=2)
    assert fp.shape == (len(mesh.faces), 2) and np.allclose(fp.sum(1), 1)
    top = np.asarray(mesh.triangles_center)[:, 1] > 0.49
    bottom = np.asarray(mesh.triangles_center)[:, 1] < -0.49
    assert np.all(fp[top, 0] > 0.5) and np.all(fp[bottom, 1] > 0.5)


def test_bad_input_is_refused_with_the_field_named(tmp_path):
    mesh, _, pts, lab, rng = _two_box_tower()
    with pytest.raises(InputError, match="segmenter"):
        DescriptorSegmenter().point_probabilities(np.zeros((3, 2)))
    with pytest.raises(InputError, match="labels"):
        DescriptorSegmenter().fit([np.zeros((5, 2))], [np.zeros(5, int)])
    with pytest.raises(InputError, match="labels"):
        DescriptorSegmenter().fit([np.zeros((5, 2))], [])
    with pytest.raises(InputError, match=r"labels\[0\]"):
        DescriptorSegmenter().fit([np.zeros((5, 2))], [np.zeros(4, int)])
    seg = DescriptorSegmenter(SegmenterConfig(rounds=3)).fit([_features(pts, rng)], [lab])
    with pytest.raises(InputError, match="columns"):
        seg.point_probabilities(np.zeros((3, 5)))
    for field, value in (("rounds", 0), ("smoothness", -1.0), ("shrinkage", 1.5), ("neighbours", 0)):
        with pytest.raises(InputError, match=field):
            SegmenterConfig(**{field: value})
    with pytest.raises(InputError, match="probabilities"):
        face_probabilities(mesh, pts, np.zeros((3, 2)))
    bad = tmp_path / "bad.npz"
    np.savez(bad, meta=np.array('{"kind": "other"}'))
    with pytest.raises(InputError, match="kind"):
        load_segmenter(bad)
    with pytest.raises(InputError, match="readable"):
        load_segmenter(tmp_path / "missing.npz")


def test_label_components_split_one_label_into_its_separate_pieces():
    from shapefam.descriptors.segment import label_components

    a = trimesh.creation.box(extents=(1, 1, 1))
    b = trimesh.creation.box(extents=(1, 1, 1))
    b.apply_translation((3, 0, 0))
    c = trimesh.creation.box(extents=(1, 1, 1))
    c.apply_translation((6, 0, 0))
    mesh = trimesh.util.concatenate([a, b, c])
    labels = np.r_[np.zeros(12, int), np.zeros(12, int), np.ones(12, int)]
    seg = label_components(mesh, labels)
    assert len(np.unique(seg)) == 3
    assert len(np.unique(seg[:12])) == 1 and len(np.unique(seg[12:24])) == 1 and seg[0] != seg[12]
    # one connected box with two labels: two pieces
    box = trimesh.creation.box().subdivide()
    two = (np.asarray(box.triangles_center)[:, 0] > 0).astype(int)
    assert len(np.unique(label_components(box, two))) == 2


def test_point_descriptors_put_the_kinds_side_by_side():
    from shapefam.descriptors.handcrafted import handcrafted_descriptors
    from shapefam.descriptors.segment import point_descriptors
    from shapefam.shape import Shape

    mesh = trimesh.creation.box().subdivide()
    shape = Shape(mesh=mesh)
    pts = np.asarray(mesh.triangles_center[:5])

    class Describer:  # stands in for a network: one column, the point's height
        def describe(self, mesh, points, faces=None):
            return np.asarray(points)[:, 1:2]

        def describe_views(self, views):
            return np.full((len(views), 1), 7.0)

    hand = point_descriptors("hand-crafted", shape, pts)
    np.testing.assert_array_equal(hand, handcrafted_descriptors(shape, pts))
    both = point_descriptors("both", shape, pts, describer=Describer())
    np.testing.assert_array_equal(both, np.column_stack([pts[:, 1], hand]))
    rendered = point_descriptors("learned", shape, pts, describer=Describer(), views=np.zeros((5, 9, 4, 4)))
    np.testing.assert_array_equal(rendered, np.full((5, 1), 7.0))
    with pytest.raises(InputError, match="kind"):
        point_descriptors("spin", shape, pts)
    with pytest.raises(InputError, match="describer"):
        point_descriptors("learned", shape, pts)
