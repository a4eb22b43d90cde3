"""The model card's training sentence (benchmarks/sketch2pm.py) names what a retrain kept."""
import pytest
from benchmark_scripts import load_benchmark


@pytest.fixture(scope="module")
def bench():
    return load_benchmark("sketch2pm")


CFG = {"num_threads": 1, "init_checkpoint": "prev.pt", "phases": ["regression"]}


def test_card_names_the_kept_phase_rule_set_version_when_it_differs(bench):
    text = bench._training_time(CFG, {"seconds": 600, "kept_phases_seconds": 1200,
                                      "kept_phases_ruleset_version": "2", "ruleset_version": "3"})
    assert "rule-set version 2" in text and "version 3" in text
    assert "10.0 min" in text and "20.0 min of training in all" in text


def test_card_is_silent_on_versions_when_they_agree_or_are_unknown(bench):
    for kept, now in (("3", "3"), (None, "3"), ("2", None)):
        text = bench._training_time(CFG, {"seconds": 600, "kept_phases_seconds": 1200,
                                          "kept_phases_ruleset_version": kept,
                                          "ruleset_version": now})
        assert "rule-set version" not in text


def test_card_of_a_fresh_run_has_no_kept_phase(bench):
    text = bench._training_time({"num_threads": 1}, {"seconds": 90})
    assert text.endswith(".") and "kept" not in text


def test_card_says_how_many_threads_a_run_took(bench):
    one = bench._training_time({"num_threads": 1}, {"seconds": 90})
    two = bench._training_time({"num_threads": 2}, {"seconds": 90})
    assert "1 thread; another job ran on the other core" in one
    assert "(2 threads)" in two and "other core" not in two


SETTINGS = {"lr_classification": 1e-4, "lr_regression": 0.003, "weight_decay": 5e-4, "dropout": 0.5,
            "regression_dropout": 0.0, "batch_size": 32, "epochs": 6, "patience": 3}


def test_card_settings_of_a_classification_retrain_name_only_its_rate_schedule_and_augmentation(bench):
    cfg = dict(SETTINGS, init_checkpoint="prev.pt", phases=["classification"], schedule="constant",
               augment=False)
    text = bench._training_settings(cfg)
    assert "constant step rate 0.0001 (classification)" in text
    assert "0.003" not in text and "regression branch: 0.0" not in text  # the kept branch's settings
    assert "augmentation off" in text and "kept regression branch" in text


def test_card_settings_of_a_fresh_run_name_both_rates(bench):
    text = bench._training_settings(dict(SETTINGS))  # configs before schedule/augment were recorded
    assert "one-cycle, peak step rate 0.0001 (classification) / 0.003 (regression)" in text
    assert "augmentation on" in text and "kept" not in text


def test_train_options_reach_the_training_config(bench):
    import argparse

    args = argparse.Namespace(ruleset="jewelry", arch="two_branch", size=128, epochs=6, patience=3,
                              threads=1, seed=0, lr_classification=1e-4, lr_regression=0.003,
                              batch_size=32, val_fraction=0.1, regression_dropout=0.0,
                              regression_pool=None, classification_pool=None, pretrain_path=None,
                              init_from="prev.pt", phases=["classification"], schedule="constant",
                              augment=False)
    cfg = bench.train_config(args)
    assert cfg.schedule == "constant" and cfg.augment is False
    assert cfg.phases == ("classification",) and cfg.init_checkpoint == "prev.pt"
    assert cfg.select_classification_by == "loss" and cfg.regression_image_size is None
    args.select_classification_by, args.regression_size = "top1", 96
    cfg = bench.train_config(args)
    assert cfg.select_classification_by == "top1" and cfg.regression_image_size == 96


def test_kept_pretraining_leaves_out_the_notes_a_card_writes_anew(bench):
    line = ("read by the regression branch reduced to 96 x 96 (area averaging), backbone output "
            "pooled to 3 x 3 (regression branch) and 2 x 2 (classification branch), backbone "
            "pre-trained on TU-Berlin sketch classification (8.4 min)")
    assert bench._pretraining_words(line) == "backbone pre-trained on TU-Berlin sketch classification (8.4 min)"
    assert bench._pretraining_words("pre-training: none") == "pre-training: none"


def test_data_commands_follow_the_input_side(bench):
    assert "--image-size 128" in bench.data_commands("containers", 128)[0]
    assert "--image-size" not in bench.data_commands("containers", 96)[0].split("(")[0]
    assert "--image-size 128" in bench.data_commands("trees", 128)[0]
    # a side without commands of its own falls back to the rule set's usual ones
    assert bench.data_commands("jewelry", 96) == bench.data_commands("jewelry", 160)


