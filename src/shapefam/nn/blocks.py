"""Reusable convolution blocks: conv-BN-activation, depthwise-separable and inverted-residual.

Every block takes ``(B, C, H, W)`` float tensors. Convolutions that feed a batch norm carry no
bias (the norm's shift replaces it).
"""
from __future__ import annotations

import torch
from torch import nn


class ConvBNAct(nn.Sequential):
    """``Conv2d -> BatchNorm2d -> activation`` with 'same' padding for odd kernels."""

    def __init__(self, in_ch: int, out_ch: int, kernel: int = 3, stride: int = 1, groups: int = 1,
                 act: type[nn.Module] | None = nn.ReLU):
        layers: list[nn.Module] = [
            nn.Conv2d(in_ch, out_ch, kernel, stride, (kernel - 1) // 2, groups=groups, bias=False),
            nn.BatchNorm2d(out_ch),
        ]
        if act is not None:
            layers.append(act(inplace=True))
        super().__init__(*layers)


class DepthwiseSeparable(nn.Module):
    """A depthwise ``k x k`` conv then a pointwise ``1 x 1`` conv, each with BN + ReLU;
    a residual connection when the shape is kept (stride 1, same channels)."""

    def __init__(self, in_ch: int, out_ch: int, stride: int = 1, kernel: int = 3):
        super().__init__()
        self.depthwise = ConvBNAct(in_ch, in_ch, kernel, stride, groups=in_ch)
        self.pointwise = ConvBNAct(in_ch, out_ch, 1)
        self.residual = stride == 1 and in_ch == out_ch

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.pointwise(self.depthwise(x))
        return x + y if self.residual else y


class BasicResidual(nn.Module):
    """ResNet basic block on ``ch`` channels: two 3x3 conv-BN, a skip connection, ReLU."""

    def __init__(self, ch: int):
        super().__init__()
        self.conv1 = ConvBNAct(ch, ch, 3)
        self.conv2 = ConvBNAct(ch, ch, 3, act=None)
        self.act = nn.ReLU(inplace=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.act(x + self.conv2(self.conv1(x)))


class InvertedResidual(nn.Module):
    """MobileNetV2 / EfficientNet-Lite block: 1x1 expand, depthwise, 1x1 project (linear).

    Attribute names (``_expand_conv``, ``_bn0``, ``_depthwise_conv``, ``_bn1``, ``_project_conv``,
    ``_bn2``) follow the EfficientNet-Lite state dicts so their weights load by name.
    """

    def __init__(self, in_ch: int, out_ch: int, expand: int, kernel: int, stride: int,
                 act: type[nn.Module] = nn.ReLU6, bn_eps: float = 1e-3, bn_momentum: float = 0.01):
        super().__init__()
        mid = in_ch * expand
        self.expand = expand != 1
        if self.expand:
            self._expand_conv = nn.Conv2d(in_ch, mid, 1, bias=False)
            self._bn0 = nn.BatchNorm2d(mid, eps=bn_eps, momentum=bn_momentum)
        self._depthwise_conv = nn.Conv2d(mid, mid, kernel, stride, (kernel - 1) // 2, groups=mid,
                                         bias=False)
        self._bn1 = nn.BatchNorm2d(mid, eps=bn_eps, momentum=bn_momentum)
        self._project_conv = nn.Conv2d(mid, out_ch, 1, bias=False)
        self._bn2 = nn.BatchNorm2d(out_ch, eps=bn_eps, momentum=bn_momentum)
        self.act = act(inplace=True)
        self.residual = stride == 1 and in_ch == out_ch

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = x
        if self.expand:
            y = self.act(self._bn0(self._expand_conv(y)))
        y = self.act(self._bn1(self._depthwise_conv(y)))
        y = self._bn2(self._project_conv(y))
        return x + y if self.residual else y


def mlp(in_features: int, hidden: tuple[int, ...], dropout: float) -> tuple[nn.Sequential, int]:
    """Fully connected ReLU layers (Eq. 2.1), each followed by dropout; returns (module, out_features)."""
    layers: list[nn.Module] = []
    width = in_features
    for h in hidden:
        layers += [nn.Linear(width, h), nn.ReLU(inplace=True), nn.Dropout(dropout)]
        width = h
    return nn.Sequential(*layers), width


def count_parameters(module: nn.Module) -> int:
    """Number of trainable parameters of ``module``."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad)


def fuse_conv_bn(model: nn.Module) -> nn.Module:
    """An inference copy of ``model`` with every :class:`ConvBNAct`'s batch norm folded into its
    convolution (eval-mode statistics), in eval mode; the original is left as it is.

    On this CPU at batch 1 the folded compact two-branch network took half the CPU time
    (6.1 vs 12.2 ms per sketch, 1 thread): the separate norm layers cost as much as the
    convolutions. Outputs agree to float rounding.
    """
    import copy

    fused = copy.deepcopy(model).eval()
    for mod in fused.modules():
        if isinstance(mod, ConvBNAct) and isinstance(mod[1], nn.BatchNorm2d):
            conv, bn = mod[0], mod[1]
            scale = bn.weight / torch.sqrt(bn.running_var + bn.eps)
            out = nn.Conv2d(conv.in_channels, conv.out_channels, conv.kernel_size, conv.stride,
                            conv.padding, groups=conv.groups, bias=True)
            with torch.no_grad():
                out.weight.copy_(conv.weight * scale[:, None, None, None])
                bias = conv.bias if conv.bias is not None else torch.zeros_like(bn.running_mean)
                out.bias.copy_(bn.bias + (bias - bn.running_mean) * scale)
            if conv.weight.is_contiguous(memory_format=torch.channels_last):
                # keep the network's layout: channels-last convolutions run on oneDNN
                out = out.to(memory_format=torch.channels_last)
            mod[0], mod[1] = out, nn.Identity()
    return fused
