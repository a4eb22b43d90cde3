"""Speed of the sketch -> parameters networks on this CPU, side by side in one run.

    python benchmarks/sketch2pm_networks.py [--threads 2] [--out results.json] [--quick]
    python benchmarks/sketch2pm_networks.py --regression-sizes 96 128 192 256   # input side

For each backbone and architecture: forward time per sketch at batch 1 (the interactive
case; median of repeated runs), end-to-end prediction time (preprocessing + network + top-3)
and training throughput (images/s for forward + backward + step of one branch at batch 64).
``--regression-sizes`` times instead the compact regression branch alone at batch 1 for each
input side (what a finer drawing for the regression costs a suggestion).
"""
from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np
import torch

from shapefam.sketch2pm.config import TrainConfig
from shapefam.sketch2pm.losses import log_loss, top_k_combinations
from shapefam.sketch2pm.networks import BACKBONES, ModelSpec, build_model, discrete_probabilities
from shapefam.sketch2pm.preprocess import preprocess_sketch
from shapefam.sketch2pm.train import images_to_input, make_optimizer

# a rule set the size of the thesis's containers: a few discrete, a dozen continuous params
NUM_CONTINUOUS, DISCRETE = 12, (6, 3)


def _sketch(size: int = 400) -> np.ndarray:
    import cv2
    img = np.full((size, size), 255, np.uint8)
    cv2.ellipse(img, (200, 120), (90, 30), 0, 0, 360, 0, 3)
    cv2.line(img, (110, 120), (140, 330), 0, 3)
    cv2.line(img, (290, 120), (260, 330), 0, 3)
    cv2.ellipse(img, (200, 330), (60, 20), 0, 0, 180, 0, 3)
    return img


def bench(threads: int = 2, quick: bool = False) -> list[dict]:
    """Measure every backbone x architecture. Timings are interleaved (round-robin over the
    models, medians over rounds) so that load from other processes hits all models alike and
    the ratios stay meaningful on a busy machine."""
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    raw = _sketch()
    models = []
    for backbone in BACKBONES:
        size = BACKBONES[backbone].default_image_size
        for arch in ("two_branch", "shared"):
            model = build_model(ModelSpec(arch, backbone, NUM_CONTINUOUS, DISCRETE, size)).eval()
            models.append((backbone, arch, size, model))

    def forward(model, x):
        with torch.inference_mode():
            out = model(x)
            top_k_combinations([p.numpy() for p in discrete_probabilities(out)], 3)

    def predict(model, size):
        forward(model, images_to_input(preprocess_sketch(raw, size)[None], size))

    rounds = 5 if quick else 20
    fwd = {i: [] for i in range(len(models))}
    pred = {i: [] for i in range(len(models))}
    for r in range(rounds + 2):  # two warm-up rounds
        for i, (_, _, size, model) in enumerate(models):
            x = torch.rand(1, 1, size, size)
            t = time.perf_counter()
            forward(model, x)
            t1 = time.perf_counter()
            predict(model, size)
            t2 = time.perf_counter()
            if r >= 2:
                fwd[i].append(t1 - t)
                pred[i].append(t2 - t1)
    rows = [{"backbone": b, "architecture": a, "image_size": s,
             "parameters_M": sum(p.numel() for p in m.parameters()) / 1e6,
             "forward_ms_batch1": 1000 * statistics.median(fwd[i]),
             "predict_ms_end_to_end": 1000 * statistics.median(pred[i])}
            for i, (b, a, s, m) in enumerate(models)]
    del models
    # training throughput of one branch (the two-branch net trains one branch at a time)
    steps = {}
    bs = 64
    trainers = []
    for backbone in BACKBONES:
        size = BACKBONES[backbone].default_image_size
        model = build_model(ModelSpec("two_branch", backbone, NUM_CONTINUOUS, DISCRETE, size)).train()
        opt, _ = make_optimizer(model.branch_parameters("classification"), 1e-3, TrainConfig.fast(), 10)
        trainers.append((backbone, model, opt, torch.rand(bs, 1, size, size)))
    target = torch.stack([torch.randint(0, n, (bs,)) for n in DISCRETE], 1)
    for r in range((2 if quick else 4) + 1):
        for backbone, model, opt, xb in trainers:
            t = time.perf_counter()
            loss = log_loss(model(xb, branches=("classification",)).discrete, target)
            opt.zero_grad()
            loss.backward()
            opt.step()
            if r:
                steps.setdefault(backbone, []).append(time.perf_counter() - t)
    for row in rows:
        row["train_images_per_s_one_branch"] = bs / statistics.median(steps[row["backbone"]])
    return rows


def regression_sizes(sizes, threads: int = 2, quick: bool = False) -> list[dict]:
    """Forward time at batch 1 of the compact two-branch network's regression branch (the
    shipped kind, channels-last as shipped) per input side, interleaved as in ``bench``."""
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    models = [(s, build_model(ModelSpec("two_branch", "compact", NUM_CONTINUOUS, DISCRETE, s))
               .eval().to(memory_format=torch.channels_last)) for s in sizes]
    times = {s: [] for s in sizes}
    for r in range((10 if quick else 40) + 2):
        for s, model in models:
            x = torch.rand(1, 1, s, s).to(memory_format=torch.channels_last)
            t = time.perf_counter()
            with torch.inference_mode():
                model(x, branches=("regression",))
            if r >= 2:
                times[s].append(time.perf_counter() - t)
    base = statistics.median(times[sizes[0]])
    return [{"image_size": s, "regression_ms_batch1": 1000 * statistics.median(times[s]),
             "ratio": statistics.median(times[s]) / base} for s in sizes]


def table(rows: list[dict]) -> str:
    head = ("| backbone | arch | input | params (M) | forward ms (batch 1) | predict ms (incl. "
            "preprocess) | train img/s (one branch) |\n|---|---|---|---|---|---|---|")
    lines = [f"| {r['backbone']} | {r['architecture']} | {r['image_size']} | {r['parameters_M']:.1f} | "
             f"{r['forward_ms_batch1']:.1f} | {r['predict_ms_end_to_end']:.1f} | "
             f"{r['train_images_per_s_one_branch']:.0f} |" for r in rows]
    return "\n".join([head, *lines])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", help="write the rows as JSON here")
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    ap.add_argument("--regression-sizes", type=int, nargs="+",
                    help="time the compact regression branch alone at these input sides")
    args = ap.parse_args(argv)
    if args.regression_sizes:
        rows = regression_sizes(args.regression_sizes, args.threads, args.quick)
        print(f"| input | regression branch ms (batch 1, {args.threads} threads) | "
              f"x {rows[0]['image_size']} px |\n|---|---|---|")
        print("\n".join(f"| {r['image_size']} | {r['regression_ms_batch1']:.1f} | {r['ratio']:.2f} |"
                        for r in rows))
    else:
        rows = bench(args.threads, args.quick)
        print(table(rows))
    if args.out:
        with open(args.out, "w") as fh:
            json.dump({"threads": args.threads, "torch": torch.__version__, "rows": rows}, fh, indent=1)


if __name__ == "__main__":
    main()