def test_ensemble_card_names_the_member_and_its_ship_command(bench, tmp_path):
    from shapefam.nn.checkpoint import save_checkpoint

    member = save_checkpoint(tmp_path / "member.pt", {"kind": "sketch2pm-int8",
                                                      "spec": {"image_size": 96}})
    card = ("# card\n\n* **Network**: n\n* **Data**: d\n* **Command**: `python benchmarks/sketch2pm.py "
            "--work WORK ship --ruleset containers --size 128`.\n")
    out = bench._with_ensemble_note(card, {"spec": {"image_size": 128}, "ruleset": "containers"},
                                    member)
    lines = out.split("\n")
    ensemble = next(i for i, line in enumerate(lines) if line.startswith("* **Ensemble**"))
    assert lines[ensemble + 1].startswith("* **Data**")
    assert "(96 px; its card: `MEMBER_CARD.md`)" in lines[ensemble]
    assert "--size 128 --ensemble-with-shipped`" in out
    shipped_pair = save_checkpoint(tmp_path / "pair.pt", {"kind": "sketch2pm-ensemble",
                                                          "members": [{"spec": {"image_size": 128}},
                                                                      {"spec": {"image_size": 96}}]})
    out = bench._with_ensemble_note(card, {"spec": {"image_size": 160}, "ruleset": "containers"},
                                    shipped_pair)
    assert "shipped ensemble (128 + 96 px" in out and "mean of the 3 networks'" in out


BEFORE = {"retrained_phases": ["classification"], "seconds": 1200, "seconds_total": 5100,
          "kept_phases_seconds": 3900, "kept_phases_train_rows": 8640, "train_rows": 11520,
          "kept_phases_ruleset_version": "2", "ruleset_version": "2"}


def test_a_retrain_from_the_shipped_network_counts_its_previous_retrain(bench):
    # fine-tuning the shipped classifier again: its 1200 s are part of the new network's time
    rec = bench.kept_phases_record(BEFORE, ["classification"], continues_shipped=True)
    assert rec["kept_phases_seconds"] == 5100
    assert rec["kept_phases_train_rows"] == 8640  # the kept regression branch's data


def test_a_retrain_from_the_previous_base_replaces_the_previous_retrain(bench):
    rec = bench.kept_phases_record(BEFORE, ["classification"], continues_shipped=False)
    assert rec["kept_phases_seconds"] == 3900 and rec["kept_phases_train_rows"] == 8640


def test_retraining_another_phase_keeps_everything_the_shipped_network_took(bench):
    rec = bench.kept_phases_record(BEFORE, ["regression"], continues_shipped=False)
    assert rec == {"kept_phases_seconds": 5100, "kept_phases_ruleset_version": "2",
                   "kept_phases_train_rows": 11520}


def test_starts_from_recognizes_the_shipped_network_and_its_members_only(bench, toy_data, tmp_path):
    from shapefam.sketch2pm.config import TrainConfig
    from shapefam.sketch2pm.suggest import compress_checkpoint, ensemble_checkpoint
    from shapefam.sketch2pm.train import train

    tiny = dict(ruleset="toy", hidden=(16,), batch_size=16, num_threads=1, epochs=1)
    a = train(TrainConfig.fast(image_size=32, **tiny), toy_data, tmp_path / "a").best_checkpoint
    b = train(TrainConfig.fast(image_size=32, seed=1, **tiny), toy_data, tmp_path / "b").best_checkpoint
    shipped = compress_checkpoint(a, tmp_path / "shipped.pt")  # int8, as a shipped model is
    assert bench.starts_from(a, shipped) and not bench.starts_from(b, shipped)
    pair = ensemble_checkpoint([b, a], tmp_path / "pair.pt")
    assert bench.starts_from(a, pair) and bench.starts_from(b, pair)
    assert not bench.starts_from(train(TrainConfig.fast(image_size=32, seed=2, **tiny), toy_data,
                                       tmp_path / "c").best_checkpoint, pair)


