"""Stochastic weight averaging (Izmailov et al. 2018) for the sketch networks.

Averaging the weights a run passes through late in training finds a flatter point than any one
of them, which often reads unseen drawings better at no inference cost (on the trees classifier,
fine-tuned from the shipped one, it tied: docs/sketch2pm.md). Batch-norm statistics of the
averaged weights are not the average of the statistics, so they are measured again on training
batches (:func:`refresh_batch_norm`).
"""
from __future__ import annotations

from typing import Callable, Iterable

import torch
from torch import nn

__all__ = ["WeightAverage", "refresh_batch_norm"]


class WeightAverage:
    """A running mean of a model's floating-point state (parameters and buffers).

    Examples
    --------
    >>> net = nn.Linear(2, 1)
    >>> avg = WeightAverage()
    >>> with torch.no_grad():
    ...     _ = net.weight.fill_(1.0); avg.update(net)
    ...     _ = net.weight.fill_(3.0); avg.update(net)
    >>> float(avg.state["weight"][0, 0]), avg.count
    (2.0, 2)
    """

    def __init__(self, state: dict | None = None, count: int = 0):
        self.state = state
        self.count = int(count)

    def update(self, model: nn.Module) -> None:
        current = {k: v.detach() for k, v in model.state_dict().items() if v.is_floating_point()}
        if self.state is None or self.count == 0:
            self.state = {k: v.clone() for k, v in current.items()}
            self.count = 1
            return
        self.count += 1
        for k, v in current.items():
            self.state[k] += (v - self.state[k]) / self.count

    def averaged_state(self, model: nn.Module) -> dict:
        """The model's full state dict with the averaged tensors in place of its own."""
        if self.state is None:
            raise ValueError("no weights averaged yet")
        return {**model.state_dict(), **{k: v.clone() for k, v in self.state.items()}}

    def to_dict(self) -> dict:
        return {"state": self.state, "count": self.count}

    @classmethod
    def from_dict(cls, d: dict | None) -> "WeightAverage":
        return cls() if not d else cls(d["state"], d["count"])


@torch.no_grad()
def refresh_batch_norm(model: nn.Module, batches: Iterable[torch.Tensor],
                       forward: Callable[[torch.Tensor], object] | None = None,
                       trained: Iterable[nn.Parameter] | None = None) -> int:
    """Re-measure the batch-norm layers' running mean and variance on ``batches`` (inputs as
    training sees them); returns the number of images used. With ``trained`` (the parameters a
    phase trains) only the layers among them are measured: ``forward`` may skip the others'
    branch. The model is left in eval mode."""
    keep = None if trained is None else {id(p) for p in trained}
    norms = [m for m in model.modules() if isinstance(m, nn.modules.batchnorm._BatchNorm)
             and (keep is None or (m.weight is not None and id(m.weight) in keep))]
    if not norms:
        return 0
    momenta = [m.momentum for m in norms]
    for m in norms:
        m.reset_running_stats()
        m.momentum = None  # cumulative average over all the batches
    model.train()
    seen = 0
    try:
        for x in batches:
            (forward or model)(x)
            seen += int(x.shape[0])
    finally:
        for m, mom in zip(norms, momenta):
            m.momentum = mom
        model.eval()
    if seen == 0:
        raise ValueError("no batches to measure the batch-norm statistics on")
    return seen
