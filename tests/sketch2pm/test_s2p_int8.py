"""The int8 backend: graphs exported from a network read like it, are used only for the weights
they were made from, and the shipped models carry graphs that match them."""
from __future__ import annotations

import json
import logging

import numpy as np
import pytest
import torch

from shapefam.errors import InputError
from shapefam.sketch.shards import SketchDataset
from shapefam.sketch2pm import int8
from shapefam.sketch2pm.config import TrainConfig
from shapefam.sketch2pm.networks import discrete_probabilities
from shapefam.sketch2pm.predict import SketchPredictor
from shapefam.sketch2pm.suggest import ensemble_checkpoint, load_network, shipped_models
from shapefam.sketch2pm.train import images_to_input, train

pytest.importorskip("onnxruntime", reason="the int8 backend needs onnxruntime")
try:
    import onnx  # noqa: F401
    import onnxscript  # noqa: F401
    CAN_EXPORT = True
except ImportError:
    CAN_EXPORT = False
EXPORT = pytest.mark.skipif(not CAN_EXPORT, reason="exporting needs onnx and onnxscript "
                                                   "(pip install 'shapefam[int8]')")
TINY = dict(ruleset="toy", hidden=(16,), batch_size=16, num_threads=1, epochs=2)


def _inputs(data, size):
    ds = SketchDataset(data)
    return images_to_input(ds.batch(np.arange(len(ds)))["images"], size)


@pytest.fixture(scope="module")
def exported(toy_data, tmp_path_factory):
    """A trained toy network's checkpoint with its int8 graphs beside it."""
    root = tmp_path_factory.mktemp("int8")
    if not CAN_EXPORT:
        pytest.skip("exporting needs onnx and onnxscript")
    run = train(TrainConfig.fast(image_size=32, **TINY), toy_data, root / "run")
    model = load_network(run.best_checkpoint)
    int8.export_int8(model, _inputs(toy_data, 32), int8.graphs_dir(run.best_checkpoint))
    return run.best_checkpoint


@EXPORT
def test_int8_graphs_read_like_the_network(exported, toy_data):
    folder = int8.graphs_dir(exported)
    manifest = json.loads((folder / int8.MANIFEST).read_text())
    assert manifest["branches"] == ["regression", "classification"]
    assert not list(folder.parent.glob(".int8-*")), "the temporary export folder is left"
    model = load_network(exported)
    x = _inputs(toy_data, 32)
    net = int8.Int8Network(folder, model.spec)
    with torch.inference_mode():
        want, got = model(x), net(x)
    assert got.continuous.shape == want.continuous.shape
    assert float((got.continuous - want.continuous).abs().mean()) < 0.03
    pw, pg = discrete_probabilities(want), discrete_probabilities(got)
    for a, b in zip(pw, pg):
        assert a.shape == b.shape
        torch.testing.assert_close(b.sum(1), torch.ones(len(b)), atol=1e-4, rtol=0)
        assert float((a.argmax(1) == b.argmax(1)).float().mean()) >= 0.9
    # one branch alone, and a batch of one (the second look and a single sketch)
    only = net(x[:1], branches=("classification",))
    assert only.continuous.shape == (1, 0) and len(only.discrete) == len(pw)


@EXPORT
def test_predictor_runs_int8_where_graphs_match_and_torch_when_asked(exported, toy_data,
                                                                     monkeypatch):
    model = load_network(exported)
    assert SketchPredictor(model, preprocess=False).backend == "int8"
    assert SketchPredictor(model, preprocess=False, backend="torch").backend == "torch"
    monkeypatch.setenv(int8.BACKEND_ENV, "torch")
    assert SketchPredictor(model, preprocess=False).backend == "torch"
    monkeypatch.setenv(int8.BACKEND_ENV, "fast")
    with pytest.raises(InputError, match=int8.BACKEND_ENV):
        SketchPredictor(model, preprocess=False)
    monkeypatch.delenv(int8.BACKEND_ENV)
    with pytest.raises(InputError, match="backend"):
        SketchPredictor(model, preprocess=False, backend="gpu")
    # same ranking on the toy sketches, through the predictor's own path
    img = SketchDataset(toy_data).batch(np.arange(8))["images"]
    t = SketchPredictor(model, preprocess=False, backend="torch").predict_batch(list(img))
    q = SketchPredictor(model, preprocess=False, backend="int8").predict_batch(list(img))
    agree = np.mean([a.top_k[0][0] == b.top_k[0][0] for a, b in zip(t, q)])
    assert agree >= 0.75