def test_speed_table_shows_the_median_and_the_slowest_sketchs_meshes(bench):
    row = {"ruleset": "trees", "model": "compact two-branch (shipped)", "threads": 1,
           "sketch_to_top3_ms": 13.46, "preprocess_ms": 2.9, "build_top3_ms": 153.2,
           "build_top3_slowest_ms": 251.4, "build_sketches": 3}
    text = bench.markdown({"speed": {"rows": [row, {**row, "model": "alexnet", "threads": 2,
                                                    "sketch_to_top3_ms": 80.0}]}})
    line = next(q for q in text.splitlines() if q.startswith("| trees | compact"))
    assert line.endswith("| 13.5 | 2.9 | 153 (251) |")
    # rows measured before the slowest sketch was recorded keep their single figure
    old = {k: v for k, v in row.items() if k not in ("build_top3_slowest_ms", "build_sketches")}
    assert "| 153 |" in bench.markdown({"speed": {"rows": [old]}})


def test_human_for_some_rule_sets_keeps_the_others_rows(bench, monkeypatch, tmp_path):
    import argparse
    import types

    saved = {}
    monkeypatch.setattr(bench, "_load_results", lambda: {"human": {"rulesets": {
        "containers": {"ours": 1.0, "retrieval": 0.5}, "trees": {"ours": 2.0}}, "gallery": "old"}})
    monkeypatch.setattr(bench, "_save_results", lambda r: saved.update(r))
    fake = types.SimpleNamespace(human_gallery=lambda out, **kw: {
        "rulesets": {r: {"ours": 3.0} for r in kw["rulesets"]}, "gallery": "new"})
    monkeypatch.setitem(__import__("sys").modules, "shapefam.sketch2pm.human_gallery", fake)
    bench.cmd_human(argparse.Namespace(out=str(tmp_path), per_category=1, seed=0, work=str(tmp_path),
                                       rulesets=["trees"]))
    assert saved["human"]["rulesets"] == {"containers": {"ours": 1.0, "retrieval": 0.5}, "trees": {"ours": 3.0}}
    assert saved["human"]["gallery"] == "new"


def test_eval_reads_a_test_set_in_chunks_as_in_one_pass(bench, tmp_path):
    import numpy as np
    import torch
    from test_suggest import random_checkpoint

    from shapefam.sketch2pm.suggest import load_network
    from shapefam.sketch2pm.train import images_to_input

    model = load_network(random_checkpoint("jewelry", tmp_path / "j.pt"))
    images = np.random.default_rng(0).integers(0, 256, (7, 32, 32)).astype(np.uint8)
    chunked = bench.outputs_in_chunks(model, images, chunk=3)
    with torch.inference_mode():
        whole = model(images_to_input(images, model.spec.image_size))
    assert chunked.continuous.shape == whole.continuous.shape
    assert torch.allclose(chunked.continuous, whole.continuous, atol=1e-5)
    assert all(torch.allclose(a, b, atol=1e-4) for a, b in zip(chunked.discrete, whole.discrete))


def test_results_table_says_when_its_test_drawings_are_not_plain(bench):
    plan = {"crown_outline_p": 0.3, "frond_outline_p": 0.5, "variants": 1}
    words = bench.drawing_options(plan)
    assert words == ["30 % of the drawings with their leaves closed into one crown outline",
                     "50 % of the palm drawings with each frond closed into its own outline"]
    assert bench.drawing_options({"variants": 1, "crown_outline_p": 0.0}) == []

    def header(data):
        text = bench.markdown({"accuracy": {"trees": {"_data": data}}})
        return next(q for q in text.splitlines() if q.startswith("Training set in WORK"))

    counts = {"train": 8, "train_shapes": 8, "test_a": 2, "test_b": 1}
    assert "the sets drawn with 30 % of the drawings" in header({**counts, "drawing": words})
    assert "drawn with" not in header(counts)  # plain drawings, or a result from before


def test_card_names_weight_averaging_and_the_option_reaches_the_config(bench):
    import argparse

    text = bench._training_settings(dict(SETTINGS, average_every=100, average_start=1))
    assert "weights averaged every 100 steps from epoch 2" in text
    assert "averaged" not in bench._training_settings(dict(SETTINGS))
    args = argparse.Namespace(ruleset="trees", arch="two_branch", size=160, epochs=4, patience=3,
                              threads=2, seed=0, lr_classification=2e-4, lr_regression=0.003,
                              batch_size=32, val_fraction=0.1, regression_dropout=0.0,
                              regression_pool=None, classification_pool=None, pretrain_path=None,
                              init_from="prev.pt", phases=["classification"], schedule="constant",
                              average_every=100, average_start=1)
    cfg = bench.train_config(args)
    assert (cfg.average_every, cfg.average_start) == (100, 1)


