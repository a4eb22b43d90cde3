import json

import numpy as np
import pytest
import torch
from torch import nn

from shapefam.errors import InputError
from shapefam.nn.checkpoint import load_checkpoint
from shapefam.sketch2pm.averaging import WeightAverage, refresh_batch_norm
from shapefam.sketch2pm.config import TrainConfig
from shapefam.sketch2pm.train import train

TINY = dict(ruleset="toy", image_size=32, hidden=(16,), batch_size=16, num_threads=1)


def test_weight_average_is_the_running_mean_of_float_state():
    net = nn.Sequential(nn.Linear(3, 2), nn.BatchNorm1d(2))
    avg = WeightAverage()
    seen = []
    for v in (1.0, 2.0, 6.0):
        with torch.no_grad():
            net[0].weight.fill_(v)
        avg.update(net)
        seen.append(v)
    assert avg.count == 3
    assert torch.allclose(avg.state["0.weight"], torch.full((2, 3), float(np.mean(seen))))
    # integer buffers (the batch counter) are not averaged; the full state still loads
    assert "1.num_batches_tracked" not in avg.state
    net.load_state_dict(avg.averaged_state(net))
    back = WeightAverage.from_dict(avg.to_dict())
    assert back.count == 3 and torch.equal(back.state["0.weight"], avg.state["0.weight"])
    with pytest.raises(ValueError):
        WeightAverage().averaged_state(net)


def test_refresh_batch_norm_measures_only_the_trained_layers():
    torch.manual_seed(0)
    a, b = nn.BatchNorm1d(4), nn.BatchNorm1d(4)
    model = nn.Sequential(a, b)
    x = torch.randn(64, 4) * 3 + 5
    n = refresh_batch_norm(model, [x[:32], x[32:]], forward=a, trained=a.parameters())
    assert n == 64 and not model.training
    assert torch.allclose(a.running_mean, x.mean(0), atol=1e-5)
    assert torch.allclose(b.running_mean, torch.zeros(4))  # untouched: not trained
    assert a.momentum == 0.1  # restored
    with pytest.raises(ValueError, match="no batches"):
        refresh_batch_norm(model, [])


def test_training_with_weight_averaging_judges_the_mean(toy_data, tmp_path):
    cfg = TrainConfig.fast(epochs=3, average_every=2, average_start=1, **TINY)
    out = tmp_path / "run"
    run = train(cfg, toy_data, out)
    epochs = json.loads((out / "metrics.json").read_text())["epochs"]
    for phase, figure in (("classification", "val_top1"), ("regression", "val_regression_error")):
        mine = [e for e in epochs if e["phase"] == phase]
        assert "averaged_weights" not in mine[0]  # averaging starts at epoch index 1
        counts = [e["averaged_weights"] for e in mine[1:]]
        assert counts[0] >= 1 and counts[1] > counts[0]  # one running mean through the phase
        assert all(figure in e for e in mine)
    assert load_checkpoint(out / "checkpoints" / "last.pt")["average"] is None  # phase ended
    assert 0 <= run.final["val_top1"] <= 1
    with pytest.raises(InputError, match="average_every"):
        TrainConfig.fast(average_every=-1, **TINY)
