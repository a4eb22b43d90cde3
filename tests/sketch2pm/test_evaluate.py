"""Evaluation: dataset generation split by shape, the metrics, and a model run over a dataset."""
from __future__ import annotations

import numpy as np
import pytest

from shapefam.errors import InputError
from shapefam.procedural import get_ruleset
from shapefam.sketch.shards import SketchDataset
from shapefam.sketch2pm.evaluate import (HELD_OUT_EVERY, TEST_B_SEED_OFFSET, TUNE_SEED_OFFSET, DatasetPlan,
                                         evaluate_model, evaluate_predictions, generate_datasets,
                                         perspective_tilt, read_provenance, resample_dataset)

from test_suggest import random_checkpoint


@pytest.fixture(scope="module")
def tree_data(tmp_path_factory):
    out = tmp_path_factory.mktemp("trees")
    plan = DatasetPlan(shapes=10, human_shapes=2, variants=2, image_size=48, shard_size=4)
    counts = generate_datasets("trees", out, plan)
    return out, counts


def test_generated_sets_are_split_by_shape(tree_data):
    out, counts = tree_data
    train, test_a, test_b = (SketchDataset(out / p) for p in ("train", "test_a", "test_b"))
    assert (len(train), len(test_a), len(test_b)) == (counts["train"], counts["test_a"], counts["test_b"])
    ids = {p: set(d.shape_id.tolist()) for p, d in (("train", train), ("a", test_a), ("b", test_b))}
    assert ids["a"] == {s for s in range(10) if s % HELD_OUT_EVERY == 0}
    assert ids["train"] == set(range(10)) - ids["a"]
    assert ids["b"] == {TEST_B_SEED_OFFSET, TEST_B_SEED_OFFSET + 1}
    assert len(train) == 2 * len(ids["train"])  # two variants per shape
    # labels are those of the recorded parameters
    rs = get_ruleset("trees")
    for row, prov in zip(range(len(train)), read_provenance(train)):
        np.testing.assert_allclose(train[row]["continuous"], rs.space.normalize(prov["params"]), atol=1e-6)
        assert train[row]["discrete"].tolist() == rs.space.discrete_indices(prov["params"]).tolist()
    img = test_b[0]["image"]
    assert img.shape == (48, 48) and set(np.unique(img)) <= {0, 255}  # normalized strokes


def test_two_workers_draw_the_same_rows_as_one(tree_data, tmp_path):
    out, counts = tree_data
    plan = DatasetPlan(shapes=10, human_shapes=2, variants=2, image_size=48, shard_size=4)
    assert generate_datasets("trees", tmp_path, plan, workers=2) == counts
    for part in ("train", "test_a", "test_b"):
        a, b = SketchDataset(out / part), SketchDataset(tmp_path / part)
        key = lambda d, i: (d[i]["shape_id"], d[i]["variant"])  # noqa: E731
        ra = {key(a, i): a[i] for i in range(len(a))}
        rb = {key(b, i): b[i] for i in range(len(b))}
        assert ra.keys() == rb.keys()
        for k in ra:
            np.testing.assert_array_equal(ra[k]["image"], rb[k]["image"])
            np.testing.assert_array_equal(ra[k]["continuous"], rb[k]["continuous"])


def test_the_tuning_set_is_drawn_like_test_a_from_shapes_no_other_part_uses(tmp_path):
    plan = DatasetPlan(shapes=5, human_shapes=0, variants=1, image_size=48, shard_size=4)
    counts = generate_datasets("trees", tmp_path, plan, parts=("tune",), tune_shapes=3)
    tune = SketchDataset(tmp_path / "tune")
    assert counts == {"tune": len(tune)} and not (tmp_path / "train").exists()
    assert set(tune.shape_id.tolist()) == {TUNE_SEED_OFFSET + i for i in range(3)}
    assert tune.manifest["metadata"]["kind"] == "tune"
    with pytest.raises(InputError, match="tuning set"):
        generate_datasets("trees", tmp_path, DatasetPlan(shapes=TUNE_SEED_OFFSET + 1), parts=("tune",))


