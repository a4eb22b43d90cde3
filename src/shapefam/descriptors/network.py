"""The view-based descriptor network (thesis 3.1.3, Fig. 3.1).

Every local view of a surface point goes through one shared image trunk (convolutions, then one
fully connected layer: the thesis pools after AlexNet's fc6, which it found best); the per-view
features are pooled over the views by an element-wise maximum ("max view pooling"; ``"mean"``
is the thesis's weaker alternative), and a learned linear map ``X_p = W Y_p`` reduces the pooled
feature to the descriptor (128-D in the thesis).

The trunk is sized for a CPU (we do not ship AlexNet weights and its 227 px input costs ~50x
more): four stride-2 ``ConvBNAct`` stages on a ``image_size`` grey image, then ``Linear`` to
``feature_dim``. Views are white-background Phong images (1 = paper); the network reads
``1 - view`` so the empty background is zero.

The thesis feeds all ``K x M x L = 36`` views (3 directions x 3 distances x 4 in-plane 90 degree
rotations). The rotations are exact copies of the 9 rendered images
(:func:`shapefam.render.local_views`), so :func:`expand_rotations` makes them on the fly from 9
stored images; :attr:`DescriptorNetConfig.rotations` says how many the network pools over.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn

from shapefam.errors import InputError
from shapefam.nn.blocks import ConvBNAct

__all__ = ["DescriptorNetConfig", "ViewPoolDescriptor", "expand_rotations", "random_rotations"]


@dataclass(frozen=True)
class DescriptorNetConfig:
    """Settings of :class:`ViewPoolDescriptor`.

    Parameters
    ----------
    image_size : int
        Side of each local view (a multiple of 16; the thesis: 227).
    width : int
        Channels of the first convolution (doubled at each of the next three stages).
    feature_dim : int
        Per-view feature size before view pooling (the thesis: fc6, 4096).
    out_dim : int
        Descriptor size (the thesis: 128).
    pooling : str
        ``"max"`` (thesis) or ``"mean"`` view pooling.
    rotations : int
        In-plane 90 degree rotations of each rendered view the network pools over: 4 as in the
        thesis (36 views from 9 images), or 1 (the 9 images as rendered).
    """

    image_size: int = 48
    width: int = 16
    feature_dim: int = 512
    out_dim: int = 128
    pooling: str = "max"
    rotations: int = 1

    def __post_init__(self):
        checks = [
            (isinstance(self.image_size, int) and self.image_size >= 16 and self.image_size % 16 == 0,
             "image_size", "a multiple of 16, at least 16"),
            (isinstance(self.width, int) and self.width >= 1, "width", "a positive integer"),
            (isinstance(self.feature_dim, int) and self.feature_dim >= 1, "feature_dim", "a positive integer"),
            (isinstance(self.out_dim, int) and self.out_dim >= 1, "out_dim", "a positive integer"),
            (self.pooling in ("max", "mean"), "pooling", "'max' or 'mean'"),
            (self.rotations in (1, 2, 4), "rotations", "1, 2 or 4"),
        ]
        for ok, name, what in checks:
            if not ok:
                raise InputError(f"must be {what}, got {getattr(self, name)!r}", field=name)

    def to_dict(self) -> dict:
        return asdict(self)


def expand_rotations(views: torch.Tensor, rotations: int) -> torch.Tensor:
    """(B, V, S, S) -> (B, V * rotations, S, S): each view followed by its copies turned
    counter-clockwise by 90, 180, 270 degrees (the order of :func:`shapefam.render.local_views`)."""
    if rotations == 1:
        return views
    turned = [torch.rot90(views, k, dims=(2, 3)) for k in range(rotations)]
    b, v, s, _ = views.shape
    return torch.stack(turned, dim=2).reshape(b, v * rotations, s, s)


def random_rotations(views: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
    """Each of the (B, V, S, S) views turned by its own random multiple of 90 degrees (training
    augmentation when the network pools over the rendered views only)."""
    k = torch.randint(0, 4, views.shape[:2], generator=generator)
    out = views.clone()
    for turn in (1, 2, 3):
        sel = k == turn
        if sel.any():
            out[sel] = torch.rot90(views[sel], turn, dims=(1, 2))
    return out


class ViewPoolDescriptor(nn.Module):
    """Local views of a point -> descriptor: shared trunk, view pooling, linear reduction.

    ``forward`` takes ``(B, V, S, S)`` float views in [0, 1] (1 = paper), the V rendered images
    of each point, and returns ``(B, out_dim)`` descriptors.
    """

    def __init__(self, config: DescriptorNetConfig = DescriptorNetConfig()):
        super().__init__()
        self.config = config
        w, s = config.width, config.image_size
        self.trunk = nn.Sequential(
            ConvBNAct(1, w, 5, 2), ConvBNAct(w, 2 * w, 3, 2),
            ConvBNAct(2 * w, 4 * w, 3, 2), ConvBNAct(4 * w, 8 * w, 3, 2),
            nn.Flatten(), nn.Linear(8 * w * (s // 16) ** 2, config.feature_dim), nn.ReLU(inplace=True))
        # X_p = W Y_p: a plain linear map, no bias (the thesis's dimensionality reduction)
        self.reduce = nn.Linear(config.feature_dim, config.out_dim, bias=False)

    def view_features(self, views: torch.Tensor) -> torch.Tensor:
        """(B, V, S, S) -> (B, V', feature_dim), V' = V x rotations."""
        s = self.config.image_size
        if views.ndim != 4 or views.shape[2:] != (s, s):
            raise InputError(f"expected (points, views, {s}, {s}) images, got {tuple(views.shape)}",
                             field="views")
        x = expand_rotations(views, self.config.rotations)
        b, v = x.shape[:2]
        y = self.trunk((1.0 - x).reshape(b * v, 1, s, s))
        return y.reshape(b, v, -1)

    def forward(self, views: torch.Tensor) -> torch.Tensor:
        y = self.view_features(views)
        pooled = y.max(dim=1).values if self.config.pooling == "max" else y.mean(dim=1)
        return self.reduce(pooled)
