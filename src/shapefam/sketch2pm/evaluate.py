"""Evaluation of sketch -> parameters models (thesis Tables 2.2-2.4, section 2.4.3).

Two test sets per rule set, both of shapes that training never saw:

* **(a) held-out shapes** - the clean synthetic line drawings of 20% of the generated shapes
  (split by shape: every sketch of a shape is on one side);
* **(b) human-like** - new shapes drawn with a stroke style and distortions that training never
  used: the hand-drawn pass of :func:`shapefam.sketch.style.hand_drawn` (wobble, width and
  pressure jitter, gaps, over-strokes) and a random perspective tilt of the whole drawing.

:func:`generate_datasets` writes the training set and both test sets in the shard format
(every image passed through :func:`~shapefam.sketch2pm.preprocess.preprocess_sketch`, the
function user sketches go through, so training and use see the same stroke normalization).
:func:`evaluate_model` and :func:`evaluate_predictions` compute the thesis's metrics: top-1 and
top-3 accuracy of the discrete combination (only valid combinations are ranked) and the mean
relative regression error over the applicable continuous parameters.
"""
from __future__ import annotations

import json
import logging
import os
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np

from shapefam.errors import InputError, check_array
from shapefam.sketch.shards import ShardWriter, SketchDataset
from shapefam.sketch2pm.preprocess import preprocess_sketch
from shapefam.sketch2pm.suggest import FrontView, rank_combinations, valid_combination_table

log = logging.getLogger(__name__)

TEST_B_SEED_OFFSET = 1_000_000   # shape seeds of the human-like set never collide with training
TUNE_SEED_OFFSET = 300_000       # the tuning set's shapes: neither training nor test (a) or (b)
HELD_OUT_EVERY = 5               # shape seed % 5 == 0 -> test set (a): 20% of the shapes


# ---------------------------------------------------------------------------------------------
# data


@dataclass(frozen=True)
class DatasetPlan:
    """Sizes and styles of the generated datasets of one rule set.

    ``shapes`` shapes are generated for training plus test set (a) (every fifth shape seed
    goes to (a)); ``human_shapes`` more for test set (b). ``variants`` sketches per shape
    (:class:`~shapefam.sketch.synthetic.SketchConfig.variants_per_shape`).
    """

    shapes: int = 1000
    human_shapes: int = 200
    variants: int = 1
    image_size: int = 96
    render_size: int = 256
    human_style: float = 1.0
    human_tilt: float = 0.06      # corner displacement of the perspective tilt, fraction of side
    shard_size: int = 256
    front_view_only: bool = False  # draw 3D shapes from their first canonical view only
    crown_outline_p: float = 0.0   # 2D trees: share of drawings with closed crown outlines
    frond_outline_p: float = 0.0   # 2D palms: share of drawings with each frond outlined
    antialias: bool = False        # grey stroke edges (preprocess_sketch(antialias=True))

    def __post_init__(self):
        if self.shapes < 0 or self.human_shapes < 0 or self.variants < 1 or self.image_size < 32:
            raise InputError("shapes, human_shapes >= 0, variants >= 1, image_size >= 32 needed")


def perspective_tilt(image: np.ndarray, amount: float, rng: np.random.Generator) -> np.ndarray:
    """Warp a drawing (H, W) uint8 (255 paper) by a random projective map: each corner moves by
    up to ``amount`` of the side (the paper held at an angle; training's affine augmentation
    cannot produce this)."""
    img = check_array("image", image, ndim=2, dtype_kind="u")
    h, w = img.shape
    src = np.float32([[0, 0], [w, 0], [w, h], [0, h]])
    dst = src + rng.uniform(-amount, amount, (4, 2)).astype(np.float32) * np.float32([w, h])
    m = cv2.getPerspectiveTransform(src, dst)
    return cv2.warpPerspective(img, m, (w, h), flags=cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_CONSTANT, borderValue=255)


def _writer(path: Path, rs, plan: DatasetPlan, kind: str) -> ShardWriter:
    space = rs.space
    return ShardWriter(path, ruleset=rs.name, ruleset_version=str(rs.version),
                       space=space.to_dict(), image_size=plan.image_size,
                       num_continuous=space.num_continuous,
                       discrete_sizes=[len(p.values) for p in space.discrete],
                       shard_size=plan.shard_size,
                       metadata={"kind": kind, "plan": plan.__dict__,
                                 "generator": "shapefam.sketch2pm.evaluate.generate_datasets"})


