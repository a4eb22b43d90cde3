"""Training loop of the sketch -> parameters networks (thesis section 2.3.2).

``train(config, data_dir, out_dir)`` writes::

    out_dir/config.json              the TrainConfig
    out_dir/checkpoints/last.pt      everything to resume (weights, optimizer, schedule, RNG, phase)
    out_dir/checkpoints/best.pt      the model to ship: best validation epoch of every phase
    out_dir/metrics.json             per-epoch metrics and the final evaluation

Phases: a :class:`TwoBranchNet` trains its classification branch first (log loss, Eq. 2.5),
then copies that trunk into the regression branch and trains it (masked squared loss, Eq. 2.4);
a :class:`SharedTrunkNet` trains both heads at once on the sum of the two losses. Each phase
stops early after ``patience`` epochs without a better validation metric and ends with the
weights of its best epoch.
"""
from __future__ import annotations

import copy
import json
import logging
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from shapefam.errors import InputError
from shapefam.nn.checkpoint import load_checkpoint, save_checkpoint
from shapefam.sketch.shards import SketchDataset, _atomic_write_bytes
from shapefam.sketch2pm.augment import augment_batch, mirror_batch
from shapefam.sketch2pm.averaging import WeightAverage, refresh_batch_norm
from shapefam.sketch2pm.config import TrainConfig
from shapefam.sketch2pm.losses import (discrete_metrics, log_loss, masked_squared_loss,
                                       regression_error)
from shapefam.sketch2pm.networks import (BACKBONES, ModelSpec, SharedTrunkNet, TwoBranchNet,
                                         build_model, discrete_probabilities, load_matching)

log = logging.getLogger(__name__)

CHECKPOINT_KIND = "sketch2pm"
PRETRAIN_KIND = "sketch2pm-backbone"
# phase -> (branches run, monitored metric, lower is better)
PHASES = {
    "classification": (("classification",), "val_loss_classification"),
    "regression": (("regression",), "val_regression_error"),
    "joint": (("regression", "classification"), "val_loss"),
}


def _no_progress(iterable, **_):
    return iterable


@dataclass
class Run:
    """A finished (or stopped) training run."""

    out_dir: Path
    model: nn.Module
    spec: ModelSpec
    config: TrainConfig
    epochs: list[dict] = field(default_factory=list)
    final: dict = field(default_factory=dict)
    seconds: float = 0.0

    @property
    def best_checkpoint(self) -> Path:
        return self.out_dir / "checkpoints" / "best.pt"


# ---------------------------------------------------------------------------------------------
# data


def images_to_input(images: np.ndarray, size: int) -> torch.Tensor:
    """Dataset images (B, S, S) uint8 (255 paper) -> (B, 1, size, size) float ink in [0, 1]."""
    x = 1.0 - torch.from_numpy(np.ascontiguousarray(images)).float().unsqueeze(1) / 255.0
    if x.shape[-1] != size:
        mode = "area" if x.shape[-1] > size else "bilinear"
        x = F.interpolate(x, size=(size, size), mode=mode,
                          **({} if mode == "area" else {"align_corners": False}))
    return x


def _batches(n: int, batch_size: int, gen: torch.Generator | None):
    """Index batches; shuffled when ``gen`` is given (training), where a last batch of one
    sketch is dropped (batch norm cannot train on a single 1x1 feature map)."""
    order = torch.randperm(n, generator=gen).numpy() if gen is not None else np.arange(n)
    for i in range(0, n, batch_size):
        batch = order[i:i + batch_size]
        if gen is not None and len(batch) == 1 and n > 1:
            return
        yield batch


def _targets(b: dict) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    return (torch.from_numpy(b["continuous"]), torch.from_numpy(b["mask"]),
            torch.from_numpy(b["discrete"]))


# ---------------------------------------------------------------------------------------------
# model set-up


def model_spec(config: TrainConfig, num_continuous: int, discrete_sizes) -> ModelSpec:
    if config.backbone not in BACKBONES:
        raise InputError(f"unknown backbone {config.backbone!r} (choose from {sorted(BACKBONES)})",
                         field="backbone")
    size = config.image_size or BACKBONES[config.backbone].default_image_size
    return ModelSpec(config.architecture, config.backbone, int(num_continuous),
                     tuple(int(n) for n in discrete_sizes), int(size), config.hidden, config.dropout,
                     config.regression_pool, config.classification_pool,
                     config.regression_image_size)


