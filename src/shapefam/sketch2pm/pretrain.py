"""Sketch-domain pre-training: classify TU-Berlin sketches (250 categories) with a trunk,
then reuse its backbone (and fully connected layers, when their sizes match) to start a
sketch -> parameters network (``TrainConfig(pretrain="tu-berlin", pretrain_path=...)``).

The data folder is ``$SHAPEFAM_DATA/tu-berlin`` (default ``../shared/data/tu-berlin`` beside
the repository): one sub-folder per category holding PNG sketches.
"""
from __future__ import annotations

import logging
import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch
from torch import nn

from shapefam.errors import InputError
from shapefam.nn.checkpoint import save_checkpoint
from shapefam.sketch2pm.networks import BACKBONES, Trunk, _head
from shapefam.sketch2pm.preprocess import DEFAULT_STROKE_WIDTH, preprocess_sketch
from shapefam.sketch2pm.train import (PRETRAIN_KIND, _batches, images_to_input, make_optimizer,
                                      optimizer_step)

log = logging.getLogger(__name__)


def data_root() -> Path:
    """``$SHAPEFAM_DATA`` or ``../shared/data`` beside the repository."""
    env = os.environ.get("SHAPEFAM_DATA")
    return Path(env) if env else Path(__file__).resolve().parents[3].parent / "shared" / "data"


@dataclass(frozen=True)
class PretrainConfig:
    backbone: str = "compact"
    image_size: int | None = None
    hidden: tuple[int, ...] | None = None
    dropout: float = 0.5
    optimizer: str = "adamw"
    schedule: str = "onecycle"
    lr: float = 2e-3
    momentum: float = 0.9
    weight_decay: float = 5e-4
    epochs: int = 10
    batch_size: int = 64
    categories: int | None = None       # first N categories (sorted); None: all
    per_category: int | None = None     # first N sketches per category; None: all
    val_fraction: float = 0.1
    stroke_width: int = DEFAULT_STROKE_WIDTH
    seed: int = 0
    num_threads: int = 2


def load_tu_berlin(root: str | os.PathLike, size: int, *, categories: int | None = None,
                   per_category: int | None = None, stroke_width: int = DEFAULT_STROKE_WIDTH,
                   progress: Callable = lambda it, **_: it):
    """Read and preprocess TU-Berlin sketches.

    Returns
    -------
    images : (N, size, size) uint8
    labels : (N,) int64
    names : list of str
        Category names, in label order.
    """
    root = Path(root)
    if not root.is_dir():
        raise InputError("TU-Berlin folder not found (set SHAPEFAM_DATA)", path=root)
    names = sorted(p.name for p in root.iterdir() if p.is_dir())[:categories]
    if not names:
        raise InputError("no category folders", path=root)
    files = []
    for label, name in enumerate(names):
        pngs = sorted((root / name).glob("*.png"), key=lambda p: (len(p.stem), p.stem))
        files += [(f, label) for f in pngs[:per_category]]
    images = np.empty((len(files), size, size), np.uint8)
    for i, (f, _) in enumerate(progress(files, total=len(files), desc="TU-Berlin")):
        images[i] = preprocess_sketch(f, size, stroke_width=stroke_width)
    return images, np.array([lab for _, lab in files], np.int64), names


class _Classifier(nn.Module):
    def __init__(self, config: PretrainConfig, num_classes: int):
        super().__init__()
        hidden = config.hidden or BACKBONES[config.backbone].default_hidden
        self.trunk = Trunk(config.backbone, tuple(hidden), config.dropout)
        self.head = _head(self.trunk.out_features, num_classes)

    def forward(self, x):
        return self.head(self.trunk(x))


def pretrain_tu_berlin(config: PretrainConfig, out_path: str | os.PathLike, *,
                       root: str | os.PathLike | None = None,
                       progress: Callable = lambda it, **_: it) -> dict:
    """Train a TU-Berlin classifier and save its trunk as a backbone checkpoint at ``out_path``.

    Returns the metrics dict (per-epoch train loss, validation accuracy, seconds) that is also
    stored in the checkpoint.
    """
    if config.backbone not in BACKBONES:
        raise InputError(f"unknown backbone {config.backbone!r}", field="backbone")
    size = config.image_size or BACKBONES[config.backbone].default_image_size
    images, labels, names = load_tu_berlin(Path(root) if root else data_root() / "tu-berlin", size,
                                           categories=config.categories,
                                           per_category=config.per_category,
                                           stroke_width=config.stroke_width, progress=progress)
    rng = np.random.default_rng(config.seed)
    order = rng.permutation(len(labels))
    n_val = int(round(config.val_fraction * len(labels)))
    val, tr = order[:n_val], order[n_val:]
    threads = torch.get_num_threads()
    torch.set_num_threads(config.num_threads)
    history = []
    t_start = time.perf_counter()
    try:
        with torch.random.fork_rng():
            torch.manual_seed(config.seed)
            # channels-last as build_model's networks: oneDNN convolutions, faster on a CPU
            model = _Classifier(config, len(names)).to(memory_format=torch.channels_last)
            gen = torch.Generator().manual_seed(config.seed)
            steps = math.ceil(len(tr) / config.batch_size)
            opt, sched = make_optimizer(model.parameters(), config.lr, config, steps * config.epochs)
            for epoch in range(config.epochs):
                model.train()
                t0, total = time.perf_counter(), 0.0
                for idx in progress(_batches(len(tr), config.batch_size, gen), total=steps,
                                    desc=f"pretrain {epoch + 1}/{config.epochs}"):
                    rows = tr[idx]
                    logits = model(images_to_input(images[rows], size))
                    loss = nn.functional.cross_entropy(logits, torch.from_numpy(labels[rows]))
                    optimizer_step(loss, opt, sched)
                    total += float(loss.detach()) * len(rows)
                record = {"epoch": epoch + 1, "train_loss": total / max(len(tr), 1),
                          "seconds": time.perf_counter() - t0}
                if len(val):
                    model.eval()
                    with torch.no_grad():
                        correct = sum(int((model(images_to_input(images[val[i:i + 256]], size))
                                           .argmax(1).numpy() == labels[val[i:i + 256]]).sum())
                                      for i in range(0, len(val), 256))
                    record["val_accuracy"] = correct / len(val)
                history.append(record)
                log.info("pretrain epoch %d: %s", epoch + 1, record)
    finally:
        torch.set_num_threads(threads)
    metrics = {"epochs": history, "seconds": time.perf_counter() - t_start,
               "train_rows": int(len(tr)), "val_rows": int(len(val)), "categories": len(names)}
    cfg = asdict(config)
    save_checkpoint(out_path, {"kind": PRETRAIN_KIND, "backbone": config.backbone,
                               "image_size": size, "config": cfg, "categories": names,
                               "backbone_state": model.trunk.backbone.state_dict(),
                               "fc_state": model.trunk.fc.state_dict(), "metrics": metrics})
    return metrics
