"""JointBoost: accuracy on separable data, the loss it decreases, the least-squares stump and its
subset search against brute force, sharing, label mapping, persistence and bad input."""
from __future__ import annotations

import io
import itertools

import numpy as np
import pytest

from shapefam.descriptors.jointboost import JointBoost, Stump
from shapefam.errors import InputError


def blobs(n_per: int, classes: int = 4, dim: int = 10, spread: float = 1.0, seed: int = 0):
    """Gaussian blobs with well-separated centres (a fixed centre seed, so train and test share them)."""
    centres = np.random.default_rng(123).normal(scale=2.5, size=(classes, dim))
    rng = np.random.default_rng(seed)
    y = np.repeat(np.arange(classes), n_per)
    x = centres[y] + rng.normal(scale=spread, size=(len(y), dim))
    return x, y


def exp_loss(h: np.ndarray, y_index: np.ndarray, s: np.ndarray | None = None) -> float:
    z = np.where(y_index[:, None] == np.arange(h.shape[1]), 1.0, -1.0)
    w = np.exp(-z * h)
    return float((w if s is None else s[:, None] * w).sum())


def discrete_data(n: int, dim: int, seed: int, classes: int = 3, values: int = 4):
    """Integer features with few values: the 32 quantile thresholds then hit every distinct value,
    so the candidate thresholds are known without looking inside the model."""
    rng = np.random.default_rng(seed)
    x = rng.integers(0, values, size=(n, dim)).astype(float)
    y = rng.integers(0, classes, size=n)
    x[:, 0] += (y == 0) * rng.integers(0, 2, size=n)  # some signal so stumps differ
    return x, y


@pytest.fixture(scope="module")
def fitted():
    x, y = blobs(100)
    return JointBoost(rounds=60).fit(x, y), x, y


def test_separable_blobs_accuracy_close_to_logistic_regression(fitted):
    from sklearn.linear_model import LogisticRegression

    model, x, y = fitted
    xt, yt = blobs(100, seed=1)
    train_acc = (model.predict(x) == y).mean()
    test_acc = (model.predict(xt) == yt).mean()
    reference = LogisticRegression(max_iter=2000).fit(x, y).score(xt, yt)
    assert train_acc >= 0.95
    assert test_acc >= 0.9
    assert test_acc >= reference - 0.05


def test_exponential_loss_starts_at_c_n_and_never_increases(fitted):
    model, x, y = fitted
    loss = np.asarray(model.train_loss_)
    assert len(loss) == model.rounds + 1
    assert loss[0] == pytest.approx(4 * len(x))
    assert np.all(np.diff(loss) <= 1e-9 * loss[0])
    assert loss[-1] < 0.1 * loss[0]
    # The tracked loss is that of the scores prediction computes, not some other bookkeeping.
    assert loss[-1] == pytest.approx(exp_loss(model.decision_function(x), y), rel=1e-9)


@pytest.mark.parametrize("shrinkage", [1.0, 0.3])
def test_loss_monotone_with_shrinkage_and_sample_weights(shrinkage):
    x, y = blobs(40, classes=5, spread=2.5, seed=3)  # overlapping: the loss cannot reach 0 quickly
    s = np.random.default_rng(0).uniform(0.1, 3.0, size=len(y))
    model = JointBoost(rounds=40, shrinkage=shrinkage).fit(x, y, sample_weight=s)
    loss = np.asarray(model.train_loss_)
    assert loss[0] == pytest.approx(5 * s.sum())
    assert np.all(np.diff(loss) <= 1e-9 * loss[0])
    assert loss[-1] < loss[0]
    assert loss[-1] == pytest.approx(exp_loss(model.decision_function(x), y, s), rel=1e-9)


def test_shrinkage_scales_the_first_stump():
    x, y = blobs(30)
    full = JointBoost(rounds=1).fit(x, y).stumps_[0]
    half = JointBoost(rounds=1, shrinkage=0.5).fit(x, y).stumps_[0]
    assert (half.feature, half.threshold) == (full.feature, full.threshold)
    assert np.array_equal(half.subset, full.subset)
    assert (half.a, half.b) == pytest.approx((full.a / 2, full.b / 2))
    assert np.allclose(half.k, full.k / 2)


