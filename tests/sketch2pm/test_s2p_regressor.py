"""A finer regression network beside a model: the classifiers read their drawing, the regression
network its own, finer one (SketchPredictor's ``regressor``, ``regression/model.pt``)."""
import numpy as np
import pytest
import torch

from shapefam.errors import InputError
from shapefam.nn.checkpoint import load_checkpoint, save_checkpoint
from shapefam.procedural import get_ruleset
from shapefam.sketch.shards import SketchDataset
from shapefam.sketch2pm.config import TrainConfig
from shapefam.sketch2pm.evaluate import evaluate_model, paired_rows
from shapefam.sketch2pm.predict import REGRESSOR_DIR, SketchPredictor, regressor_beside
from shapefam.sketch2pm.suggest import Suggester, load_network, regression_checkpoint
from shapefam.sketch2pm.train import images_to_input, train
from shapefam.web.untrained import write_untrained_checkpoint
from toy_family import write_toy_dataset

TINY = dict(ruleset="toy", hidden=(16,), batch_size=16, num_threads=1, epochs=1)


@pytest.fixture(scope="module")
def toy_pair(tmp_path_factory):
    """The same toy sketches drawn at 32 and at 48 px, the 48 px rows in another order."""
    root = tmp_path_factory.mktemp("pair")
    coarse = write_toy_dataset(root / "coarse", size=32)
    fine = write_toy_dataset(root / "fine", size=48, shard_size=5)
    return coarse, fine


@pytest.fixture(scope="module")
def toy_nets(toy_pair, tmp_path_factory):
    coarse, fine = toy_pair
    root = tmp_path_factory.mktemp("nets")
    model = train(TrainConfig.fast(image_size=32, **TINY), coarse, root / "model").best_checkpoint
    wide = train(TrainConfig.fast(image_size=48, seed=1, **TINY), fine, root / "wide").best_checkpoint
    return model, wide, regression_checkpoint(wide, root / "regression.pt")


def test_regression_checkpoint_keeps_the_regression_branch_alone(toy_nets):
    _, wide, reg = toy_nets
    net, full = load_network(reg), load_network(wide)
    assert net.spec.discrete_sizes == () and net.spec.num_continuous == 3
    assert net.classification_trunk is None and net.meta["ruleset"] == "toy"
    x = torch.rand(4, 1, 48, 48)
    with torch.no_grad():
        out = net(x)
        want = full(x, branches=("regression",)).continuous
    assert out.discrete == []
    assert torch.allclose(out.continuous, want, atol=2e-2)  # int8-stored weights


def test_regression_checkpoint_refuses_a_shared_trunk(toy_pair, tmp_path):
    shared = train(TrainConfig.fast(image_size=32, architecture="shared", **TINY), toy_pair[0],
                   tmp_path / "shared").best_checkpoint
    with pytest.raises(InputError, match="two-branch") as err:
        regression_checkpoint(shared, tmp_path / "r.pt")
    assert err.value.field == "architecture"


def test_continuous_from_the_regressor_classes_from_the_model(toy_nets, toy_pair):
    model_path, _, reg = toy_nets
    model, regressor = load_network(model_path), load_network(reg)
    pred = SketchPredictor(model, preprocess=False, backend="torch", regressor=regressor)
    assert pred.regression_side == 48
    x, f = torch.rand(3, 1, 32, 32), torch.rand(3, 1, 48, 48)
    cont, probs = pred.read(x, f)
    with torch.no_grad():
        assert torch.allclose(cont, regressor(f).continuous, atol=1e-4)
        own = SketchPredictor(model, preprocess=False, backend="torch").read(x)
    for a, b in zip(probs, own[1]):
        assert torch.allclose(a, b, atol=1e-5)
    with pytest.raises(InputError, match="48 px") as err:
        pred.read(x)
    assert err.value.field == "fine"
    with pytest.raises(InputError, match="fine="):
        pred.read(x, torch.rand(3, 1, 32, 32))


