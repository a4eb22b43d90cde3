"""Training configuration of a sketch -> parameters network (a frozen dataclass, saved as JSON)."""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields, replace

from shapefam.errors import InputError
from shapefam.sketch2pm.augment import AugmentConfig

PRETRAIN_CHOICES = ("none", "imagenet", "tu-berlin")


@dataclass(frozen=True)
class TrainConfig:
    """Settings of one training run.

    ``epochs`` applies to each phase: a two-branch network trains its classification branch,
    then its regression branch (initialised from the classifier), each up to ``epochs`` epochs
    with early stopping after ``patience`` epochs without improvement of the phase's validation
    metric. Use :meth:`thesis` for the thesis's optimizer (SGD, step rates 0.01 / 0.0001,
    batch 64) and :meth:`fast` for AdamW with a one-cycle schedule.
    """

    ruleset: str = ""                    # checked against the dataset's manifest when set
    backbone: str = "compact"            # networks.BACKBONES key
    architecture: str = "two_branch"     # "two_branch" | "shared"
    pretrain: str = "none"               # "none" | "imagenet" | "tu-berlin"
    pretrain_path: str | None = None     # backbone checkpoint for pretrain="tu-berlin"
    image_size: int | None = None        # None: the backbone's default
    hidden: tuple[int, ...] | None = None  # fully connected widths; None: the backbone's default
    dropout: float = 0.5
    optimizer: str = "sgd"               # "sgd" | "adamw"
    lr_classification: float = 0.01
    lr_regression: float = 0.0001
    momentum: float = 0.9
    weight_decay: float = 5e-4
    schedule: str = "constant"           # "constant" | "onecycle"
    epochs: int = 10
    batch_size: int = 64
    patience: int = 3
    val_fraction: float = 0.2
    max_train_rows: int | None = None    # cap the training rows (CPU budget); None: all
    seed: int = 0
    augment: bool = False
    augment_config: AugmentConfig = field(default_factory=AugmentConfig)
    num_threads: int = 2

    def __post_init__(self):
        checks = [
            (self.architecture in ("two_branch", "shared"), "architecture", "two_branch or shared"),
            (self.pretrain in PRETRAIN_CHOICES, "pretrain", f"one of {PRETRAIN_CHOICES}"),
            (self.optimizer in ("sgd", "adamw"), "optimizer", "sgd or adamw"),
            (self.schedule in ("constant", "onecycle"), "schedule", "constant or onecycle"),
            (self.epochs >= 1, "epochs", ">= 1"),
            (self.batch_size >= 1, "batch_size", ">= 1"),
            (self.patience >= 1, "patience", ">= 1"),
            (0.0 <= self.val_fraction < 1.0, "val_fraction", "in [0, 1)"),
            (0.0 <= self.dropout < 1.0, "dropout", "in [0, 1)"),
            (self.image_size is None or self.image_size >= 32, "image_size", ">= 32"),
            (self.pretrain != "tu-berlin" or bool(self.pretrain_path), "pretrain_path",
             "set when pretrain is tu-berlin"),
        ]
        for ok, name, want in checks:
            if not ok:
                raise InputError(f"must be {want}, got {getattr(self, name)!r}", field=name)

    @classmethod
    def thesis(cls, **overrides) -> "TrainConfig":
        """The thesis's settings: SGD, step rate 0.01 (classification) / 0.0001 (regression),
        batch 64, weight decay 5e-4, dropout 0.5."""
        return cls(**{"optimizer": "sgd", "lr_classification": 0.01, "lr_regression": 0.0001,
                      "schedule": "constant", "batch_size": 64, **overrides})

    @classmethod
    def fast(cls, **overrides) -> "TrainConfig":
        """AdamW with a one-cycle schedule (converges in far fewer epochs on a CPU).

        The regression phase peaks at a 7x lower step rate than classification (the thesis
        used 100x lower with SGD): fitting 200 containers sketches for 1000 steps, the mean
        regression error on the training sketches was 3.5% at 3e-4, 17% at 1e-3, 24% at 3e-3.
        """
        return cls(**{"optimizer": "adamw", "lr_classification": 2e-3, "lr_regression": 3e-4,
                      "schedule": "onecycle", "batch_size": 64, "augment": True, **overrides})

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "TrainConfig":
        known = {f.name for f in fields(cls)}
        unknown = set(d) - known
        if unknown:
            raise InputError(f"unknown config fields {sorted(unknown)}")
        d = dict(d)
        if isinstance(d.get("augment_config"), dict):
            d["augment_config"] = AugmentConfig(**d["augment_config"])
        if d.get("hidden") is not None:
            d["hidden"] = tuple(d["hidden"])
        return cls(**d)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1)

    def with_changes(self, **changes) -> "TrainConfig":
        return replace(self, **changes)
