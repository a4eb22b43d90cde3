"""Sketch -> procedural-parameter networks (thesis section 2.3.1, appendix B).

Input: ``(B, 1, S, S)`` float ink maps in [0, 1] (1 = ink, 0 = paper). Every network returns a
:class:`ModelOutput` with ``continuous`` ``(B, C)`` sigmoid values (Eq. 2.2) and ``discrete``, a
list of ``(B, n_r)`` logits, one per discrete parameter (softmax of Eq. 2.3 applied by the loss
or by :func:`discrete_probabilities`).

Backbones (``BACKBONES`` registry):

* ``compact`` — ours, for a 2-core CPU: a small ResNet-style CNN for 96-128 px.
* ``alexnet`` — the thesis's AlexNet-style layers, 1-channel 227 x 227 input (appendix B).
* ``efficientnet_lite0`` — EfficientNet-Lite0; can start from ImageNet weights.

Heads: :class:`TwoBranchNet` (the thesis: separate regression and classification sub-networks;
the regression one is initialised from the trained classification one) and
:class:`SharedTrunkNet` (one trunk, both heads).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import NamedTuple

import torch
import torch.nn.functional as F
from torch import nn

from shapefam.errors import InputError
from shapefam.nn.blocks import BasicResidual, ConvBNAct, mlp
from shapefam.nn.efficientnet_lite import EfficientNetLite0


class ModelOutput(NamedTuple):
    continuous: torch.Tensor          # (B, C) in (0, 1)
    discrete: list[torch.Tensor]      # R tensors (B, n_r) of logits


# ---------------------------------------------------------------------------------------------
# backbones: (B, 1, S, S) ink -> (B, F)


class CompactBackbone(nn.Module):
    """A small ResNet-style CNN for 1-channel sketches (our CPU default).

    A stride-2 stem, then per stage a stride-2 3x3 conv and, from the second stage on, one
    basic residual block (/32 in all). Plain 3x3 convolutions rather than depthwise-separable
    ones: on this CPU (oneDNN) they measured ~3x faster at batch 1 and ~1.7x faster to train
    for the same widths. A ``pool x pool`` average pool keeps coarse layout (where the parts
    are matters for proportions), giving ``pool**2 * widths[-1]`` features.
    """

    default_image_size = 112
    default_hidden = (256,)

    def __init__(self, widths: tuple[int, ...] = (24, 32, 64, 128, 256), pool: int = 2,
                 in_channels: int = 1):
        super().__init__()
        stem, *stages = widths
        layers: list[nn.Module] = [ConvBNAct(in_channels, stem, 3, 2)]
        ch = stem
        for i, w in enumerate(stages):
            layers.append(ConvBNAct(ch, w, 3, 2))
            if i > 0:
                layers.append(BasicResidual(w))
            ch = w
        self.features = nn.Sequential(*layers)
        self.pool = nn.AdaptiveAvgPool2d(pool)
        self.out_features = pool * pool * ch

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.pool(self.features(x)).flatten(1)


class AlexNetBackbone(nn.Module):
    """AlexNet-style convolution layers of appendix B on a 1-channel 227 x 227 image.

    conv1 96 11x11/4, ReLU, LRN, max-pool 3/2; conv2 256 5x5 (2 groups: 5x5x48 filters), ReLU,
    LRN, max-pool; conv3 384 3x3x256; conv4 384 3x3x192 (2 groups); conv5 256 3x3x192
    (2 groups), max-pool -> 256 x 6 x 6. The appendix says 384 filters for conv5 but also that
    the layers follow AlexNet [64], whose conv5 has 256; we follow AlexNet. LRN: size 5,
    alpha 1e-4, beta 0.75, k 2 (the appendix's alpha=2.0 is AlexNet's k). The two 4096-node
    fully connected layers with dropout 0.5 belong to the trunk (``default_hidden``).
    """

    default_image_size = 227
    default_hidden = (4096, 4096)

    def __init__(self):
        super().__init__()
        lrn = lambda: nn.LocalResponseNorm(5, alpha=1e-4, beta=0.75, k=2.0)  # noqa: E731
        self.features = nn.Sequential(
            nn.Conv2d(1, 96, 11, 4), nn.ReLU(inplace=True), lrn(), nn.MaxPool2d(3, 2),
            nn.Conv2d(96, 256, 5, padding=2, groups=2), nn.ReLU(inplace=True), lrn(),
            nn.MaxPool2d(3, 2),
            nn.Conv2d(256, 384, 3, padding=1), nn.ReLU(inplace=True),
            nn.Conv2d(384, 384, 3, padding=1, groups=2), nn.ReLU(inplace=True),
            nn.Conv2d(384, 256, 3, padding=1, groups=2), nn.ReLU(inplace=True),
            nn.MaxPool2d(3, 2),
        )
        # 227 -> 6x6; other sizes are pooled to 6x6 so fc6 keeps AlexNet's 9216 inputs
        self.pool = nn.AdaptiveMaxPool2d(6)
        self.out_features = 256 * 6 * 6

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.pool(self.features(x)).flatten(1)


class EfficientNetLite0Backbone(nn.Module):
    """EfficientNet-Lite0 on a sketch; paper is shown as white (+1) and ink as black (-1), the
    way its ImageNet weights saw photos normalized to [-1, 1]."""

    default_image_size = 128
    default_hidden = (256,)

    def __init__(self):
        super().__init__()
        self.net = EfficientNetLite0(in_channels=1)
        self.out_features = self.net.out_features

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(1.0 - 2.0 * x)


BACKBONES: dict[str, type[nn.Module]] = {
    "compact": CompactBackbone,
    "alexnet": AlexNetBackbone,
    "efficientnet_lite0": EfficientNetLite0Backbone,
}


def make_backbone(name: str, pool: int | None = None) -> nn.Module:
    """Build a backbone by registry name; ``pool`` sets the compact backbone's output grid."""
    if name not in BACKBONES:
        raise InputError(f"unknown backbone {name!r} (choose from {sorted(BACKBONES)})", field="backbone")
    if pool is None:
        return BACKBONES[name]()
    if name != "compact":
        raise InputError(f"the output grid is a setting of the compact backbone only, not {name!r}",
                         field="pool")
    return CompactBackbone(pool=int(pool))


