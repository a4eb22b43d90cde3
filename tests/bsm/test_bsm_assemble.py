"""Part assembly (shapefam.bsm.assemble): picks the closest training part per label, cuts it out,
deforms it onto the sampled points."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from shapefam.bsm.assemble import AssembledShape, PartSource, assemble_shape
from shapefam.errors import InputError

SEAT, LEG = 0, 1
# (seat extents, seat height, leg radius, leg height) of the three training "chairs"
SHAPES = [((1.0, 1.0, 0.2), 1.0, 0.10, 1.0),
          ((1.6, 1.2, 0.3), 1.4, 0.15, 1.4),
          ((0.8, 0.7, 0.15), 0.7, 0.06, 0.7)]


def chair(extents, seat_z, radius, height):
    """A seat box over a leg cylinder; the K points are the parts' vertices, which are indexed
    the same on every chair (same topology), so correspondence is exact."""
    seat = trimesh.creation.box(extents).subdivide()
    seat.apply_translation((0, 0, seat_z))
    leg = trimesh.creation.cylinder(radius=radius, height=height, sections=8)
    leg.apply_translation((0, 0, height / 2))
    mesh = trimesh.Trimesh(np.concatenate([seat.vertices, leg.vertices]),
                           np.concatenate([seat.faces, leg.faces + len(seat.vertices)]), process=False)
    labels = np.concatenate([np.full(len(seat.faces), SEAT), np.full(len(leg.faces), LEG)])
    point_labels = np.concatenate([np.full(len(seat.vertices), SEAT), np.full(len(leg.vertices), LEG)])
    return mesh, labels, np.asarray(mesh.vertices).copy(), point_labels


@pytest.fixture(scope="module")
def training():
    built = [chair(*s) for s in SHAPES]
    meshes = [b[0] for b in built]
    face_labels = [b[1] for b in built]
    train_points = np.stack([b[2] for b in built])
    point_labels = built[0][3]
    train_exists = np.ones((len(built), 2), dtype=bool)
    return dict(point_labels=point_labels, train_points=train_points, train_exists=train_exists,
                meshes=meshes, face_labels=face_labels)


def run(training, sample, exists=(True, True), **kwargs):
    return assemble_shape(sample, np.asarray(exists), training["point_labels"],
                          training["train_points"], training["train_exists"], training["meshes"],
                          training["face_labels"], **kwargs)


def part_vertices(result: AssembledShape, label):
    used = np.unique(np.asarray(result.mesh.faces)[result.face_labels == label])
    return np.asarray(result.mesh.vertices)[used]


def test_training_sample_gives_back_that_shape(training):
    sample = training["train_points"][1]
    result = run(training, sample)
    assert [(s.label, s.shape) for s in result.sources] == [(SEAT, 1), (LEG, 1)]
    assert all(isinstance(s, PartSource) and s.distance == 0.0 for s in result.sources)
    mesh1, labels1 = training["meshes"][1], training["face_labels"][1]
    assert len(result.mesh.faces) == len(mesh1.faces)
    assert result.face_labels.shape == (len(result.mesh.faces),)
    for label in (SEAT, LEG):
        want = np.asarray(mesh1.vertices)[np.unique(mesh1.faces[labels1 == label])]
        assert np.abs(part_vertices(result, label) - want).max() < 1e-6
    # the faces are those of shape 1's parts (same triangles, in order)
    tri = np.asarray(result.mesh.vertices)[result.mesh.faces]
    assert np.abs(tri - np.asarray(mesh1.vertices)[mesh1.faces]).max() < 1e-6


def test_parts_come_from_the_closest_shapes(training):
    tp, labels = training["train_points"], training["point_labels"]
    sample = np.where((labels == SEAT)[:, None], tp[0], tp[2])
    result = run(training, sample, deform=False)
    assert {s.label: s.shape for s in result.sources} == {SEAT: 0, LEG: 2}
    assert all(s.distance == 0.0 for s in result.sources)
    assert np.allclose(part_vertices(result, SEAT), tp[0][labels == SEAT])
    assert np.allclose(part_vertices(result, LEG), tp[2][labels == LEG])


def test_distance_is_the_mean_point_distance(training):
    tp, labels = training["train_points"], training["point_labels"]
    sample = 0.5 * (tp[0] + tp[1]) + 0.01
    result = run(training, sample, deform=False)
    for s in result.sources:
        k = labels == s.label
        want = min(np.linalg.norm(tp[t][k] - sample[k], axis=1).mean() for t in range(3))
        assert np.isclose(s.distance, want)
        assert np.isclose(np.linalg.norm(tp[s.shape][k] - sample[k], axis=1).mean(), want)


def test_missing_part_is_left_out(training):
    result = run(training, training["train_points"][0], exists=(True, False))
    assert [s.label for s in result.sources] == [SEAT]
    assert set(np.unique(result.face_labels)) == {SEAT}
    assert len(result.mesh.faces) == int((training["face_labels"][0] == SEAT).sum())


def test_exclude_is_honoured(training):
    sample = training["train_points"][1]
    result = run(training, sample, exclude=(1,), deform=False)
    assert all(s.shape != 1 for s in result.sources)
    assert all(s.distance > 0 for s in result.sources)
    # the nearer of the two left: shape 0's parts are closer to shape 1's than shape 2's are
    assert {s.label: s.shape for s in result.sources} == {SEAT: 0, LEG: 0}


def test_train_exists_is_honoured(training):
    exists = training["train_exists"].copy()
    exists[1, LEG] = False
    result = assemble_shape(training["train_points"][1], np.array([True, True]),
                            training["point_labels"], training["train_points"], exists,
                            training["meshes"], training["face_labels"])
    assert {s.label: s.shape for s in result.sources} == {SEAT: 1, LEG: 0}


def test_deformation_moves_the_part_onto_the_targets(training):
    tp, labels = training["train_points"], training["point_labels"]
    seat = labels == SEAT
    src = tp[1][seat]
    centre = src.mean(axis=0)
    # widen the seat, shear it a little and lift it: not a rigid motion
    shear = np.array([[1.0, 0, 0], [0, 1, 0], [0.1, 0, 1]])
    target = (src - centre) @ (np.diag([1.1, 1.0, 1.0]) @ shear).T + centre + [0, 0, 0.1]
    sample = tp[1].copy()
    sample[seat] = target
    before = np.linalg.norm(src - target, axis=1).mean()
    result = run(training, sample)
    assert {s.label: s.shape for s in result.sources} == {SEAT: 1, LEG: 1}
    # the seat's part vertices are its constraint sources (in order), now deformed
    moved = part_vertices(result, SEAT)
    after = np.linalg.norm(moved - target, axis=1).mean()
    # conservative (E_rot resists the stretch and shear), but most of the way there
    assert after < 0.3 * before, (before, after)
    assert np.linalg.norm(moved.mean(axis=0) - target.mean(axis=0)) < 0.01
    assert np.ptp(moved[:, 0]) > np.ptp(src[:, 0]) + 0.02       # it did widen
    # the leg's targets equal its sources: it does not move
    assert np.abs(part_vertices(result, LEG) - tp[1][labels == LEG]).max() < 1e-9
    # without deformation the part stays where it was
    rigid = run(training, sample, deform=False)
    assert np.allclose(part_vertices(rigid, SEAT), src)


def test_unlabelled_faces_are_never_used(training):
    face_labels = [fl.copy() for fl in training["face_labels"]]
    face_labels[1][face_labels[1] == LEG] = -1
    result = assemble_shape(training["train_points"][1], np.array([True, True]),
                            training["point_labels"], training["train_points"],
                            training["train_exists"], training["meshes"], face_labels, deform=False)
    assert {s.label: s.shape for s in result.sources} == {SEAT: 1, LEG: 0}
    assert (result.face_labels >= 0).all()


def bad(training, **override):
    args = dict(sample_points=training["train_points"][0], sample_exists=np.array([True, True]),
                point_labels=training["point_labels"], train_points=training["train_points"],
                train_exists=training["train_exists"], meshes=training["meshes"],
                face_labels=training["face_labels"])
    kwargs = {k: override.pop(k) for k in ("exclude", "deform") if k in override}
    args.update(override)
    with pytest.raises(InputError) as err:
        assemble_shape(**args, **kwargs)
    return err.value


def test_bad_input(training):
    tp, K = training["train_points"], training["train_points"].shape[1]
    assert bad(training, sample_points=tp[0][:, :2]).field == "sample_points"
    assert bad(training, sample_points=np.full((K, 3), np.nan)).field == "sample_points"
    assert bad(training, point_labels=training["point_labels"][:-1]).field == "point_labels"
    assert bad(training, point_labels=np.full(K, 2)).field == "point_labels"
    assert bad(training, train_points=tp[:, :-1]).field == "train_points"
    assert bad(training, train_exists=np.ones((2, 2), bool)).field == "train_exists"
    assert bad(training, train_exists=np.ones((3, 2))).field == "train_exists"
    assert bad(training, sample_exists=np.array([1, 1])).field == "sample_exists"
    assert bad(training, meshes=training["meshes"][:2]).field == "meshes"
    assert bad(training, face_labels=[fl[:-1] for fl in training["face_labels"]]).field == "face_labels[0]"
    assert bad(training, face_labels=[fl + 5 for fl in training["face_labels"]]).field == "face_labels[0]"
    assert bad(training, exclude=(3,)).field == "exclude"
    assert bad(training, sample_exists=np.array([False, False])).field == "sample_exists"


def test_label_without_candidate(training):
    err = bad(training, exclude=(0, 1, 2))
    assert err.field == "label 0"
    exists = training["train_exists"].copy()
    exists[:, LEG] = False
    err = bad(training, train_exists=exists)
    assert err.field == "label 1" and "1" in str(err)


def test_stray_fragments_of_a_part_are_left_out():
    from shapefam.bsm.assemble import drop_fragments

    big = trimesh.creation.box(extents=(1, 1, 1))
    speck = trimesh.creation.box(extents=(0.05, 0.05, 0.05))
    speck.apply_translation((3, 0, 0))
    both = trimesh.util.concatenate([big, speck])
    v, f = drop_fragments(np.asarray(both.vertices), np.asarray(both.faces), 0.03)
    assert len(f) == len(big.faces) and np.abs(v).max() <= 0.5 + 1e-9
    v2, f2 = drop_fragments(np.asarray(both.vertices), np.asarray(both.faces), 0.0)
    assert len(f2) == len(both.faces)