def apply_pretraining(model: nn.Module, config: TrainConfig) -> None:
    """Initialise every trunk's backbone from ImageNet or TU-Berlin weights (or leave it)."""
    if config.pretrain == "none":
        return
    if config.pretrain == "imagenet":
        if config.backbone != "efficientnet_lite0":
            raise InputError("ImageNet weights are available for the efficientnet_lite0 backbone "
                             f"only, not {config.backbone!r}", field="pretrain")
        from shapefam.nn.efficientnet_lite import load_imagenet_weights
        for trunk in model.trunks():
            load_imagenet_weights(trunk.backbone.net)
        return
    ckpt = load_checkpoint(config.pretrain_path)
    if ckpt.get("kind") != PRETRAIN_KIND:
        raise InputError("not a TU-Berlin backbone checkpoint (train one with "
                         "shapefam train tu-berlin)", path=config.pretrain_path)
    if ckpt["backbone"] != config.backbone:
        raise InputError(f"checkpoint holds a {ckpt['backbone']!r} backbone, the run uses "
                         f"{config.backbone!r}", path=config.pretrain_path, field="backbone")
    for trunk in model.trunks():
        trunk.backbone.load_state_dict(ckpt["backbone_state"])
        fc = trunk.fc.state_dict()
        if all(k in ckpt["fc_state"] and ckpt["fc_state"][k].shape == v.shape for k, v in fc.items()):
            trunk.fc.load_state_dict(ckpt["fc_state"])


def make_optimizer(params, lr: float, config: TrainConfig, total_steps: int):
    params = list(params)
    if config.optimizer == "sgd":
        opt = torch.optim.SGD(params, lr=lr, momentum=config.momentum, weight_decay=config.weight_decay)
    else:
        opt = torch.optim.AdamW(params, lr=lr, weight_decay=config.weight_decay)
    sched = None
    if config.schedule == "onecycle":
        sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=max(total_steps, 1),
                                                    pct_start=0.25)
    return opt, sched


def optimizer_step(loss: torch.Tensor, opt, sched) -> None:
    """One update; the schedule is never stepped past its end (OneCycleLR raises there)."""
    opt.zero_grad(set_to_none=True)
    loss.backward()
    opt.step()
    if sched is not None and sched.last_epoch + 1 < sched.total_steps:
        sched.step()


def _phases(model: nn.Module, config: TrainConfig) -> list[str]:
    if isinstance(model, TwoBranchNet):
        phases = [p for p, trunk in (("classification", model.classification_trunk),
                                     ("regression", model.regression_trunk)) if trunk is not None]
    else:
        phases = ["joint"]
    if config.phases is None:
        return phases
    unknown = sorted(set(config.phases) - set(phases))
    if unknown:
        raise InputError(f"this network has no {unknown} phase (it has {phases})", field="phases")
    return [p for p in phases if p in config.phases]


def _kept_branches(model: nn.Module, retrained: list[str]) -> list[str]:
    """The branches of ``model`` that a run of these phases leaves as the init checkpoint had
    them (a shared trunk trains as one, so nothing is kept)."""
    existing = _phases(model, TrainConfig())
    return [b for b in existing if b != "joint" and b not in retrained]


def apply_init_checkpoint(model: nn.Module, spec: ModelSpec, config: TrainConfig) -> None:
    """Start from a trained network's weights (a run checkpoint or a shipped, compressed one).

    A trunk's output grid may differ when its phase is trained (the regression trunk restarts
    from the classifier anyway): the tensors of another shape keep their start."""
    if not config.init_checkpoint:
        return
    from shapefam.sketch2pm.suggest import load_network

    init = load_network(config.init_checkpoint)
    if not isinstance(init, (TwoBranchNet, SharedTrunkNet)):  # an ensemble's weights are its members'
        raise InputError("an ensemble cannot start a run; start from one of its members "
                         "(written out by shapefam.sketch2pm.suggest.ensemble_member(PATH, 0, "
                         "DST): member 0 holds the regression branch)",
                         path=config.init_checkpoint, field="init_checkpoint")
    theirs = init.meta["spec"].to_dict()
    mine = spec.to_dict()
    # convolutions and adaptive pooling do not depend on the input side, so a retrained
    # branch may read another side; a kept branch must read the side it learned from
    free = {"dropout", "image_size", "regression_image_size"}
    retrained = _phases(model, config)
    for phase in retrained:
        free.add(f"{phase}_pool")
    if config.regression_start == "checkpoint":  # its regression weights are kept: same layers
        free.discard("regression_pool")
    differ = sorted(k for k in mine if k not in free and mine[k] != theirs.get(k))
    their_spec = init.meta["spec"]
    for branch in _kept_branches(model, retrained):
        if spec.branch_image_size(branch) != their_spec.branch_image_size(branch):
            differ.append("image_size" if branch == "classification" or
                          spec.regression_image_size is None else "regression_image_size")
    if differ:
        raise InputError(f"the checkpoint's network differs from this run's in {differ}",
                         path=config.init_checkpoint, field="init_checkpoint")
    load_matching(model, init.state_dict())


