"""benchmarks/sketch2pm_diagnostics.py: the lookalikes measurement (differing ink, bounds, table)."""
import argparse
import json

import numpy as np
import pytest
from benchmark_scripts import load_benchmark
from shapefam.procedural import get_ruleset


@pytest.fixture(scope="module")
def bench():
    return load_benchmark("sketch2pm_diagnostics")


def drawing(*boxes):
    img = np.full((32, 32), 255, np.uint8)
    for r0, r1, c0, c1 in boxes:
        img[r0:r1, c0:c1] = 0
    return img


def test_differing_ink_counts_only_ink_away_from_the_other_drawing(bench):
    a = drawing((10, 11, 4, 28))
    assert bench._differing_ink(a, a) == 0
    # a stroke one pixel lower is within the tolerance: the same drawing to a reader
    assert bench._differing_ink(a, drawing((11, 12, 4, 28))) == 0
    # an added 3 x 3 blob far from the stroke: its 9 pixels differ, in one direction only
    assert bench._differing_ink(a, drawing((10, 11, 4, 28), (20, 23, 10, 13))) == 9
    # no drawing at all: every ink pixel differs
    assert bench._differing_ink(a, None) == 24


def test_lookalikes_runs_the_shipped_network_and_writes_its_section(bench, tmp_path, monkeypatch):
    monkeypatch.setattr(bench.common, "RESULTS", tmp_path)
    args = argparse.Namespace(ruleset="jewelry", swap="decoration", shapes=3, seed=0)
    res = bench.cmd_lookalikes(args)
    assert res["shapes"] == 3 and 0.0 <= res["top1"] <= 1.0
    assert sum(b["shapes"] for b in res["bands"]) == 3
    bounds = list(res["accuracy_bounds"].values())
    # a looser notion of "alike" can only lower the best possible accuracy
    assert all(1.0 >= x >= y > 0 for x, y in zip(bounds, bounds[1:]))
    rows = [json.loads(line) for line in (tmp_path / res["rows_file"]).read_text().splitlines()]
    assert len(rows) == 3
    for r in rows:  # every other valid decoration of the outline was drawn, never the own one
        assert r["value"] not in r["alternatives"] and r["alternatives"]
        assert all(isinstance(v, int) and v >= 0 for v in r["alternatives"].values())
    text = bench.markdown({"lookalikes": {"jewelry": res}})
    assert "Can a drawing show the decoration? jewelry" in text
    assert text.count("| beads |") + text.count("| spikes |") + text.count("| loops |") + text.count("| rope |") >= 1


def test_lookalikes_refuses_an_unknown_parameter(bench):
    with pytest.raises(SystemExit, match="--swap must be one of"):
        bench.cmd_lookalikes(argparse.Namespace(ruleset="jewelry", swap="colour", shapes=1, seed=0))


def _toy_network_and_work(toy_data, tmp_path):
    """A one-epoch toy network and a WORK folder whose toy/test_a is the toy data."""
    from shapefam.sketch2pm.config import TrainConfig
    from shapefam.sketch2pm.train import train

    run = train(TrainConfig.fast(ruleset="toy", image_size=32, hidden=(16,), batch_size=16,
                                 num_threads=1, epochs=1), toy_data, tmp_path / "run")
    (tmp_path / "work" / "toy").mkdir(parents=True)
    (tmp_path / "work" / "toy" / "test_a").symlink_to(toy_data)
    return run.best_checkpoint, tmp_path / "work"


def test_confusions_count_every_test_sketch_once_and_write_their_section(bench, toy_data, tmp_path):
    from shapefam.sketch.shards import SketchDataset

    model, work = _toy_network_and_work(toy_data, tmp_path)
    args = argparse.Namespace(work=str(work), ruleset="toy", model=str(model), redraw=0)
    res = bench.cmd_confusions(args)
    ds = SketchDataset(toy_data)
    assert res["sketches"] == len(ds) and len(res["parameters"]) == len(ds.discrete_sizes)
    for r, p in enumerate(res["parameters"].values()):
        truth = ds.batch(np.arange(len(ds)))["discrete"][:, r]
        assert sum(v["sketches"] for v in p["per_value"].values()) == len(ds)
        # the per-value accuracies, weighted by their counts, give the overall top-1
        assert np.isclose(sum(v["sketches"] * v["top1"] for v in p["per_value"].values()) / len(ds), p["top1"])
        mistakes = round((1 - p["top1"]) * len(ds))
        assert sum(c["sketches"] for c in p["confusions"]) <= mistakes
        assert all(c["true"] != c["read_as"] for c in p["confusions"])
        assert len(p["per_value"]) == len(np.unique(truth))
    text = bench.markdown({"confusions": {"toy": res}})
    assert "Which classes are confused? toy" in text and "Most frequent mistakes" in text


