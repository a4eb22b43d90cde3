"""Losses of thesis section 2.3.2 and the evaluation metrics of a sketch -> parameters network.

The weight-decay terms of Eqs. 2.4/2.5 (lambda ||theta||^2) are left to the optimizer's
``weight_decay`` (Caffe's convention, as the thesis used Caffe). The data terms are averaged over
the batch (Caffe's losses are per-example means), summed over parameters as in the equations.
"""
from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F


def masked_squared_loss(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Eq. 2.4 data term: ``sum_c [mask] (O_c - O^_c)^2``, mean over the batch.

    Parameters
    ----------
    pred, target : (B, C) float
    mask : (B, C) bool
        True where the continuous parameter applies to the sketch's shape.
    """
    if pred.shape[1] == 0:
        return pred.sum() * 0.0
    diff = (pred - target) ** 2 * mask.to(pred.dtype)
    return diff.sum() / max(pred.shape[0], 1)


def log_loss(logits: list[torch.Tensor], target: torch.Tensor) -> torch.Tensor:
    """Eq. 2.5 data term: ``-sum_r ln Prob(D_r = d^_r)`` under a softmax, mean over the batch.

    Parameters
    ----------
    logits : list of R tensors (B, n_r)
    target : (B, R) int64
    """
    if not logits:
        return target.new_zeros((), dtype=torch.float32)
    return sum(F.cross_entropy(z, target[:, r], reduction="mean") for r, z in enumerate(logits))


def top_k_combinations(probs: list[np.ndarray], k: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` most probable joint discrete values under independent per-parameter softmaxes.

    Parameters
    ----------
    probs : list of R arrays (B, n_r)
    k : int

    Returns
    -------
    combos : (B, k', R) int64
        Value index per parameter, best first (k' = min(k, prod n_r)).
    joint : (B, k') float64
        Their joint probabilities (product of the marginals).

    A beam of width k over the parameters is exact: a top-k joint value's prefix is among the
    top-k prefixes, since every factor is positive.
    """
    b = probs[0].shape[0] if probs else 0
    logp = np.zeros((b, 1))
    combos = np.zeros((b, 1, 0), np.int64)
    for p in probs:
        n = p.shape[1]
        # float64 first: in float32 the 1e-300 floor is itself 0 and log(0) warns
        p = np.maximum(np.asarray(p, np.float64), 1e-300)
        cand = logp[:, :, None] + np.log(p)[:, None, :]  # (B, beam, n)
        flat = cand.reshape(b, -1)
        keep = min(k, flat.shape[1])
        idx = np.argsort(-flat, axis=1, kind="stable")[:, :keep]
        beam, val = np.divmod(idx, n)
        combos = np.concatenate([np.take_along_axis(combos, beam[:, :, None], 1), val[:, :, None]], 2)
        logp = np.take_along_axis(flat, idx, 1)
    return combos, np.exp(logp)


def discrete_metrics(probs: list[np.ndarray], target: np.ndarray, ks=(1, 3)) -> dict:
    """Joint top-k accuracy (the true combination among the k most probable) and per-parameter
    top-1 accuracy. ``target`` (B, R) int."""
    if not probs or len(target) == 0:
        return {}
    combos, _ = top_k_combinations(probs, max(ks))
    hit = (combos == target[:, None, :]).all(axis=2)  # (B, k')
    out = {f"top{k}": float(hit[:, :k].any(axis=1).mean()) for k in ks}
    out["top1_per_param"] = [float((p.argmax(1) == target[:, r]).mean()) for r, p in enumerate(probs)]
    return out


def regression_error(pred: np.ndarray, target: np.ndarray, mask: np.ndarray) -> float:
    """Mean ``|pred - target|`` over applicable continuous parameters, in normalized space.

    Parameters are normalized to [0, 1], so this is the error relative to each parameter's
    range (the thesis's relative regression error). NaN when no parameter applies.
    """
    m = mask.astype(bool)
    if not m.any():
        return float("nan")
    return float(np.abs(pred - target)[m].mean())