def test_test_a_alone_holds_the_same_rows_as_the_full_build(tmp_path):
    plan = DatasetPlan(shapes=11, human_shapes=0, variants=1, image_size=48, shard_size=4)
    alone = generate_datasets("trees", tmp_path / "alone", plan, parts=("test_a",))
    full = generate_datasets("trees", tmp_path / "full", plan, parts=("train",))
    assert alone == {"test_a": full["test_a"]} and not (tmp_path / "alone" / "train").exists()
    a, b = SketchDataset(tmp_path / "alone" / "test_a"), SketchDataset(tmp_path / "full" / "test_a")
    assert sorted(a.shape_id.tolist()) == sorted(b.shape_id.tolist()) == [0, 5, 10]
    ia, ib = np.argsort(a.shape_id), np.argsort(b.shape_id)
    np.testing.assert_array_equal(a.batch(ia)["images"], b.batch(ib)["images"])
    with pytest.raises(InputError, match="unknown part"):
        generate_datasets("trees", tmp_path / "x", plan, parts=("test_c",))


def test_a_resumed_generation_adds_only_the_missing_shapes(tmp_path):
    small = DatasetPlan(shapes=4, human_shapes=0, variants=1, image_size=48, shard_size=2)
    first = generate_datasets("trees", tmp_path, small, parts=("train",))
    more = generate_datasets("trees", tmp_path, DatasetPlan(shapes=7, human_shapes=0, variants=1,
                                                            image_size=48, shard_size=2),
                             parts=("train",))
    assert first["train"] + first["test_a"] == 4 and more["train"] + more["test_a"] == 7
    ids = SketchDataset(tmp_path / "train").shape_id.tolist()
    assert sorted(ids) == [1, 2, 3, 4, 6]  # seeds 0 and 5 are test set (a)
    # drawn another way, the new rows would not match the stored ones: refused, nothing written
    with pytest.raises(InputError, match="frond_outline_p") as exc:
        generate_datasets("trees", tmp_path, DatasetPlan(shapes=9, human_shapes=0, variants=1, image_size=48,
                                                         shard_size=2, frond_outline_p=0.5), parts=("train",))
    assert exc.value.field == "metadata.plan.frond_outline_p" and "manifest.json" in str(exc.value.path)
    assert sorted(SketchDataset(tmp_path / "train").shape_id.tolist()) == [1, 2, 3, 4, 6]


def test_resample_keeps_labels(tree_data, tmp_path):
    out, _ = tree_data
    src = SketchDataset(out / "train")
    dst = SketchDataset(resample_dataset(out / "train", tmp_path / "r", 32))
    assert dst.image_size == 32 and len(dst) == len(src)
    np.testing.assert_array_equal(dst.discrete, src.discrete)
    np.testing.assert_array_equal(dst.shape_id, src.shape_id)
    assert read_provenance(dst)[3]["params"] == read_provenance(src)[3]["params"]


def test_evaluate_predictions_hand_computed():
    rows = {"discrete": np.array([[0, 1], [2, 0]]),
            "continuous": np.array([[0.5, 0.5], [0.2, 0.9]]),
            "mask": np.array([[True, False], [True, True]])}
    combos = np.array([[[0, 1], [1, 1], [2, 2]],      # right at rank 1
                       [[1, 0], [0, 0], [2, 0]]])     # right at rank 3
    cont = np.array([[0.6, 0.0], [0.2, 0.5]])
    m = evaluate_predictions(combos, cont, rows)
    assert m["top1"] == 0.5 and m["top3"] == 1.0 and m["n"] == 2
    # applicable errors: 0.1, 0.0, 0.4 -> mean 0.5/3; per sketch: 0.1 and 0.2 -> 0.15
    assert m["regression_error"] == pytest.approx(0.5 / 3)
    assert m["regression_error_per_sketch_mean"] == pytest.approx(0.15)


def test_perspective_tilt_keeps_paper_white_and_is_seeded():
    img = np.full((64, 64), 255, np.uint8)
    img[20:44, 30] = 0
    a = perspective_tilt(img, 0.05, np.random.default_rng(1))
    b = perspective_tilt(img, 0.05, np.random.default_rng(1))
    np.testing.assert_array_equal(a, b)
    assert a[0, 0] == 255 and a.min() < 128
    np.testing.assert_array_equal(perspective_tilt(img, 0.0, np.random.default_rng(0)), img)


