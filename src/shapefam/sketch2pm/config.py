"""Training configuration of a sketch -> parameters network (a frozen dataclass, saved as JSON)."""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields, replace

from shapefam.errors import InputError
from shapefam.sketch2pm.augment import AugmentConfig

PRETRAIN_CHOICES = ("none", "imagenet", "tu-berlin")
PHASE_CHOICES = ("classification", "regression", "joint")
SELECT_CHOICES = ("loss", "top1")
# where the regression phase starts: the trained classifier (the thesis's order), the init
# checkpoint's own regression branch, or random weights (a regression network of its own, to
# ship beside a model's classifiers: its classification branch stays untrained)
REGRESSION_STARTS = ("classifier", "checkpoint", "random")


def _is_grid(value) -> bool:
    """A backbone output grid setting: None (the default) or a side of 1 to 8 cells."""
    return value is None or (isinstance(value, int) and not isinstance(value, bool)
                             and 1 <= value <= 8)


@dataclass(frozen=True)
class TrainConfig:
    """Settings of one training run.

    ``epochs`` applies to each phase: a two-branch network trains its classification branch,
    then its regression branch (initialised from the classifier), each up to ``epochs`` epochs
    with early stopping after ``patience`` epochs without improvement of the phase's validation
    metric. Use :meth:`thesis` for the thesis's optimizer (SGD, step rates 0.01 / 0.0001,
    batch 64) and :meth:`fast` for AdamW with a one-cycle schedule.

    ``init_checkpoint`` with ``phases=("regression",)`` retrains only the regression branch of a
    trained two-branch network (its classification branch is kept as it is). The regression
    phase starts from the classifier's weights (the thesis's order) unless ``regression_start``
    is "checkpoint": then it goes on from the checkpoint's own regression branch (fine-tuning
    a trained regressor further instead of training it again).
    """

    ruleset: str = ""                    # checked against the dataset's manifest when set
    backbone: str = "compact"            # networks.BACKBONES key
    architecture: str = "two_branch"     # "two_branch" | "shared"
    pretrain: str = "none"               # "none" | "imagenet" | "tu-berlin"
    pretrain_path: str | None = None     # backbone checkpoint for pretrain="tu-berlin"
    image_size: int | None = None        # None: the backbone's default
    regression_image_size: int | None = None  # the regression trunk's side; None: image_size
    hidden: tuple[int, ...] | None = None  # fully connected widths; None: the backbone's default
    dropout: float = 0.5
    regression_dropout: float | None = None  # the regression trunk's dropout; None: ``dropout``
    regression_pool: int | None = None   # the regression trunk's output grid; None: the backbone's
    classification_pool: int | None = None  # the same for the classification trunk
    optimizer: str = "sgd"               # "sgd" | "adamw"
    lr_classification: float = 0.01
    lr_regression: float = 0.0001
    momentum: float = 0.9
    weight_decay: float = 5e-4
    schedule: str = "constant"           # "constant" | "onecycle"
    epochs: int = 10
    batch_size: int = 64
    patience: int = 3
    # which validation figure picks the classification phase's best epoch (and its early
    # stop): "loss" (the log loss of Eq. 2.5) or "top1" (joint top-1 accuracy). Late in a
    # one-cycle schedule the loss can stall while top-1 still rises (containers at 128 px:
    # loss best at epoch 3 with 96.8 % top-1, 97.3 % at epoch 6).
    select_classification_by: str = "loss"
    val_fraction: float = 0.2
    max_train_rows: int | None = None    # cap the training rows (CPU budget); None: all
    seed: int = 0
    init_checkpoint: str | None = None   # start from these weights (a run's best.pt or a shipped model)
    phases: tuple[str, ...] | None = None  # None: every phase of the architecture
    regression_start: str = "classifier"  # "classifier" | "checkpoint" (its regression branch)
    augment: bool = False
    # stochastic weight averaging (shapefam.sketch2pm.averaging): every ``average_every`` steps
    # from epoch ``average_start`` of each phase (0: the first) the weights join a running mean,
    # and each epoch is judged and kept by that mean (training goes on from its own). 0: off.
    average_every: int = 0
    average_start: int = 0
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
            (self.average_every >= 0, "average_every", ">= 0 (0: no weight averaging)"),
            (self.average_start >= 0, "average_start", ">= 0"),
            (self.patience >= 1, "patience", ">= 1"),
            (self.select_classification_by in SELECT_CHOICES, "select_classification_by",
             f"one of {SELECT_CHOICES}"),
            (0.0 <= self.val_fraction < 1.0, "val_fraction", "in [0, 1)"),
            (0.0 <= self.dropout < 1.0, "dropout", "in [0, 1)"),
            (self.regression_dropout is None or 0.0 <= self.regression_dropout < 1.0,
             "regression_dropout", "None or in [0, 1)"),
            *[(_is_grid(getattr(self, name)), name, "None or an integer in [1, 8]")
              for name in ("regression_pool", "classification_pool")],
            (self.phases is None or (len(self.phases) > 0 and set(self.phases) <= set(PHASE_CHOICES)),
             "phases", f"None or a non-empty subset of {PHASE_CHOICES}"),
            (self.phases is None or "classification" in self.phases or bool(self.init_checkpoint)
             or self.regression_start == "random",
             "init_checkpoint", "set when the classification phase is skipped (the regression "
             "branch starts from a trained classifier; regression_start 'random' starts it "
             "from random weights)"),
            (self.regression_start != "random" or self.phases == ("regression",),
             "phases", "('regression',) when regression_start is 'random' (a regression network "
             "of its own)"),
            (self.regression_start in REGRESSION_STARTS, "regression_start",
             f"one of {REGRESSION_STARTS}"),
            (self.regression_start != "checkpoint" or bool(self.init_checkpoint),
             "init_checkpoint", "set when regression_start is 'checkpoint' (the regression "
             "branch goes on from that checkpoint's)"),
            (self.image_size is None or self.image_size >= 32, "image_size", ">= 32"),
            (self.regression_image_size is None or self.regression_image_size >= 32,
             "regression_image_size", "None or >= 32"),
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
        """AdamW with a one-cycle schedule (converges in far fewer epochs on a CPU), and no
        dropout in the regression branch.

        Retraining the containers regression branch from the trained classifier (14.4k
        sketches at 96 px, batch 32, augmentation, 5 epochs), the validation regression error
        was 19.7% with dropout 0.5 at peak step rate 3e-4 after 16 epochs (the earlier
        setting), and after 5 epochs: 18.8% with dropout 0.1 at 1e-3, 17.8% without dropout at
        1e-3, 16.6% without dropout at 3e-3. Dropout starves a regression output of the
        precision it needs; the classification branch keeps the thesis's 0.5.
        """
        return cls(**{"optimizer": "adamw", "lr_classification": 2e-3, "lr_regression": 3e-3,
                      "regression_dropout": 0.0, "schedule": "onecycle", "batch_size": 64,
                      "augment": True, **overrides})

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
        for key in ("hidden", "phases"):
            if d.get(key) is not None:
                d[key] = tuple(d[key])
        return cls(**d)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1)

    def with_changes(self, **changes) -> "TrainConfig":
        return replace(self, **changes)