def test_raw_sketches_are_prepared_twice(toy_nets):
    model_path, _, reg = toy_nets
    pred = SketchPredictor(load_network(model_path), backend="torch", regressor=load_network(reg))
    sketch = np.full((300, 200), 255, np.uint8)
    sketch[60:240, 40:44] = sketch[60:64, 40:160] = 0
    p = pred.predict(sketch)
    assert p.image.shape == (32, 32) and p.regression_image.shape == (48, 48)
    assert p.continuous.shape == (3,)
    with torch.no_grad():
        want = pred.regressor(images_to_input(p.regression_image[None], 48)).continuous[0]
    assert np.allclose(p.continuous, want.numpy(), atol=1e-5)
    plain = SketchPredictor(load_network(model_path), backend="torch").predict(sketch)
    assert plain.regression_image is None


def test_a_regressor_for_other_parameters_is_refused(toy_nets, tmp_path):
    model_path, _, reg = toy_nets
    other = load_checkpoint(reg)
    other["ruleset"] = "containers"
    save_checkpoint(tmp_path / "other.pt", other)
    with pytest.raises(InputError, match="another ruleset") as err:
        SketchPredictor(load_network(model_path), regressor=load_network(tmp_path / "other.pt"))
    assert err.value.field == "regressor"
    classifier_only = load_network(model_path)  # any network without continuous outputs
    classifier_only.spec = type(classifier_only.spec)(**{**classifier_only.spec.to_dict(),
                                                         "num_continuous": 0})
    with pytest.raises(InputError, match="predicts 0 continuous"):
        SketchPredictor(load_network(model_path), regressor=classifier_only)


def test_evaluation_pairs_the_fine_rows_by_shape(toy_nets, toy_pair):
    model_path, _, reg = toy_nets
    coarse, fine = (SketchDataset(p) for p in toy_pair)
    rows = paired_rows(coarse, fine)
    assert (fine.shape_id[rows] == coarse.shape_id).all() and (fine.variant[rows] == coarse.variant).all()
    pred = SketchPredictor(load_network(model_path), preprocess=False, backend="torch",
                           regressor=load_network(reg))
    rs = _toy_ruleset()
    got = evaluate_model(pred, coarse, rs, batch_size=7, fine_dataset=fine)
    b = coarse.batch(np.arange(len(coarse)))
    with torch.no_grad():
        want = pred.regressor(images_to_input(fine.batch(rows)["images"], 48)).continuous.numpy()
    diff = np.abs(want - b["continuous"])[b["mask"]]
    assert got["regression_error"] == pytest.approx(float(diff.mean()), abs=1e-5)
    with pytest.raises(InputError, match="fine_dataset"):
        evaluate_model(pred, coarse, rs)
    train_part, _ = fine.split(0.5, seed=0)
    with pytest.raises(InputError, match="not in") as err:
        paired_rows(coarse, train_part)
    assert "shape" in str(err.value)


def _toy_ruleset():
    """What evaluate_model reads of a rule set, for the toy family (kind x crossbar)."""
    class Space:
        discrete = [object(), object()]

        @staticmethod
        def combinations():
            return [{"kind": k, "bar": b} for k in range(3) for b in range(2)]

        @staticmethod
        def discrete_indices(c):
            return [c["kind"], c["bar"]]

        @staticmethod
        def visible():
            return np.ones(3, bool)

    return type("Toy", (), {"space": Space()})()


def test_suggester_uses_the_regressor_beside_the_model(tmp_path):
    model = write_untrained_checkpoint("containers", tmp_path / "model.pt", image_size=48,
                                       hidden=(16,))
    assert regressor_beside(model) is None
    wide = write_untrained_checkpoint("containers", tmp_path / "wide.pt", image_size=64,
                                      hidden=(16,), seed=1)
    (tmp_path / REGRESSOR_DIR).mkdir()
    regression_checkpoint(wide, tmp_path / REGRESSOR_DIR / "model.pt")
    assert regressor_beside(model) == tmp_path / REGRESSOR_DIR / "model.pt"
    sug = Suggester.load("containers", model, backend="torch")
    assert sug.predictor.regression_side == 64
    sketch = np.full((200, 200), 255, np.uint8)
    sketch[40:160, 60:64] = sketch[40:160, 140:144] = sketch[156:160, 60:144] = 0
    s = sug.suggest(sketch, k=2)
    assert len(s) == 2 and s[0].continuous_normalized.shape == (get_ruleset("containers").space.num_continuous,)
    with torch.no_grad():
        fine = sug.predictor.prepare_regression(sketch)
        want = sug.predictor.regressor(images_to_input(fine[None], 64)).continuous[0].numpy()
    assert np.allclose(s[0].continuous_normalized, np.clip(want, 0, 1), atol=1e-5)
    own = Suggester.load("containers", model, backend="torch", regressor=None)
    assert own.predictor.regressor is None
    with pytest.raises(InputError, match="fine="):
        sug.suggest_prepared(sug.predictor.prepare(sketch)[None])
    both = sug.suggest_prepared(sug.predictor.prepare(sketch)[None], k=2, fine=fine[None])
    assert np.allclose(both[0][0].continuous_normalized, s[0].continuous_normalized, atol=1e-6)


