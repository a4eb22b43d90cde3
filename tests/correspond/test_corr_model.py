"""Learning part templates (Algorithm 1) and a collection model on small generated chairs."""
from dataclasses import replace

import numpy as np
import pytest

from shapefam.correspond import meanfield as mf
from shapefam.correspond.collection import CollectionModel
from shapefam.correspond.model import DeformationConfig, DeformationModel, templates_from_exemplar
from shapefam.correspond.samples import sample_shape
from shapefam.datasets.families import make_collection
from shapefam.errors import InputError

FAST = DeformationConfig(template_points=300, outer_iterations=2, inner_iterations=2, deformation_iterations=5)


@pytest.fixture(scope="module")
def chairs():
    coll = make_collection("chairs", 24, 0)
    four = [s for s in coll if s.metadata["fine_class"] == "four-legged"][:3]
    return coll, four


def _samples(shapes, points=800):
    return [sample_shape(s, points=points, seed=i) for i, s in enumerate(shapes)]


def test_templates_from_exemplar_cover_every_part_with_enough_points(chairs):
    coll, four = chairs
    ex = _samples(four[:1])[0]
    t = templates_from_exemplar(ex, coll.label_names, 200, 20)
    assert set(np.unique(t.labels)) == set(np.unique(ex.labels))
    for lab in np.unique(t.labels):
        assert (t.labels == lab).sum() >= 21
    # neighbours stay within their part
    assert np.all(t.labels[t.neighbours] == t.labels[:, None])


def test_fit_labels_its_group_better_than_chance_and_keeps_distributions_normalised(chairs):
    coll, four = chairs
    samples = _samples(four)
    model = DeformationModel(FAST).fit(samples, 0, coll.label_names)
    assert model.n_iter_ >= 1 and len(model.states_) == 3
    for st, s in zip(model.states_, samples):
        np.testing.assert_allclose(np.bincount(st.pair_p, weights=st.corr), 1.0)
        np.testing.assert_allclose(st.seg.sum(axis=1), 1.0)
        acc = (st.point_labels() == s.labels).mean()
        assert acc > 0.8, acc    # seat / back / legs of aligned four-legged chairs
    # a new shape under the learned templates
    new = sample_shape(four[1], points=800, seed=99)
    st = model.fit_shape(new)
    assert (st.point_labels() == new.labels).mean() > 0.8


def test_exemplar_without_labels_and_bad_exemplar_index_are_refused(chairs):
    coll, four = chairs
    samples = _samples(four[:2])
    with pytest.raises(InputError, match="exemplar"):
        DeformationModel(FAST).fit([replace(s, labels=None) for s in samples], 0, coll.label_names)
    with pytest.raises(InputError, match="exemplar"):
        DeformationModel(FAST).fit(samples, 5, coll.label_names)
    with pytest.raises(RuntimeError, match="not fitted"):
        DeformationModel(FAST).fit_shape(samples[0])


def test_config_rejects_nonsense():
    with pytest.raises(InputError, match="template_points"):
        DeformationConfig(template_points=0)
    with pytest.raises(InputError, match="tolerance"):
        DeformationConfig(tolerance=-1)


def test_a_shape_missing_a_part_gets_that_label_switched_off(chairs):
    coll, _ = chairs
    # a swivel chair with armrests as exemplar, one without armrests as the other shape
    arm = coll.label_names.index("armrest")
    swivels = [s for s in coll if s.metadata["fine_class"] == "swivel"]
    with_arms = next(s for s in swivels if arm in s.labels)
    without = next(s for s in swivels if arm not in s.labels)
    samples = _samples([with_arms, without])
    model = DeformationModel(FAST).fit(samples, 0, coll.label_names)
    st = model.states_[1]
    assert (st.point_labels() == arm).mean() < 0.02


def test_collection_model_uses_only_exemplar_labels_and_matches_points(chairs):
    coll, _ = chairs
    shapes = list(coll)[:6]
    samples = _samples(shapes, points=600)
    fine = sorted({s.metadata["fine_class"] for s in shapes})
    groups = [fine.index(s.metadata["fine_class"]) for s in shapes]
    model = CollectionModel(FAST, groups=groups).fit(samples, coll.label_names)
    ex = set(model.clustering_.exemplars.tolist())
    assert len(ex) == len(fine)
    # scrambling the labels of non-exemplars changes nothing
    scrambled = [s if i in ex else replace(s, labels=np.zeros_like(s.labels)) for i, s in enumerate(samples)]
    again = CollectionModel(FAST, groups=groups).fit(scrambled, coll.label_names)
    for i in range(len(shapes)):
        np.testing.assert_array_equal(model.point_labels(i), again.point_labels(i))
        prob = model.point_label_probabilities(i)
        assert prob.shape == (len(samples[i].points), len(coll.label_names))
        np.testing.assert_allclose(prob.sum(1), 1, atol=1e-6)
        np.testing.assert_array_equal(np.argmax(prob, 1), model.point_labels(i))
    # a shape's own points map back near themselves; match_points returns points of the other shape
    q = samples[0].points[:20]
    back = model.match_points(0, 0, q)
    assert np.linalg.norm(back - q, axis=1).mean() < 0.1 * samples[0].scale
    b = next(i for i in range(1, 6) if groups[i] != groups[0])
    out = model.match_points(0, b, q)
    assert out.shape == (20, 3)
    assert np.all(np.isin(out.view([("", out.dtype)] * 3), samples[b].points.view([("", out.dtype)] * 3)))
    with pytest.raises(InputError, match="top_assignment"):
        CollectionModel(FAST, groups=groups, top_assignment="soft").fit(samples, coll.label_names)


def test_part_counts_make_the_exemplar_a_member_with_the_most_parts(chairs):
    coll, _ = chairs
    shapes = list(coll)[:6]
    samples = _samples(shapes, points=400)
    counts = [len(np.unique(s.labels)) for s in samples]
    fast = replace(FAST, template_points=150, outer_iterations=1)
    model = CollectionModel(fast, groups=[0] * 6, part_counts=counts).fit(samples, coll.label_names)
    assert counts[int(model.clustering_.exemplars[0])] == max(counts)


def test_a_part_that_starts_far_from_the_shape_is_switched_off_at_the_start():
    from shapefam.correspond.model import initial_state

    rng = np.random.default_rng(0)
    near = rng.random((60, 3))
    far = rng.random((60, 3)) + np.array([0.0, 5.0, 0.0])
    pts = np.concatenate([near, far])
    lab = np.repeat([0, 1], 60)
    t = mf.Templates(points=pts, labels=lab, features=None, neighbours=mf.knn_within(pts, lab, 5),
                     label_names=("a", "b"))
    x = near + 0.01 * rng.normal(size=near.shape)
    s = mf.ShapeSamples(points=x, features=None, neighbours=mf.knn_within(x, None, 5),
                        scale=float(np.linalg.norm(np.ptp(x, axis=0))))
    st = initial_state(t, s, DeformationConfig())
    assert st.active.tolist() == [True, False]
    assert np.all(lab[st.pair_k] == 0)
    st = initial_state(t, s, DeformationConfig(missing_part_distance=0.0))
    assert st.active.tolist() == [True, True]
