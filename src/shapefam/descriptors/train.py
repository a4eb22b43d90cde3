"""Siamese training of the descriptor network with the contrastive loss (thesis 3.1.4, Eq. 3.2).

    L(w) = sum_{(a,b) in C} D^2(X_a, X_b) + sum_{(a,c) not in C} max(m - D(X_a, X_c), 0)^2 + lambda ||w||^2

Each step takes ``batch_pairs`` corresponding pairs (:mod:`shapefam.descriptors.pairs`) and as
many non-corresponding ones, as the thesis does (32 + 32). The thesis does not say how it drew
the non-corresponding ones; two ways (``negatives``):

* ``"random"``: for each of ``batch_pairs`` further pairs (a, b), a sample ``c`` of b's shape
  lying farther than ``negative_distance`` (a fraction of the shape's bounding-box diagonal) from
  b: a neighbour of the match is not a wrong answer worth pushing away. Most such pairs are
  already far apart in descriptor space, so they teach little.
* ``"hardest"`` (default): no extra points; for each corresponding pair (a_i, b_i) of the batch,
  the nearest b_j (j != i) in descriptor space is a_i's non-corresponding partner, as in
  HardNet (Mishchuk et al. 2017). Same loss, same number of pairs, half the images per step.
  Another pair's b_j is a different surface point (on another shape, or farther than
  ``negative_distance`` from b_i on the same shape; closer ones are skipped).

Margin m = 1, lambda = 5e-4 (as L2 weight decay in Adam), Adam updates, as in the thesis; the
thesis gives no step size (``lr``, decayed to zero along a cosine with ``schedule="cosine"``).

A run folder holds ``config.json``, ``checkpoints/last.pt`` (weights, optimizer, step, random
states: ``train`` resumes from it), ``metrics.json`` (one row per evaluation on the validation
view set: the loss and CMC / accuracy figures of :mod:`shapefam.descriptors.evaluate`) and
``model.pt``, the best network so far by validation CMC at rank 10 (what
:func:`shapefam.descriptors.describe.load_describer` reads). Training stops after ``steps``
steps or when ``patience`` evaluations in a row brought no improvement.
"""
from __future__ import annotations

import json
import logging
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from shapefam.descriptors.network import DescriptorNetConfig, ViewPoolDescriptor, random_rotations
from shapefam.errors import InputError
from shapefam.io.atomic import atomic_open
from shapefam.nn.checkpoint import load_checkpoint, save_checkpoint

log = logging.getLogger(__name__)

__all__ = ["DescriptorTrainConfig", "contrastive_loss", "hardest_negative_loss", "describe_views",
           "train_descriptors",
           "SELECT_METRIC"]

SELECT_METRIC = "cmc@10"


