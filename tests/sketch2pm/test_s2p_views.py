import numpy as np
import pytest
import torch

from shapefam.errors import InputError
from shapefam.sketch.shards import SketchDataset
from shapefam.sketch2pm.config import TrainConfig
from shapefam.sketch2pm.networks import discrete_probabilities
from shapefam.sketch2pm.predict import SketchPredictor
from shapefam.sketch2pm.suggest import compress_checkpoint, load_network, set_second_look
from shapefam.sketch2pm.train import images_to_input, train
from shapefam.sketch2pm.views import SecondLook, second_look_probabilities, warp_batch

TINY = dict(ruleset="toy", image_size=32, hidden=(16,), batch_size=16, num_threads=1)


def test_warp_batch_turns_and_zooms_about_the_centre():
    x = torch.zeros(1, 1, 33, 33)
    x[0, 0, 16, 16:30] = 1.0  # a stroke from the centre to the right
    assert torch.equal(warp_batch(x), x)  # no warp: the same pixels
    up = warp_batch(x, 90.0)
    ys, xs = torch.nonzero(up[0, 0] > 0.5, as_tuple=True)
    assert (xs - 16).abs().max() <= 1 and ys.float().mean() != 16  # now vertical
    small = warp_batch(x, 0.0, 0.5)
    assert (small[0, 0] > 0.5).sum() < (x[0, 0] > 0.5).sum()  # half as long


def test_second_look_averages_only_the_uncertain_rows():
    x = torch.rand(4, 1, 8, 8)
    probs = [torch.tensor([[0.9, 0.1], [0.5, 0.5], [0.6, 0.4], [1.0, 0.0]])]
    look = SecondLook(angles=(3.0,), zooms=(1.1,), below=0.7)
    flat = lambda z: [torch.tensor([[0.0, 1.0]]).expand(z.shape[0], 2)]  # noqa: E731
    out = second_look_probabilities(flat, x, probs, look, torch.tensor([1, 2]))
    assert torch.equal(out[0][[0, 3]], probs[0][[0, 3]])
    assert torch.allclose(out[0][1], torch.tensor([0.5 / 3, 2.5 / 3]))  # three readings
    assert torch.equal(probs[0][1], torch.tensor([0.5, 0.5]))  # the input is not changed


@pytest.mark.parametrize("bad", [dict(angles=(), zooms=()), dict(angles=(45.0,)),
                                 dict(zooms=(3.0,)), dict(below=0.0), dict(below=1.5)])
def test_second_look_settings_are_checked(bad):
    with pytest.raises(InputError):
        SecondLook(**bad)


def test_setting_round_trips_and_bad_stored_settings_are_named():
    look = SecondLook(angles=(4.0, -4.0), zooms=(0.94, 1.06), below=0.95)
    assert SecondLook.from_dict(look.to_dict()) == look
    assert SecondLook.from_dict(None) is None
    with pytest.raises(InputError, match="below"):
        SecondLook.from_dict({"angles": [4]})


def test_a_stored_second_look_is_what_the_predictor_follows(toy_data, tmp_path):
    run = train(TrainConfig.fast(epochs=1, **TINY), toy_data, tmp_path / "run")
    small = compress_checkpoint(run.best_checkpoint, tmp_path / "small.pt")
    assert SketchPredictor(load_network(small)).second_look is None  # nothing stored: off
    look = SecondLook(angles=(5.0,), below=1.0)
    set_second_look(small, look)
    pred = SketchPredictor(load_network(small))
    assert pred.second_look == look
    assert SketchPredictor(load_network(small), second_look=None).second_look is None
    with pytest.raises(InputError, match="second_look"):
        SketchPredictor(load_network(small), second_look="always")
    # below=1.0 reads every sketch twice: the mean of the drawing's and the turned drawing's
    images = SketchDataset(toy_data).batch(np.arange(5))["images"]
    x = images_to_input(images, 32)
    _, probs = pred.read(x)
    with torch.no_grad():
        a = discrete_probabilities(pred.model(x))
        b = discrete_probabilities(pred.model(warp_batch(x, 5.0)))
    for p, pa, pb in zip(probs, a, b):
        assert torch.allclose(p, (pa + pb) / 2, atol=1e-6)
    set_second_look(small, None)
    assert SketchPredictor(load_network(small)).second_look is None
    with pytest.raises(InputError):
        set_second_look(small, {"angles": [4]})