def stump_error(x, z, w, feature, theta, subset):
    """Weighted squared error of the least-squares stump for (feature, theta, subset), brute force."""
    above = x[:, feature] > theta
    err = 0.0
    for side in (above, ~above):
        ws, zs = w[side][:, subset], z[side][:, subset]
        if ws.sum() > 0:
            err += (ws * (zs - (ws * zs).sum() / ws.sum()) ** 2).sum()
    for c in np.flatnonzero(~subset):
        err += (w[:, c] * (z[:, c] - (w[:, c] * z[:, c]).sum() / w[:, c].sum()) ** 2).sum()
    return err


def test_first_stump_is_the_least_squares_fit_and_beats_single_class_and_all_class_stumps():
    x, y = discrete_data(90, 3, seed=5)
    s = np.random.default_rng(1).uniform(0.2, 2.0, size=len(y))
    C = 3
    z = np.where(y[:, None] == np.arange(C), 1.0, -1.0)
    w = s[:, None] * np.ones((1, C))
    model = JointBoost(rounds=1).fit(x, y, sample_weight=s)
    st = model.stumps_[0]
    h = model.decision_function(x)
    model_error = float((w * (z - h) ** 2).sum())
    # The model's outputs are the least-squares values for its own (feature, threshold, subset).
    assert model_error == pytest.approx(stump_error(x, z, w, st.feature, st.threshold, st.subset), rel=1e-12)
    assert np.all(st.k[st.subset] == 0)
    errors = {}
    for f in range(x.shape[1]):
        for theta in np.unique(x[:, f]):
            for size in range(1, C + 1):
                for sub in itertools.combinations(range(C), size):
                    mask = np.isin(np.arange(C), sub)
                    errors[(f, theta, sub)] = stump_error(x, z, w, f, theta, mask)
    singles = min(e for (f, t, sub), e in errors.items() if len(sub) == 1)
    everyone = min(e for (f, t, sub), e in errors.items() if len(sub) == C)
    # Greedy forward selection looks at every single class and at the full set along its path.
    assert model_error <= min(singles, everyone) + 1e-9
    assert model_error >= min(errors.values()) - 1e-9


def test_classes_sharing_a_feature_get_a_shared_stump():
    # Feature 0 separates {0, 1} from {2, 3}; features 1 and 2 tell the classes within each pair apart.
    rng = np.random.default_rng(2)
    y = np.repeat(np.arange(4), 50)
    x = rng.normal(scale=0.3, size=(len(y), 6))
    x[:, 0] += np.where(y < 2, 2.0, -2.0)
    x[:, 1] += np.where(y == 0, 0.5, -0.5) * (y < 2)
    x[:, 2] += np.where(y == 2, 0.5, -0.5) * (y >= 2)
    model = JointBoost(rounds=10).fit(x, y)
    first = model.stumps_[0]
    assert first.feature == 0
    assert set(np.flatnonzero(first.subset)) in ({0, 1}, {2, 3})
    assert max(int(s.subset.sum()) for s in model.stumps_) >= 2
    assert (model.predict(x) == y).mean() >= 0.95


def test_probabilities_shapes_argmax_and_softmax_of_twice_h(fitted):
    model, x, _ = fitted
    xt, _ = blobs(10, seed=7)
    p = model.predict_proba(xt)
    h = model.decision_function(xt)
    assert p.shape == h.shape == (len(xt), 4)
    assert np.all(p >= 0)
    assert np.allclose(p.sum(axis=1), 1.0)
    e = np.exp(2 * h)
    assert np.allclose(p, e / e.sum(axis=1, keepdims=True))
    assert np.array_equal(model.predict(xt), model.classes_[np.argmax(p, axis=1)])
    assert model.predict(xt).shape == (len(xt),)


def test_non_contiguous_labels_map_back_and_do_not_change_the_fit():
    x, y = blobs(40, classes=3)
    labels = np.array([2, 5, 7])
    mapped = JointBoost(rounds=20).fit(x, labels[y])
    plain = JointBoost(rounds=20).fit(x, y)
    assert mapped.classes_.tolist() == [2, 5, 7]
    pred = mapped.predict(x)
    assert set(pred.tolist()) <= {2, 5, 7}
    assert (pred == labels[y]).mean() >= 0.95
    assert np.array_equal(mapped.decision_function(x), plain.decision_function(x))


