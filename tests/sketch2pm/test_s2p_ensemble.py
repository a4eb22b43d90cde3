"""ClassifierEnsemble and ensemble_checkpoint: class probabilities averaged over networks that
read the drawing at their own sides, continuous parameters from the first."""
import pytest
import torch
import torch.nn.functional as F

from shapefam.errors import InputError
from shapefam.nn.checkpoint import load_checkpoint, save_checkpoint
from shapefam.sketch2pm.config import TrainConfig
from shapefam.sketch2pm.networks import ClassifierEnsemble, discrete_probabilities
from shapefam.sketch2pm.suggest import ensemble_checkpoint, ensemble_member, load_network
from shapefam.sketch2pm.train import train

TINY = dict(ruleset="toy", hidden=(16,), batch_size=16, num_threads=1, epochs=1)


@pytest.fixture(scope="module")
def two_runs(toy_data, tmp_path_factory):
    root = tmp_path_factory.mktemp("ens")
    fine = train(TrainConfig.fast(image_size=40, **TINY), toy_data, root / "fine")
    coarse = train(TrainConfig.fast(image_size=32, seed=1, **TINY), toy_data, root / "coarse")
    return fine.best_checkpoint, coarse.best_checkpoint


def test_probabilities_are_the_members_mean_and_regression_the_first_members(two_runs, tmp_path):
    path = ensemble_checkpoint(list(two_runs), tmp_path / "ens.pt")
    ens = load_network(path)
    fine, coarse = (load_network(p) for p in two_runs)
    assert isinstance(ens, ClassifierEnsemble) and ens.spec.image_size == 40
    x = torch.rand(3, 1, 40, 40)
    with torch.no_grad():
        out = ens(x)
        pf = discrete_probabilities(fine(x))
        pc = discrete_probabilities(coarse(F.interpolate(x, size=(32, 32), mode="area")))
        want_cont = fine(x).continuous
    # int8 members: the loaded file is compared with the members loaded the same way
    for got, a, b in zip(discrete_probabilities(out), pf, pc):
        assert torch.allclose(got, (a + b) / 2, atol=2e-2)
        assert torch.allclose(got.sum(1), torch.ones(3), atol=1e-5)
    assert torch.allclose(out.continuous, want_cont, atol=2e-2)
    # only the first member keeps a regression branch
    assert [m.spec.num_continuous > 0 for m in ens.members] == [True, False]
    assert ens.meta["ruleset"] == "toy" and len(ens.meta["members"]) == 2
    regression_only = ens(x, branches=("regression",))
    assert regression_only.discrete == [] and regression_only.continuous.shape == (3, 3)


def test_bad_members_are_named(two_runs, tmp_path):
    fine, coarse = two_runs
    with pytest.raises(InputError, match="reads 40 px"):
        ensemble_checkpoint([coarse, fine], tmp_path / "bigger_second.pt")
    other = load_checkpoint(coarse)
    other["ruleset"] = "containers"
    save_checkpoint(tmp_path / "other.pt", other)
    with pytest.raises(InputError, match="another rule set") as err:
        ensemble_checkpoint([fine, tmp_path / "other.pt"], tmp_path / "mixed.pt")
    assert "other.pt" in str(err.value)
    grey = load_checkpoint(coarse)
    grey["antialias"] = True  # learned from grey stroke edges: reads another prepared drawing
    save_checkpoint(tmp_path / "grey.pt", grey)
    with pytest.raises(InputError, match="stroke edges") as err:
        ensemble_checkpoint([fine, tmp_path / "grey.pt"], tmp_path / "edges.pt")
    assert err.value.field == "antialias"
    with pytest.raises(InputError, match="at least two"):
        ClassifierEnsemble([load_network(fine)])
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(InputError):
        ensemble_checkpoint([fine, tmp_path / "junk.pt"], tmp_path / "junk_ens.pt")
    assert not (tmp_path / "junk_ens.pt").exists()


def test_an_ensemble_cannot_start_a_training_run(two_runs, toy_data, tmp_path):
    path = ensemble_checkpoint(list(two_runs), tmp_path / "ens.pt")
    cfg = TrainConfig.fast(image_size=40, init_checkpoint=str(path), **TINY)
    with pytest.raises(InputError, match="ensemble cannot start a run.*ensemble_member"):
        train(cfg, toy_data, tmp_path / "from_ensemble")
    # its first member can: the network whose regression branch the ensemble reads
    first = ensemble_member(path, 0, tmp_path / "member0.pt")
    x = torch.rand(2, 1, 40, 40)
    with torch.no_grad():
        assert torch.equal(load_network(first)(x).continuous, load_network(path)(x).continuous)
    run = train(cfg.with_changes(init_checkpoint=str(first), phases=("regression",),
                                 regression_start="checkpoint"), toy_data, tmp_path / "from_member")
    assert [e["phase"] for e in run.epochs] == ["regression"]
    with pytest.raises(InputError, match="no member 2"):
        ensemble_member(path, 2, tmp_path / "none.pt")
    with pytest.raises(InputError, match="not an ensemble"):
        ensemble_member(two_runs[0], 0, tmp_path / "plain.pt")


def test_an_ensemble_member_contributes_each_of_its_networks(two_runs, tmp_path):
    fine, coarse = two_runs
    pair = ensemble_checkpoint([fine, coarse], tmp_path / "pair.pt")
    # a new network beside a shipped ensemble (ship --ensemble-with-shipped): three classifiers
    three = load_network(ensemble_checkpoint([fine, pair], tmp_path / "three.pt"))
    assert [m.spec.image_size for m in three.members] == [40, 40, 32]
    assert [m.spec.num_continuous > 0 for m in three.members] == [True, False, False]
    x = torch.rand(2, 1, 40, 40)
    with torch.no_grad():
        parts = [discrete_probabilities(load_network(p)(xs))
                 for p, xs in ((fine, x), (fine, x), (coarse, F.interpolate(x, size=(32, 32), mode="area")))]
        for got, *each in zip(discrete_probabilities(three(x)), *parts):
            assert torch.allclose(got, sum(each) / 3, atol=2e-2)