def test_a_regression_network_of_its_own_trains_from_random_weights(toy_pair, tmp_path):
    with pytest.raises(InputError, match="regression_start") as err:
        TrainConfig.fast(image_size=48, regression_start="random", **TINY)  # every phase
    assert err.value.field == "phases"
    with pytest.raises(InputError) as err:
        TrainConfig.fast(image_size=48, phases=("regression",), **TINY)  # thesis order: no classifier
    assert err.value.field == "init_checkpoint"
    cfg = TrainConfig.fast(image_size=48, phases=("regression",), regression_start="random", **TINY)
    run = train(cfg, toy_pair[1], tmp_path / "run")
    net = load_network(regression_checkpoint(run.best_checkpoint, tmp_path / "r.pt"))
    assert net.spec.image_size == 48 and net.spec.discrete_sizes == ()
    metrics = __import__("json").loads((tmp_path / "run" / "metrics.json").read_text())
    assert {e["phase"] for e in metrics["epochs"]} == {"regression"}


def test_cli_suggest_reads_the_regressor_beside_the_model_unless_told(tmp_path, capsys):
    import json

    from PIL import Image

    from shapefam.cli.main import main

    model = write_untrained_checkpoint("containers", tmp_path / "m" / "model.pt", image_size=48,
                                       hidden=(16,))
    (tmp_path / "m" / REGRESSOR_DIR).mkdir()
    regression_checkpoint(write_untrained_checkpoint("containers", tmp_path / "w.pt", image_size=64,
                                                     hidden=(16,), seed=3),
                          tmp_path / "m" / REGRESSOR_DIR / "model.pt")
    sketch = np.full((200, 200), 255, np.uint8)
    sketch[40:160, 60:64] = sketch[40:160, 140:144] = sketch[156:160, 60:144] = 0
    Image.fromarray(sketch).save(tmp_path / "s.png")
    outs = {}
    for name, extra in (("beside", []), ("none", ["--regressor", "none"])):
        assert main(["suggest", str(tmp_path / "s.png"), "--ruleset", "containers", "-k", "1",
                     "--out", str(tmp_path / name), "--model", str(model), "--formats", "stl",
                     *extra]) == 0
        outs[name] = json.loads((tmp_path / name / "summary.json").read_text())["suggestions"][0]
    want = Suggester.load("containers", model, backend="torch").suggest(sketch, k=1)[0]
    got = outs["beside"]["params"]
    assert all(got[k] == pytest.approx(v, rel=1e-5) for k, v in want.params.items()
               if isinstance(v, float))
    assert outs["beside"]["params"] != outs["none"]["params"]
    assert main(["suggest", str(tmp_path / "s.png"), "--ruleset", "containers", "--out",
                 str(tmp_path / "x"), "--model", str(model), "--regressor",
                 str(tmp_path / "missing.pt")]) == 2
    assert "missing.pt" in capsys.readouterr().err


def test_a_regressor_of_the_classifiers_side_reads_their_drawing(toy_nets, toy_pair, tmp_path):
    model_path, _, _ = toy_nets
    same = train(TrainConfig.fast(image_size=32, seed=2, phases=("regression",),
                                  regression_start="random", **TINY), toy_pair[0], tmp_path / "same")
    reg = load_network(regression_checkpoint(same.best_checkpoint, tmp_path / "r.pt"))
    pred = SketchPredictor(load_network(model_path), backend="torch", regressor=reg)
    sketch = np.full((120, 120), 255, np.uint8)
    sketch[20:100, 30:34] = 0
    p = pred.predict(sketch)
    assert p.regression_image is p.image  # prepared once
    with torch.no_grad():
        want = reg(images_to_input(p.image[None], 32)).continuous[0].numpy()
    assert np.allclose(p.continuous, want, atol=1e-5)