# ---------------------------------------------------------------------------------------------
# trunks and heads


def load_matching(module: nn.Module, state: dict) -> None:
    """Load the tensors of ``state`` whose shapes match ``module``'s; the others keep theirs."""
    mine = module.state_dict()
    mine.update({k: v for k, v in state.items() if k in mine and mine[k].shape == v.shape})
    module.load_state_dict(mine)


class Trunk(nn.Module):
    """Backbone then fully connected ReLU layers with dropout: a sketch's feature vector h_L."""

    def __init__(self, backbone: str, hidden: tuple[int, ...], dropout: float,
                 pool: int | None = None):
        super().__init__()
        self.backbone = make_backbone(backbone, pool)
        self.fc, self.out_features = mlp(self.backbone.out_features, tuple(hidden), dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc(self.backbone(x))


def _head(in_features: int, out_features: int) -> nn.Linear:
    # thesis: regression/classification weights start from N(0, 0.01), biases 0
    layer = nn.Linear(in_features, out_features)
    nn.init.normal_(layer.weight, 0.0, 0.01)
    nn.init.zeros_(layer.bias)
    return layer


@dataclass(frozen=True)
class ModelSpec:
    """Everything needed to rebuild a network (stored in checkpoints)."""

    architecture: str                 # "two_branch" | "shared"
    backbone: str                     # a BACKBONES key
    num_continuous: int
    discrete_sizes: tuple[int, ...]
    image_size: int
    hidden: tuple[int, ...] | None = None   # None: the backbone's default
    dropout: float = 0.5
    # output grid of each trunk's compact backbone (None: its default, 2 x 2); a finer grid
    # keeps where the strokes are, which proportions depend on
    regression_pool: int | None = None
    classification_pool: int | None = None
    # side of the drawing the regression trunk reads (None: image_size). The input is always
    # image_size; a smaller regression side is an area-downsampled copy, so a fine classifier
    # can sit beside a coarser regression branch trained on coarser drawings
    regression_image_size: int | None = None

    def branch_image_size(self, branch: str) -> int:
        """The input side one branch ("regression" or "classification") reads."""
        if branch == "regression" and self.regression_image_size is not None:
            return int(self.regression_image_size)
        return int(self.image_size)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "ModelSpec":
        d = dict(d)
        d["discrete_sizes"] = tuple(d["discrete_sizes"])
        if d.get("hidden") is not None:
            d["hidden"] = tuple(d["hidden"])
        return cls(**d)

    def resolved_hidden(self) -> tuple[int, ...]:
        if self.hidden is not None:
            return tuple(self.hidden)
        if self.backbone not in BACKBONES:
            raise InputError(f"unknown backbone {self.backbone!r}", field="backbone")
        return tuple(BACKBONES[self.backbone].default_hidden)


class _Heads(nn.Module):
    def __init__(self, features: int, num_continuous: int, discrete_sizes: tuple[int, ...]):
        super().__init__()
        self.discrete_sizes = tuple(int(n) for n in discrete_sizes)
        self.regression = _head(features, num_continuous) if num_continuous else None
        self.classification = _head(features, sum(self.discrete_sizes)) if self.discrete_sizes else None
        self.num_continuous = num_continuous

    def continuous(self, h: torch.Tensor) -> torch.Tensor:
        if self.regression is None:
            return h.new_zeros((h.shape[0], 0))
        return torch.sigmoid(self.regression(h))

    def discrete(self, h: torch.Tensor) -> list[torch.Tensor]:
        if self.classification is None:
            return []
        return list(torch.split(self.classification(h), self.discrete_sizes, dim=1))


class TwoBranchNet(nn.Module):
    """The thesis's network: a regression sub-network and a classification sub-network with the
    same layers but their own weights (Fig. 2.1).

    ``forward(x, branches=("regression", "classification"))``; a branch left out returns an
    empty ``continuous`` (B, 0) or an empty ``discrete`` list, and costs nothing.
    """

    def __init__(self, spec: ModelSpec):
        super().__init__()
        self.spec = spec
        hidden = spec.resolved_hidden()
        self.regression_trunk = (Trunk(spec.backbone, hidden, spec.dropout, spec.regression_pool)
                                 if spec.num_continuous else None)
        self.classification_trunk = (Trunk(spec.backbone, hidden, spec.dropout, spec.classification_pool)
                                     if spec.discrete_sizes else None)
        width = (self.regression_trunk or self.classification_trunk).out_features
        self.heads = _Heads(width, spec.num_continuous, spec.discrete_sizes)

    def forward(self, x: torch.Tensor, branches=("regression", "classification")) -> ModelOutput:
        cont = x.new_zeros((x.shape[0], 0))
        disc: list[torch.Tensor] = []
        if "regression" in branches and self.regression_trunk is not None:
            cont = self.heads.continuous(self.regression_trunk(self._regression_input(x)))
        if "classification" in branches and self.classification_trunk is not None:
            disc = self.heads.discrete(self.classification_trunk(x))
        return ModelOutput(cont, disc)

    def _regression_input(self, x: torch.Tensor) -> torch.Tensor:
        side = self.spec.regression_image_size
        if side is None or x.shape[-1] == side:
            return x
        # area averaging: on the containers test set a 96 px network reads 128 px drawings
        # reduced this way as well as its own 96 px drawings (regression 13.15 % vs 13.16 %)
        return F.interpolate(x, size=(side, side), mode="area")

    def branch_parameters(self, branch: str) -> list[nn.Parameter]:
        """Trainable parameters of one branch (trunk + its head layer)."""
        trunk = self.regression_trunk if branch == "regression" else self.classification_trunk
        head = self.heads.regression if branch == "regression" else self.heads.classification
        return [p for m in (trunk, head) if m is not None for p in m.parameters()]

    def init_regression_from_classification(self) -> None:
        """Copy the classification trunk (conv + fully connected layers) into the regression
        trunk: the thesis fine-tunes regression starting from the fine-tuned classifier. With
        another output grid (``regression_pool``) the first fully connected layer has another
        input width and keeps its random start; everything else is copied."""
        if self.regression_trunk is not None and self.classification_trunk is not None:
            load_matching(self.regression_trunk, self.classification_trunk.state_dict())

    def trunks(self) -> list[Trunk]:
        return [t for t in (self.regression_trunk, self.classification_trunk) if t is not None]


class SharedTrunkNet(nn.Module):
    """One trunk feeding both the regression and the classification layer (half the cost)."""

    def __init__(self, spec: ModelSpec):
        super().__init__()
        for name in ("regression_pool", "classification_pool", "regression_image_size"):
            if getattr(spec, name) is not None:
                raise InputError(f"{name} is a setting of the two-branch network (the shared "
                                 "trunk has one backbone for both outputs)", field=name)
        self.spec = spec
        self.trunk = Trunk(spec.backbone, spec.resolved_hidden(), spec.dropout)
        self.heads = _Heads(self.trunk.out_features, spec.num_continuous, spec.discrete_sizes)

    def forward(self, x: torch.Tensor, branches=("regression", "classification")) -> ModelOutput:
        h = self.trunk(x)
        cont = self.heads.continuous(h) if "regression" in branches else x.new_zeros((x.shape[0], 0))
        disc = self.heads.discrete(h) if "classification" in branches else []
        return ModelOutput(cont, disc)

    def branch_parameters(self, branch: str) -> list[nn.Parameter]:
        return list(self.parameters())

    def trunks(self) -> list[Trunk]:
        return [self.trunk]


ARCHITECTURES: dict[str, type[nn.Module]] = {"two_branch": TwoBranchNet, "shared": SharedTrunkNet}


def build_model(spec: ModelSpec) -> nn.Module:
    """Build a network from its spec (random weights)."""
    if spec.architecture not in ARCHITECTURES:
        raise InputError(f"unknown architecture {spec.architecture!r} (choose from "
                         f"{sorted(ARCHITECTURES)})", field="architecture")
    if spec.num_continuous < 0 or any(n < 1 for n in spec.discrete_sizes):
        raise InputError("num_continuous must be >= 0 and every discrete size >= 1")
    if spec.num_continuous == 0 and not spec.discrete_sizes:
        raise InputError("a model needs continuous or discrete parameters")
    side = spec.regression_image_size
    if side is not None and not 32 <= side <= spec.image_size:
        raise InputError(f"must be between 32 and image_size ({spec.image_size}), got {side!r}",
                         field="regression_image_size")
    # Channels-last weights: at batch 1 PyTorch sends small contiguous convolutions down its
    # slow im2col path, channels-last ones to oneDNN. Same outputs (to float rounding); on this
    # CPU the compact network answers a sketch ~1.8x faster and trains ~1.3x faster.
    return ARCHITECTURES[spec.architecture](spec).to(memory_format=torch.channels_last)


def discrete_probabilities(output: ModelOutput) -> list[torch.Tensor]:
    """Softmax (Eq. 2.3) of each discrete parameter's logits: R tensors (B, n_r)."""
    return [torch.softmax(z, dim=1) for z in output.discrete]


class ClassifierEnsemble(nn.Module):
    """Trained networks of one rule set read together: the discrete probabilities are the mean
    of every member's (each member reads the input area-reduced to its own side), the
    continuous parameters are the first member's.

    Shipped for containers and trees, a 128 px classifier beside the 96 px one: containers
    held-out top-1 97.1 % against 97.2 % (128 px alone) and 95.9 % (96 px alone), on TU-Berlin
    sketches within noise of the 96 px one where the 128 px one alone was worse; trees 84.9 %
    against 81.1 % (docs/sketch2pm.md). ``spec`` is the first member's (the input side the
    ensemble reads); it is not trained as a whole.
    """

    def __init__(self, members: list[nn.Module]):
        super().__init__()
        if len(members) < 2:
            raise InputError("an ensemble needs at least two networks", field="members")
        first = members[0]
        for i, m in enumerate(members[1:], 1):
            if tuple(m.spec.discrete_sizes) != tuple(first.spec.discrete_sizes):
                raise InputError(f"member {i} has other discrete parameters "
                                 f"({m.spec.discrete_sizes} vs {first.spec.discrete_sizes})",
                                 field="members")
            if m.spec.image_size > first.spec.image_size:
                raise InputError(f"member {i} reads {m.spec.image_size} px, more than the first "
                                 f"member's {first.spec.image_size} px input", field="members")
        self.members = nn.ModuleList(members)
        self.spec = first.spec

    @property
    def classification_trunk(self):
        return getattr(self.members[0], "classification_trunk", None)

    def trunks(self) -> list[Trunk]:
        return self.members[0].trunks()

    def forward(self, x: torch.Tensor, branches=("regression", "classification")) -> ModelOutput:
        out = self.members[0](x, branches)
        if "classification" not in branches or not out.discrete:
            return out
        sums = [torch.softmax(z, dim=1) for z in out.discrete]
        for m in self.members[1:]:
            side = m.spec.image_size
            xm = x if x.shape[-1] == side else F.interpolate(x, size=(side, side), mode="area")
            for s, z in zip(sums, m(xm, ("classification",)).discrete):
                s.add_(torch.softmax(z, dim=1))
        # log of the mean probability: a softmax of it (discrete_probabilities) gives the mean
        n = len(self.members)
        return ModelOutput(out.continuous, [torch.log(s / n) for s in sums])
