"""Learned refinement: a network that compares a sketch with a drawing of the current estimate.

The regression branch reads a sketch alone and must place every parameter on an absolute
scale; drawings a few pixels apart are hard for it to tell apart (docs/sketch2pm.md, "What
limits the accuracy"). A *refiner* reads two images side by side, the sketch and the line
drawing of the current estimate (drawn as the training sketches are), and predicts the
correction of the normalized continuous parameters, in the spirit of iterative error feedback
(Carreira et al. 2016) and DeepIM (Li et al. 2018): telling where two aligned drawings differ is
an easier, more local task than reading values off one. Applied a few times from the network's
estimate, each step draws the new estimate again::

    x_{t+1} = clip(x_t + R(sketch, drawing(x_t)), 0, 1)

Training pairs come from a sketch dataset: each row's parameters are moved by Gaussian noise
of a random scale (:func:`perturb`; log-uniform from 1 % to 30 % of the ranges, the network's
errors and the smaller ones left after a step) and drawn (:func:`make_pairs`, resumable, one
file per chunk); the target is the move back. Discrete values stay the row's own: the refiner
corrects the continuous parameters of a chosen discrete combination.
"""
from __future__ import annotations

import json
import logging
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from shapefam.errors import InputError
from shapefam.nn.blocks import mlp
from shapefam.sketch2pm.networks import CompactBackbone

log = logging.getLogger(__name__)

CHECKPOINT_KIND = "shapefam-sketch2pm-refiner/1"
PAIRS_FORMAT = "shapefam-refine-pairs/1"
CHUNK_ROWS = 256
SIGMA_RANGE = (0.01, 0.30)


def _refiner_augment():
    from shapefam.sketch2pm.augment import AugmentConfig

    return AugmentConfig(rotate_deg=3.0, scale=0.04, translate=0.025)


# ---------------------------------------------------------------------------------------------
# network


@dataclass(frozen=True)
class RefinerSpec:
    """Everything needed to rebuild a refiner (stored in its checkpoint)."""

    ruleset: str
    num_continuous: int
    image_size: int                  # side both images are read at
    draw_size: int                   # side the estimate is drawn at (the training sketches')
    hidden: tuple[int, ...] = (256,)
    max_step: float = 0.5            # largest correction per step (normalized units)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "RefinerSpec":
        d = dict(d)
        d["hidden"] = tuple(d["hidden"])
        return cls(**d)