def test_eval_reads_as_a_user_gets_it_with_the_stored_second_look(bench, tmp_path):
    import numpy as np
    import torch
    from test_suggest import random_checkpoint

    from shapefam.sketch2pm.predict import SketchPredictor
    from shapefam.sketch2pm.suggest import load_network, set_second_look
    from shapefam.sketch2pm.train import images_to_input
    from shapefam.sketch2pm.views import SecondLook

    path = random_checkpoint("jewelry", tmp_path / "j.pt")
    set_second_look(path, SecondLook(angles=(5.0,), below=1.0))
    model = load_network(path)
    images = np.random.default_rng(0).integers(0, 256, (7, 32, 32)).astype(np.uint8)
    cont, probs = bench.readings_in_chunks(model, images, chunk=3)
    x = images_to_input(images, model.spec.image_size)
    want_cont, want = SketchPredictor(model, preprocess=False).read(x)
    _, plain = SketchPredictor(model, preprocess=False, second_look=None).read(x)
    assert np.allclose(cont, want_cont.numpy(), atol=1e-5)
    assert all(np.allclose(a, b.numpy(), atol=1e-5) for a, b in zip(probs, want))
    assert not all(np.allclose(a, b.numpy(), atol=1e-5) for a, b in zip(probs, plain))


def test_card_of_a_model_with_a_second_look_says_how_it_reads(bench):
    card = "# Model card\n\n* **Training**: x.\n\n## Metrics\n\n| set |\n"
    out = bench.with_second_look_note(card, {"angles": [4.0, -4.0], "zooms": [], "below": 0.95})
    head, _, rest = out.partition("## Metrics")
    assert "* **Inference**: where the best reading's probability is under 0.95" in head
    assert "turned by +4, -4 degrees" in head and "--second-look 4 -4 --second-look-below 0.95" in head
    assert rest == "\n\n| set |\n"


def test_card_says_which_backend_runs_the_network(bench, tmp_path):
    import json

    card = "# m\n\n* **Network**: two-branch.\n* **Data**: drawings.\n"
    ck = tmp_path / "model.pt"
    text = bench.with_backend_note(card, ck, "trees")
    assert "* **Backend**: torch (no int8 graphs" in text
    (tmp_path / "int8").mkdir()
    (tmp_path / "int8" / "manifest.json").write_text(json.dumps({"calibration_sketches": 64}))
    (tmp_path / "int8" / "classification.onnx").write_bytes(b"x" * 2_300_000)
    again = bench.with_backend_note(text, ck, "trees")
    lines = again.splitlines()
    assert sum(ln.startswith("* **Backend**") for ln in lines) == 1  # replaced, not added
    at = next(i for i, ln in enumerate(lines) if ln.startswith("* **Backend**"))
    assert lines[at - 1].startswith("* **Network**") and "`classification.onnx` 2.3 MB" in lines[at]
    assert "64 training sketches" in lines[at] and "--calibration WORK/trees/train" in lines[at]


def test_ship_exports_graphs_for_the_shipped_weights_and_drops_them_when_it_cannot(
        bench, toy_data, tmp_path, caplog):
    import logging

    pytest.importorskip("onnxscript", reason="exporting needs onnx and onnxscript")
    from shapefam.sketch2pm import int8
    from shapefam.sketch2pm.config import TrainConfig
    from shapefam.sketch2pm.predict import SketchPredictor
    from shapefam.sketch2pm.suggest import compress_checkpoint, load_network
    from shapefam.sketch2pm.train import train

    tiny = dict(ruleset="toy", hidden=(16,), batch_size=16, num_threads=1, epochs=1)
    best = train(TrainConfig.fast(image_size=32, **tiny), toy_data, tmp_path / "run").best_checkpoint
    shipped = compress_checkpoint(best, tmp_path / "models" / "model.pt")
    bench.export_graphs(shipped, toy_data)
    assert SketchPredictor(load_network(shipped)).backend == "int8"
    # no training sketches to calibrate on: the graphs (of whatever weights) are removed
    with caplog.at_level(logging.WARNING):
        bench.export_graphs(shipped, tmp_path / "missing")
    assert not int8.graphs_dir(shipped).exists() and "runs in torch" in caplog.text


