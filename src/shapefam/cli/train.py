"""``shapefam train``: train networks.

    shapefam train sketch2pm --ruleset R --data DIR --out runs/NAME [options]
    shapefam train tu-berlin --out FILE.pt [options]     (sketch-domain pre-training)
    shapefam train refiner --data DIR --out runs/NAME [--init-from MODEL.pt] [options]
    shapefam train descriptors --train VIEWS --val VIEWS --out runs/NAME [options]
"""
from __future__ import annotations

import argparse
import json
import logging

from shapefam.cli.progress import progress
from shapefam.errors import InputError

log = logging.getLogger(__name__)


def register(subparsers) -> None:
    parser = subparsers.add_parser("train", help="train networks (sketch2pm, tu-berlin pre-training, "
                                                 "refiner, descriptors)")
    sub = parser.add_subparsers(dest="target", metavar="TARGET", required=True)

    p = sub.add_parser("sketch2pm", help="train a sketch -> procedural-parameters network")
    p.add_argument("--ruleset", required=True, help="rule set name (must match the dataset)")
    p.add_argument("--data", required=True, help="dataset folder (manifest.json + shards/)")
    p.add_argument("--out", required=True, help="run folder, e.g. runs/NAME")
    p.add_argument("--preset", choices=("thesis", "fast"), default="fast",
                   help="thesis: SGD 0.01/0.0001; fast: AdamW one-cycle + augmentation (default)")
    p.add_argument("--epochs", type=int, help="epochs per phase")
    p.add_argument("--batch-size", type=int)
    p.add_argument("--image-size", type=int, help="network input side (default per backbone)")
    p.add_argument("--regression-image-size", type=int, metavar="PX",
                   help="side the regression branch reads (an area-reduced copy of the input; "
                        "default: the input side)")
    p.add_argument("--backbone", default="compact",
                   choices=("compact", "alexnet", "efficientnet_lite0"))
    p.add_argument("--arch", default="two_branch", choices=("two_branch", "shared"))
    p.add_argument("--pretrain", default="none", choices=("none", "imagenet", "tu-berlin"))
    p.add_argument("--pretrain-path", help="backbone checkpoint for --pretrain tu-berlin")
    p.add_argument("--lr", type=float, help="step rate for both phases (overrides the preset)")
    p.add_argument("--lr-classification", type=float, help="step rate of the classification phase")
    p.add_argument("--lr-regression", type=float,
                   help="step rate of the regression (or shared-trunk) phase")
    p.add_argument("--regression-dropout", type=float,
                   help="dropout of the regression branch (default: the preset's dropout)")
    p.add_argument("--regression-pool", type=int, metavar="N",
                   help="output grid (N x N) of the regression branch's compact backbone "
                        "(default 2)")
    p.add_argument("--classification-pool", type=int, metavar="N",
                   help="the same for the classification branch (default 2)")
    p.add_argument("--init-from", metavar="CHECKPOINT",
                   help="start from a trained network (a run's best.pt or a shipped model.pt)")
    p.add_argument("--phases", nargs="+", choices=("classification", "regression", "joint"),
                   help="train only these phases (e.g. --phases regression with --init-from)")
    p.add_argument("--regression-start", choices=("classifier", "checkpoint", "random"),
                   help="where the regression phase starts: the trained classifier (the "
                        "thesis's order, default), the --init-from network's own regression "
                        "branch (to fine-tune it further) or random weights (with --phases "
                        "regression: a regression network of its own, shipped beside a model's "
                        "classifiers; its classification branch stays untrained)")
    p.add_argument("--val-fraction", type=float, help="share of the shapes held out for validation")
    p.add_argument("--patience", type=int)
    p.add_argument("--select-classification-by", choices=("loss", "top1"),
                   help="validation figure that picks the classifier's best epoch (default loss)")
    p.add_argument("--max-train-rows", type=int, help="cap the number of training sketches")
    p.add_argument("--augment", action=argparse.BooleanOptionalAction, default=None)
    p.add_argument("--mirror", type=float,
                   help="share of training drawings mirrored left to right, with the sided "
                        "parameters' targets flipped (rule sets whose shapes are mirror-symmetric "
                        "in distribution: those with RuleSet.mirror_sided; no built-in one yet)")
    p.add_argument("--schedule", choices=("onecycle", "constant"),
                   help="step-rate schedule (default: the preset's; constant suits fine-tuning "
                        "with --init-from)")
    p.add_argument("--average-every", type=int, metavar="STEPS",
                   help="stochastic weight averaging: average the weights every STEPS steps and "
                        "judge and keep each epoch by the mean (default 0: off)")
    p.add_argument("--average-start", type=int, metavar="EPOCH",
                   help="first epoch (0-based, per phase) whose weights join the mean")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--resume", action="store_true", help="continue from checkpoints/last.pt")
    p.set_defaults(func=run_sketch2pm)

    q = sub.add_parser("tu-berlin", help="pre-train a backbone on TU-Berlin sketch classification")
    q.add_argument("--out", required=True, help="backbone checkpoint file to write")
    q.add_argument("--data", help="TU-Berlin folder (default $SHAPEFAM_DATA/tu-berlin)")
    q.add_argument("--backbone", default="compact",
                   choices=("compact", "alexnet", "efficientnet_lite0"))
    q.add_argument("--image-size", type=int)
    q.add_argument("--epochs", type=int, default=10)
    q.add_argument("--batch-size", type=int, default=64)
    q.add_argument("--categories", type=int, help="use the first N categories")
    q.add_argument("--per-category", type=int, help="use the first N sketches per category")
    q.add_argument("--threads", type=int, default=2)
    q.add_argument("--seed", type=int, default=0)
    q.set_defaults(func=run_tu_berlin)

    r = sub.add_parser("refiner", help="train a refiner: sketch + drawing of an estimate -> "
                                       "correction of the continuous parameters")
    r.add_argument("--data", required=True, help="training dataset folder (as for sketch2pm)")
    r.add_argument("--out", required=True, help="run folder (pairs/ and the checkpoints go there)")
    r.add_argument("--pairs", help="pairs folder (default OUT/pairs; drawn there when missing, "
                                   "resumed when partial)")
    r.add_argument("--per-row", type=int, default=2, help="perturbed estimates drawn per sketch")
    r.add_argument("--init-from", metavar="MODEL.pt",
                   help="start from this sketch2pm network's regression branch (recommended)")
    r.add_argument("--image-size", type=int, default=128, help="side both images are read at")
    r.add_argument("--epochs", type=int, default=8)
    r.add_argument("--batch-size", type=int, default=32)
    r.add_argument("--lr", type=float, default=2e-3, help="peak step rate (one-cycle)")
    r.add_argument("--workers", type=int, default=2, help="processes drawing the pairs")
    r.add_argument("--threads", type=int, default=2)
    r.add_argument("--seed", type=int, default=0)
    r.set_defaults(func=run_refiner)

    d = sub.add_parser("descriptors", help="train the multi-view point-descriptor network (thesis 3.1)")
    d.add_argument("--train", required=True, help="view set of the training shapes "
                                                  "(shapefam descriptors views)")
    d.add_argument("--val", required=True, help="view set of the validation shapes")
    d.add_argument("--out", required=True, help="run folder (resumes when it holds a run)")
    d.add_argument("--pairs", default="registration", choices=("registration", "truth"),
                   help="training correspondences: part-based registration (the thesis) or the "
                        "generator's exact ones (an upper bound)")
    d.add_argument("--shape-pairs", type=int, default=400, help="random shape pairs to match")
    d.add_argument("--steps", type=int, default=1600)
    d.add_argument("--batch-pairs", type=int, default=64,
                   help="corresponding pairs per step, each with a non-corresponding partner (64 "
                        "with --negatives hardest reads as many images as the thesis's 32 + 32)")
    d.add_argument("--negatives", default="hardest", choices=("hardest", "random"),
                   help="non-corresponding partners: the nearest other b in the batch (default) or "
                        "a random far sample (one more image stack per pair)")
    d.add_argument("--lr", type=float, default=1e-3)
    d.add_argument("--schedule", default="cosine", choices=("cosine", "constant"))
    d.add_argument("--eval-every", type=int, default=200)
    d.add_argument("--patience", type=int, default=4)
    d.add_argument("--width", type=int, default=16, help="channels of the first convolution")
    d.add_argument("--pooling", default="max", choices=("max", "mean"))
    d.add_argument("--rotations", type=int, default=1, choices=(1, 4),
                   help="in-plane rotations pooled over (4: the thesis's 36 views; 1: the 9 "
                        "rendered ones, turned at random in training)")
    d.add_argument("--dim", type=int, default=128, help="descriptor size")
    d.add_argument("--threads", type=int, default=2)
    d.add_argument("--seed", type=int, default=0)
    d.set_defaults(func=run_descriptors)


