import numpy as np
import pytest
import torch

from shapefam.errors import InputError
from shapefam.sketch2pm.networks import (AlexNetBackbone, ModelSpec, SharedTrunkNet, TwoBranchNet,
                                         build_model, discrete_probabilities)


@pytest.mark.parametrize("arch", ["two_branch", "shared"])
def test_output_shapes(arch):
    net = build_model(ModelSpec(arch, "compact", 4, (3, 2), 32, hidden=(16,)))
    net.eval()
    out = net(torch.rand(5, 1, 32, 32))
    assert out.continuous.shape == (5, 4)
    assert ((out.continuous > 0) & (out.continuous < 1)).all()
    assert [z.shape for z in out.discrete] == [(5, 3), (5, 2)]
    for p in discrete_probabilities(out):
        assert torch.allclose(p.sum(1), torch.ones(5))
    only = net(torch.rand(2, 1, 32, 32), branches=("classification",))
    assert only.continuous.shape == (2, 0) and len(only.discrete) == 2


def test_no_discrete_or_no_continuous_parameters():
    net = build_model(ModelSpec("two_branch", "compact", 3, (), 32, hidden=(8,))).eval()
    out = net(torch.rand(1, 1, 32, 32))
    assert out.continuous.shape == (1, 3) and out.discrete == [] and net.classification_trunk is None
    net = build_model(ModelSpec("shared", "compact", 0, (4,), 32, hidden=(8,))).eval()
    out = net(torch.rand(1, 1, 32, 32))
    assert out.continuous.shape == (1, 0) and out.discrete[0].shape == (1, 4)
    with pytest.raises(InputError):
        build_model(ModelSpec("shared", "compact", 0, (), 32))
    with pytest.raises(InputError, match="backbone"):
        build_model(ModelSpec("shared", "resnet9000", 1, (), 32))


def test_regression_branch_initialised_from_classification():
    net = build_model(ModelSpec("two_branch", "compact", 2, (3,), 32, hidden=(8,)))
    r, c = net.regression_trunk.state_dict(), net.classification_trunk.state_dict()
    assert any(not torch.equal(r[k], c[k]) for k in r if r[k].is_floating_point())
    net.init_regression_from_classification()
    r = net.regression_trunk.state_dict()
    assert all(torch.equal(r[k], c[k]) for k in r)
    # copies, not shared storage: training one branch leaves the other alone
    with torch.no_grad():
        next(net.regression_trunk.parameters()).add_(1.0)
    assert not torch.equal(next(net.regression_trunk.parameters()),
                           next(net.classification_trunk.parameters()))
    ids_r = {id(p) for p in net.branch_parameters("regression")}
    ids_c = {id(p) for p in net.branch_parameters("classification")}
    assert not ids_r & ids_c


def test_regression_pool_widens_only_the_regression_trunk():
    net = build_model(ModelSpec("two_branch", "compact", 2, (3,), 64, hidden=(8,), regression_pool=3))
    assert net.regression_trunk.backbone.out_features == 9 * 256
    assert net.classification_trunk.backbone.out_features == 4 * 256
    out = net.eval()(torch.rand(2, 1, 64, 64))
    assert out.continuous.shape == (2, 2) and out.discrete[0].shape == (2, 3)
    # from the classifier: every convolution is copied, the wider first fc layer keeps its start
    fc_before = net.regression_trunk.fc[0].weight.detach().clone()
    net.init_regression_from_classification()
    r, c = net.regression_trunk.state_dict(), net.classification_trunk.state_dict()
    conv = [k for k in r if k.startswith("backbone.")]
    assert conv and all(torch.equal(r[k], c[k]) for k in conv)
    assert torch.equal(net.regression_trunk.fc[0].weight, fc_before)
    with pytest.raises(InputError, match="regression_pool"):
        build_model(ModelSpec("shared", "compact", 2, (3,), 64, regression_pool=3))
    wide = build_model(ModelSpec("two_branch", "compact", 2, (3,), 64, hidden=(8,),
                                 classification_pool=3))
    assert wide.classification_trunk.backbone.out_features == 9 * 256
    assert wide.regression_trunk.backbone.out_features == 4 * 256
    with pytest.raises(InputError, match="compact"):
        build_model(ModelSpec("two_branch", "alexnet", 2, (3,), 64, regression_pool=3))


def test_heads_start_small():
    net = build_model(ModelSpec("two_branch", "compact", 2, (3,), 32, hidden=(8,)))
    w = net.heads.classification.weight.detach()
    assert float(w.std()) < 0.03 and torch.all(net.heads.classification.bias == 0)


def test_alexnet_backbone_matches_appendix_b():
    b = AlexNetBackbone().eval()
    conv = [m for m in b.features if isinstance(m, torch.nn.Conv2d)]
    assert [tuple(c.weight.shape) for c in conv] == [
        (96, 1, 11, 11), (256, 48, 5, 5), (384, 256, 3, 3), (384, 192, 3, 3), (256, 192, 3, 3)]
    assert conv[0].stride == (4, 4)
    with torch.no_grad():
        feat = b.features(torch.rand(1, 1, 227, 227))
    assert feat.shape == (1, 256, 6, 6)


def test_regression_image_size_feeds_the_regression_trunk_a_reduced_copy():
    spec = ModelSpec("two_branch", "compact", 2, (3,), 64, hidden=(8,), regression_image_size=48)
    net = build_model(spec).eval()
    assert spec.branch_image_size("regression") == 48 and spec.branch_image_size("classification") == 64
    x = torch.rand(2, 1, 64, 64)
    seen = []
    net.regression_trunk.register_forward_pre_hook(lambda m, args: seen.append(args[0].shape))
    with torch.no_grad():
        out = net(x)
        reduced = torch.nn.functional.interpolate(x, size=(48, 48), mode="area")
        expect = net.heads.continuous(net.regression_trunk(reduced))
    assert seen[0] == (2, 1, 48, 48)
    assert torch.allclose(out.continuous, expect)
    # the classification branch reads the drawing as it is
    with torch.no_grad():
        assert torch.allclose(out.discrete[0], net.heads.discrete(net.classification_trunk(x))[0])
    assert ModelSpec.from_dict(spec.to_dict()) == spec
    old = {k: v for k, v in spec.to_dict().items() if k != "regression_image_size"}
    assert ModelSpec.from_dict(old).regression_image_size is None   # checkpoints from before
    for bad in (16, 96):
        with pytest.raises(InputError, match="regression_image_size"):
            build_model(ModelSpec("two_branch", "compact", 2, (3,), 64, regression_image_size=bad))
    with pytest.raises(InputError, match="regression_image_size"):
        build_model(ModelSpec("shared", "compact", 2, (3,), 64, regression_image_size=48))


def test_networks_are_built_channels_last_with_unchanged_outputs():
    import copy

    torch.manual_seed(0)
    net = build_model(ModelSpec("two_branch", "compact", 3, (4, 2), 48, hidden=(16,))).eval()
    convs = [m for m in net.modules() if isinstance(m, torch.nn.Conv2d)]
    assert convs and all(m.weight.is_contiguous(memory_format=torch.channels_last) for m in convs)
    plain = copy.deepcopy(net).to(memory_format=torch.contiguous_format)
    x = torch.rand(3, 1, 48, 48)
    with torch.inference_mode():
        a, b = net(x), plain(x)
    assert torch.allclose(a.continuous, b.continuous, atol=1e-5)
    for p, q in zip(a.discrete, b.discrete):
        assert torch.allclose(p, q, atol=1e-5)