class RefinerNet(nn.Module):
    """(B, 2, S, S) ink of [sketch, drawing of the estimate] -> (B, C) correction in
    ``[-max_step, max_step]``."""

    def __init__(self, spec: RefinerSpec):
        super().__init__()
        self.spec = spec
        self.backbone = CompactBackbone(in_channels=2)
        self.fc, width = mlp(self.backbone.out_features, tuple(spec.hidden), 0.0)
        self.head = nn.Linear(width, spec.num_continuous)
        nn.init.normal_(self.head.weight, 0.0, 0.01)
        nn.init.zeros_(self.head.bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.spec.max_step * torch.tanh(self.head(self.fc(self.backbone(x))))

    def init_from_regression(self, model: nn.Module) -> None:
        """Start from a trained two-branch network's regression trunk. The stem's filters see
        the sketch with their trained weights and the drawing with the same weights negated,
        so the first features respond to where the two differ."""
        if hasattr(model, "members"):  # an ensemble: its continuous outputs are the first member's
            model = model.members[0]
        trunk = getattr(model, "regression_trunk", None)
        if trunk is None or not hasattr(trunk, "backbone") or not hasattr(trunk.backbone, "features"):
            raise InputError("the network has no compact regression branch to start from",
                             field="init_from")
        state = {k: v.clone() for k, v in trunk.backbone.state_dict().items()}
        stem = "features.0.0.weight"
        state[stem] = torch.cat([state[stem], -state[stem]], dim=1)
        self.backbone.load_state_dict(state)
        self.fc.load_state_dict(trunk.fc.state_dict())


def shipped_refiner(ruleset: str) -> Path:
    """The refiner shipped beside a rule set's model (``data/models/R/refiner.pt``)."""
    from shapefam.sketch2pm.suggest import shipped_models

    models = shipped_models()
    path = models[ruleset].parent / "refiner.pt" if ruleset in models else None
    if path is None or not path.exists():
        have = sorted(r for r, m in models.items() if (m.parent / "refiner.pt").exists())
        raise InputError(f"no shipped refiner for rule set {ruleset!r} (shipped for: "
                         f"{', '.join(have) or 'none'}); pass a refiner checkpoint "
                         "(shapefam train refiner)", field="refiner")
    return path


def save_refiner(path, net: RefinerNet, extra: dict | None = None, *, half: bool = False) -> Path:
    """Write a refiner checkpoint; ``half`` stores the floating-point weights as float16 (half
    the file, for shipping; :func:`load_refiner` reads them back as float32)."""
    from shapefam.nn.checkpoint import save_checkpoint

    state = {k: (v.half() if half and v.is_floating_point() else v) for k, v in net.state_dict().items()}
    return save_checkpoint(path, {"kind": CHECKPOINT_KIND, "spec": net.spec.to_dict(),
                                  "model_state": state, **(extra or {})})


def load_refiner(path) -> RefinerNet:
    from shapefam.nn.checkpoint import load_checkpoint

    ck = load_checkpoint(path)
    if ck.get("kind") != CHECKPOINT_KIND:
        raise InputError("not a sketch2pm refiner checkpoint", path=path)
    net = RefinerNet(RefinerSpec.from_dict(ck["spec"]))
    net.load_state_dict({k: (v.float() if v.is_floating_point() else v)
                         for k, v in ck["model_state"].items()})
    net.eval()
    return net


# ---------------------------------------------------------------------------------------------
# training pairs


def perturb(c: np.ndarray, mask: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Move the applicable normalized parameters by N(0, sigma^2), sigma log-uniform in
    :data:`SIGMA_RANGE` (one per row), clipped to [0, 1]."""
    lo, hi = np.log(SIGMA_RANGE[0]), np.log(SIGMA_RANGE[1])
    sigma = np.exp(rng.uniform(lo, hi, size=(c.shape[0], 1)))
    moved = np.clip(c + rng.normal(size=c.shape) * sigma, 0.0, 1.0)
    return np.where(mask, moved, c).astype(np.float32)


def row_view(variant: str) -> int:
    """The canonical view index of a dataset row, from its variant's name
    (:meth:`shapefam.sketch.synthetic.VariantSpec.from_name`); 0 for a name of another form."""
    from shapefam.sketch.synthetic import VariantSpec

    try:
        return VariantSpec.from_name(variant).view
    except InputError:
        return 0


def _pairs_chunk(args) -> str:
    source, out, ruleset_name, chunk, per_row, seed, backend = args
    from shapefam.procedural.base import get_ruleset
    from shapefam.sketch.shards import SketchDataset
    from shapefam.sketch2pm.fit import SketchDrawer

    torch.set_num_threads(1)
    path = Path(out) / f"chunk-{chunk:05d}.npz"
    if path.exists():
        return str(path)
    ds = SketchDataset(source, verify=False)
    rs = get_ruleset(ruleset_name)
    drawer = SketchDrawer(rs, ds.image_size, backend=backend)
    rows = np.arange(chunk * CHUNK_ROWS, min((chunk + 1) * CHUNK_ROWS, len(ds)))
    rng = np.random.default_rng([seed, chunk])
    b = ds.batch(rows)
    rows_out, starts, renders = [], [], []
    for _ in range(per_row):
        c0 = perturb(b["continuous"].astype(np.float64), b["mask"], rng)
        for j, r in enumerate(rows):
            prov = ds.provenance(int(r))
            disc = {p.name: prov["params"][p.name] for p in rs.space.discrete}
            params = rs.space.denormalize(c0[j], disc)
            img = drawer.draw(params, views=[row_view(prov["variant"])])[0]
            if img is None:
                continue
            rows_out.append(r)
            starts.append(c0[j])
            renders.append(img)
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, row=np.asarray(rows_out, np.int64), start=np.asarray(starts, np.float32),
             render=np.asarray(renders, np.uint8))
    os.replace(tmp, path)
    return str(path)


def make_pairs(source, out, *, per_row: int = 2, workers: int = 2, seed: int = 0,
               limit: int | None = None, backend: str | None = None, progress=None) -> Path:
    """Draw ``per_row`` perturbed estimates of every row of the dataset ``source`` into
    ``out`` (chunks of :data:`CHUNK_ROWS` rows; finished chunks are kept on a rerun)."""
    from shapefam.sketch.shards import SketchDataset

    ds = SketchDataset(source, verify=False)
    if ds.antialias:  # the refiner reads sketches as binary strokes, as it reads a person's
        raise InputError("the refiner learns from binary strokes; this dataset was drawn with "
                         "grey stroke edges (--antialias)", path=Path(source) / "manifest.json",
                         field="metadata.plan.antialias")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    n = len(ds) if limit is None else min(int(limit), len(ds))
    chunks = list(range((n + CHUNK_ROWS - 1) // CHUNK_ROWS))
    info = {"format": PAIRS_FORMAT, "source": str(Path(source).resolve()), "ruleset": ds.ruleset,
            "per_row": per_row, "seed": seed, "rows": n, "chunk_rows": CHUNK_ROWS}
    meta = out / "pairs.json"
    if meta.exists():
        old = json.loads(meta.read_text())
        for key in ("source", "per_row", "seed", "chunk_rows"):
            if old.get(key) != info[key]:
                raise InputError(f"the pairs there were drawn with {key}={old.get(key)!r}, not "
                                 f"{info[key]!r}; use another folder", path=meta, field=key)
    meta.write_text(json.dumps(info, indent=1))
    jobs = [(str(source), str(out), ds.ruleset, c, per_row, seed, backend) for c in chunks]
    t0 = time.time()
    pool = None
    if workers <= 1:
        done = map(_pairs_chunk, jobs)
    else:
        import multiprocessing as mp

        pool = ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"))
        done = pool.map(_pairs_chunk, jobs)
    try:
        for i, _ in enumerate(done):
            if progress:
                progress(i + 1, len(jobs), time.time() - t0)
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    return out


def read_pairs(directory) -> dict:
    """All chunks of a pairs folder: ``row`` (N,), ``start`` (N, C), ``render`` (N, S, S)."""
    files = sorted(Path(directory).glob("chunk-*[0-9].npz"))
    if not files:
        raise InputError("no pair chunks", path=directory)
    parts = [np.load(f) for f in files]
    return {k: np.concatenate([p[k] for p in parts]) for k in ("row", "start", "render")}


# ---------------------------------------------------------------------------------------------
# training


def _pair_input(targets: np.ndarray, renders: np.ndarray, size: int) -> torch.Tensor:
    from shapefam.sketch2pm.train import images_to_input

    return torch.cat([images_to_input(targets, size), images_to_input(renders, size)], dim=1)


def _masked_mse(pred, target, mask):
    m = mask.float()
    return ((pred - target) ** 2 * m).sum() / m.sum().clamp(min=1.0)


def train_refiner(pairs_dir, source, out, *, init_from=None, image_size: int = 128,
                  epochs: int = 8, batch_size: int = 32, lr: float = 2e-3,
                  weight_decay: float = 5e-4, val_every: int = 20, threads: int = 2,
                  seed: int = 0, resume: bool = True, progress=print,
                  augment="default") -> Path:
    """Train a refiner on the pairs of ``pairs_dir`` (drawn from the dataset ``source``).

    One shape in ``val_every`` (drawn at random, all its rows) is held out for validation. AdamW with
    a one-cycle schedule; ``out/last.pt`` after each epoch (resume continues there),
    ``out/best.pt`` at the best validation error after one step; ``out/metrics.json``.

    ``augment`` (an :class:`~shapefam.sketch2pm.augment.AugmentConfig`, None for none) distorts
    the sketch channel only, so the refiner learns to compare a drawing with a sketch that does
    not lie exactly on it: trained on clean pairs alone, it made the human-like test set worse
    (jewelry (b): 12.2 -> 13.5 % after two steps, while (a) went 10.0 -> 9.5 %). The default
    is the classifier's augmentation at half the turn, zoom and shift.
    """
    from shapefam.sketch2pm.augment import augment_batch

    if isinstance(augment, str) and augment == "default":
        augment = _refiner_augment()
    from shapefam.nn.checkpoint import load_checkpoint, save_checkpoint
    from shapefam.sketch.shards import SketchDataset
    from shapefam.sketch2pm.suggest import load_network

    torch.set_num_threads(threads)
    torch.manual_seed(seed)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ds = SketchDataset(source, verify=False)
    pairs = read_pairs(pairs_dir)
    rows = pairs["row"]
    labels = ds.batch(np.arange(len(ds)))
    shape_id = labels["shape_id"][rows]
    ids = np.unique(shape_id)
    held = np.random.default_rng(seed).permutation(ids)[: max(1, len(ids) // val_every)]
    is_val = np.isin(shape_id, held)
    tr, va = np.flatnonzero(~is_val), np.flatnonzero(is_val)
    spec = RefinerSpec(ruleset=ds.ruleset, num_continuous=ds.num_continuous, image_size=image_size,
                       draw_size=ds.image_size)
    net = RefinerNet(spec)
    if init_from is not None:
        net.init_from_regression(load_network(init_from))
    steps_per_epoch = len(tr) // batch_size
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=weight_decay)
    # (at least 10 steps: the one-cycle phases need room, even for a tiny set)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, pct_start=0.25,
                                                total_steps=max(epochs * steps_per_epoch, 10))
    history, start_epoch, best = [], 0, float("inf")
    last = out / "last.pt"
    if resume and last.exists():
        ck = load_checkpoint(last)
        if ck.get("epochs") != epochs:
            raise InputError(f"the run was started for {ck.get('epochs')} epochs, not {epochs} "
                             "(its schedule depends on them); pass the same or start a new run",
                             path=last, field="epochs")
        net.load_state_dict(ck["model_state"])
        opt.load_state_dict(ck["optimizer"])
        sched.load_state_dict(ck["schedule"])
        history, start_epoch, best = ck["history"], ck["epoch"] + 1, ck["best"]
    gen, aug_gen = torch.Generator(), torch.Generator()
    cont, mask = labels["continuous"], labels["mask"]

    def batch(ix, train=False):
        r = rows[ix]
        x = _pair_input(labels["images"][r], pairs["render"][ix], image_size)
        if train and augment is not None:
            x = torch.cat([augment_batch(x[:, :1].contiguous(), augment, aug_gen), x[:, 1:]], dim=1)
        start = torch.from_numpy(pairs["start"][ix])
        return x, start, torch.from_numpy(cont[r]), torch.from_numpy(mask[r])

    for epoch in range(start_epoch, epochs):
        # seeded per epoch, so a resumed run shuffles and augments as an uninterrupted one
        gen.manual_seed(seed * 1000 + epoch)
        aug_gen.manual_seed(seed * 1000 + epoch + 500)
        order = tr[torch.randperm(len(tr), generator=gen).numpy()]
        net.train()
        t0, total = time.time(), 0.0
        for s in range(steps_per_epoch):
            x, start, true, m = batch(np.sort(order[s * batch_size:(s + 1) * batch_size]), train=True)
            loss = _masked_mse(net(x), true - start, m)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            if sched.last_epoch + 1 < sched.total_steps:
                sched.step()
            total += loss.item()
            if progress and (s + 1) % 100 == 0:
                progress(f"epoch {epoch + 1} step {s + 1}/{steps_per_epoch} loss {total / (s + 1):.5f}")
        val = evaluate_pairs(net, batch, va)
        rec = {"epoch": epoch + 1, "train_loss": total / max(steps_per_epoch, 1),
               "seconds": time.time() - t0, **val}
        history.append(rec)
        if val["error_after"] < best:
            best = val["error_after"]
            save_refiner(out / "best.pt", net, {"history": history})
        save_checkpoint(last, {"kind": CHECKPOINT_KIND, "spec": spec.to_dict(),
                               "model_state": net.state_dict(), "optimizer": opt.state_dict(),
                               "schedule": sched.state_dict(), "history": history,
                               "epoch": epoch, "epochs": epochs, "best": best})
        (out / "metrics.json").write_text(json.dumps(history, indent=1))
        if progress:
            progress(json.dumps(rec))
    return out / "best.pt"


@torch.no_grad()
def evaluate_pairs(net, batch, index, batch_size: int = 128) -> dict:
    """Mean |x - true| over applicable parameters before and after one step, on pairs."""
    net.eval()
    before = after = count = 0.0
    for i in range(0, len(index), batch_size):
        x, start, true, m = batch(index[i:i + batch_size])
        moved = (start + net(x)).clamp(0, 1)
        mf = m.float()
        before += float(((start - true).abs() * mf).sum())
        after += float(((moved - true).abs() * mf).sum())
        count += float(mf.sum())
    return {"error_before": before / max(count, 1), "error_after": after / max(count, 1)}


# ---------------------------------------------------------------------------------------------
# use


class Refiner:
    """Refines continuous parameters of a rule set's suggestions against their sketch.

    ``refine(sketches, normalized, discrete, steps)``: ``sketches`` (B, S, S) uint8
    preprocessed drawings (255 paper), ``normalized`` (B, C) starting estimates in [0, 1],
    ``discrete`` a list of B discrete-value dicts. Returns (B, C) refined estimates and the
    per-step history. Only applicable, non-integer parameters move.
    """

    def __init__(self, ruleset, net: RefinerNet, *, draw_size: int | None = None,
                 views: list[int] | None = None, backend: str | None = None):
        from shapefam.sketch2pm.fit import SketchDrawer

        self.ruleset = ruleset
        self.net = net.eval()
        self.draw_size = int(draw_size or net.spec.draw_size)
        self.drawer = SketchDrawer(ruleset, self.draw_size, backend=backend)
        self.views = views

    def closest_view(self, sketch: np.ndarray, x, disc, views=None) -> int:
        """The canonical view (of ``views``; None: all) whose drawing of ``x`` is nearest the
        sketch by chamfer distance; 0 when there is one."""
        from shapefam.sketch2pm.agreement import chamfer_distance

        if self.ruleset.dimension == 2:
            return 0
        if views is not None and len(views) == 1:  # nothing to choose: no drawing needed
            return int(views[0])
        params = self.ruleset.space.denormalize(np.clip(x, 0.0, 1.0), disc)
        drawings = self.drawer.draw(params, views=views)
        if len(drawings) == 1:
            return 0 if views is None else views[0]
        dists = [np.inf if d is None else chamfer_distance(sketch, d) for d in drawings]
        pick = int(np.argmin(dists))
        return pick if views is None else views[pick]

    def _draw(self, x, disc, view):
        params = self.ruleset.space.denormalize(np.clip(x, 0.0, 1.0), disc)
        img = self.drawer.draw(params, views=[view])[0]
        return np.full((self.draw_size, self.draw_size), 255, np.uint8) if img is None else img

    @torch.no_grad()
    def refine(self, sketches: np.ndarray, normalized: np.ndarray, discrete: list, steps: int = 2,
               views: list[int] | None = None) -> tuple[np.ndarray, list[np.ndarray]]:
        x = np.asarray(normalized, np.float64).copy()
        # integer parameters keep the network's value: a drawing changes only where one rounds
        # to the next integer, and refining them measured worse (jewelry star_points
        # 3.0 -> 3.7 %, deco_count 7.1 -> 7.2 % on 400 held-out sketches)
        space = self.ruleset.space
        movable = np.array([not p.integer for p in space.continuous])
        masks = np.stack([space.mask(d) & movable for d in discrete])
        views = views or [0] * len(x)
        history = [x.copy()]
        for _ in range(steps):
            renders = np.stack([self._draw(x[i], discrete[i], views[i]) for i in range(len(x))])
            inp = _pair_input(np.asarray(sketches), renders, self.net.spec.image_size)
            delta = self.net(inp).double().numpy()
            x = np.where(masks, np.clip(x + delta, 0.0, 1.0), x)
            history.append(x.copy())
        return x, history