def _labels(rs, params) -> dict:
    space = rs.space
    cont = np.clip(space.normalize(params), 0.0, 1.0).astype(np.float32)
    return {"continuous": cont, "mask": space.mask(params),
            "discrete": space.discrete_indices(params)}


def generate_datasets(ruleset: str, out_dir: str | os.PathLike, plan: DatasetPlan = DatasetPlan(),
                      *, deadline: float | None = None, parts=("train", "human"),
                      workers: int = 1, tune_shapes: int = 0) -> dict:
    """Write ``out_dir/{train,test_a,test_b}`` shard datasets for one rule set (resumable).

    Parameters
    ----------
    ruleset : str
        A registered rule set name.
    out_dir : path
    plan : DatasetPlan
    deadline : float, optional
        ``time.time()`` after which no new training shape is started (the human-like set is
        still written); lets a fixed CPU budget decide the training-set size.
    parts : tuple of str
        Which parts to write: "train" (train + test_a), "test_a" (test set (a) alone: its
        fifth of the shapes, to re-measure a network whose data are gone), "human" (test_b)
        and/or "tune" (a tuning set drawn like test (a) from ``tune_shapes`` shapes of seeds no
        other part uses: for choosing inference settings away from the test sets).
    workers : int
        Processes drawing the sketches (1: this process). A shape's sketches depend only on
        its seed, so the datasets hold the same rows whatever the worker count (shards may
        order them differently).

    Returns
    -------
    dict
        ``{part: number of sketches}``.
    """
    from shapefam.parallel import make_executor
    from shapefam.procedural import get_ruleset

    rs = get_ruleset(ruleset)
    if plan.front_view_only:
        rs = FrontView(rs)
    out = Path(out_dir)
    folders = {"train": ("train", "test_a"), "test_a": ("test_a",), "human": ("test_b",),
               "tune": ("tune",)}
    unknown = sorted(set(parts) - set(folders))
    if unknown:
        raise InputError(f"unknown part(s) {', '.join(unknown)} (known: {', '.join(folders)})",
                         field="parts")
    if "tune" in parts and plan.shapes > TUNE_SEED_OFFSET:
        raise InputError(f"with more than {TUNE_SEED_OFFSET} shapes the tuning set's seeds would "
                         "be training shapes", field="shapes")
    for part in parts:
        for name in folders.get(part, ()):
            _check_same_drawing_plan(out / name, plan)
    counts = {}
    with make_executor(workers=int(workers)) as executor:
        if "train" in parts:
            with _writer(out / "train", rs, plan, "train") as w_train, \
                    _writer(out / "test_a", rs, plan, "test_a") as w_test:
                done = w_train.done_shape_ids | w_test.done_shape_ids
                todo = [seed for seed in range(plan.shapes) if seed not in done]
                for seed, rows in _draw_shapes(executor, ruleset, plan, "clean", todo, deadline):
                    (w_test if seed % HELD_OUT_EVERY == 0 else w_train).add_shape(seed, rows)
            counts["train"], counts["test_a"] = w_train.num_rows, w_test.num_rows
        elif "test_a" in parts:
            with _writer(out / "test_a", rs, plan, "test_a") as w:
                todo = [seed for seed in range(0, plan.shapes, HELD_OUT_EVERY)
                        if seed not in w.done_shape_ids]
                for seed, rows in _draw_shapes(executor, ruleset, plan, "clean", todo, deadline):
                    w.add_shape(seed, rows)
            counts["test_a"] = w.num_rows
        if "human" in parts:
            with _writer(out / "test_b", rs, plan, "test_b") as w:
                done = w.done_shape_ids
                todo = [TEST_B_SEED_OFFSET + i for i in range(plan.human_shapes)
                        if TEST_B_SEED_OFFSET + i not in done]
                for seed, rows in _draw_shapes(executor, ruleset, plan, "human", todo, None):
                    w.add_shape(seed, rows)
            counts["test_b"] = w.num_rows
        if "tune" in parts:
            with _writer(out / "tune", rs, plan, "tune") as w:
                todo = [TUNE_SEED_OFFSET + i for i in range(int(tune_shapes))
                        if TUNE_SEED_OFFSET + i not in w.done_shape_ids]
                for seed, rows in _draw_shapes(executor, ruleset, plan, "clean", todo, None):
                    w.add_shape(seed, rows)
            counts["tune"] = w.num_rows
    return counts


# plan fields a resumed build may change: how many shapes, not how they are drawn
_RESUMABLE_FIELDS = ("shapes", "human_shapes", "shard_size")


