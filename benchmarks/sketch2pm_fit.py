"""Does fitting the suggestions to the sketch beat the network alone? Both on the same sketches.

    python benchmarks/sketch2pm_fit.py [--work WORK] [--rulesets containers,jewelry] [--below 0.9]

For each rule set: test sets like ``benchmarks/sketch2pm.py``'s ((a) every fifth of ``--shapes``
clean shapes, held out from the shipped model's training by the same seed rule; (b)
``--human-shapes`` new shapes in the hand-drawn style with a tilt), written to WORK/R (resumable;
the 80 % training part is drawn too and not used). Every sketch gets the shipped network's top-3
suggestions; when the first one's probability is below ``--below``, the three are fitted to the
sketch (``Suggester.fit``, ``--evaluations`` drawings each) and re-ranked by drawing distance.
Both rankings are scored side by side: top-1 / top-3 of the discrete combination and the
regression error of the first suggestion (applicable parameters, units of each range; the
"visible" figure leaves out what a drawing cannot show). Per-sketch records go to
WORK/R/fit_records_<set>.jsonl, so an interrupted run resumes where it stopped.

Writes benchmarks/results/sketch2pm_fit.md and .json.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
SETS = {"a": "test_a", "b": "test_b"}


def _combo(space, s) -> list[int]:
    return [int(p.index(s.discrete[p.name])) for p in space.discrete]


def _record(sug, fit_cfg, below, image, row) -> dict:
    space = sug.ruleset.space
    net = sug.suggest_prepared(image[None], k=3)[0]
    t0 = time.perf_counter()
    fitted = sug.fit(image, net, fit_cfg, below=below, prepared=True)
    seconds = time.perf_counter() - t0
    truth = [int(v) for v in row["discrete"]]
    mask = np.asarray(row["mask"], bool)
    vis = space.visible()
    out = {"truth": truth, "p1": float(net[0].probability), "fitted": fitted[0].drawing_distance is not None,
           "seconds": seconds,
           "net_ranking": [{"combo": _combo(space, n), "probability": n.probability} for n in net],
           "fit_ranking": [{"combo": _combo(space, f), "distance": f.drawing_distance} for f in fitted]}
    for name, ranked in (("net", net), ("fit", fitted)):
        combos = [_combo(space, s) for s in ranked]
        diff = np.abs(np.asarray(ranked[0].continuous_normalized) - np.asarray(row["continuous"]))
        out[name] = {"top1": combos[0] == truth, "top3": truth in combos[:3],
                     "err": diff[mask].tolist(), "err_visible": diff[mask & vis].tolist(),
                     "distance": ranked[0].drawing_distance}
    return out


def _read_records(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def run_set(sug, ds, path: Path, fit_cfg, below: float, limit: int | None, start: int = 0) -> list[dict]:
    """Per-sketch records of one test set (resumes from ``path``). A sketch already scored at
    another threshold with the same fit settings is reused when it falls on the same side of
    this threshold (the fit is deterministic)."""
    done = _read_records(path) if path.is_file() else []
    donors = {}
    stem = path.name.split("_below")[0]      # set and first index
    evals = path.name.split("_evals")[1]     # evaluations and margin
    for other in sorted(path.parent.glob(f"{stem}_below*_evals{evals}")):  # same fit settings
        if other != path:
            for r in _read_records(other):
                if (r["p1"] < below) == r["fitted"]:
                    donors[r["index"]] = r
    n = len(ds) if limit is None else min(start + limit, len(ds))
    t0 = time.perf_counter()
    with open(path, "a") as fh:
        for i in range(start + len(done), n):
            row = ds[i]
            rec = donors.get(i) or {"index": i, **_record(sug, fit_cfg, below, row["image"], row)}
            fh.write(json.dumps(rec) + "\n")
            fh.flush()
            done.append(rec)
            if (i + 1) % 25 == 0 or i + 1 == n:
                fitted = sum(r["fitted"] for r in done)
                print(f"  {path.name}: {i + 1 - start}/{n - start} sketches, {fitted} fitted, "
                      f"{time.perf_counter() - t0:.0f} s", flush=True)
    return done[:n - start]


def summarize(records: list[dict]) -> dict:
    out = {"n": len(records), "fitted": int(sum(r["fitted"] for r in records))}
    for name in ("net", "fit"):
        out[name] = {
            "top1": float(np.mean([r[name]["top1"] for r in records])),
            "top3": float(np.mean([r[name]["top3"] for r in records])),
            "regression_error": float(np.mean([e for r in records for e in r[name]["err"]])),
            "regression_error_visible": float(np.mean([e for r in records for e in r[name]["err_visible"]])),
        }
    secs = [r["seconds"] for r in records if r["fitted"]]
    out["seconds_per_fitted_sketch"] = float(np.median(secs)) if secs else 0.0
    return out


def _markdown(results: dict) -> str:
    lines = ["# sketch2pm: fitting suggestions to the sketch", "",
             "Generated by `python benchmarks/sketch2pm_fit.py` (settings per row below). The shipped network's "
             "top-3 suggestions, and the same three fitted to the sketch and re-ranked by drawing "
             "distance (`Suggester.fit`) when the first one's probability is below the threshold; "
             "both on the same sketches. (a): held-out clean line drawings; (b): hand-drawn style "
             "with a perspective tilt. Regression error: first suggestion, applicable parameters, "
             "units of each range (visible: without what a drawing cannot show). Time: median "
             "seconds per fitted sketch, on the shared 2-core CPU.", "",
             "| rule set | set | sketches | fitted | top-1 network | top-1 fitted | top-3 network "
             "| top-3 fitted | regr. network | regr. fitted | visible network | visible fitted | s / fitted sketch |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for rs, sets in results["rulesets"].items():
        for key, s in sets.items():
            if key == "tu_berlin":
                continue
            n, f = s["net"], s["fit"]
            lines.append(f"| {rs} | ({key}) | {s['n']} | {s['fitted']} | {n['top1']:.1%} | {f['top1']:.1%} | "
                         f"{n['top3']:.1%} | {f['top3']:.1%} | {n['regression_error']:.1%} | "
                         f"{f['regression_error']:.1%} | {n['regression_error_visible']:.1%} | "
                         f"{f['regression_error_visible']:.1%} | {s['seconds_per_fitted_sketch']:.1f} |")
    lines += ["", "Settings per row: fit below top-1 probability, drawings per suggestion, compass steps, "
                  "clean shapes drawn (every fifth in (a)), human-like shapes, sketch limit:", ""]
    for rs, sets in results["rulesets"].items():
        for key, s in sets.items():
            if key == "tu_berlin":
                continue
            c = s["config"]
            lines.append(f"* {rs} ({key}): below {c['below']}, {c['evaluations']} drawings, switch margin "
                         f"{c.get('margin', 0)}, steps {c['steps']}, --shapes {c['shapes']}, "
                         f"--human-shapes {c['human_shapes']}, first sketch {c.get('start', {}).get(key, 0)}, "
                         f"--limit {c['limit']}")
    lines += ["", "Pictures of sketches whose first suggestion the fit changed (per row: the sketch, the "
                  "network's first suggestion drawn, the fitted one drawn): "
              + ", ".join(f"[{rs}](sketch2pm_fit_{rs}.png)" for rs in results["rulesets"])]
    tub = {rs: sets["tu_berlin"]["sketches"] for rs, sets in results["rulesets"].items() if "tu_berlin" in sets}
    if tub:
        lines += ["", "Real sketches (TU-Berlin, the first sketch of each category the gallery samples, "
                      "always fitted; per row the sketch, the network's first suggestion drawn, the "
                      "fitted one drawn). The fitted distance is what the fit minimizes, so it is "
                      "lower by construction: these are pictures to judge, not a score. "
                  + ", ".join(f"[{rs}](sketch2pm_fit_tu_berlin_{rs}.png)" for rs in tub), "",
                  "| rule set | category | network's first | fitted first | distance network | distance fitted |",
                  "|---|---|---|---|---|---|"]
        for rs, items in tub.items():
            for it in items:
                lines.append(f"| {rs} | {it['category']} | {', '.join(map(str, it['network'].values()))} | "
                             f"{', '.join(map(str, it['fitted'].values()))} | {it['network_distance']:.4f} | "
                             f"{it['fitted_distance']:.4f} |")
    return "\n".join(lines) + "\n"


def changed_figure(sug, ds, records: list[dict], path: Path, cfg, below: float, count: int = 4) -> Path | None:
    """A picture of the first sketches whose first suggestion the fit changed: per row the
    sketch, the network's first suggestion drawn, the fitted first suggestion drawn."""
    import cv2

    from shapefam.sketch2pm.fit import SketchDrawer, _Target, sketch_views
    from shapefam.viz.images import save_png

    picked = [r["index"] for r in records if r["fitted"] and r["net"]["top1"] != r["fit"]["top1"]][:count]
    if not picked:
        return None
    drawer = SketchDrawer(sug.ruleset, sug.predictor.spec.image_size)
    views = sketch_views(sug.ruleset)
    rows = []
    for i in picked:
        image = ds[i]["image"]
        net = sug.suggest_prepared(image[None], k=3)[0]
        fitted = sug.fit(image, net, cfg, below=below, prepared=True)
        target = _Target(image)
        tiles = [image]
        for s in (net[0], fitted[0]):
            drawings = [d for d in drawer.draw(s.params, views=views) if d is not None]
            tiles.append(min(drawings, key=target.distance))
        tiles = [np.pad(cv2.resize(t, (160, 160), interpolation=cv2.INTER_AREA), 3, constant_values=150)
                 for t in tiles]
        rows.append(np.concatenate(tiles, 1))
    return save_png(path, np.concatenate(rows, 0))