def set_regression_dropout(model: nn.Module, config: TrainConfig) -> None:
    """Dropout only acts in training, so the regression trunk's rate is a training setting:
    the checkpoint's network (and its spec) are the same for any rate."""
    if config.regression_dropout is None or not isinstance(model, TwoBranchNet):
        return
    if model.regression_trunk is not None:
        for m in model.regression_trunk.modules():
            if isinstance(m, nn.Dropout):
                m.p = config.regression_dropout


# ---------------------------------------------------------------------------------------------
# evaluation


@torch.no_grad()
def evaluate(model: nn.Module, ds: SketchDataset, image_size: int, *, batch_size: int = 128,
             branches=("regression", "classification")) -> dict:
    """Losses and metrics of ``model`` on ``ds``: ``loss_regression`` / ``loss_classification``
    (Eqs. 2.4/2.5 data terms per sketch), ``top1`` / ``top3`` (joint discrete combination),
    ``top1_per_param``, ``regression_error`` (mean |diff| of applicable normalized params)."""
    was_training = model.training
    model.eval()
    conts, masks, preds, discs = [], [], [], []
    probs: list[list[np.ndarray]] = []
    loss_r = loss_c = 0.0
    for idx in _batches(len(ds), batch_size, None):
        b = ds.batch(idx)
        cont, mask, disc = _targets(b)
        out = model(images_to_input(b["images"], image_size), branches=branches)
        n = len(idx)
        if "regression" in branches and out.continuous.shape[1]:
            loss_r += float(masked_squared_loss(out.continuous, cont, mask)) * n
            preds.append(out.continuous.numpy())
        if "classification" in branches and out.discrete:
            loss_c += float(log_loss(out.discrete, disc)) * n
            probs.append([p.numpy() for p in discrete_probabilities(out)])
        conts.append(b["continuous"]), masks.append(b["mask"]), discs.append(b["discrete"])
    model.train(was_training)
    n = max(len(ds), 1)
    res: dict = {}
    if preds:
        res["loss_regression"] = loss_r / n
        res["regression_error"] = regression_error(np.concatenate(preds), np.concatenate(conts),
                                                   np.concatenate(masks))
    if probs:
        res["loss_classification"] = loss_c / n
        joined = [np.concatenate([p[r] for p in probs]) for r in range(len(probs[0]))]
        res.update(discrete_metrics(joined, np.concatenate(discs)))
    res["loss"] = res.get("loss_regression", 0.0) + res.get("loss_classification", 0.0)
    return res


# ---------------------------------------------------------------------------------------------
# the loop


def _write_json(path: Path, obj) -> None:
    data = json.dumps(obj, indent=1, default=float).encode()
    _atomic_write_bytes(path, lambda fh: fh.write(data))


def _model_payload(model, spec, config, ds: SketchDataset) -> dict:
    return {"kind": CHECKPOINT_KIND, "spec": spec.to_dict(), "config": config.to_dict(),
            "model_state": model.state_dict(), "ruleset": ds.ruleset,
            "ruleset_version": ds.manifest.get("ruleset_version"), "space": ds.space,
            "dataset_image_size": ds.image_size, "antialias": ds.antialias}