def test_redrawn_mistakes_measure_ink_between_the_shape_and_the_class_read(bench, tmp_path):
    from shapefam.sketch.shards import SketchDataset
    from shapefam.sketch2pm.evaluate import DatasetPlan, generate_datasets

    generate_datasets("trees", tmp_path, DatasetPlan(shapes=8, human_shapes=0, variants=1, image_size=48,
                                                     shard_size=4), parts=("train",))
    ds = SketchDataset(tmp_path / "train")
    truth = ds.batch(np.arange(len(ds)))["discrete"]
    guess = truth.copy()
    families = ds.discrete_sizes[0]
    guess[1, 0] = (truth[1, 0] + families // 2) % families   # one mistake: another family
    res = bench._redraw_mistakes(ds, guess, truth, 48, limit=10)
    assert res["mistakes"] == 1 and res["redrawn"] == 1 and res["drawn"] == 1
    # another family draws another tree: some ink differs, so it is not below every threshold
    assert res["median_ink"] > 0 and list(res["below"].values())[0] == 0.0
    # without mistakes nothing is redrawn
    assert bench._redraw_mistakes(ds, truth, truth, 48, limit=10)["redrawn"] == 0
    text = bench.markdown({"confusions": {"trees": {"model": "m", "sketches": len(ds), "data": "d",
                                                     "image_size": 48, "parameters": {}, "redrawn": res}}})
    assert "Readable mistakes? 1 of the 1" in text


def test_mirror_reads_test_a_as_drawn_and_mirrored_and_skips_missing_real_sketches(bench, toy_data, tmp_path):
    from shapefam.sketch.shards import SketchDataset
    from shapefam.sketch2pm.train import evaluate, load

    model, work = _toy_network_and_work(toy_data, tmp_path)
    args = argparse.Namespace(work=str(work), ruleset="toy", model=str(model), limit=None,
                              data=str(tmp_path / "no-tu-berlin"))
    res = bench.cmd_mirror(args)
    ds = SketchDataset(toy_data)
    assert res["sketches"] == len(ds)
    # as drawn, it is the training code's own top-1 on the same sketches
    assert np.isclose(res["top1"]["drawn"], evaluate(load(model), ds, 32)["top1"])
    assert all(0 <= v <= 1 for v in res["top1"].values())
    assert "skipped" in res["tu_berlin"]
    text = bench.markdown({"mirror": {"toy": res}})
    assert "Does a mirror image read alike? toy" in text and "TU-Berlin skipped" in text


def test_paired_agreement_reports_the_difference_its_interval_and_the_counts(bench):
    a = np.array([0.03, 0.02, 0.04, 0.05])
    b = a + np.array([0.01, -0.005, 0.0, 0.002])
    res = bench.paired_agreement(a, b, rounds=2000)
    assert np.isclose(res["diff"], np.mean(b - a)) and np.isclose(res["a"] + res["diff"], res["b"])
    assert res["interval"][0] <= res["diff"] <= res["interval"][1]
    assert (res["worse"], res["better"], res["sketches"]) == (2, 1, 4)
    same = bench.paired_agreement(a, a, rounds=100)
    assert same["diff"] == 0 and same["interval"] == [0.0, 0.0] and same["worse"] == same["better"] == 0


def test_real_pair_of_a_network_with_itself_changes_nothing(bench, tmp_path, shared_data):
    from test_suggest import random_checkpoint

    model = random_checkpoint("trees", tmp_path / "trees.pt")
    args = argparse.Namespace(ruleset="trees", a=str(model), b=str(model), seeds=[0, 1],
                              per_category=1, data=str(shared_data))
    res = bench.cmd_real_pair(args)
    # one sketch per category, the same network twice: identical scores, nothing changed
    assert res["sketches"] == 3 and set(res["categories"]) == {"tree", "palm tree", "potted plant"}
    assert res["diff"] == 0 and res["top1_changed"] == 0 and res["a"] == res["b"] > 0
    text = bench.markdown({"real_pair": {"trees": res}})
    assert "Two networks on real sketches, trees" in text and "| palm tree | 1 |" in text
    # another network: the category means, weighted by their counts, give the overall ones
    other = random_checkpoint("trees", tmp_path / "other.pt", seed=1)
    res2 = bench.cmd_real_pair(argparse.Namespace(**{**vars(args), "b": str(other)}))
    assert np.isclose(res2["a"], res["a"]) and np.isclose(res2["diff"], res2["b"] - res2["a"])
    for side in ("a", "b"):
        weighted = sum(c["sketches"] * c[side] for c in res2["categories"].values()) / res2["sketches"]
        assert np.isclose(weighted, res2[side])
    assert res2["worse"] + res2["better"] <= res2["sketches"]
    # readings: one top-1 reading per sketch; tracking every family counts every sketch
    for c in res2["categories"].values():
        assert sum(c["read_a"].values()) == sum(c["read_b"].values()) == c["sketches"]
    families = list(get_ruleset("trees").space.discrete[0].values)
    res3 = bench.cmd_real_pair(argparse.Namespace(**{**vars(args), "b": str(other), "seeds": [0],
                                                     "track": "family=" + ",".join(families)}))
    assert all(c["tracked_a"] == c["tracked_b"] == {"top1": 1, "top3": 1}
               for c in res3["categories"].values())
    none = bench.cmd_real_pair(argparse.Namespace(**{**vars(args), "seeds": [0], "track": "family=no_such"}))
    assert all(c["tracked_a"] == {"top1": 0, "top3": 0} for c in none["categories"].values())
    assert "read as family=no_such" in bench.markdown({"real_pair": {"trees": none}})
    with pytest.raises(SystemExit, match="--track"):
        bench.parse_track("family")


def test_second_look_rows_agree_with_the_predictor_at_never_and_always(bench, toy_data, tmp_path):
    from shapefam.sketch.shards import SketchDataset
    from shapefam.sketch2pm.predict import SketchPredictor
    from shapefam.sketch2pm.train import images_to_input
    from shapefam.sketch2pm.suggest import load_network
    from shapefam.sketch2pm.views import SecondLook

    model, _ = _toy_network_and_work(toy_data, tmp_path)
    args = argparse.Namespace(ruleset="toy", model=str(model), data=[f"toy={toy_data}"],
                              angles=[4.0, -4.0], zooms=[1.06], below=[0.9, 1.0], name=None)
    res = bench.cmd_second_look(args)
    rows = res["sets"]["toy"]["rows"]
    assert [r["below"] for r in rows] == [0.0, 0.9, 1.0]
    assert rows[0]["looked"] == 0.0 and rows[-1]["looked"] == 1.0
    ds = SketchDataset(toy_data)
    b = ds.batch(np.arange(len(ds)))
    for row, look in ((rows[0], None), (rows[-1], SecondLook((4.0, -4.0), (1.06,), 1.0))):
        pred = SketchPredictor(load_network(model), preprocess=False, second_look=look)
        _, probs = pred.read(images_to_input(b["images"], 32))
        guess = np.stack([p.numpy().argmax(1) for p in probs], 1)
        assert np.isclose(row["top1"], (guess == b["discrete"]).all(1).mean())
    text = bench.markdown({"second_look": {"toy": res}})
    assert "A second look at unsure sketches, toy" in text and "| toy |" in text


def test_floor_section_lists_each_parameter_beside_the_shipped_error(bench, tmp_path, monkeypatch):
    monkeypatch.setattr(bench.common, "RESULTS", tmp_path)
    (tmp_path / "sketch2pm.json").write_text(json.dumps(
        {"accuracy": {"trees": {"_per_parameter": {"test_a": {"height": {"error": 0.221}}}}}}))
    args = argparse.Namespace(ruleset="trees", shapes=1, size=64, grid=2, refine=1, tolerances=[0, 50],
                              slices="parameters", seed=0, workers=1)
    res = bench.cmd_floor(args)
    assert res["shipped_error"] == {"height": 0.221} and res["shapes"] == 1
    text = bench.markdown({"floor": {"trees": res}})
    assert "## What one drawing hides, trees (`floor`)" in text
    assert "| parameter | shapes | identical | within 50 px | shipped network, test (a) |" in text
    assert "| height | 1 |" in text and "22.1% |" in text
    assert "| all (pooled, as the regression error) |" in text


def test_regression_views_as_drawn_is_the_plain_regression_error(bench, toy_data, tmp_path):
    from shapefam.sketch.shards import SketchDataset
    from shapefam.sketch2pm.losses import regression_error
    from shapefam.sketch2pm.predict import SketchPredictor

    model, _ = _toy_network_and_work(toy_data, tmp_path)
    res = bench.cmd_regression_views(argparse.Namespace(ruleset="toy", model=str(model),
                                                        data=str(toy_data), limit=20))
    assert res["sketches"] == 20 and set(res["errors"]) == set(bench.REGRESSION_VIEWS)
    b = SketchDataset(toy_data).batch(np.arange(20))
    plain = SketchPredictor.load(model, backend="torch", preprocess=False).predict_batch(list(b["images"]))
    want = regression_error(np.stack([p.continuous for p in plain]), b["continuous"], b["mask"])
    assert res["errors"]["as drawn"] == pytest.approx(want, abs=1e-5)
    assert all(0.0 <= v <= 1.0 for v in res["errors"].values())
    assert "| turned +-3 deg |" in bench.markdown({"regression_views": {"toy": res}})


def test_far_lookalikes_measures_parameters_and_ink_from_start_to_end_and_writes_its_section(bench):
    row = bench._far_lookalike(("trees", 0, 6, 0.1, 64, 0))
    assert 0.0 <= row["error_start"] <= 1.0 and 0.0 <= row["error_end"] <= 1.0
    assert row["ink_own"] > 0 and row["ink_start"] >= 0 and row["ink_end"] >= 0
    res = {"ruleset": "trees", "shapes": 1, "evaluations": 6, "sigma": 0.1, "size": 64, "seed": 0,
           "rows": [row]}
    text = bench.markdown({"far_lookalikes": {"trees": res}})
    assert "Alike drawings, parameters apart: trees" in text and f"| 0 | {row['discrete']} |" in text


def test_the_scale_floor_section_lists_only_the_lengths(bench):
    from shapefam.sketch2pm.identifiability import regression_floor

    res = regression_floor("trees", shapes=1, size=64, grid=2, tolerances=(0,), refine=1, slices="scale")
    d = res.to_dict()
    d.update(minutes=0.1, ruleset_version="7", shipped_error={"height": 0.2})
    text = bench.markdown({"floor": {"trees_scale": d}})
    assert "the scale, trees_scale" in text and "| height | 1 |" in text and "| branch_angle |" not in text


def test_draw_distance_redraws_the_truth_exactly_and_moves_it_by_each_level(bench, tmp_path):
    from shapefam.sketch2pm.evaluate import DatasetPlan, generate_datasets

    generate_datasets("jewelry", tmp_path, DatasetPlan(shapes=10, human_shapes=0, image_size=128,
                                                       front_view_only=True), parts=("train",))
    res = bench.cmd_draw_distance(argparse.Namespace(data=str(tmp_path / "train"), model=None,
                                                     limit=8, levels=[0.02, 0.1], threads=1, seed=0))
    rows = res["rows"]
    assert list(rows) == ["true", "moved 0.02", "moved 0.1", "network"] and res["compared"] > 0
    assert rows["true"]["error"] == 0.0 and rows["true"]["chamfer_mean"] == 0.0
    assert 0.0 < rows["moved 0.02"]["error"] <= 0.02 + 1e-9 < rows["moved 0.1"]["error"] <= 0.1 + 1e-9
    assert rows["moved 0.1"]["chamfer_mean"] > 0.0
    text = bench.markdown({"draw_distance": {"jewelry": res}})
    assert "How near an estimate draws: jewelry" in text and "| moved 0.1 |" in text


def test_drawings_trains_alike_on_each_dataset_and_writes_its_section(bench, tmp_path):
    from toy_family import write_toy_dataset

    for name, seed in (("a", 0), ("b", 1)):
        write_toy_dataset(tmp_path / name / "train", n_shapes=12, seed=seed)
        write_toy_dataset(tmp_path / name / "test_a", n_shapes=6, seed=seed + 10)
    args = argparse.Namespace(data=[str(tmp_path / "a"), str(tmp_path / "b")], rows=1000,
                              test_rows=8, steps=4, every=2, lr=1e-3, threads=1,
                              width=1.0)
    res = bench.cmd_drawings(args)
    assert [r["data"] for r in res["runs"]] == args.data
    for run in res["runs"]:
        assert run["train_sketches"] == 24 and run["test_sketches"] == 8
        assert [c[0] for c in run["curve"]] == [2, 4]
        assert 0 < run["curve"][-1][1] < 1 and 0 < run["train_error"] < 1
    text = bench.markdown({"drawings": {"toy": res}})
    assert "drawn different ways: toy" in text and text.count("binary strokes") == 2
    # a later run trained alike adds its rows (replacing a dataset measured again); another
    # training setting starts the table anew
    again = bench.cmd_drawings(argparse.Namespace(**{**vars(args), "data": [str(tmp_path / "b")]}))
    merged = bench.merge_drawings(res, again)
    assert [r["data"] for r in merged["runs"]] == args.data
    assert merged["runs"][1] is again["runs"][0]
    assert bench.merge_drawings(res, dict(again, steps=8)) == dict(again, steps=8)
    # a wider trunk on the same drawings is a row of its own
    wide = bench.cmd_drawings(argparse.Namespace(**{**vars(args), "data": [str(tmp_path / "b")],
                                                    "width": 0.5}))
    assert len(bench.merge_drawings(merged, wide)["runs"]) == 3
    assert "trunk 0.5x as wide" in bench.markdown({"drawings": {"toy": bench.merge_drawings(merged, wide)}})


@pytest.mark.parametrize("readout", ["coords", "keypoints"])
def test_drawings_with_a_positional_readout_is_a_row_of_its_own(bench, tmp_path, readout):
    import torch
    from toy_family import write_toy_dataset

    from s2p_diagnostics.readouts import ReadoutNet

    net = ReadoutNet(5, readout)
    out = net(torch.rand(2, 1, 64, 64)).continuous
    assert out.shape == (2, 5) and ((out > 0) & (out < 1)).all()
    write_toy_dataset(tmp_path / "a" / "train", n_shapes=12, seed=0)
    write_toy_dataset(tmp_path / "a" / "test_a", n_shapes=6, seed=10)
    args = argparse.Namespace(data=[str(tmp_path / "a")], rows=1000, test_rows=8, steps=2,
                              every=2, lr=1e-3, threads=1, width=1.0)
    plain = bench.cmd_drawings(args)
    other = bench.cmd_drawings(argparse.Namespace(**vars(args), readout=readout))
    assert other["runs"][0]["readout"] == readout and 0 < other["runs"][0]["train_error"] < 1
    merged = bench.merge_drawings(plain, other)
    assert len(merged["runs"]) == 2
    assert bench.READOUT_NAMES[readout] in bench.markdown({"drawings": {"toy": merged}})


def test_rescaled_lengths_undo_one_common_scale_and_keep_the_rest(bench):
    low, high = np.array([1.0, 0.5, 0.0]), np.array([3.0, 1.5, 10.0])
    is_length = np.array([True, True, False])
    true = np.array([[0.5, 0.4, 0.3]])                      # native 2.0, 0.9, 3.0
    native = low + true * (high - low)
    pred = (native * np.array([1.2, 1.2, 1.0]) - low) / (high - low)   # lengths 20 % too large
    pred[0, 2] = 0.7                                        # a wrong non-length, kept
    scales = np.exp(np.linspace(np.log(0.5), np.log(2.0), 2001))
    out = bench.rescaled_lengths(pred, true, np.ones_like(true, bool), low, high, is_length, scales)
    np.testing.assert_allclose(out[0, :2], true[0, :2], atol=2e-3)
    assert out[0, 2] == 0.7
    # lengths that do not apply neither choose the scale nor stop it applying to the others
    mask = np.array([[True, False, True]])
    odd = pred.copy()
    odd[0, 1] = 0.0
    out = bench.rescaled_lengths(odd, true, mask, low, high, is_length, scales)
    assert abs(out[0, 0] - true[0, 0]) < 2e-3
    text = bench.markdown({"scale_known": {"containers": {
        "model": "m.pt", "data": "d", "sketches": 10, "lengths": ["height"], "as_read": 0.13,
        "scale_known": 0.118, "lengths_as_read": 0.135, "lengths_scale_known": 0.11}}})
    assert "| all applicable | 13.0% | 11.8% |" in text


def test_scale_known_reads_as_the_plain_error_and_never_worse_on_the_lengths(bench, toy_data, tmp_path,
                                                                             monkeypatch):
    import types

    import shapefam.procedural as procedural
    from shapefam.sketch.shards import SketchDataset
    from shapefam.sketch2pm.losses import regression_error
    from shapefam.sketch2pm.predict import SketchPredictor

    model, _ = _toy_network_and_work(toy_data, tmp_path)
    params = [types.SimpleNamespace(name=n, low=lo, high=hi)
              for n, lo, hi in (("size", 0.5, 2.0), ("offset", -1.0, 1.0), ("aspect", 0.2, 1.0))]
    toy = types.SimpleNamespace(lengths=("size", "aspect"), space=types.SimpleNamespace(continuous=params))
    monkeypatch.setattr(procedural, "get_ruleset", lambda name: toy)
    res = bench.cmd_scale_known(argparse.Namespace(ruleset="toy", model=str(model), data=str(toy_data),
                                                   limit=20, threads=1))
    b = SketchDataset(toy_data).batch(np.arange(20))
    plain = SketchPredictor.load(model, backend="torch", preprocess=False).predict_batch(list(b["images"]))
    want = regression_error(np.stack([p.continuous for p in plain]), b["continuous"], b["mask"])
    assert res["sketches"] == 20 and res["as_read"] == pytest.approx(want, abs=1e-5)
    assert res["lengths_scale_known"] <= res["lengths_as_read"] + 1e-12  # the scale 1 is a choice
    assert "If the drawing's scale were known: toy" in bench.markdown({"scale_known": {"toy": res}})


def test_a_named_data_size_entry_gets_its_table_and_power_law(bench):
    a, b = bench.power_law([1000, 4000], [0.2, 0.1])
    assert b == pytest.approx(0.5) and a * 1000 ** -b == pytest.approx(0.2)
    runs = [{"train_sketches": 1000, "curve": [[10, 0.3], [20, 0.2]]},
            {"train_sketches": 4000, "curve": [[10, 0.25], [20, 0.1]]}]
    text = bench.markdown({"data_size_named": {"big": {"steps": 20, "test_sketches": 5, "runs": runs,
                                                        "work": "W"}}})
    assert "less regression error? big (`data-size --name`)" in text and "| 4000 | 20 | `W` | 10.0% | 10.0% |" in text
    # error = 6.32 N^-0.5 reaches 1.5 % at (6.32 / 0.015) ** 2 = 1.8e5 sketches
    assert "1.8e+05 training sketches" in text


def test_a_larger_set_measured_later_joins_the_named_entry(bench):
    before = {"steps": 20, "test_sketches": 5, "work": "A",
              "runs": [{"train_sketches": 1000, "curve": [[20, 0.3]]}, {"train_sketches": 4000, "curve": [[20, 0.2]]}]}
    new = {"steps": 40, "test_sketches": 5, "work": "B",
           "runs": [{"train_sketches": 16000, "curve": [[40, 0.1]], "steps": 40},
                    {"train_sketches": 4000, "curve": [[40, 0.15]], "steps": 40}]}
    merged = bench.merge_data_size(before, new)
    assert [(r["train_sketches"], r["steps"], r["work"]) for r in merged["runs"]] == \
        [(1000, 20, "A"), (4000, 40, "B"), (16000, 40, "B")]
    assert bench.merge_data_size(before, dict(new, test_sketches=9)) == dict(new, test_sketches=9)
    assert "| 1000 | 20 | `A` | 30.0% | 30.0% |" in bench.markdown({"data_size_named": {"x": merged}})


def test_error_readings_measure_one_difference_against_the_range_the_value_and_both(bench):
    low, high = np.array([1.0, -1.0]), np.array([3.0, 1.0])
    true = np.array([[0.5, 0.5], [0.25, 0.75]])     # values 2.0, 0.0 and 1.5, 0.5
    pred = np.array([[0.75, 0.5], [0.25, 1.0]])     # values 2.5, 0.0 and 1.5, 1.0
    mask = np.array([[True, True], [True, True]])
    r = bench.error_readings(pred, true, mask, low, high)
    assert r["range"] == pytest.approx((0.25 + 0 + 0 + 0.25) / 4)
    # the reference 0 has no relative difference: left out of the mean, one entry in four
    assert r["value_excluded"] == pytest.approx(0.25)
    assert r["value_mean"] == pytest.approx((0.5 / 2.0 + 0 + 0.5 / 0.5) / 3)
    assert r["value_median"] == pytest.approx(0.125)   # of 0.25, 0 (0 against 0), 0 and 1
    assert r["symmetric"] == pytest.approx((0.5 / 2.25 + 0 + 0 + 0.5 / 0.75) / 4)  # 0 and 0 agree
    # a masked entry counts in none of them
    r2 = bench.error_readings(pred, true, np.array([[True, True], [True, False]]), low, high)
    assert r2["range"] == pytest.approx(0.25 / 3) and r2["value_mean"] == pytest.approx(0.125)
    text = bench.markdown({"error_readings": {"toy": {
        "model": "m.pt", "data": "d", "sketches": 2, "pooled": r, "per_parameter": {"size": r}}}})
    assert "Readings of the regression error: toy" in text and "| size | 12.5% |" in text


def test_doubled_strokes_draws_each_stroke_twice_and_only_adds_ink(bench):
    img = drawing((4, 28, 10, 11))
    once, twice = bench.doubled_strokes(img, 0), bench.doubled_strokes(img, 8)
    assert once.shape == twice.shape == (128, 128)
    assert (once == 0).sum() == 16 * (img == 0).sum()
    assert ((once == 0) <= (twice == 0)).all() and (twice == 0).sum() > (once == 0).sum()
    assert (twice[40, 44:48] == 0).all() and (once[40, 44:48] == 255).all()  # the copy, 4 px right


def test_doubled_strokes_reads_both_networks_and_writes_its_section(bench, tmp_path):
    from shapefam.sketch2pm.evaluate import DatasetPlan, generate_datasets
    from shapefam.sketch2pm.suggest import regression_checkpoint
    from test_suggest import random_checkpoint

    generate_datasets("containers", tmp_path / "d48", DatasetPlan(shapes=10, human_shapes=0,
                                                                  image_size=48), parts=("test_a",))
    (tmp_path / "d48" / "test_a").rename(tmp_path / "test_a_48")
    model = random_checkpoint("containers", tmp_path / "m.pt", image_size=32)
    reg = regression_checkpoint(random_checkpoint("containers", tmp_path / "w.pt", image_size=48),
                                tmp_path / "r.pt")
    args = argparse.Namespace(ruleset="containers", data=str(tmp_path), regressor=str(reg),
                              model=str(model), gap=2, limit=50, threads=1)
    res = bench.cmd_doubled_strokes(args)
    assert [r["gap_px"] for r in res["rows"]] == [0, 2] and res["sketches"] == 2
    assert res["model_px"] == 32 and res["regressor_px"] == 48
    assert all(0 <= r[k] <= 1 for r in res["rows"] for k in ("model", "regressor"))
    assert set(res["rises"]["model"]) == set(res["rises"]["regressor"]) and res["rises"]["model"]
    text = bench.markdown({"doubled_strokes": {"containers": res}})
    assert "Doubled strokes: containers" in text and "| twice, 2 px apart |" in text
