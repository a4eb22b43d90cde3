"""Learned refinement against the network alone: regression error after each refining step.

    python benchmarks/sketch2pm_refine.py --ruleset jewelry --refiner RUN/best.pt \\
        --data WORK/jewelry/test_a [--limit 600] [--steps 3] [--name jewelry_a]

The shipped network (or ``--model``) reads each test sketch; its first suggestion (discrete
values and regressed continuous parameters) is refined ``--steps`` times by the refiner
(``shapefam.sketch2pm.refine``), each step drawing the estimate again. Reported per step: the
regression error (mean |x - true| over the applicable continuous parameters, normalized by each
range: the issue's metric), the same over the visible parameters, per parameter at the start
and at the end, and seconds per sketch. Results: benchmarks/results/sketch2pm_refine.{json,md}
(one entry per ``--name``) and a picture of the first sketches
(sketch2pm_refine_NAME.png: the sketch in grey, the estimate's drawing in red before and after).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
sys.path.insert(0, str(ROOT / "src"))


def run(args) -> dict:
    import torch

    from shapefam.procedural import get_ruleset
    from shapefam.sketch.shards import SketchDataset
    from shapefam.sketch2pm.fit import sketch_views
    from shapefam.sketch2pm.refine import Refiner, load_refiner, row_view
    from shapefam.sketch2pm.suggest import Suggester

    torch.set_num_threads(args.threads)
    rs = get_ruleset(args.ruleset)
    ds = SketchDataset(args.data, verify=False)
    idx = np.arange(min(args.limit, len(ds)))
    b = ds.batch(idx)
    sug = Suggester.load(args.ruleset, args.model, threads=None)
    net = load_refiner(args.refiner)
    if net.spec.ruleset != rs.name:
        raise SystemExit(f"{args.refiner}: a refiner for {net.spec.ruleset!r}, not {rs.name!r}")
    if net.spec.draw_size != ds.image_size:
        raise SystemExit(f"{args.data}: drawn at {ds.image_size} px; the refiner compares "
                         f"{net.spec.draw_size} px drawings")
    refiner = Refiner(rs, net)
    t0 = time.time()
    firsts = [s[0] for s in sug.suggest_prepared(b["images"], k=1)]
    seconds_network = (time.time() - t0) / len(idx)
    start = np.stack([s.continuous_normalized for s in firsts])
    disc = [s.discrete for s in firsts]
    t0 = time.time()
    # the view each estimate is drawn in is picked from the sketch, as Suggester.refine does
    # (the row's own camera is ground truth; it is only counted, beside the pick)
    views = [refiner.closest_view(b["images"][i], start[i], disc[i], sketch_views(rs))
             for i in range(len(idx))]
    row_views = [row_view(ds.provenance(int(i))["variant"]) for i in idx]
    steps = [[] for _ in range(args.steps + 1)]
    for j in range(0, len(idx), 32):
        sl = slice(j, j + 32)
        _, hist = refiner.refine(b["images"][sl], start[sl], disc[sl], steps=args.steps,
                                 views=views[sl])
        for t, h in enumerate(hist):
            steps[t].append(h)
    seconds_refine = (time.time() - t0) / len(idx)
    est = [np.concatenate(s) for s in steps]
    true, mask, vis = b["continuous"].astype(np.float64), b["mask"], rs.space.visible()
    true_disc = [{p.name: ds.provenance(int(i))["params"][p.name] for p in rs.space.discrete}
                 for i in idx]
    right = np.array([d == t for d, t in zip(disc, true_disc)])
    per_step = []
    for t, x in enumerate(est):
        e = np.abs(x - true)
        per_step.append({"step": t, "regression_error": float(e[mask].mean()),
                         "regression_error_visible": float(e[mask & vis[None]].mean()),
                         "regression_error_top1_right": float(e[right][mask[right]].mean())})
    e0, e1 = np.abs(est[0] - true), np.abs(est[-1] - true)
    per_param = {name: {"start": float(e0[mask[:, c], c].mean()), "end": float(e1[mask[:, c], c].mean())}
                 for c, name in enumerate(rs.space.continuous_names) if mask[:, c].any()}
    if args.picture:
        picture(rs, refiner, b["images"][:8], est[0][:8], est[-1][:8], disc[:8], views[:8],
                RESULTS / f"sketch2pm_refine_{args.name or args.ruleset}.png")
    return {"ruleset": rs.name, "data": str(args.data), "sketches": int(len(idx)),
            "refiner": str(args.refiner), "model": str(args.model or "shipped"),
            "steps": per_step, "per_parameter": per_param, "top1": float(right.mean()),
            "view_as_drawn": float(np.mean([v == r for v, r in zip(views, row_views)])),
            "seconds_per_sketch_network": seconds_network,
            "seconds_per_sketch_refine": seconds_refine, "refine_steps": args.steps,
            "command": " ".join(sys.argv)}


def picture(rs, refiner, sketches, before, after, disc, views, path) -> None:
    """Two sketches per row, each twice: the estimate's drawing (red) over the sketch (grey),
    from the network and after refining, labelled."""
    from PIL import Image

    from shapefam.sketch2pm.human_gallery import _label

    tiles = []
    for i in range(len(sketches)):
        pair = []
        for x, name in ((before[i], "network"), (after[i], "refined")):
            d = refiner._draw(x, disc[i], views[i])
            rgb = np.stack([sketches[i]] * 3, -1).astype(np.float32)
            rgb = 255 - (255 - rgb) * 0.45          # the sketch in light grey
            rgb[d < 128] = (220, 30, 30)
            pair.append(_label(rgb.astype(np.uint8), name))
        tiles.append(np.concatenate(pair, 1))
    gap = np.full((tiles[0].shape[0], 12, 3), 255, np.uint8)
    rows = [np.concatenate([tiles[j], gap, tiles[j + 1]], 1) if j + 1 < len(tiles)
            else np.concatenate([tiles[j], gap, np.full_like(tiles[j], 255)], 1)
            for j in range(0, len(tiles), 2)]
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.concatenate(rows, 0)).save(path)


def markdown(results: dict) -> str:
    lines = ["# Learned refinement (`benchmarks/sketch2pm_refine.py`)", "",
             "The network's first suggestion, then the refiner's steps (each draws the estimate "
             "again). Regression error: mean |x - true| over the applicable continuous parameters, "
             "normalized by each range; 'visible': those a drawing can show; 'top-1 right': only "
             "the sketches whose discrete values the network read right.", ""]
    for name, r in results.items():
        lines += [f"## {name}", "", f"{r['sketches']} sketches of `{r['data']}`, refiner "
                  f"`{r['refiner']}`, network {r['model']} (top-1 {r['top1']:.1%}); "
                  f"{r['seconds_per_sketch_refine']:.2f} s per sketch for {r['refine_steps']} "
                  f"steps (the network: {1000 * r['seconds_per_sketch_network']:.1f} ms)"
                  + (f"; the view picked from the sketch is the one it was drawn in for "
                     f"{r['view_as_drawn']:.1%}" if "view_as_drawn" in r else "") + ".", "",
                  "| step | regression error | visible | top-1 right |", "|---|---|---|---|"]
        for s in r["steps"]:
            lines.append(f"| {s['step']} | {s['regression_error']:.2%} | "
                         f"{s['regression_error_visible']:.2%} | {s['regression_error_top1_right']:.2%} |")
        lines += ["", "| parameter | network | refined |", "|---|---|---|"]
        for p, v in r["per_parameter"].items():
            lines.append(f"| {p} | {v['start']:.1%} | {v['end']:.1%} |")
        lines += ["", f"`{r['command']}`", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--ruleset", required=True)
    p.add_argument("--refiner", required=True, help="refiner checkpoint (train refiner's best.pt)")
    p.add_argument("--data", required=True, help="test dataset folder, e.g. WORK/R/test_a")
    p.add_argument("--model", help="sketch2pm network (default: the shipped one)")
    p.add_argument("--limit", type=int, default=600)
    p.add_argument("--steps", type=int, default=3)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--name", help="entry name (default: the rule set)")
    p.add_argument("--no-picture", dest="picture", action="store_false")
    args = p.parse_args(argv)
    result = run(args)
    path = RESULTS / "sketch2pm_refine.json"
    results = json.loads(path.read_text()) if path.exists() else {}
    results[args.name or args.ruleset] = result
    RESULTS.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(results, indent=1))
    (RESULTS / "sketch2pm_refine.md").write_text(markdown(results))
    print(markdown({args.name or args.ruleset: result}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