def train(config: TrainConfig, data_dir: str | os.PathLike, out_dir: str | os.PathLike, *,
          resume: bool = False, progress: Callable = _no_progress) -> Run:
    """Train a sketch -> parameters network on a shard dataset; see the module docstring.

    Parameters
    ----------
    config : TrainConfig
    data_dir : path
        A dataset folder written by :class:`shapefam.sketch.shards.ShardWriter`.
    out_dir : path
        The run folder (``runs/NAME``).
    resume : bool
        Continue from ``checkpoints/last.pt``; without it an existing run is an error.
    progress : callable
        ``progress(iterable, total=, desc=)`` wrapper for the batches (the CLI passes a bar).
    """
    out_dir = Path(out_dir)
    ckpt_dir = out_dir / "checkpoints"
    last_path, best_path = ckpt_dir / "last.pt", ckpt_dir / "best.pt"
    if last_path.exists() and not resume:
        raise InputError("run folder already holds a training run (use resume to continue)",
                         path=out_dir)
    ds = SketchDataset(data_dir)
    if config.ruleset and config.ruleset != ds.ruleset:
        raise InputError(f"dataset is for rule set {ds.ruleset!r}, not {config.ruleset!r}",
                         path=data_dir, field="ruleset")
    if len(ds) == 0:
        raise InputError("dataset holds no sketches", path=data_dir)
    meta = ds.manifest.get("metadata", {})
    if "build" in meta and "resampled_from" not in meta:
        log.warning("%s: drawings of `shapefam dataset build` are stored as drawn, not with the "
                    "strokes normalized the way SketchPredictor prepares a sketch "
                    "(preprocess_sketch); a network trained on them reads people's sketches in "
                    "another style. shapefam.sketch2pm.evaluate.resample_dataset(SRC, DST, SIZE) "
                    "writes a prepared copy; sets built by `python -m shapefam.sketch2pm.evaluate` "
                    "are prepared already.", data_dir)
    train_ds, val_ds = ds.split(config.val_fraction, config.seed)
    if config.max_train_rows is not None and len(train_ds) > config.max_train_rows:
        pick = np.random.default_rng(config.seed).choice(len(train_ds), config.max_train_rows,
                                                         replace=False)
        train_ds = train_ds.subset(np.sort(pick))
    spec = model_spec(config, ds.num_continuous, ds.discrete_sizes)
    sided = mirror_columns(config, ds, data_dir)
    ckpt_dir.mkdir(parents=True, exist_ok=True)
    _write_json(out_dir / "config.json", config.to_dict())

    threads = torch.get_num_threads()
    torch.set_num_threads(config.num_threads)
    try:
        with torch.random.fork_rng():
            torch.manual_seed(config.seed)
            return _train_loop(config, spec, ds, train_ds, val_ds, out_dir, last_path, best_path,
                               resume, progress, sided)
    finally:
        torch.set_num_threads(threads)


def mirror_columns(config: TrainConfig, ds: SketchDataset, data_dir) -> list[int]:
    """Continuous columns whose normalized target becomes 1 - t in a mirrored sketch; checks that
    mirror augmentation (``augment_config.p_mirror``) suits the dataset's rule set."""
    if not (config.augment and config.augment_config.p_mirror > 0):
        return []
    from shapefam.procedural import get_ruleset

    rs = get_ruleset(ds.ruleset)
    field_name = "augment_config.p_mirror"
    if rs.mirror_sided is None:
        raise InputError(f"rule set {ds.ruleset!r} does not promise mirror-symmetric shapes, so a "
                         "mirrored drawing may be none of its shapes; train without mirroring",
                         path=data_dir, field=field_name)
    if str(ds.manifest.get("ruleset_version")) != str(rs.version):
        raise InputError(f"dataset drawn with rule set version {ds.manifest.get('ruleset_version')}, "
                         f"this library's {ds.ruleset!r} is version {rs.version}; its mirror "
                         "symmetry may not hold for the data", path=data_dir, field=field_name)
    names = [c["name"] for c in ds.manifest["space"]["continuous"]]
    cols = []
    for name in rs.mirror_sided:
        if name not in names:
            raise InputError(f"sided parameter {name!r} is not among the dataset's continuous "
                             "parameters", path=data_dir, field=field_name)
        c = ds.manifest["space"]["continuous"][names.index(name)]
        if not math.isclose(c["low"], -c["high"]):
            raise InputError(f"sided parameter {name!r} has range {c['low']}..{c['high']}, not "
                             "symmetric about 0", path=data_dir, field=field_name)
        cols.append(names.index(name))
    return cols