def tu_berlin_figure(name: str, path: Path, cfg, per_category: int = 1, data_root=None) -> dict:
    """Real sketches: the first of each TU-Berlin category of the rule set (the gallery's own
    sampling), fitted always. Per row: the sketch, the network's first suggestion drawn, the
    fitted first suggestion drawn. Returns per sketch the category, both first classes and both
    distances (the fitted one is what the fit minimizes: a picture to look at, not a score)."""
    import zlib

    import cv2

    from shapefam.datasets import tu_berlin
    from shapefam.sketch2pm.fit import SketchDrawer, _Target, sketch_views
    from shapefam.sketch2pm.human_gallery import CATEGORIES
    from shapefam.sketch2pm.preprocess import preprocess_sketch
    from shapefam.sketch2pm.suggest import Suggester
    from shapefam.viz.images import save_png

    ds = tu_berlin(data_root)
    sug = Suggester.load(name)
    size = sug.predictor.spec.image_size
    drawer = SketchDrawer(sug.ruleset, size)
    views = sketch_views(sug.ruleset)
    rows, out = [], []
    for cat in CATEGORIES[name]:
        if cat not in ds:
            continue
        rng = np.random.default_rng([0, zlib.crc32(f"{name}/{cat}".encode())])
        for j in sorted(rng.choice(ds.count(cat), min(6, ds.count(cat)), replace=False))[:per_category]:
            image = preprocess_sketch(ds.image(cat, int(j)), size)
            net = sug.suggest(image, k=3)
            fitted = sug.fit(image, net, cfg, prepared=True)
            target = _Target(image)
            tiles = [image]
            for s in (net[0], fitted[0]):
                tiles.append(min((d for d in drawer.draw(s.params, views=views) if d is not None),
                                 key=target.distance))
            out.append({"category": cat, "index": int(j), "network": net[0].discrete,
                        "fitted": fitted[0].discrete, "network_distance": target.distance(tiles[1]),
                        "fitted_distance": fitted[0].drawing_distance})
            print(f"  TU-Berlin {cat} #{j}: {out[-1]}", flush=True)
            rows.append(np.concatenate([np.pad(cv2.resize(t, (160, 160), interpolation=cv2.INTER_AREA), 3,
                                               constant_values=150) for t in tiles], 1))
    if rows:
        save_png(path, np.concatenate(rows, 0))
    return {"sketches": out}


