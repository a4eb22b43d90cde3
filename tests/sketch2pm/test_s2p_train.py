import json

import numpy as np
import pytest
import torch

from shapefam.errors import InputError
from shapefam.sketch.shards import SketchDataset
from shapefam.sketch2pm.config import TrainConfig
from shapefam.sketch2pm.predict import SketchPredictor
from shapefam.sketch2pm.train import images_to_input, load, train

TINY = dict(ruleset="toy", image_size=32, hidden=(16,), batch_size=16, num_threads=1)


def test_train_writes_run_and_checkpoint_round_trips(toy_data, tmp_path):
    run = train(TrainConfig.fast(epochs=2, **TINY), toy_data, tmp_path / "run")
    files = {p.name for p in (tmp_path / "run").rglob("*")}
    assert {"config.json", "metrics.json", "last.pt", "best.pt"} <= files
    assert not [f for f in files if f.endswith(".tmp")]
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    phases = [e["phase"] for e in metrics["epochs"]]
    assert phases == ["classification"] * 2 + ["regression"] * 2
    first = metrics["epochs"][0]
    assert {"train_loss", "val_loss_classification", "val_top1", "val_top3",
            "images_per_s"} <= set(first)
    assert 0 <= first["val_top1"] <= first["val_top3"] <= 1
    assert "val_regression_error" in metrics["epochs"][-1]
    assert {"val_top1", "val_top3", "val_regression_error"} <= set(metrics["final"])
    cfg = TrainConfig.from_dict(json.loads((tmp_path / "run" / "config.json").read_text()))
    assert cfg == run.config
    # load rebuilds the same network: same outputs
    model = load(run.best_checkpoint)
    x = images_to_input(SketchDataset(toy_data).batch(np.arange(6))["images"], 32)
    with torch.no_grad():
        a, b = run.model.eval()(x), model(x)
    assert torch.allclose(a.continuous, b.continuous)
    assert all(torch.allclose(p, q) for p, q in zip(a.discrete, b.discrete))
    assert model.meta["ruleset"] == "toy" and model.meta["space"] == {"name": "toy"}


def test_resume_continues_the_epoch_count(toy_data, tmp_path):
    out = tmp_path / "run"
    train(TrainConfig.thesis(epochs=1, **TINY), toy_data, out)
    with pytest.raises(InputError, match="resume"):
        train(TrainConfig.thesis(epochs=1, **TINY), toy_data, out)
    run = train(TrainConfig.thesis(epochs=2, **TINY), toy_data, out, resume=True)
    # the first run finished both phases with 1 epoch each; resuming with 2 epochs per phase
    # adds nothing to finished phases, so the count is kept, not restarted
    assert [(e["phase"], e["epoch"]) for e in run.epochs] == [("classification", 1), ("regression", 1)]


def test_resume_mid_phase(toy_data, tmp_path):
    out = tmp_path / "run"
    cfg = TrainConfig.fast(epochs=2, architecture="shared", **TINY)
    train(cfg.with_changes(epochs=1), toy_data, out)
    # pretend the run was killed after its first epoch: put the phase back in progress
    from shapefam.nn.checkpoint import load_checkpoint, save_checkpoint
    ck = load_checkpoint(out / "checkpoints" / "last.pt")
    ck["state"].update(phase_index=0, epoch=1, bad=0, best=ck["state"]["epochs"][0]["val_loss"])
    save_checkpoint(out / "checkpoints" / "last.pt", ck)
    run = train(cfg, toy_data, out, resume=True)
    assert [(e["phase"], e["epoch"]) for e in run.epochs] == [("joint", 1), ("joint", 2)]


def test_training_lowers_the_loss_and_learns_the_toy_kinds(toy_data, tmp_path):
    cfg = TrainConfig.fast(epochs=20, patience=20, val_fraction=0.0, augment=False, dropout=0.0,
                           architecture="shared", lr_classification=1e-2, lr_regression=1e-2, **TINY)
    run = train(cfg, toy_data, tmp_path / "run")
    losses = [e["train_loss"] for e in run.epochs]
    assert min(losses[-3:]) < 0.5 * losses[0]
    from shapefam.sketch2pm.train import evaluate
    m = evaluate(run.model, SketchDataset(toy_data), 32)
    assert m["top1_per_param"][0] > 0.6  # chance is 1/3


def test_ruleset_mismatch_and_empty_backbone_errors(toy_data, tmp_path):
    with pytest.raises(InputError, match="rule set"):
        train(TrainConfig.fast(**{**TINY, "ruleset": "trees"}), toy_data, tmp_path / "r")
    with pytest.raises(InputError, match="ImageNet"):
        train(TrainConfig.fast(pretrain="imagenet", epochs=1, **TINY), toy_data, tmp_path / "r2")
    with pytest.raises(InputError, match="pretrain_path"):
        TrainConfig(pretrain="tu-berlin")