def _train_loop(config, spec, ds, train_ds, val_ds, out_dir, last_path, best_path, resume,
                progress, sided=()) -> Run:
    model = build_model(spec)
    phases = _phases(model, config)
    apply_pretraining(model, config)
    apply_init_checkpoint(model, spec, config)
    set_regression_dropout(model, config)
    state = {"phase_index": 0, "epoch": 0, "best": math.inf, "bad": 0, "epochs": [],
             "seconds": 0.0}
    gen = torch.Generator().manual_seed(config.seed)
    saved_opt = None
    average = WeightAverage()
    if resume and last_path.exists():
        ck = load_checkpoint(last_path)
        if ck.get("spec") != spec.to_dict():
            raise InputError("the run was started with a different model; start a new run",
                             path=last_path)
        model.load_state_dict(ck["model_state"])
        state = ck["state"]
        gen.set_state(ck["generator"])
        torch.set_rng_state(ck["torch_rng"])
        saved_opt = ck.get("optimizer")
        average = WeightAverage.from_dict(ck.get("average"))
        log.info("resuming %s at phase %s epoch %d", out_dir, phases[min(state["phase_index"],
                 len(phases) - 1)], state["epoch"])
    steps = math.ceil(len(train_ds) / config.batch_size)
    t_run = time.perf_counter() - state["seconds"]

    def save_last(opt=None, sched=None):
        state["seconds"] = time.perf_counter() - t_run
        save_checkpoint(last_path, {**_model_payload(model, spec, config, ds), "state": state,
                                    "generator": gen.get_state(), "torch_rng": torch.get_rng_state(),
                                    "average": average.to_dict() if average.count else None,
                                    "optimizer": None if opt is None else {
                                        "opt": opt.state_dict(),
                                        "sched": sched.state_dict() if sched else None}})

    while state["phase_index"] < len(phases):
        phase = phases[state["phase_index"]]
        branches, monitor = PHASES[phase]
        if phase == "classification" and config.select_classification_by == "top1":
            monitor = "val_top1"
        if phase == "regression" and state["epoch"] == 0 and config.regression_start == "classifier":
            model.init_regression_from_classification()
        branch = "classification" if phase == "classification" else "regression"
        lr = config.lr_classification if phase == "classification" else config.lr_regression
        params = model.branch_parameters(branch) if phase != "joint" else list(model.parameters())
        opt, sched = make_optimizer(params, lr, config, steps * config.epochs)
        if saved_opt is not None:
            opt.load_state_dict(saved_opt["opt"])
            if sched is not None and saved_opt["sched"] is not None:
                sched.load_state_dict(saved_opt["sched"])
            saved_opt = None
        while state["epoch"] < config.epochs and state["bad"] < config.patience:
            averaging = config.average_every > 0 and state["epoch"] >= config.average_start
            record = _train_epoch(model, train_ds, val_ds, spec, config, phase, branches, opt,
                                  sched, gen, steps, progress, state["epoch"], sided,
                                  average=average if averaging else None)
            own_weights = None
            if averaging and average.count:  # judge (and keep) the mean, train on from our own
                own_weights = copy.deepcopy(model.state_dict())
                _load_average(model, average, train_ds, spec, config, branches, params,
                              seed=config.seed * 7919 + len(state["epochs"]))
                record["averaged_weights"] = average.count
                if len(val_ds):
                    record.update({f"val_{k}": v for k, v in
                                   evaluate(model, val_ds, spec.image_size, branches=branches).items()})
            value = record.get(monitor, record.get("train_loss"))
            if monitor == "val_top1" and monitor in record:
                value = -value  # higher is better; state["best"] keeps "lower is better"
            improved = value < state["best"]
            if improved:
                state["best"], state["bad"] = value, 0
                save_checkpoint(best_path, _model_payload(model, spec, config, ds))
            else:
                state["bad"] += 1
            record["monitor"], record["improved"] = monitor, improved
            state["epochs"].append(record)
            state["epoch"] += 1
            log.info("%s epoch %d: %s", phase, state["epoch"], _summary(record))
            if own_weights is not None:
                model.load_state_dict(own_weights)
            save_last(opt, sched)
            _write_json(out_dir / "metrics.json", {"epochs": state["epochs"]})
        # end of phase: continue from its best epoch
        if best_path.exists():
            model.load_state_dict(load_checkpoint(best_path)["model_state"])
        state.update(phase_index=state["phase_index"] + 1, epoch=0, best=math.inf, bad=0)
        average = WeightAverage()  # each phase averages its own weights
        save_last()
    final = {f"val_{k}": v for k, v in evaluate(model, val_ds, spec.image_size).items()} if len(val_ds) else {}
    save_checkpoint(best_path, _model_payload(model, spec, config, ds))
    seconds = time.perf_counter() - t_run
    _write_json(out_dir / "metrics.json", {"epochs": state["epochs"], "final": final,
                                           "seconds": seconds, "train_rows": len(train_ds),
                                           "val_rows": len(val_ds)})
    model.eval()
    return Run(out_dir, model, spec, config, state["epochs"], final, seconds)