def _check_same_drawing_plan(part_dir: Path, plan: DatasetPlan) -> None:
    """Refuse to resume a dataset part drawn with another plan (a style option, the tilt...):
    the new rows would be drawn differently from the stored ones. Fields an older manifest
    lacks count as their defaults (they did not exist, so the old build drew that way)."""
    manifest = part_dir / "manifest.json"
    if not manifest.is_file():
        return
    stored = json.loads(manifest.read_text()).get("metadata", {}).get("plan")
    if stored is None:
        return
    defaults = DatasetPlan().__dict__
    for key, value in plan.__dict__.items():
        if key in _RESUMABLE_FIELDS:
            continue
        before = stored.get(key, defaults[key])
        if before != value:
            raise InputError(f"the stored sketches were drawn with {key}={before!r}, this build "
                             f"asks for {value!r}: draw into a new folder", path=manifest,
                             field=f"metadata.plan.{key}")


CHUNK = 8  # shapes per worker task: large enough to amortize a task, small enough to lose little


def _draw_shapes(executor, ruleset: str, plan: DatasetPlan, style: str, seeds: list[int],
                 deadline: float | None):
    """Yield ``(seed, rows)`` for ``seeds`` as the executor finishes them; after ``deadline``
    no more are yielded (work still in flight is dropped, a resumed run redoes it)."""
    chunks = [(ruleset, plan.__dict__, style, seeds[i:i + CHUNK]) for i in range(0, len(seeds), CHUNK)]
    finished = 0
    for _, results in executor.imap_unordered(_draw_chunk, chunks):
        for seed, rows in results:
            yield seed, rows
            finished += 1
        if deadline is not None and time.time() > deadline:
            log.info("%s: deadline reached after %d new shapes", ruleset, finished)
            return


@lru_cache(maxsize=4)
def _generator(ruleset: str, plan: DatasetPlan, style: str):
    """The rule set and sketch generator of one style, made once per process."""
    from shapefam.procedural import get_ruleset
    from shapefam.sketch.synthetic import SketchConfig, SketchGenerator

    rs = get_ruleset(ruleset)
    if plan.front_view_only:
        rs = FrontView(rs)
    # drawn at twice the stored side (four times where strokes keep their sub-pixel place)
    size = min((4 if plan.antialias else 2) * plan.image_size, plan.render_size)
    if style == "human":
        cfg = SketchConfig(image_size=size, render_size=plan.render_size, line_width=1.8,
                           variants_per_shape=1, style_strength=plan.human_style,
                           crown_outline_p=plan.crown_outline_p, frond_outline_p=plan.frond_outline_p)
    else:
        cfg = SketchConfig(image_size=size, render_size=plan.render_size,
                           variants_per_shape=plan.variants, crown_outline_p=plan.crown_outline_p,
                           frond_outline_p=plan.frond_outline_p)
    return rs, SketchGenerator(rs, cfg)


def _draw_chunk(task) -> list[tuple[int, list[dict]]]:
    """Worker (module level: picklable): every sketch row of a chunk of shape seeds."""
    ruleset, plan_fields, style, seeds = task
    plan = DatasetPlan(**plan_fields)
    rs, gen = _generator(ruleset, plan, style)
    tilt = plan.human_tilt if style == "human" else None
    return [(seed, _shape_rows(rs, gen, seed, tilt, plan)) for seed in seeds]


def _shape_rows(rs, gen, seed: int, tilt: float | None, plan: DatasetPlan) -> list[dict]:
    params = rs.sample(np.random.default_rng([seed, 0x5A3]))
    labels = _labels(rs, params)
    rng = np.random.default_rng([seed, 0x711])
    rows = []
    for sk in gen.sketches(params, seed=seed):
        img = sk.image
        if tilt:
            img = perspective_tilt(img, tilt, rng)
        try:
            img = preprocess_sketch(img, plan.image_size, antialias=plan.antialias)
        except InputError:
            log.warning("%s seed %d: empty sketch skipped", rs.name, seed)
            continue
        rows.append({"image": img, "variant": sk.variant.name,
                     "provenance": {"seed": seed, "params": params}, **labels})
    return rows


def read_provenance(dataset: SketchDataset) -> list[dict]:
    """Every row's provenance record, in row order (reads each shard's JSONL once)."""
    import json

    rows = []
    for entry in dataset.manifest["shards"]:
        with open(dataset.directory / entry["provenance"]) as fh:
            rows.extend(json.loads(line) for line in fh)
    return [rows[i] for i in dataset.indices]