def run_sketch2pm(args) -> int:
    from shapefam.sketch2pm.config import TrainConfig
    from shapefam.sketch2pm.train import train

    overrides = {"ruleset": args.ruleset, "backbone": args.backbone, "architecture": args.arch,
                 "pretrain": args.pretrain, "pretrain_path": args.pretrain_path,
                 "image_size": args.image_size, "seed": args.seed, "num_threads": args.threads}
    for key, value in (("epochs", args.epochs), ("batch_size", args.batch_size),
                       ("patience", args.patience), ("max_train_rows", args.max_train_rows),
                       ("augment", args.augment), ("schedule", args.schedule),
                       ("average_every", args.average_every),
                       ("average_start", args.average_start),
                       ("val_fraction", args.val_fraction),
                       ("select_classification_by", args.select_classification_by),
                       ("regression_image_size", args.regression_image_size),
                       ("regression_dropout", args.regression_dropout),
                       ("regression_pool", args.regression_pool),
                       ("classification_pool", args.classification_pool),
                       ("init_checkpoint", args.init_from),
                       ("regression_start", args.regression_start),
                       ("phases", tuple(args.phases) if args.phases else None)):
        if value is not None:
            overrides[key] = value
    if args.lr is not None:
        overrides.update(lr_classification=args.lr, lr_regression=args.lr)
    for key in ("lr_classification", "lr_regression"):
        if getattr(args, key) is not None:
            overrides[key] = getattr(args, key)
    if args.mirror is not None:
        from shapefam.sketch2pm.augment import AugmentConfig
        overrides["augment_config"] = AugmentConfig(p_mirror=args.mirror)
    make = TrainConfig.thesis if args.preset == "thesis" else TrainConfig.fast
    config = make(**overrides)
    run = train(config, args.data, args.out, resume=args.resume, progress=progress)
    print(json.dumps({"run": str(run.out_dir), "checkpoint": str(run.best_checkpoint),
                      "seconds": round(run.seconds, 1), **run.final}, default=float))
    return 0


