"""Regression readouts that keep where the strokes are, for the ``drawings --readout`` test.

The shipped trunk average-pools its last (3 x 3 or 4 x 4) map to 2 x 2 before the fully
connected layers, so a line's place survives only in what the features encode. Two known ways
to hand a network positions, measured here against it (not shipped):

* ``coords``: two more input channels holding each pixel's x and y in [-1, 1] ("CoordConv").
* ``keypoints``: a spatial soft-argmax on the stride-8 map: 64 learned heat maps, each read as
  the expected (x, y) under its softmax and its peak logit, 192 numbers beside the pooled
  features.
"""
from __future__ import annotations

import torch
from torch import nn

from shapefam.nn.blocks import BasicResidual, mlp
from shapefam.sketch2pm.networks import CompactBackbone, ModelOutput

READOUTS = ("pooled", "coords", "keypoints")
KEYPOINTS = 64


def _grid(h: int, w: int) -> tuple[torch.Tensor, torch.Tensor]:
    ys = torch.linspace(-1, 1, h).view(1, 1, h, 1)
    xs = torch.linspace(-1, 1, w).view(1, 1, 1, w)
    return xs, ys


class ReadoutNet(nn.Module):
    """The shipped compact backbone (``CompactBackbone``, default widths) with one of READOUTS
    before the fully connected layer and the sigmoid head."""

    # CompactBackbone.features: stem, stage 1, stage 2 conv + residual = stride 8 after these
    STRIDE_8 = 4

    def __init__(self, num_continuous: int, readout: str):
        super().__init__()
        if readout not in READOUTS:
            raise ValueError(f"readout must be one of {READOUTS}, got {readout!r}")
        self.readout = readout
        self.backbone = CompactBackbone(in_channels=3 if readout == "coords" else 1)
        width = self.backbone.out_features
        if readout == "keypoints":
            mid = self.backbone.features[self.STRIDE_8 - 1].conv2[0].out_channels
            self.heat = nn.Sequential(BasicResidual(mid), nn.Conv2d(mid, KEYPOINTS, 1))
            width += 3 * KEYPOINTS
        self.fc, out = mlp(width, (256,), 0.0)
        self.head = nn.Linear(out, num_continuous)
        nn.init.normal_(self.head.weight, 0.0, 0.01)
        nn.init.zeros_(self.head.bias)

    def forward(self, x: torch.Tensor, branches=("regression",)) -> ModelOutput:
        if self.readout == "coords":
            xs, ys = _grid(*x.shape[-2:])
            b = x.shape[0]
            x = torch.cat([x, xs.expand(b, 1, *x.shape[-2:]), ys.expand(b, 1, *x.shape[-2:])], 1)
        features = self.backbone.features
        mid = features[:self.STRIDE_8](x)
        parts = [self.backbone.pool(features[self.STRIDE_8:](mid)).flatten(1)]
        if self.readout == "keypoints":
            logits = self.heat(mid)
            b, k, h, w = logits.shape
            p = torch.softmax(logits.flatten(2), -1).view(b, k, h, w)
            xs, ys = _grid(h, w)
            parts += [(p * xs).sum((2, 3)), (p * ys).sum((2, 3)),
                      torch.tanh(logits.flatten(2).amax(-1) / 10)]
        h = self.fc(torch.cat(parts, 1))
        return ModelOutput(torch.sigmoid(self.head(h)), [])
