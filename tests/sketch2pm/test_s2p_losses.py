import itertools

import numpy as np
import torch

from shapefam.sketch2pm.losses import (discrete_metrics, log_loss, masked_squared_loss,
                                       regression_error, top_k_combinations)


def test_masked_squared_loss_by_hand():
    pred = torch.tensor([[0.5, 0.2, 0.9], [0.1, 0.1, 0.1]])
    target = torch.tensor([[0.0, 0.2, 0.0], [0.4, 0.1, 0.6]])
    mask = torch.tensor([[True, True, False], [True, False, True]])
    # sketch 1: 0.25 + 0 (0.81 masked out); sketch 2: 0.09 + 0.25 (0 masked) -> mean over 2
    assert torch.isclose(masked_squared_loss(pred, target, mask), torch.tensor((0.25 + 0.34) / 2))
    # a masked-out parameter gets no gradient
    p = pred.clone().requires_grad_()
    masked_squared_loss(p, target, mask).backward()
    assert p.grad[0, 2] == 0 and p.grad[1, 1] == 0 and p.grad[0, 0] != 0


def test_log_loss_by_hand():
    z1 = torch.log(torch.tensor([[0.7, 0.2, 0.1], [0.1, 0.1, 0.8]]))
    z2 = torch.log(torch.tensor([[0.5, 0.5], [0.9, 0.1]]))
    target = torch.tensor([[0, 1], [2, 0]])
    want = -(np.log(0.7) + np.log(0.5) + np.log(0.8) + np.log(0.9)) / 2
    assert np.isclose(float(log_loss([z1, z2], target)), want, atol=1e-6)


def test_top_k_combinations_match_brute_force():
    rng = np.random.default_rng(0)
    probs = [rng.dirichlet(np.ones(n), size=4) for n in (3, 5, 2)]
    combos, joint = top_k_combinations(probs, 4)
    for b in range(4):
        scores = {c: np.prod([probs[r][b, v] for r, v in enumerate(c)])
                  for c in itertools.product(range(3), range(5), range(2))}
        best = sorted(scores, key=lambda c: -scores[c])[:4]
        assert [tuple(c) for c in combos[b]] == best
        assert np.allclose(joint[b], [scores[c] for c in best])


def test_top_k_combinations_rank_float32_zeros_without_warning():
    import warnings

    probs = [np.array([[0.0, 1.0, 0.0]], np.float32), np.array([[0.25, 0.75]], np.float32)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")   # a softmax that underflowed to 0 must not warn
        combos, joint = top_k_combinations(probs, 3)
    assert [tuple(c) for c in combos[0]] == [(1, 1), (1, 0), (0, 1)]
    assert np.allclose(joint[0], [0.75, 0.25, 0.0]) and np.isfinite(joint).all()


def test_discrete_metrics_and_regression_error():
    probs = [np.array([[0.6, 0.4], [0.3, 0.7]]), np.array([[0.9, 0.1], [0.5, 0.5]])]
    target = np.array([[1, 0], [1, 1]])
    m = discrete_metrics(probs, target, ks=(1, 3))
    # sketch 0 ranks (0,0) .54, (1,0) .36 -> hit at rank 2; sketch 1 ties (1,0)/(1,1) at .35
    assert m["top1_per_param"] == [0.5, 0.5]
    assert m["top3"] == 1.0 and m["top1"] in (0.0, 0.5)
    pred = np.array([[0.5, 0.0], [0.2, 0.9]])
    tgt = np.array([[0.0, 1.0], [0.4, 0.9]])
    assert np.isclose(regression_error(pred, tgt, np.array([[True, False], [True, True]])),
                      (0.5 + 0.2 + 0.0) / 3)
