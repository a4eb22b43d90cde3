"""CRF correspondences -> BSM training data -> BSM -> synthesized meshes, on a few generated chairs."""
import numpy as np
import pytest

from shapefam.bsm.baselines import IndependentBeta, PCAGaussian
from shapefam.bsm.data import CorrespondedShapes, from_collection
from shapefam.bsm.model import BetaShapeMachine, BSMConfig, load_model, save_model
from shapefam.bsm.synthesis import synthesize
from shapefam.correspond.collection import CollectionModel
from shapefam.correspond.model import DeformationConfig
from shapefam.correspond.samples import sample_shape
from shapefam.datasets.families.generate import make_collection
from shapefam.errors import InputError

FAST = BSMConfig(pretrain_epochs=20, epochs=20, structure_epochs=20)


@pytest.fixture(scope="module")
def fitted():
    coll = make_collection("chairs", 6, 3)
    samples = [sample_shape(s, points=400, seed=i) for i, s in enumerate(coll)]
    cfg = DeformationConfig(template_points=300, outer_iterations=2, inner_iterations=4)
    model = CollectionModel(cfg, groups=[0, 0, 0, 1, 1, 1]).fit(samples, coll.label_names)
    return coll, samples, model, from_collection(model, samples, [s.name for s in coll])


def test_every_shape_gets_the_same_points_snapped_to_its_surface(fitted):
    coll, samples, model, data = fitted
    k = sum(len(t.points) for t in model.top_templates_.values())
    assert data.points.shape == (len(coll), k, 3) and data.point_labels.shape == (k,)
    for t, s in enumerate(samples):
        for lab in range(len(coll.label_names)):
            assert data.exists[t, lab] == (lab in model.top_templates_ and model.state(t).active[lab]
                                           and lab in set(model.group_models_[model.clustering_.labels[t]].templates_.labels))
        ok = data.exists[t, data.point_labels]
        assert np.isnan(data.points[t, ~ok]).all()
        on = data.points[t, ok] + data.centers[t]
        d = np.min(np.linalg.norm(on[:, None] - s.points[None], axis=2), axis=1)
        assert d.max() < 1e-9                                          # snapped onto its samples


def test_points_land_on_their_own_part(fitted):
    """Scored with the true labels the model never saw: a point of label l sits on a face of label l."""
    coll, samples, model, data = fitted
    ex = set(model.clustering_.exemplars.tolist())
    hits = []
    for t, s in enumerate(samples):
        if t in ex:
            continue
        ok = np.flatnonzero(data.exists[t, data.point_labels])
        nearest = np.argmin(np.linalg.norm((data.points[t, ok] + data.centers[t])[:, None] - s.points[None], axis=2), axis=1)
        true = np.asarray(coll[t].labels)[s.faces[nearest]]
        hits.append((true == data.point_labels[ok]).mean())
    assert np.mean(hits) > 0.8


def test_corresponded_shapes_round_trip_and_bad_files(fitted, tmp_path):
    data = fitted[3]
    back = CorrespondedShapes.load(data.save(tmp_path / "c.npz"))
    np.testing.assert_array_equal(back.points, data.points)
    assert back.names == data.names and back.label_names == data.label_names
    (tmp_path / "bad.npz").write_bytes(b"nope")
    with pytest.raises(InputError, match="bad.npz"):
        CorrespondedShapes.load(tmp_path / "bad.npz")
    with pytest.raises(InputError, match="fitted CollectionModel"):
        from_collection(CollectionModel(), fitted[1])


def test_synthesis_assembles_parts_of_training_shapes(fitted, tmp_path):
    coll, samples, model, data = fitted
    bsm = BetaShapeMachine(FAST, seed=0).fit(data.points, data.exists, data.point_labels)
    bsm = load_model(save_model(bsm, tmp_path / "bsm.npz"))
    labels = [np.asarray(s.labels) for s in coll]
    shapes, points, exists = synthesize(bsm, data, [s.mesh for s in coll], labels, 2, seed=1)
    assert len(shapes) == 2 and points.shape == (2,) + data.points.shape[1:]
    for s, e in zip(shapes, exists):
        assert len(s.face_labels) == len(s.mesh.faces) > 0
        assert set(np.unique(s.face_labels)) == set(np.flatnonzero(e))
        assert all(data.exists[p.shape, p.label] for p in s.sources)
        # the assembled shape lies in the collection's object-centred frame
        lo, hi = np.nanmin(data.points, axis=(0, 1)), np.nanmax(data.points, axis=(0, 1))
        assert (s.mesh.vertices.min(axis=0) > lo - 0.5 * (hi - lo)).all()
    (tmp_path / "x.npz").write_bytes(b"nope")
    with pytest.raises(InputError, match="x.npz"):
        load_model(tmp_path / "x.npz")


@pytest.mark.parametrize("baseline", [IndependentBeta, PCAGaussian])
def test_baselines_sample_like_the_bsm(fitted, baseline):
    data = fitted[3]
    m = baseline().fit(data.points, data.exists, data.point_labels)
    pts, ex = m.sample(5, seed=0)
    assert pts.shape == (5,) + data.points.shape[1:] and ex.shape == (5, data.exists.shape[1])
    assert np.isnan(pts[~ex[:, data.point_labels]]).all() and np.isfinite(pts[ex[:, data.point_labels]]).all()
    with pytest.raises(InputError):
        m.sample(0)


def test_joint_model_refines_states_with_the_bsm_prior(fitted):
    import copy

    from shapefam.bsm.joint import JointModel, beta_prior, group_to_top_points

    coll, samples, model, data = fitted
    bsm = BetaShapeMachine(FAST, seed=0).fit(data.points, data.exists, data.point_labels)
    mean, prec = beta_prior(bsm, data.points, data.exists)
    ok = data.exists[:, data.point_labels]
    assert np.isfinite(mean).all() and (prec >= 0).all() and (prec[~ok] == 0).all() and (prec[ok] > 0).any()
    mapping = group_to_top_points(model)
    k = len(data.point_labels)
    assert all(len(m) == len(g.templates_.points) and m.min() >= 0 and m.max() < k
               for m, g in zip(mapping, model.group_models_))
    # a mapped point carries the label of its group template point
    for m, g in zip(mapping, model.group_models_):
        assert (data.point_labels[m] == g.templates_.labels).all()
    before = [model.state(t).deform.copy() for t in range(len(samples))]
    joint = JointModel(copy.deepcopy(model), bsm_config=FAST, rounds=1).fit(samples, coll.label_names, fitted=True)
    moved = [np.abs(joint.collection_.state(t).deform - before[t]).max() for t in range(len(samples))]
    assert max(moved) > 0
    assert joint.data_.points.shape == data.points.shape
    with pytest.raises(InputError, match="rounds"):
        JointModel(model, rounds=0).fit(samples, coll.label_names, fitted=True)