def resample_dataset(src: str | os.PathLike, dst: str | os.PathLike, size: int) -> Path:
    """Copy a dataset with every image re-normalized at another size (``preprocess_sketch``
    on the stored image), labels and provenance unchanged. Resumable like any ShardWriter."""
    ds = SketchDataset(src)
    prov = read_provenance(ds)
    m = ds.manifest
    with ShardWriter(dst, ruleset=m["ruleset"], ruleset_version=m["ruleset_version"],
                     space=m["space"], image_size=int(size), num_continuous=ds.num_continuous,
                     discrete_sizes=ds.discrete_sizes, shard_size=int(m.get("shard_size", 256)),
                     metadata={**m.get("metadata", {}), "resampled_from": str(src)}) as w:
        done = w.done_shape_ids
        for i in range(len(ds)):
            row = ds[i]
            if row["shape_id"] in done:
                continue
            p = {k: v for k, v in prov[i].items() if k not in ("shape_id", "variant")}
            w.add(image=preprocess_sketch(row["image"], int(size), antialias=ds.antialias),
                  continuous=row["continuous"],
                  mask=row["mask"], discrete=row["discrete"], shape_id=row["shape_id"],
                  variant=row["variant"], provenance=p)
    return Path(dst)


# ---------------------------------------------------------------------------------------------
# metrics


def evaluate_predictions(combos: np.ndarray, continuous: np.ndarray, dataset_rows: dict,
                         ks=(1, 3), visible: np.ndarray | None = None) -> dict:
    """Metrics of ranked predictions against a dataset's labels.

    Parameters
    ----------
    combos : (B, k, R) int
        Ranked discrete combinations (best first).
    continuous : (B, C) float
        Predicted normalized continuous parameters.
    dataset_rows : dict
        ``discrete`` (B, R), ``continuous`` (B, C), ``mask`` (B, C) (e.g. a
        :meth:`SketchDataset.batch` result).

    Returns
    -------
    dict
        ``top1``, ``top3`` (fractions), ``regression_error`` (mean |pred - true| over applicable
        parameters, in units of each parameter's range), ``regression_error_per_sketch_mean``
        (the mean over sketches of each sketch's own mean) and ``n``; with ``visible`` (C,) bool
        (:attr:`ContinuousParameter.visible`) holding a False, also
        ``regression_error_visible`` over the applicable parameters a drawing can show.
    """
    target = np.asarray(dataset_rows["discrete"])
    out: dict = {"n": int(len(target))}
    if target.shape[1]:
        hit = (np.asarray(combos) == target[:, None, :]).all(axis=2)
        for k in ks:
            out[f"top{k}"] = float(hit[:, :k].any(axis=1).mean()) if len(hit) else float("nan")
    mask = np.asarray(dataset_rows["mask"], bool)
    if mask.shape[1]:
        diff = np.abs(np.asarray(continuous, np.float64) - dataset_rows["continuous"])
        out["regression_error"] = float(diff[mask].mean()) if mask.any() else float("nan")
        per = [d[m].mean() for d, m in zip(diff, mask) if m.any()]
        out["regression_error_per_sketch_mean"] = float(np.mean(per)) if per else float("nan")
        if visible is not None and not np.all(visible):
            shown = mask & np.asarray(visible, bool)[None, :]
            out["regression_error_visible"] = float(diff[shown].mean()) if shown.any() else float("nan")
    return out


def paired_rows(dataset: SketchDataset, other: SketchDataset) -> np.ndarray:
    """For each row of ``dataset``, the row of ``other`` holding the same sketch (shape id and
    variant): the same sets drawn at another size, whose rows may be stored in another order."""
    rows = dataset.indices
    return positions_of(dataset.shape_id[rows], dataset.variant[rows], other)


def positions_of(shape_ids, variants, other: SketchDataset) -> np.ndarray:
    """The rows of ``other`` that hold these sketches (shape id and variant, one each)."""
    rows = other.indices
    where = {(int(s), str(v)): i for i, (s, v) in enumerate(zip(other.shape_id[rows],
                                                               other.variant[rows]))}
    keys = [(int(s), str(v)) for s, v in zip(shape_ids, variants)]
    missing = [k for k in keys if k not in where]
    if missing:
        raise InputError(f"{len(missing)} of {len(keys)} sketches are not in {other.directory} "
                         f"(first: shape {missing[0][0]}, variant {missing[0][1]!r}); pair a "
                         "test set with the same sketches drawn at the other size",
                         path=other.directory)
    return np.array([where[k] for k in keys], dtype=np.int64)