def test_predictor_ranks_combinations_by_joint_probability(toy_data, tmp_path):
    run = train(TrainConfig.fast(epochs=1, **TINY), toy_data, tmp_path / "run")
    pred = SketchPredictor.load(run.best_checkpoint, top_k=3)
    from toy_family import draw_toy
    img = draw_toy(1, 1, np.array([0.5, 0.5, 0.5]), 96, width=3)
    p = pred.predict(img)
    assert p.continuous.shape == (3,) and p.image.shape == (32, 32)
    assert [len(q) for q in p.discrete_probs] == [3, 2]
    assert all(np.isclose(q.sum(), 1, atol=1e-5) for q in p.discrete_probs)
    joint = [j for _, j in p.top_k]
    assert len(p.top_k) == 3 and joint == sorted(joint, reverse=True)
    for combo, j in p.top_k:
        assert np.isclose(j, p.discrete_probs[0][combo[0]] * p.discrete_probs[1][combo[1]])
    with pytest.raises(InputError, match="no strokes"):
        pred.predict(np.full((40, 40), 255, np.uint8))


def test_regression_only_retrain_keeps_the_classifier(toy_data, tmp_path):
    first = train(TrainConfig.fast(epochs=1, **TINY), toy_data, tmp_path / "first")
    cfg = TrainConfig.fast(epochs=1, init_checkpoint=str(first.best_checkpoint),
                           phases=("regression",), regression_dropout=0.0, **TINY)
    run = train(cfg, toy_data, tmp_path / "again")
    assert [e["phase"] for e in run.epochs] == ["regression"]
    before, after = load(first.best_checkpoint), load(run.best_checkpoint)
    kept = before.classification_trunk.state_dict()
    assert all(torch.equal(v, after.classification_trunk.state_dict()[k]) for k, v in kept.items())
    changed = before.regression_trunk.state_dict()
    assert any(not torch.equal(v, after.regression_trunk.state_dict()[k])
               for k, v in changed.items() if v.is_floating_point())
    drop = [m.p for m in run.model.regression_trunk.modules() if isinstance(m, torch.nn.Dropout)]
    assert drop and set(drop) == {0.0}
    assert TrainConfig.from_dict(json.loads((tmp_path / "again" / "config.json").read_text())) == cfg


def test_regression_can_go_on_from_the_checkpoints_own_regression_branch(toy_data, tmp_path):
    first = train(TrainConfig.fast(epochs=1, **TINY), toy_data, tmp_path / "first")
    start = dict(load(first.best_checkpoint).regression_trunk.named_parameters())

    def moved(out, **changes) -> float:
        """Largest change of a regression weight from the checkpoint's, after one epoch at a
        vanishing step rate (so the weights stay where the phase started)."""
        cfg = TrainConfig.fast(epochs=1, init_checkpoint=str(first.best_checkpoint),
                               phases=("regression",), lr_regression=1e-9, schedule="constant",
                               **TINY).with_changes(**changes)
        trunk = train(cfg, toy_data, tmp_path / out).model.regression_trunk
        return max(float((p - start[k]).abs().max()) for k, p in trunk.named_parameters())

    assert moved("on", regression_start="checkpoint") < 1e-6
    assert moved("again") > 1e-3  # the default starts again from the classifier's weights
    with pytest.raises(InputError, match="regression_start"):
        TrainConfig.fast(regression_start="mine")
    with pytest.raises(InputError, match="init_checkpoint"):
        TrainConfig.fast(regression_start="checkpoint", phases=("classification", "regression"))
    # going on from its regression branch keeps that branch's layers
    with pytest.raises(InputError, match="regression_pool"):
        moved("grid", regression_start="checkpoint", regression_pool=3)


def test_regression_retrain_may_change_the_regression_grid(toy_data, tmp_path):
    first = train(TrainConfig.fast(epochs=1, **TINY), toy_data, tmp_path / "first")
    cfg = TrainConfig.fast(epochs=1, init_checkpoint=str(first.best_checkpoint),
                           phases=("regression",), regression_pool=3, **TINY)
    run = train(cfg, toy_data, tmp_path / "wide")
    after = load(run.best_checkpoint)
    assert after.meta["spec"].regression_pool == 3
    assert after.regression_trunk.backbone.out_features == 9 * 256
    kept = load(first.best_checkpoint).classification_trunk.state_dict()
    assert all(torch.equal(v, after.classification_trunk.state_dict()[k]) for k, v in kept.items())
    # a kept branch must match the checkpoint's network
    kept_regression = TrainConfig.fast(epochs=1, init_checkpoint=str(first.best_checkpoint),
                                       phases=("classification",), regression_pool=3, **TINY)
    with pytest.raises(InputError, match="regression_pool"):
        train(kept_regression, toy_data, tmp_path / "kept")
    for name in ("regression_pool", "classification_pool"):
        with pytest.raises(InputError, match=name):
            TrainConfig.fast(**{name: 0}, **TINY)