def main(argv=None) -> None:
    from shapefam.sketch.shards import SketchDataset
    from shapefam.sketch2pm.evaluate import DatasetPlan, generate_datasets
    from shapefam.sketch2pm.fit import FitConfig, sketch_views
    from shapefam.sketch2pm.suggest import Suggester

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--work", default=str(ROOT / "runs" / "sketch2pm_fit"),
                    help="folder for the test sets and per-sketch records (default runs/sketch2pm_fit)")
    ap.add_argument("--rulesets", default="containers,jewelry")
    ap.add_argument("--shapes", type=int, default=2000, help="clean shapes drawn; every fifth is in (a)")
    ap.add_argument("--human-shapes", type=int, default=150)
    ap.add_argument("--sets", default="a,b")
    ap.add_argument("--limit", type=int, help="at most this many sketches per set")
    ap.add_argument("--below", type=float, default=0.9)
    ap.add_argument("--evaluations", type=int, default=FitConfig().max_evaluations)
    ap.add_argument("--margin", type=float, default=FitConfig().switch_margin,
                    help="FitConfig.switch_margin")
    ap.add_argument("--start", default="",
                    help="first sketch index per set, e.g. a=160,b=150: leave out sketches used to "
                         "choose the settings")
    ap.add_argument("--workers", type=int, default=1, help="processes drawing the test sets")
    ap.add_argument("--out", default=str(RESULTS / "sketch2pm_fit"), help="results path stem")
    ap.add_argument("--tu-berlin", type=int, default=0, metavar="N",
                    help="also fit the first N TU-Berlin sketches of each category of the rule set "
                         "and draw them (sketch2pm_fit_tu_berlin_<R>.png)")
    ap.add_argument("--data", default=None, help="data folder with tu-berlin/ (default: SHAPEFAM_DATA)")
    args = ap.parse_args(argv)
    cfg = FitConfig(max_evaluations=args.evaluations, switch_margin=args.margin)
    starts = {k.strip(): int(v) for k, v in (item.split("=") for item in args.start.split(",") if item.strip())}
    results = {"config": {"below": args.below, "evaluations": args.evaluations, "steps": list(cfg.steps),
                          "margin": args.margin, "start": starts,
                          "shapes": args.shapes, "human_shapes": args.human_shapes, "limit": args.limit},
               "rulesets": {}}
    work = Path(args.work)
    for name in [r.strip() for r in args.rulesets.split(",") if r.strip()]:
        sug = Suggester.load(name)
        size = sug.predictor.spec.image_size
        plan = DatasetPlan(shapes=args.shapes, human_shapes=args.human_shapes, variants=1,
                           image_size=size, front_view_only=sketch_views(sug.ruleset) == [0])
        print(f"{name}: test sets in {work / name}", flush=True)
        generate_datasets(name, work / name, plan, workers=args.workers)
        results["rulesets"][name] = {}
        for key in [s.strip() for s in args.sets.split(",") if s.strip()]:
            ds = SketchDataset(work / name / SETS[key])
            # records of other settings must not be resumed into these
            start = starts.get(key, 0)
            path = work / name / (f"fit_records_{key}_from{start}_below{args.below:g}"
                                  f"_evals{args.evaluations}_margin{args.margin:g}.jsonl")
            recs = run_set(sug, ds, path, cfg, args.below, args.limit, start)
            results["rulesets"][name][key] = {**summarize(recs), "config": results["config"]}
            if key == "a":
                changed_figure(sug, ds, recs, Path(args.out).parent / f"sketch2pm_fit_{name}.png",
                               cfg, args.below)
        if args.tu_berlin:
            results["rulesets"][name]["tu_berlin"] = tu_berlin_figure(
                name, Path(args.out).parent / f"sketch2pm_fit_tu_berlin_{name}.png", cfg,
                args.tu_berlin, args.data)
            print(f"  ({key}) {json.dumps(results['rulesets'][name][key])}", flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    # runs per rule set (e.g. one per core) add to the same results
    merged = {"rulesets": {}}
    if out.with_suffix(".json").is_file():
        merged = json.loads(out.with_suffix(".json").read_text())
    for name, sets in results["rulesets"].items():
        merged["rulesets"].setdefault(name, {}).update(sets)
    out.with_suffix(".json").write_text(json.dumps(merged, indent=1))
    out.with_suffix(".md").write_text(_markdown(merged))
    print(f"wrote {out.with_suffix('.md')}")


if __name__ == "__main__":
    main()