def evaluate_model(predictor, dataset: SketchDataset, ruleset, *, batch_size: int = 128,
                   limit: int | None = None, fine_dataset: SketchDataset | None = None) -> dict:
    """Run a :class:`~shapefam.sketch2pm.predict.SketchPredictor` (built with
    ``preprocess=False``: dataset images are already normalized) over a dataset and compute
    :func:`evaluate_predictions` with valid-only ranking. The predictor reads as it would read
    a person's sketch (its second look included, where set). A predictor with a regression
    network of its own reads its drawings from ``fine_dataset``: the same sketches at that
    network's side (:func:`paired_rows`)."""
    from shapefam.sketch2pm.train import images_to_input

    side = getattr(predictor, "regression_side", None)
    if side is not None and fine_dataset is None:
        raise InputError(f"the predictor's regression network reads {side} px drawings: pass "
                         "the same sketches drawn at that size as fine_dataset",
                         field="fine_dataset")
    pairs = paired_rows(dataset, fine_dataset) if side is not None else None
    table = valid_combination_table(ruleset)
    n = len(dataset) if limit is None else min(limit, len(dataset))
    combos, conts, rows = [], [], {"discrete": [], "continuous": [], "mask": []}
    for i in range(0, n, batch_size):
        idx = np.arange(i, min(i + batch_size, n))
        b = dataset.batch(idx)
        fine = (None if pairs is None else
                images_to_input(fine_dataset.batch(pairs[idx])["images"], side))
        cont, probs_t = predictor.read(images_to_input(b["images"], predictor.spec.image_size), fine)
        probs = [p.numpy() for p in probs_t]
        c, _ = rank_combinations(probs, table, 3)
        combos.append(c)
        conts.append(cont.numpy())
        for key in rows:
            rows[key].append(b[key])
    if not combos:
        raise InputError("dataset is empty", path=dataset.directory)
    rows = {k: np.concatenate(v) for k, v in rows.items()}
    return evaluate_predictions(np.concatenate(combos), np.concatenate(conts), rows,
                                visible=ruleset.space.visible())


def _main(argv=None) -> None:
    """``python -m shapefam.sketch2pm.evaluate generate RULESET OUT [--shapes N] ...``"""
    import argparse

    ap = argparse.ArgumentParser(description="generate sketch2pm train/test datasets")
    ap.add_argument("ruleset")
    ap.add_argument("out")
    ap.add_argument("--shapes", type=int, default=1000)
    ap.add_argument("--human-shapes", type=int, default=200)
    ap.add_argument("--variants", type=int, default=1)
    ap.add_argument("--image-size", type=int, default=96)
    ap.add_argument("--minutes", type=float, default=None,
                    help="stop starting new training shapes after this many minutes")
    ap.add_argument("--parts", default="train,human",
                    help="comma-separated: train (train + test_a), test_a (alone), human "
                         "(test_b), tune")
    ap.add_argument("--tune-shapes", type=int, default=0,
                    help="shapes in the tuning set (--parts tune; seeds from 300000)")
    ap.add_argument("--front-view-only", action="store_true")
    ap.add_argument("--antialias", action="store_true",
                    help="grey stroke edges that keep where a line lies to a fraction of a pixel "
                         "(draw with --render-size of at least four times --image-size)")
    ap.add_argument("--render-size", type=int, default=DatasetPlan.render_size,
                    help="width of the line drawing before cropping (default %(default)s)")
    ap.add_argument("--workers", type=int, default=1, help="processes drawing sketches (default 1)")
    ap.add_argument("--crown-outlines", type=float, default=0.0, metavar="P",
                    help="2D trees: share of drawings whose leaves are closed into one crown "
                         "outline (default 0)")
    ap.add_argument("--frond-outlines", type=float, default=0.0, metavar="P",
                    help="2D palms: share of drawings with each frond closed into its own "
                         "outline (default 0)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    cv2.setNumThreads(1)
    plan = DatasetPlan(shapes=args.shapes, human_shapes=args.human_shapes, variants=args.variants,
                       image_size=args.image_size, front_view_only=args.front_view_only,
                       antialias=args.antialias, render_size=args.render_size,
                       crown_outline_p=args.crown_outlines, frond_outline_p=args.frond_outlines)
    deadline = None if args.minutes is None else time.time() + 60 * args.minutes
    t = time.time()
    counts = generate_datasets(args.ruleset, args.out, plan, deadline=deadline,
                               parts=tuple(args.parts.split(",")), workers=args.workers,
                               tune_shapes=args.tune_shapes)
    log.info("%s: %s in %.0f s", args.ruleset, counts, time.time() - t)


if __name__ == "__main__":
    _main()