def test_init_checkpoint_may_change_the_input_side_only_when_every_phase_retrains(toy_data, tmp_path):
    first = train(TrainConfig.fast(epochs=1, **TINY), toy_data, tmp_path / "first")
    finer = {**TINY, "image_size": 40}
    run = train(TrainConfig.fast(epochs=1, init_checkpoint=str(first.best_checkpoint), **finer),
                toy_data, tmp_path / "finer")
    assert load(run.best_checkpoint).meta["spec"].image_size == 40
    # the finer network starts from every weight of the coarser one
    from shapefam.sketch2pm.networks import build_model
    from shapefam.sketch2pm.train import apply_init_checkpoint, model_spec

    cfg = TrainConfig.fast(epochs=1, init_checkpoint=str(first.best_checkpoint), **finer)
    ds = SketchDataset(toy_data)
    spec = model_spec(cfg, ds.num_continuous, ds.discrete_sizes)
    model = build_model(spec)
    apply_init_checkpoint(model, spec, cfg)
    start = load(first.best_checkpoint).state_dict()
    assert all(torch.equal(v, model.state_dict()[k]) for k, v in start.items())
    kept = TrainConfig.fast(epochs=1, init_checkpoint=str(first.best_checkpoint),
                            phases=("classification",), **finer)
    with pytest.raises(InputError, match="image_size"):
        train(kept, toy_data, tmp_path / "kept")


def test_retrain_options_are_checked(toy_data, tmp_path):
    with pytest.raises(InputError, match="init_checkpoint"):
        TrainConfig.fast(phases=("regression",), **TINY)
    with pytest.raises(InputError, match="phases"):
        TrainConfig.fast(phases=("painting",), **TINY)
    with pytest.raises(InputError, match="regression_dropout"):
        TrainConfig.fast(regression_dropout=1.5, **TINY)
    first = train(TrainConfig.fast(epochs=1, **TINY), toy_data, tmp_path / "first")
    other = TrainConfig.fast(epochs=1, init_checkpoint=str(first.best_checkpoint),
                             phases=("regression",), **{**TINY, "hidden": (8,)})
    with pytest.raises(InputError, match="differs"):
        train(other, toy_data, tmp_path / "other")
    shared = TrainConfig.fast(epochs=1, architecture="shared", phases=("regression",),
                              init_checkpoint=str(first.best_checkpoint), **TINY)
    with pytest.raises(InputError, match="no \\['regression'\\] phase"):
        train(shared, toy_data, tmp_path / "shared")


def test_a_finer_classifier_may_sit_beside_the_kept_regression_branch(toy_data, tmp_path):
    first = train(TrainConfig.fast(epochs=1, **TINY), toy_data, tmp_path / "first")
    finer = {**TINY, "image_size": 40}
    cfg = TrainConfig.fast(epochs=1, init_checkpoint=str(first.best_checkpoint),
                           phases=("classification",), regression_image_size=32, **finer)
    run = train(cfg, toy_data, tmp_path / "finer")
    after = load(run.best_checkpoint)
    spec = after.meta["spec"]
    assert (spec.image_size, spec.branch_image_size("regression")) == (40, 32)
    kept = load(first.best_checkpoint).regression_trunk.state_dict()
    assert all(torch.equal(v, after.regression_trunk.state_dict()[k]) for k, v in kept.items())
    # the kept branch must read the side it learned from
    wrong = cfg.with_changes(regression_image_size=36)
    with pytest.raises(InputError, match="regression_image_size"):
        train(wrong, toy_data, tmp_path / "wrong")
    # and a run from the mixed network that keeps its classifier must keep its input side
    back = TrainConfig.fast(epochs=1, init_checkpoint=str(run.best_checkpoint),
                            phases=("regression",), **TINY)
    with pytest.raises(InputError, match="image_size"):
        train(back, toy_data, tmp_path / "back")


def test_classifier_epoch_may_be_chosen_by_top1(toy_data, tmp_path):
    run = train(TrainConfig.fast(epochs=3, patience=3, select_classification_by="top1",
                                 phases=("classification",), **TINY), toy_data, tmp_path / "t1")
    cls = [e for e in run.epochs if e["phase"] == "classification"]
    assert {e["monitor"] for e in cls} == {"val_top1"}
    best = max(e["val_top1"] for e in cls)
    first_best = next(i for i, e in enumerate(cls) if e["val_top1"] == best)
    assert [e["improved"] for e in cls][first_best] is True
    assert not any(e["improved"] for e in cls[first_best + 1:])
    with pytest.raises(InputError, match="select_classification_by"):
        TrainConfig.fast(select_classification_by="accuracy", **TINY)