def test_speed_table_shows_photo_sized_sketches_beside_reading_them_at_full_size(bench):
    row = {"ruleset": "containers", "model": "compact two-branch (shipped)", "threads": 1,
           "sketch_to_top3_ms": 6.9, "preprocess_ms": 2.6}
    photo = {"ruleset": "containers", "threads": 1, "input_px": 3000, "image_size": 128,
             "prepare_ms": 12.0, "prepare_full_size_ms": 240.0, "sketch_to_top3_ms": 17.25}
    text = bench.markdown({"speed": {"rows": [row], "photo": [photo]}})
    assert "| containers | 1 | 128 | 12.0 | 240.0 | 20.0x | 17.2 |" in text
    assert "Photo-sized" not in bench.markdown({"speed": {"rows": [row]}})  # older results


EV = {"test_a": {"with_regressor": {"n": 6400, "regression_error": 0.11},
                 "model_alone": {"n": 6400, "regression_error": 0.132}},
      "test_b": {"with_regressor": {"n": 150, "regression_error": 0.14},
                 "model_alone": {"n": 150, "regression_error": 0.153}}}


def test_main_card_says_where_the_continuous_parameters_come_from(bench):
    card = "# Model card\n\n* **Network**: x.\n* **Data**: y.\n\n## Metrics\n"
    once = bench.with_regressor_note(card, 192, EV)
    lines = once.splitlines()
    note = [ln for ln in lines if ln.startswith(bench.REGRESSOR_NOTE)]
    assert len(note) == 1 and lines.index(note[0]) == lines.index("* **Data**: y.") - 1
    assert "192 x 192" in note[0] and "11.0% against 13.2%" in note[0] and "(b) 14.0% against 15.3%" in note[0]
    again = bench.with_regressor_note(once, 192, {"test_a": {**EV["test_a"], "with_regressor":
                                                             {"n": 6400, "regression_error": 0.1}}})
    assert again.count(bench.REGRESSOR_NOTE) == 1 and "10.0% against 13.2%" in again


def test_regressor_card_compares_both_readings_of_the_same_sketches(bench):
    class Train:
        manifest = {"num_shapes": 32000}

        def __len__(self):
            return 25600

    ck = {"spec": {"image_size": 192, "backbone": "compact", "hidden": None},
          "config": {"num_threads": 2, "schedule": "onecycle", "lr_classification": 0.01,
                     "lr_regression": 0.0005, "weight_decay": 0.0005, "dropout": 0.5,
                     "regression_dropout": 0.0, "batch_size": 32, "augment": False, "epochs": 8,
                     "patience": 3, "regression_start": "checkpoint"}}
    card = bench.regressor_card("containers", ck, {"seconds": 3000, "train_rows": 23040,
                                                   "val_rows": 2560,
                                                   "final": {"val_regression_error": 0.1}},
                                EV, Train(), 1_200_000, "DATA CMD", "TRAIN CMD")
    assert "| (a) held-out shapes | 6400 | 11.0% | 13.2% |" in card
    assert "| validation (training split) | 2560 | 10.0% | - |" in card
    assert "DATA CMD" in card and "TRAIN CMD" in card and "50.0 min" in card
    assert "25600 sketches of 32000 shapes" in card
    assert "fine-tuned from the regression branch" in card and "run by onnxruntime" in card
    other = bench.regressor_card("containers", {**ck, "config": {**ck["config"],
                                                                 "regression_start": "random"}},
                                 {"seconds": 60}, EV, Train(), 1, "D", "T", int8_graphs=False)
    assert "trained from random weights" in other and "run by torch (no int8 graph)" in other


def test_chunked_readings_take_the_continuous_parameters_from_a_regressor(bench, tmp_path):
    import numpy as np

    from test_suggest import random_checkpoint

    from shapefam.sketch2pm.predict import SketchPredictor
    from shapefam.sketch2pm.suggest import load_network, regression_checkpoint
    from shapefam.sketch2pm.train import images_to_input

    model = load_network(random_checkpoint("jewelry", tmp_path / "j.pt"))
    reg = load_network(regression_checkpoint(random_checkpoint("jewelry", tmp_path / "w.pt",
                                                               image_size=48), tmp_path / "r.pt"))
    rng = np.random.default_rng(0)
    images = rng.integers(0, 256, (7, 32, 32)).astype(np.uint8)
    fine = rng.integers(0, 256, (7, 48, 48)).astype(np.uint8)
    cont, probs = bench.readings_in_chunks(model, images, chunk=3, regressor=reg, fine=fine)
    want, want_probs = SketchPredictor(model, preprocess=False, regressor=reg).read(
        images_to_input(images, 32), images_to_input(fine, 48))
    assert np.allclose(cont, want.numpy(), atol=1e-5)
    assert all(np.allclose(a, b.numpy(), atol=1e-5) for a, b in zip(probs, want_probs))
