"""The Beta Shape Machine on a two-mode toy family: learning, sampling, descriptors, formulas."""
import numpy as np
import pytest
from scipy.special import expit

from shapefam.bsm.model import BetaShapeMachine, BSMConfig
from shapefam.errors import InputError

CONFIG = BSMConfig(layers=3, h1_ratio=0.5, h2_ratio=0.5, h3_ratio=0.5, pretrain_epochs=200, epochs=400)  # the thesis's 3 layers
SCALES = (np.array([1.0, 1.0, 1.0]), np.array([2.0, 0.6, 1.0]))


def toy_family(num=60, points=40, seed=0):
    """Two parts; every shape is one of two scalings of a base cloud (+ noise); part 1 is
    missing on a fifth of the second mode's shapes."""
    rng = np.random.default_rng(seed)
    base = rng.uniform(-1, 1, size=(points, 3))
    labels = np.repeat([0, 1], points // 2)
    mode = rng.integers(0, 2, size=num)
    pts = np.stack([base * SCALES[m] + rng.normal(0, 0.02, size=(points, 3)) for m in mode])
    exists = np.ones((num, 2), bool)
    exists[mode == 1, 1] = rng.random((mode == 1).sum()) < 0.8
    pts[~exists[:, labels]] = np.nan
    return pts, exists, labels, mode, base


@pytest.fixture(scope="module")
def fitted():
    pts, exists, labels, mode, base = toy_family()
    return BetaShapeMachine(CONFIG, seed=0).fit(pts, exists, labels), pts, exists, labels, mode, base


def present(exists, labels):
    return exists[:, labels]


def test_reconstruction_beats_the_mean_shape(fitted):
    model, pts, exists, labels, _, _ = fitted
    ok = present(exists, labels)
    rec = model.reconstruct(pts, exists)
    mean_shape = np.nanmean(pts, axis=0)
    err = np.abs(rec - pts)[ok].mean()
    assert err < 0.4 * np.abs(mean_shape - pts)[ok].mean()
    assert err < 0.05


def test_samples_lie_on_the_modes_and_cover_both(fitted):
    model, pts, exists, labels, mode, base = fitted
    samples, ex = model.sample(200, seed=3)
    part0 = labels == 0
    dist = np.stack([np.abs(samples[:, part0] - base[part0] * s).mean(axis=(1, 2)) for s in SCALES])
    assert np.min(dist, axis=0).mean() < 0.05                     # on a mode, not between them
    frac = (dist[1] < dist[0]).mean()
    assert abs(frac - mode.mean()) < 0.2
    assert np.isnan(samples[~ex[:, labels]]).all() and np.isfinite(samples[ex[:, labels]]).all()
    assert ex[:, 0].all()                                         # part 0 is on every training shape


def test_given_existence_is_respected(fitted):
    model, *_ = fitted
    want = np.array([[True, False]] * 5)
    samples, ex = model.sample(5, seed=0, exists=want)
    assert (ex == want).all() and np.isnan(samples[:, 20:]).all()


def test_top_layer_descriptor_separates_the_modes(fitted):
    model, pts, exists, labels, mode, _ = fitted
    desc = model.transform(pts, exists)
    assert desc.shape == (len(pts), model.units_[-1])
    d = np.abs(desc[:, None] - desc[None]).sum(axis=2)
    np.fill_diagonal(d, np.inf)
    assert (mode[np.argmin(d, axis=1)] == mode).mean() >= 0.9


def test_data_scores_above_scrambled_shapes(fitted):
    model, pts, exists, labels, _, _ = fitted
    rng = np.random.default_rng(1)
    scrambled = pts[:, rng.permutation(pts.shape[1])]
    full = np.ones_like(exists)
    clean = np.nan_to_num(pts, nan=0.0)
    assert model.unnormalized_log_prob(clean, full).mean() > model.unnormalized_log_prob(np.nan_to_num(scrambled), full).mean()


def test_state_dict_round_trip(fitted):
    model, pts, exists, *_ = fitted
    again = BetaShapeMachine.from_state_dict(model.state_dict())
    np.testing.assert_allclose(again.transform(pts, exists), model.transform(pts, exists))
    a, _ = again.sample(4, seed=9)
    b, _ = model.sample(4, seed=9)
    np.testing.assert_allclose(a, b)


def test_mean_field_inputs_follow_the_formulas(fitted):
    """Q(H1_m) and the Beta parameters of Q(D) against Eq. 3.4 / C.3 written out term by term."""
    model, pts, exists, labels, *_ = fitted
    d01, e = model._prepare(pts[:2], exists[:2])
    q2 = np.random.default_rng(0).random((2, model.units_[1]))
    got = expit(model._h1_input(model._log_terms(d01, e), q2))
    q1 = np.random.default_rng(1).random((2, model.units_[0]))
    alpha, beta = model._beta_params(q1)
    for t in range(2):
        for lab, (p, sl) in enumerate(zip(model.parts_, model.h1_slices_)):
            a, b, c, d = (w[lab] for w in (model.a_, model.b_, model.c_, model.d_))
            for j, m in enumerate(range(sl.start, sl.stop)):
                x = model.biases_[0][m] + q2[t] @ model.weights_[0][m]
                for i, k in enumerate(p):
                    for tau in range(3):
                        r = 3 * i + tau
                        x += e[t, lab] * ((a[r, j] - c[r, j]) * np.log(d01[t, k, tau])
                                          + (b[r, j] - d[r, j]) * np.log(1 - d01[t, k, tau]))
                assert got[t, m] == pytest.approx(expit(x), rel=1e-9)
            k, tau = p[3], 1
            r = 3 * 3 + tau
            qq = q1[t, sl]
            assert alpha[t, k, tau] == pytest.approx(model.a0_[k, tau] + qq @ a[r] + (1 - qq) @ c[r])
            assert beta[t, k, tau] == pytest.approx(model.b0_[k, tau] + qq @ b[r] + (1 - qq) @ d[r])


def test_point_weights_stay_positive_and_history_is_recorded(fitted):
    model, *_ = fitted
    for lst in (model.a_, model.b_, model.c_, model.d_):
        assert all((w >= 0).all() for w in lst)
    assert (model.a0_ > 0).all() and (model.b0_ > 0).all()
    stages = {h["stage"] for h in model.history_}
    assert {"pretrain D-H1", "pretrain H1-H2", "pretrain H2-H3", "joint", "structure E-G"} <= stages


def test_thesis_update_rule_runs_with_its_bold_driver():
    pts, exists, labels, *_ = toy_family(num=20)
    cfg = BSMConfig(optimizer="momentum", negative_statistic="mean", layers=1, pretrain_epochs=30,
                    structure_epochs=5)
    model = BetaShapeMachine(cfg, seed=0).fit(pts, exists, labels)
    rates = [h["learning_rate"] for h in model.history_ if h["stage"] == "pretrain D-H1"]
    assert rates[0] == pytest.approx(1e-3) and len(set(np.round(rates, 12))) > 1
    assert len(model.units_) == 1


def test_bad_input_is_refused():
    pts, exists, labels, *_ = toy_family(num=6)
    with pytest.raises(InputError, match="points"):
        BetaShapeMachine(CONFIG).fit(pts[:, :, :2], exists, labels)
    with pytest.raises(InputError, match="exists"):
        BetaShapeMachine(CONFIG).fit(pts, exists[:3], labels)
    with pytest.raises(InputError, match="point_labels"):
        BetaShapeMachine(CONFIG).fit(pts, exists, labels + 5)
    bad = pts.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(InputError, match="finite"):
        BetaShapeMachine(CONFIG).fit(bad, exists, labels)
    with pytest.raises(InputError, match="layers"):
        BetaShapeMachine(BSMConfig(layers=4)).fit(pts, exists, labels)
    with pytest.raises(RuntimeError, match="not fitted"):
        BetaShapeMachine().sample(3)


def test_default_one_layer_model_learns_the_modes_too():
    pts, exists, labels, mode, base = toy_family()
    model = BetaShapeMachine(BSMConfig(h1_ratio=0.5), seed=0).fit(pts, exists, labels)
    assert len(model.units_) == 1
    ok = exists[:, labels]
    assert np.abs(model.reconstruct(pts, exists) - pts)[ok].mean() < 0.05
    samples, _ = model.sample(100, seed=2)
    part0 = labels == 0
    dist = np.stack([np.abs(samples[:, part0] - base[part0] * s).mean(axis=(1, 2)) for s in SCALES])
    assert np.min(dist, axis=0).mean() < 0.05 and 0.2 < (dist[1] < dist[0]).mean() < 0.8


def test_prior_start_and_given_top_layers(fitted):
    model, pts, exists, labels, mode, base = fitted
    samples, ex = model.sample(50, seed=4, start="prior")
    assert np.isfinite(samples[ex[:, labels]]).all()
    # the top layer of a shape of each mode, given directly, brings back that mode
    top = model.transform(pts, exists)
    for m in (0, 1):
        i = int(np.flatnonzero((mode == m) & exists[:, 1])[0])
        got, _ = model.sample(1, seed=0, top=top[i:i + 1], exists=exists[i:i + 1])
        part0 = labels == 0
        near = [np.abs(got[0, part0] - base[part0] * s).mean() for s in SCALES]
        assert int(np.argmin(near)) == m
    with pytest.raises(InputError, match="start"):
        model.sample(2, start="nowhere")
