"""The mean-field updates of the CRF deformation model against Appendix C, on small arrays."""
import numpy as np
import pytest

from shapefam.correspond import meanfield as mf


def _toy(seed=0, num_k=30, num_p=60, d=4, labels=2):
    rng = np.random.default_rng(seed)
    y = rng.normal(size=(num_k, 3))
    lab = np.arange(num_k) % labels
    t = mf.Templates(points=y, labels=lab, features=rng.normal(size=(num_k, d)),
                     neighbours=mf.knn_within(y, lab, 5), label_names=tuple(f"l{i}" for i in range(labels)))
    x = rng.normal(size=(num_p, 3))
    s = mf.ShapeSamples(points=x, features=rng.normal(size=(num_p, d)), neighbours=mf.knn_within(x, None, 6),
                        scale=float(np.linalg.norm(np.ptp(x, axis=0))))
    deform = y + 0.1 * rng.normal(size=y.shape)
    pp, kk = mf.candidate_pairs(deform, x, np.ones(num_k, bool), per_template=8, per_point=4)
    st = mf.ShapeState(deform=deform, deform_var=np.full_like(y, 0.01), pair_p=pp, pair_k=kk,
                       corr=mf.grouped_softmax(rng.normal(size=len(pp)), pp),
                       seg=mf.softmax_rows(rng.normal(size=(num_p, labels))), active=np.ones(labels, bool))
    cov = mf.Covariances(deformation=np.array([0.5, 0.4, 0.3]), smoothness=np.array([0.2, 0.3, 0.25]),
                         correspondence=np.full(d, 2.0), boundary=np.full(d, 1.5))
    return t, s, st, cov


def test_candidate_pairs_cover_every_sample_and_are_sorted_unique():
    t, s, st, _ = _toy()
    assert set(np.unique(st.pair_p)) == set(range(len(s.points)))
    codes = st.pair_p * len(t.points) + st.pair_k
    assert np.all(np.diff(codes) > 0)


def test_candidate_pairs_skip_inactive_template_points():
    t, s, st, _ = _toy()
    ok = t.labels == 0
    pp, kk = mf.candidate_pairs(st.deform, s.points, ok, per_template=8, per_point=4)
    assert np.all(ok[kk])


def test_correspondences_are_a_distribution_per_sample_and_follow_C13():
    t, s, st, cov = _toy()
    f = mf.Factors()
    mf.update_correspondences(st, t, s, cov, f)
    sums = np.bincount(st.pair_p, weights=st.corr)
    np.testing.assert_allclose(sums, 1.0)
    # brute force for one sample
    p = 7
    rows = np.flatnonzero(st.pair_p == p)
    logits = []
    for r in rows:
        k = st.pair_k[r]
        v = -0.5 * np.sum((st.deform[k] - s.points[p]) ** 2 / cov.deformation)
        v -= 0.5 * np.sum(st.deform_var[k] / cov.deformation)
        v -= 0.5 * np.sum((t.features[k] - s.features[p]) ** 2 / cov.correspondence)
        v -= np.log(mf.EPSILON) * st.seg[p, t.labels[k]]
        logits.append(v)
    e = np.exp(np.array(logits) - max(logits))
    np.testing.assert_allclose(st.corr[rows], e / e.sum(), rtol=1e-10)


def test_segmentations_follow_C14_and_deactivated_labels_get_zero():
    t, s, st, cov = _toy(labels=3)
    f = mf.Factors(per_dimension_phi=False)
    phi = mf.boundary_phi(s, cov, f)
    old = st.seg.copy()
    st.active = np.array([True, True, False])
    mf.update_segmentations(st, t, s, phi)
    np.testing.assert_allclose(st.seg.sum(axis=1), 1.0)
    assert np.all(st.seg[:, 2] == 0)
    p = 3
    mass = mf.label_mass(st, t, len(s.points))[p]
    logits = []
    for lab in range(2):
        v = np.log(mf.EPSILON) * (1 - mass[lab])
        for j, q in enumerate(s.neighbours[p]):
            ph = np.clip(np.exp(-0.5 * np.sum((s.features[p] - s.features[q]) ** 2 / cov.boundary)),
                         mf.PHI_CLIP, 1 - mf.PHI_CLIP)
            assert phi[p, j] == pytest.approx(ph)
            v += old[q, lab] * np.log(ph) + (1 - old[q, lab]) * np.log(1 - ph)
        logits.append(v)
    e = np.exp(np.array(logits) - max(logits))
    np.testing.assert_allclose(st.seg[p, :2], e / e.sum(), rtol=1e-10)


def test_one_deformation_sweep_is_equation_C1():
    t, s, st, cov = _toy()
    f = mf.Factors()
    old = st.deform.copy()
    mf.update_deformations(st, t, s, cov, f, iterations=1)
    k = 11
    rows = np.flatnonzero(st.pair_k == k)
    w = st.corr[rows]
    nb = t.neighbours[k]
    prec = w.sum() / cov.deformation + len(nb) / cov.smoothness
    mu = old[nb] + (t.points[k] - t.points[nb])
    rhs = (w[:, None] * s.points[st.pair_p[rows]]).sum(axis=0) / cov.deformation + mu.sum(axis=0) / cov.smoothness
    np.testing.assert_allclose(st.deform[k], rhs / prec, rtol=1e-10)
    np.testing.assert_allclose(st.deform_var[k], 1 / prec, rtol=1e-10)