def _load_average(model, average: WeightAverage, train_ds, spec, config, branches, trained,
                  *, seed: int, batches: int = 64) -> None:
    """Put the averaged weights into ``model`` and measure their batch-norm statistics on
    ``batches`` training batches, augmented as training draws them (a generator of its own,
    so the run's draws are the same with or without averaging)."""
    model.load_state_dict(average.averaged_state(model))
    gen = torch.Generator().manual_seed(seed)

    def inputs():
        for k, idx in enumerate(_batches(len(train_ds), config.batch_size, gen)):
            if k >= batches:
                return
            x = images_to_input(train_ds.batch(np.sort(idx))["images"], spec.image_size)
            yield augment_batch(x, config.augment_config, gen) if config.augment else x

    refresh_batch_norm(model, inputs(), forward=lambda x: model(x, branches=branches),
                       trained=trained)


def _train_epoch(model, train_ds, val_ds, spec, config, phase, branches, opt, sched, gen, steps,
                 progress, epoch, sided=(), average: WeightAverage | None = None) -> dict:
    model.train()
    t0 = time.perf_counter()
    total = count = 0.0
    bar = progress(_batches(len(train_ds), config.batch_size, gen), total=steps,
                   desc=f"{phase} {epoch + 1}/{config.epochs}")
    for step, idx in enumerate(bar):
        b = train_ds.batch(np.sort(idx))
        cont, mask, disc = _targets(b)
        x = images_to_input(b["images"], spec.image_size)
        if config.augment:
            if config.augment_config.p_mirror > 0:  # no draw otherwise: earlier runs replay
                x, cont = mirror_batch(x, cont, list(sided), config.augment_config.p_mirror, gen)
            x = augment_batch(x, config.augment_config, gen)
        out = model(x, branches=branches)
        loss = 0.0
        if "regression" in branches:
            loss = loss + masked_squared_loss(out.continuous, cont, mask)
        if "classification" in branches:
            loss = loss + log_loss(out.discrete, disc)
        optimizer_step(loss, opt, sched)
        total += float(loss.detach()) * len(idx)
        count += len(idx)
        if average is not None and (step + 1) % config.average_every == 0:
            average.update(model)
    seconds = time.perf_counter() - t0
    record = {"phase": phase, "epoch": epoch + 1, "train_loss": total / max(count, 1),
              "lr": opt.param_groups[0]["lr"], "seconds": seconds,
              "images_per_s": count / max(seconds, 1e-9)}
    if len(val_ds) and not (average is not None and average.count):  # else: the mean's, later
        record.update({f"val_{k}": v for k, v in
                       evaluate(model, val_ds, spec.image_size, branches=branches).items()})
    return record


def _summary(record: dict) -> str:
    keys = ("train_loss", "val_loss_classification", "val_top1", "val_top3", "val_regression_error",
            "images_per_s")
    return ", ".join(f"{k}={record[k]:.4g}" for k in keys if k in record)


# ---------------------------------------------------------------------------------------------
# loading


def load(path: str | os.PathLike) -> nn.Module:
    """Rebuild a trained network from a checkpoint (``best.pt`` or ``last.pt``), in eval mode.

    The returned module has a ``meta`` dict attribute: ``spec``, ``config``, ``ruleset``,
    ``ruleset_version``, ``space``, ``library_version``, ``second_look`` (a stored
    :class:`~shapefam.sketch2pm.views.SecondLook` setting as a dict, or None).
    """
    ck = load_checkpoint(path)
    if ck.get("kind") != CHECKPOINT_KIND:
        raise InputError("not a sketch2pm model checkpoint", path=path)
    spec = ModelSpec.from_dict(ck["spec"])
    model = build_model(spec)
    model.load_state_dict(ck["model_state"])
    model.eval()
    model.meta = checkpoint_meta(ck, spec)
    return model


def checkpoint_meta(ck: dict, spec: ModelSpec) -> dict:
    """The ``meta`` dict of a network rebuilt from a checkpoint (plain or compressed)."""
    return {"spec": spec, "config": ck["config"], "ruleset": ck.get("ruleset"),
            "ruleset_version": ck.get("ruleset_version"), "space": ck.get("space"),
            "library_version": ck.get("library_version"), "second_look": ck.get("second_look"),
            # the drawings it learned from had grey stroke edges: sketches are read the same way
            "antialias": bool(ck.get("antialias", False))}