def test_evaluate_model_runs_a_predictor_over_a_dataset(tree_data, tmp_path):
    from shapefam.sketch2pm.predict import SketchPredictor

    out, _ = tree_data
    pred = SketchPredictor.load(random_checkpoint("trees", tmp_path / "m.pt", image_size=48),
                                preprocess=False)
    m = evaluate_model(pred, SketchDataset(out / "test_a"), get_ruleset("trees"), batch_size=3)
    assert m["n"] == 4 and 0 <= m["top1"] <= m["top3"] <= 1
    assert 0 <= m["regression_error"] <= 1
    with pytest.raises(InputError):
        DatasetPlan(variants=0)


def test_regression_error_over_visible_parameters_leaves_out_the_hidden_ones():
    from shapefam.sketch2pm.evaluate import evaluate_predictions

    rows = {"discrete": np.zeros((2, 1), int), "continuous": np.zeros((2, 3)),
            "mask": np.array([[1, 1, 1], [1, 1, 0]], bool)}
    pred = np.array([[0.1, 0.3, 0.5], [0.1, 0.3, 0.9]])
    combos = np.zeros((2, 1, 1), int)
    full = evaluate_predictions(combos, pred, rows)
    assert np.isclose(full["regression_error"], (0.1 + 0.3 + 0.5 + 0.1 + 0.3) / 5)
    assert "regression_error_visible" not in full
    part = evaluate_predictions(combos, pred, rows, visible=np.array([True, False, True]))
    assert np.isclose(part["regression_error_visible"], (0.1 + 0.5 + 0.1) / 3)
    # every parameter visible: no second figure
    assert "regression_error_visible" not in evaluate_predictions(combos, pred, rows,
                                                                  visible=np.ones(3, bool))


def test_grey_stroke_edges_are_recorded_and_read_back_by_the_network_trained_on_them(tmp_path):
    from shapefam.sketch2pm.config import TrainConfig
    from shapefam.sketch2pm.predict import SketchPredictor
    from shapefam.sketch2pm.refine import make_pairs
    from shapefam.sketch2pm.suggest import line_drawing
    from shapefam.sketch2pm.train import train

    plan = DatasetPlan(shapes=6, human_shapes=0, variants=1, image_size=48, shard_size=4,
                       antialias=True, render_size=192)
    generate_datasets("trees", tmp_path / "grey", plan, parts=("train",))
    ds = SketchDataset(tmp_path / "grey" / "train")
    assert ds.antialias and len(np.unique(ds[0]["image"])) > 2
    binary = DatasetPlan(shapes=6, human_shapes=0, variants=1, image_size=48, shard_size=4,
                         render_size=192)
    generate_datasets("trees", tmp_path / "binary", binary, parts=("train",))
    assert not SketchDataset(tmp_path / "binary" / "train").antialias
    # the stored plan keeps a resumed build from mixing the two
    with pytest.raises(InputError, match="antialias"):
        generate_datasets("trees", tmp_path / "grey", binary, parts=("train",))
    # resampling keeps the edges the rows were drawn with
    small = SketchDataset(resample_dataset(tmp_path / "grey" / "train", tmp_path / "grey32", 32))
    assert small.antialias and len(np.unique(small[0]["image"])) > 2
    run = train(TrainConfig.fast(ruleset="trees", image_size=48, hidden=(8,), epochs=1,
                                 batch_size=4, num_threads=1, val_fraction=0.0), ds.directory,
                tmp_path / "run")
    pred = SketchPredictor.load(run.best_checkpoint)
    assert pred.meta["antialias"] is True
    raw = read_provenance(ds)[0]
    drawing = line_drawing(get_ruleset("trees"), raw["params"], raw["seed"], None)
    assert len(np.unique(pred.prepare(drawing))) > 2  # grey edges, as it learned from
    with pytest.raises(InputError, match="binary strokes"):
        make_pairs(ds.directory, tmp_path / "pairs", per_row=1, workers=1)