def run_tu_berlin(args) -> int:
    from shapefam.sketch2pm.pretrain import PretrainConfig, pretrain_tu_berlin

    config = PretrainConfig(backbone=args.backbone, image_size=args.image_size, epochs=args.epochs,
                            batch_size=args.batch_size, categories=args.categories,
                            per_category=args.per_category, seed=args.seed,
                            num_threads=args.threads)
    metrics = pretrain_tu_berlin(config, args.out, root=args.data, progress=progress)
    last = metrics["epochs"][-1] if metrics["epochs"] else {}
    print(json.dumps({"checkpoint": args.out, "seconds": round(metrics["seconds"], 1), **last}))
    return 0


def run_refiner(args) -> int:
    from pathlib import Path

    from shapefam.sketch2pm.refine import make_pairs, train_refiner

    out = Path(args.out)
    pairs = Path(args.pairs) if args.pairs else out / "pairs"
    make_pairs(args.data, pairs, per_row=args.per_row, workers=args.workers, seed=args.seed,
               progress=lambda i, n, t: log.info("pairs: %d/%d chunks, %.1f min", i, n, t / 60))
    best = train_refiner(pairs, args.data, out, init_from=args.init_from,
                         image_size=args.image_size, epochs=args.epochs,
                         batch_size=args.batch_size, lr=args.lr, threads=args.threads,
                         seed=args.seed, progress=log.info)
    history = json.loads((out / "metrics.json").read_text())
    print(json.dumps({"checkpoint": str(best), **min(history, key=lambda h: h["error_after"])}))
    return 0


def run_descriptors(args) -> int:
    from shapefam.descriptors.network import DescriptorNetConfig
    from shapefam.descriptors.pairs import correspondence_pairs
    from shapefam.descriptors.train import DescriptorTrainConfig, train_descriptors
    from shapefam.descriptors.views import load_view_set

    tconf, train = load_view_set(args.train)
    vconf, val = load_view_set(args.val)
    if (vconf.family, vconf.image_size) != (tconf.family, tconf.image_size):
        raise InputError(f"the validation views ({vconf.family}, {vconf.image_size} px) differ from the "
                         f"training views ({tconf.family}, {tconf.image_size} px)", field="--val")
    net = DescriptorNetConfig(image_size=tconf.image_size, width=args.width, out_dim=args.dim,
                              pooling=args.pooling, rotations=args.rotations)
    config = DescriptorTrainConfig(steps=args.steps, batch_pairs=args.batch_pairs, lr=args.lr,
                                   negatives=args.negatives, schedule=args.schedule,
                                   eval_every=args.eval_every, patience=args.patience, seed=args.seed,
                                   threads=args.threads, net=net)
    pairs = correspondence_pairs(tconf.family, train, shape_pairs=args.shape_pairs, method=args.pairs,
                                 seed=args.seed, progress=progress)
    best = train_descriptors(args.out, train, pairs, val, family=tconf.family, view_config=tconf.to_dict(),
                             config=config, progress=progress)
    print(json.dumps({"model": f"{args.out}/model.pt", "pairs": len(pairs), **best}))
    return 0