@dataclass(frozen=True)
class DescriptorTrainConfig:
    """Settings of a descriptor training run (see the module docstring)."""

    steps: int = 1600
    batch_pairs: int = 64
    lr: float = 1e-3
    weight_decay: float = 5e-4
    margin: float = 1.0
    negative_distance: float = 0.1
    negatives: str = "hardest"
    schedule: str = "cosine"
    augment: bool = True
    eval_every: int = 200
    patience: int = 4
    seed: int = 0
    threads: int | None = None
    net: DescriptorNetConfig = field(default_factory=DescriptorNetConfig)

    def __post_init__(self):
        if isinstance(self.net, dict):
            object.__setattr__(self, "net", DescriptorNetConfig(**self.net))
        for name in ("steps", "batch_pairs", "eval_every", "patience"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise InputError(f"must be a positive integer, got {v!r}", field=name)
        for name in ("lr", "margin", "negative_distance"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise InputError(f"must be a positive number, got {v!r}", field=name)
        if self.negatives not in ("hardest", "random"):
            raise InputError(f"must be 'hardest' or 'random', got {self.negatives!r}", field="negatives")
        if self.schedule not in ("cosine", "constant"):
            raise InputError(f"must be 'cosine' or 'constant', got {self.schedule!r}", field="schedule")
        if not (np.isfinite(self.weight_decay) and self.weight_decay >= 0):
            raise InputError(f"must be >= 0, got {self.weight_decay!r}", field="weight_decay")

    def to_dict(self) -> dict:
        return asdict(self)


def contrastive_loss(x_a: torch.Tensor, x_b: torch.Tensor, same: torch.Tensor, margin: float = 1.0) -> torch.Tensor:
    """Eq. 3.2 without the weight term, averaged over the pairs.

    ``x_a, x_b`` are (P, d) descriptors, ``same`` (P,) bool: corresponding or not.
    """
    d2 = ((x_a - x_b) ** 2).sum(dim=1)
    d = torch.sqrt(d2 + 1e-12)  # the epsilon keeps the gradient finite at D = 0
    return torch.where(same, d2, torch.clamp(margin - d, min=0.0) ** 2).mean()


def hardest_negative_loss(x_a: torch.Tensor, x_b: torch.Tensor, blocked: torch.Tensor,
                          margin: float = 1.0) -> torch.Tensor:
    """Eq. 3.2 over P corresponding pairs (x_a[i], x_b[i]) and, as the P non-corresponding pairs,
    each x_a[i] with its nearest x_b[j] not ``blocked[i, j]`` (the pairs averaged, as in
    :func:`contrastive_loss`)."""
    d2 = torch.cdist(x_a, x_b).pow(2)
    pos = torch.diagonal(d2)
    far = d2.masked_fill(blocked, float("inf")).min(dim=1).values
    finite = torch.isfinite(far)
    neg = torch.clamp(margin - torch.sqrt(far[finite] + 1e-12), min=0.0) ** 2
    return torch.cat([pos, neg]).mean()


def _as_float(views: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(views)).float().div_(255.0)


@torch.no_grad()
def describe_views(model: ViewPoolDescriptor, views: np.ndarray, *, batch: int = 64) -> np.ndarray:
    """(n, V, S, S) uint8 views -> (n, out_dim) float32 descriptors (the model in eval mode)."""
    was_training = model.training
    model.eval()
    try:
        out = [model(_as_float(views[i:i + batch])).numpy() for i in range(0, len(views), batch)]
    finally:
        model.train(was_training)
    d = model.config.out_dim
    return np.concatenate(out, axis=0).astype(np.float32) if out else np.zeros((0, d), np.float32)


def _validate(model, shapes, feature_symmetry) -> dict:
    from shapefam.descriptors.evaluate import candidate_views, score_descriptors, summary

    descs = [describe_views(model, candidate_views(s)) for s in shapes]
    return summary(score_descriptors(shapes, descs, feature_symmetry=feature_symmetry))


class _Batcher:
    """Draws the views of positive and negative pairs from an in-memory view set."""

    def __init__(self, shapes, pairs, config: DescriptorTrainConfig, rng: np.random.Generator):
        self.views = np.concatenate([s.views for s in shapes], axis=0)
        sizes = np.array([len(s.views) for s in shapes])
        self.offset = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        self.sizes = sizes
        self.points = [s.points for s in shapes]
        self.radius = np.array([config.negative_distance * s.diagonal for s in shapes])
        self.pairs = pairs
        self.config = config
        self.rng = rng

    def _negatives(self, shape_b: np.ndarray, index_b: np.ndarray) -> np.ndarray:
        """A sample of each shape farther than the negative radius from the given sample."""
        out = np.empty(len(shape_b), np.int64)
        for r, (b, j) in enumerate(zip(shape_b, index_b)):
            pts = self.points[b]
            for _ in range(32):
                c = int(self.rng.integers(self.sizes[b]))
                if np.linalg.norm(pts[c] - pts[j]) > self.radius[b]:
                    break
            out[r] = c
        return out

    def positives(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Views of ``batch_pairs`` corresponding pairs (a's, then b's) and the (P, P) bool mask of
        the b_j that may not serve as a_i's negative (b_i itself and b_j near b_i on its shape)."""
        p, n = self.pairs, self.config.batch_pairs
        pos = self.rng.integers(len(p), size=n)
        first = self.offset[p.shape_a[pos]] + p.index_a[pos]
        second = self.offset[p.shape_b[pos]] + p.index_b[pos]
        sb, jb = p.shape_b[pos], p.index_b[pos]
        blocked = np.eye(n, dtype=bool)
        for i in range(n):
            same = np.flatnonzero(sb == sb[i])
            near = np.linalg.norm(self.points[sb[i]][jb[same]] - self.points[sb[i]][jb[i]], axis=1)
            blocked[i, same[near <= self.radius[sb[i]]]] = True
        views = _as_float(self.views[np.concatenate([first, second])])
        return views, torch.from_numpy(blocked)

    def batch(self) -> tuple[torch.Tensor, torch.Tensor]:
        p, n = self.pairs, self.config.batch_pairs
        pos = self.rng.integers(len(p), size=n)
        neg = self.rng.integers(len(p), size=n)
        neg_c = self._negatives(p.shape_b[neg], p.index_b[neg])
        first = np.concatenate([self.offset[p.shape_a[pos]] + p.index_a[pos],
                                self.offset[p.shape_a[neg]] + p.index_a[neg]])
        second = np.concatenate([self.offset[p.shape_b[pos]] + p.index_b[pos],
                                 self.offset[p.shape_b[neg]] + neg_c])
        views = _as_float(self.views[np.concatenate([first, second])])
        same = torch.from_numpy(np.concatenate([np.ones(n, bool), np.zeros(n, bool)]))
        return views, same


def _write_json(path: Path, obj) -> None:
    with atomic_open(path, "w", encoding="utf-8") as fh:
        json.dump(obj, fh, indent=2)


def train_descriptors(run_dir, train_shapes, pairs, val_shapes, *, family: str, view_config: dict,
                      config: DescriptorTrainConfig = DescriptorTrainConfig(),
                      progress: Callable | None = None) -> dict:
    """Train (or resume) a descriptor network in ``run_dir``; returns the best validation row.

    Parameters
    ----------
    train_shapes, val_shapes : list of :class:`shapefam.descriptors.views.ShapeViews`
    pairs : :class:`shapefam.descriptors.pairs.PairSet` over ``train_shapes``
    family : str
        Recorded in the model file (and gives the feature-point symmetry for validation).
    view_config : dict
        The view set's settings (:meth:`ViewSetConfig.to_dict`), stored with the model so
        descriptors of new shapes are computed from views made the same way.
    """
    from shapefam.datasets.families import FAMILIES

    run = Path(run_dir)
    (run / "checkpoints").mkdir(parents=True, exist_ok=True)
    cfg_path = run / "config.json"
    record = {"train": config.to_dict(), "family": family, "views": view_config}
    if cfg_path.exists():
        old = json.loads(cfg_path.read_text())
        if old.get("train", {}).get("net") != record["train"]["net"] or old.get("views") != view_config:
            raise InputError("the run folder holds a run with another network or view set; use a new folder",
                             field=str(run))
    else:
        _write_json(cfg_path, record)
    if len(val_shapes) < 2:
        raise InputError("need at least two validation shapes", field="val_shapes")
    if config.net.image_size != view_config.get("image_size"):
        raise InputError(f"the network reads {config.net.image_size} px views, the view set has "
                         f"{view_config.get('image_size')} px", field="image_size")
    if config.threads:
        torch.set_num_threads(int(config.threads))
    torch.manual_seed(config.seed)
    model = ViewPoolDescriptor(config.net)
    opt = torch.optim.Adam(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    rng = np.random.default_rng(config.seed)
    gen = torch.Generator().manual_seed(config.seed + 1)
    step, history, best, stale = 0, [], None, 0
    last = run / "checkpoints" / "last.pt"
    if last.exists():
        ck = load_checkpoint(last)
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["optimizer"])
        step, history, stale = int(ck["step"]), list(json.loads(ck["history"])), int(ck["stale"])
        rng.bit_generator.state = json.loads(ck["numpy_rng"])
        gen.set_state(ck["torch_rng"])
        best = max((h[SELECT_METRIC] for h in history), default=None)
        log.info("resuming %s at step %d", run, step)
    symmetry = FAMILIES[family].feature_symmetry
    batcher = _Batcher(train_shapes, pairs, config, rng)
    model_info = {"kind": "point-descriptor", "family": family, "net": config.net.to_dict(),
                  "views": view_config}
    losses: list[float] = []
    t0 = time.perf_counter()
    bar = progress(total=config.steps, desc="descriptor steps", unit="step") if progress else None
    if bar is not None:
        bar.update(step)
    model.train()
    while step < config.steps and stale < config.patience:
        if config.negatives == "hardest":
            views, blocked = batcher.positives()
        else:
            views, same = batcher.batch()
        if config.augment and config.net.rotations == 1:
            views = random_rotations(views, gen)
        x = model(views)
        half = len(x) // 2
        if config.negatives == "hardest":
            loss = hardest_negative_loss(x[:half], x[half:], blocked, config.margin)
        else:
            loss = contrastive_loss(x[:half], x[half:], same, config.margin)
        if config.schedule == "cosine":
            for group in opt.param_groups:
                group["lr"] = float(0.5 * config.lr * (1.0 + np.cos(np.pi * step / config.steps)))
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        losses.append(loss.item())
        step += 1
        if bar is not None:
            bar.update(1)
        if step % config.eval_every == 0 or step == config.steps:
            row = {"step": step, "loss": float(np.mean(losses)), "seconds": round(time.perf_counter() - t0, 1)}
            row.update(_validate(model, val_shapes, symmetry))
            history.append(row)
            losses = []
            log.info("step %d: loss %.4f, validation %s %.3f", step, row["loss"], SELECT_METRIC, row[SELECT_METRIC])
            if best is None or row[SELECT_METRIC] > best:
                best, stale = row[SELECT_METRIC], 0
                save_checkpoint(run / "model.pt", dict(model_info, model=model.state_dict(), step=step,
                                                       metrics=json.dumps(row)))
            else:
                stale += 1
            save_checkpoint(last, {"model": model.state_dict(), "optimizer": opt.state_dict(), "step": step,
                                   "history": json.dumps(history), "stale": stale,
                                   "numpy_rng": json.dumps(rng.bit_generator.state, default=int),
                                   "torch_rng": gen.get_state()})
            _write_json(run / "metrics.json", history)
    if bar is not None:
        bar.close()
    if not history:
        raise InputError("no evaluation happened (steps < eval_every?)", field="steps")
    return max(history, key=lambda h: h[SELECT_METRIC])