@EXPORT
def test_graphs_of_other_weights_are_never_used(exported, tmp_path, caplog):
    model = load_network(exported)
    with torch.no_grad():
        next(model.parameters()).add_(0.01)  # the weights changed since the export
    with caplog.at_level(logging.WARNING):
        assert int8.graphs_for(model, int8.graphs_dir(exported)) is None
    assert "other weights" in caplog.text
    assert SketchPredictor(model, preprocess=False).backend == "torch"
    with pytest.raises(InputError, match="no int8 graphs for these weights"):
        SketchPredictor(model, preprocess=False, backend="int8")
    # a damaged manifest is named and ignored
    bad = tmp_path / "int8"
    bad.mkdir()
    (bad / int8.MANIFEST).write_text("{not json")
    with caplog.at_level(logging.WARNING):
        assert int8.graphs_for(load_network(exported), bad) is None
    assert "damaged" in caplog.text


@EXPORT
def test_a_damaged_graph_file_is_named_and_torch_runs_instead(exported, tmp_path, caplog):
    import shutil

    ck = tmp_path / "run" / exported.name
    ck.parent.mkdir()
    shutil.copyfile(exported, ck)
    shutil.copytree(int8.graphs_dir(exported), int8.graphs_dir(ck))
    (int8.graphs_dir(ck) / "classification.onnx").write_bytes(b"not a graph")
    model = load_network(ck)
    with caplog.at_level(logging.WARNING):
        assert SketchPredictor(model, preprocess=False).backend == "torch"
    assert "classification.onnx" in caplog.text
    with pytest.raises(InputError, match="cannot load int8 graph") as exc:
        SketchPredictor(model, preprocess=False, backend="int8")
    assert "classification.onnx" in str(exc.value)


def test_a_network_from_no_file_runs_in_torch_unless_int8_is_demanded(toy_data):
    from shapefam.sketch2pm.networks import ModelSpec, build_model

    model = build_model(ModelSpec("two_branch", "compact", 3, (3, 2), 32)).eval()
    assert SketchPredictor(model, preprocess=False).backend == "torch"
    with pytest.raises(InputError, match="not loaded from a checkpoint"):
        SketchPredictor(model, preprocess=False, backend="int8")


def test_fingerprint_follows_weights_not_metadata(toy_data, tmp_path):
    from shapefam.sketch2pm.networks import ModelSpec, build_model

    torch.manual_seed(0)
    a = build_model(ModelSpec("two_branch", "compact", 3, (3, 2), 32)).eval()
    torch.manual_seed(0)
    b = build_model(ModelSpec("two_branch", "compact", 3, (3, 2), 32)).eval()
    b.meta = {"anything": 1}
    assert int8.weights_fingerprint(a) == int8.weights_fingerprint(b)
    with torch.no_grad():
        next(b.parameters())[0].add_(1e-3)
    assert int8.weights_fingerprint(a) != int8.weights_fingerprint(b)


@EXPORT
def test_an_ensemble_exports_and_reads_its_mean(toy_data, exported, tmp_path):
    run2 = train(TrainConfig.fast(image_size=32, seed=1, **TINY), toy_data, tmp_path / "coarse")
    path = ensemble_checkpoint([exported, run2.best_checkpoint], tmp_path / "ens" / "model.pt")
    model = load_network(path)
    x = _inputs(toy_data, 32)
    int8.export_int8(model, x, int8.graphs_dir(path))
    pred = SketchPredictor(model, preprocess=False)
    assert pred.backend == "int8"
    with torch.inference_mode():
        want = discrete_probabilities(model(x, ("classification",)))
        got = pred.classify(x)
    for a, b in zip(want, got):
        assert float((a - b).abs().mean()) < 0.05


def test_calibration_inputs_are_checked(toy_data, tmp_path):
    x = int8.calibration_inputs(toy_data, 32, count=10)
    assert tuple(x.shape) == (10, 1, 32, 32) and 0 <= float(x.min()) and float(x.max()) <= 1
    if CAN_EXPORT:
        from shapefam.sketch2pm.networks import ModelSpec, build_model

        model = build_model(ModelSpec("two_branch", "compact", 3, (3, 2), 32)).eval()
        with pytest.raises(InputError, match=r"\(N, 1, 32, 32\)"):
            int8.export_int8(model, x[:, :, :16, :16], tmp_path / "int8")
        assert not (tmp_path / "int8").exists()


@pytest.mark.parametrize("ruleset", ("containers", "trees"))
def test_shipped_models_carry_matching_int8_graphs(ruleset):
    path = shipped_models()[ruleset]
    model = load_network(path)
    assert int8.graphs_for(model, int8.graphs_dir(path)) is not None
    assert SketchPredictor(model).backend == "int8"
    total = sum(p.stat().st_size for p in int8.graphs_dir(path).glob("*.onnx"))
    assert total < 10_000_000
    # the card says so
    assert "* **Backend**: int8 graphs" in (path.parent / "MODEL_CARD.md").read_text()


def test_jewelry_runs_in_torch_as_its_card_says():
    # its int8 graphs read test (a) under the 97 % target (docs/sketch2pm.md, int8 inference)
    path = shipped_models()["jewelry"]
    assert not int8.graphs_dir(path).exists()
    assert SketchPredictor(load_network(path)).backend == "torch"
    assert "* **Backend**: torch" in (path.parent / "MODEL_CARD.md").read_text()