def test_integer_sample_weights_equal_duplicated_rows():
    x, y = discrete_data(60, 4, seed=9)
    s = np.random.default_rng(3).integers(1, 4, size=len(y))
    weighted = JointBoost(rounds=15).fit(x, y, sample_weight=s)
    repeated = JointBoost(rounds=15).fit(np.repeat(x, s, axis=0), np.repeat(y, s))
    assert np.allclose(weighted.decision_function(x), repeated.decision_function(x), atol=1e-9)


def test_state_dict_round_trip_through_npz(fitted):
    model, x, _ = fitted
    state = model.state_dict()
    assert all(isinstance(v, (np.ndarray, int, float)) for v in state.values())
    buf = io.BytesIO()
    np.savez(buf, **{k: np.asarray(v) for k, v in state.items()})
    buf.seek(0)
    with np.load(buf, allow_pickle=False) as z:
        loaded = JointBoost.from_state_dict({k: z[k] for k in z.files})
    xt, _ = blobs(20, seed=4)
    assert np.array_equal(loaded.decision_function(xt), model.decision_function(xt))
    assert np.array_equal(loaded.classes_, model.classes_)
    assert loaded.train_loss_ == model.train_loss_
    assert len(loaded.stumps_) == model.rounds and isinstance(loaded.stumps_[0], Stump)


def test_degenerate_columns_and_perfect_separation_stay_finite():
    rng = np.random.default_rng(0)
    y = rng.integers(0, 3, size=80)
    x = np.column_stack([np.zeros(80), y * 10.0, rng.normal(size=80)])  # constant, perfect, noise
    progress = []
    model = JointBoost(rounds=30, progress=lambda r, n: progress.append((r, n))).fit(x, y)
    assert progress == [(r, 30) for r in range(1, 31)]
    assert np.isfinite(model.decision_function(x)).all()
    assert np.array_equal(model.predict(x), y)
    assert all(s.feature != 0 for s in model.stumps_)  # the constant column never reduces the error
    assert np.all(np.diff(model.train_loss_) <= 0)


@pytest.mark.parametrize("kwargs, field", [
    ({"X": np.zeros(10)}, "X"),
    ({"X": np.array([[0.0, np.nan]] * 10)}, "X"),
    ({"X": np.array([[0.0, np.inf]] * 10)}, "X"),
    ({"y": np.zeros(9, dtype=int)}, "y"),
    ({"y": np.zeros(10, dtype=int)}, "y"),
    ({"y": np.linspace(0, 1, 10)}, "y"),
    ({"sample_weight": -np.ones(10)}, "sample_weight"),
    ({"sample_weight": np.ones(3)}, "sample_weight"),
])
def test_fit_rejects_bad_input_naming_the_field(kwargs, field):
    args = {"X": np.random.default_rng(0).normal(size=(10, 2)), "y": np.arange(10) % 2, "sample_weight": None}
    args.update(kwargs)
    with pytest.raises(InputError) as exc:
        JointBoost(rounds=2).fit(args["X"], args["y"], sample_weight=args["sample_weight"])
    assert exc.value.field == field


@pytest.mark.parametrize("kwargs, field", [
    ({"rounds": 0}, "rounds"), ({"rounds": 2.5}, "rounds"), ({"num_thresholds": 0}, "num_thresholds"),
    ({"shrinkage": 0.0}, "shrinkage"), ({"shrinkage": 1.5}, "shrinkage"),
])
def test_settings_are_checked(kwargs, field):
    with pytest.raises(InputError) as exc:
        JointBoost(**kwargs)
    assert exc.value.field == field


def test_prediction_checks_features_and_fitted_state(fitted):
    model, x, _ = fitted
    with pytest.raises(InputError) as exc:
        model.predict_proba(x[:, :5])
    assert exc.value.field == "X"
    with pytest.raises(InputError) as exc:
        model.decision_function(np.where(np.eye(len(x), x.shape[1]) > 0, np.nan, x))
    assert exc.value.field == "X"
    with pytest.raises(RuntimeError):
        JointBoost().predict(x)
    state = model.state_dict()
    del state["subset"]
    with pytest.raises(InputError) as exc:
        JointBoost.from_state_dict(state)
    assert exc.value.field == "subset"