def test_a_deformation_prior_adds_its_precision_weighted_mean():
    """With the BSM's Gaussian factor (Eq. 3.5's product), one sweep is Eq. C.1 plus the prior term."""
    t, s, st, cov = _toy()
    old = st.deform.copy()
    rng = np.random.default_rng(5)
    mean = rng.normal(size=old.shape)
    prec = rng.uniform(0, 50, size=old.shape)
    prec[3] = 0.0
    mf.update_deformations(st, t, s, cov, mf.Factors(), iterations=1, prior=(mean, prec))
    k = 11
    rows = np.flatnonzero(st.pair_k == k)
    w = st.corr[rows]
    nb = t.neighbours[k]
    p = w.sum() / cov.deformation + len(nb) / cov.smoothness + prec[k]
    mu = old[nb] + (t.points[k] - t.points[nb])
    rhs = ((w[:, None] * s.points[st.pair_p[rows]]).sum(axis=0) / cov.deformation + mu.sum(axis=0) / cov.smoothness
           + prec[k] * mean[k])
    np.testing.assert_allclose(st.deform[k], rhs / p, rtol=1e-10)
    # a zero-precision prior changes nothing; an overwhelming one pins D to its mean
    t2, s2, st2, cov2 = _toy()
    ref = _toy()[2]
    mf.update_deformations(st2, t2, s2, cov2, mf.Factors(), iterations=1, prior=(mean, np.zeros_like(prec)))
    mf.update_deformations(ref, t2, s2, cov2, mf.Factors(), iterations=1)
    np.testing.assert_allclose(st2.deform, ref.deform)
    mf.update_deformations(st2, t2, s2, cov2, mf.Factors(), iterations=3, prior=(mean, np.full_like(prec, 1e12)))
    np.testing.assert_allclose(st2.deform, mean, atol=1e-6)


def test_deformations_with_exact_support_stay_put():
    """Template points sitting exactly on samples they own, with neighbours in the same shape, are a fixed point."""
    rng = np.random.default_rng(1)
    y = rng.normal(size=(40, 3))
    lab = np.zeros(40, dtype=np.int64)
    t = mf.Templates(points=y, labels=lab, features=None, neighbours=mf.knn_within(y, lab, 6), label_names=("a",))
    shift = np.array([0.3, -0.2, 0.1])
    s = mf.ShapeSamples(points=y + shift, features=None, neighbours=mf.knn_within(y, None, 6), scale=1.0)
    st = mf.ShapeState(deform=y + shift, deform_var=np.zeros_like(y), pair_p=np.arange(40), pair_k=np.arange(40),
                       corr=np.ones(40), seg=np.ones((40, 1)), active=np.ones(1, bool))
    cov = mf.Covariances(np.ones(3) * 0.1, np.ones(3) * 0.1, None, None)
    mf.update_deformations(st, t, s, cov, mf.Factors(), iterations=10)
    np.testing.assert_allclose(st.deform, y + shift, atol=1e-12)


def test_covariances_are_C2_diagonals():
    t, s, st, cov = _toy()
    got = mf.update_covariances([st], [s], t, scale=1.0)
    diff = st.deform[st.pair_k] - s.points[st.pair_p]
    np.testing.assert_allclose(got.deformation, (st.corr[:, None] * diff ** 2).sum(0) / st.corr.sum())
    r = (st.deform[:, None] - st.deform[t.neighbours]) - (t.points[:, None] - t.points[t.neighbours])
    np.testing.assert_allclose(got.smoothness, (r ** 2).mean(axis=(0, 1)))
    fd = t.features[st.pair_k] - s.features[st.pair_p]
    np.testing.assert_allclose(got.correspondence, (st.corr[:, None] * fd ** 2).sum(0) / st.corr.sum())
    fb = s.features[:, None] - s.features[s.neighbours]
    np.testing.assert_allclose(got.boundary, (fb ** 2).mean(axis=(0, 1)))


def test_template_update_is_C12_and_a_translated_copy_is_a_fixed_point():
    t, s, st, _ = _toy()
    st.deform = t.points + np.array([1.0, 2.0, -0.5])
    new = mf.update_templates(t, [st], iterations=3)
    np.testing.assert_allclose(new, t.points, atol=1e-12)
    # one sweep on a random deformation, brute force for one point
    rng = np.random.default_rng(3)
    st.deform = t.points + 0.2 * rng.normal(size=t.points.shape)
    new = mf.update_templates(t, [st], iterations=1)
    k = 5
    nb = t.neighbours[k]
    want = np.mean(t.points[nb] + (st.deform[k] - st.deform[nb]), axis=0)
    np.testing.assert_allclose(new[k], want)


def test_deactivation_switches_off_only_labels_without_support():
    t, s, st, _ = _toy(labels=3)
    st.seg[:, 2] = 1e-5
    st.seg /= st.seg.sum(axis=1, keepdims=True)
    gone = mf.deactivate_missing_parts(st)
    assert gone.tolist() == [2]
    assert st.active.tolist() == [True, True, False]
    np.testing.assert_allclose(st.seg.sum(axis=1), 1.0)


def test_best_template_point_is_the_argmax_per_sample():
    t, s, st, _ = _toy()
    best = st.best_template_point()
    for p in (0, 10, 33):
        rows = np.flatnonzero(st.pair_p == p)
        assert best[p] == st.pair_k[rows[np.argmax(st.corr[rows])]]
