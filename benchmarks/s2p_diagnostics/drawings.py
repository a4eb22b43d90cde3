"""What a drawing shows: the scale floor, one-parameter slices, far lookalikes, how near
estimates draw, lookalike classes."""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from shapefam.sketch2pm.identifiability import INK_TOLERANCE, differing_ink

from . import common
from .common import _pct


def cmd_scale_floor(args) -> dict:
    from shapefam.procedural import get_ruleset

    rs = get_ruleset("containers")
    space = rs.space
    rng = np.random.default_rng(args.seed)
    scales = np.exp(np.linspace(np.log(0.2), np.log(5.0), 4001))
    errors: dict[str, list[float]] = {n: [] for n in rs.lengths}
    for _ in range(args.shapes):
        p = rs.sample(rng)
        mask = space.mask(p)
        names = [n for n in rs.lengths if mask[space.continuous_names.index(n)]]
        lo = np.array([space.parameter(n).low for n in names])
        hi = np.array([space.parameter(n).high for n in names])
        v = np.array([p[n] for n in names])
        inside = np.all((scales[:, None] * v >= lo - 1e-12) & (scales[:, None] * v <= hi + 1e-12), 1)
        # uniform prior on each length: the density of the scale s carries the Jacobian s^(k-1);
        # the grid is uniform in log s, so ds = s dlog s adds one more s
        w = inside * scales ** len(names)
        s_med = scales[np.searchsorted(np.cumsum(w) / w.sum(), 0.5)]
        for n, vi, a, c in zip(names, v, lo, hi):
            errors[n].append(abs(s_med * vi - vi) / (c - a))
    rows = {n: float(np.mean(e)) for n, e in errors.items() if e}
    allv = [x for e in errors.values() for x in e]
    print({k: round(100 * v, 1) for k, v in rows.items()}, "mean", round(100 * np.mean(allv), 1))
    return {"shapes": args.shapes, "rows": rows, "mean": float(np.mean(allv))}


def _far_lookalike(job):
    ruleset, i, evaluations, sigma, size, seed = job
    from shapefam.procedural import get_ruleset
    from shapefam.sketch2pm.fit import FitConfig, SketchFitter

    rs = get_ruleset(ruleset)
    space = rs.space
    rng = np.random.default_rng([seed, i])
    p = rs.sample(rng)
    fitter = SketchFitter(rs, size, FitConfig(max_evaluations=evaluations,
                                              steps=(0.16, 0.08, 0.04, 0.02, 0.01, 0.005)))
    own = fitter.drawer.draw(p, views=[0], seed=i)[0]
    x = space.normalize(p)
    discrete = {d.name: p[d.name] for d in space.discrete}
    m = space.mask(p).astype(bool)
    x0 = x.copy()
    x0[m] = np.clip(x[m] + sigma * rng.standard_normal(int(m.sum())), 0.0, 1.0)
    start = fitter.drawer.draw(space.validate(space.denormalize(x0, discrete)), views=[0], seed=i)[0]
    t0 = time.time()
    r = fitter.fit(own, discrete, x0, seed=i, view=0)
    end = fitter.drawer.draw(r.params, views=[0], seed=i)[0]
    label = "-".join(str(p[d.name]) for d in space.discrete)
    return {"shape": i, "discrete": label,
            "error_start": float(np.abs(x0 - x)[m].mean()), "error_end": float(np.abs(r.normalized - x)[m].mean()),
            "ink_start": differing_ink(own, start), "ink_end": differing_ink(own, end),
            "ink_own": int((own < 128).sum()), "seconds": round(time.time() - t0, 1)}


def moved_by(true: np.ndarray, mask: np.ndarray, level: float, direction: np.ndarray) -> np.ndarray:
    """``true`` moved along ``direction`` so that the mean |move| over the applicable parameters
    is ``level`` (normalized units), clipped to [0, 1]; the others kept."""
    d = direction / max(np.abs(direction[mask]).mean(), 1e-12) * level
    return np.where(mask, np.clip(true + d, 0.0, 1.0), true)


def cmd_draw_distance(args) -> dict:
    """How near the network's estimates draw to the sketch, beside the true parameters moved at
    random by given mean errors: the chamfer distance that an estimate's error buys."""
    import torch

    from shapefam.procedural import get_ruleset
    from shapefam.sketch.shards import SketchDataset
    from shapefam.sketch2pm.agreement import chamfer_distance
    from shapefam.sketch2pm.fit import SketchDrawer
    from shapefam.sketch2pm.refine import row_view
    from shapefam.sketch2pm.suggest import Suggester

    torch.set_num_threads(args.threads)
    ds = SketchDataset(args.data, verify=False)
    rs = get_ruleset(ds.ruleset)
    rows = np.arange(min(args.limit, len(ds)))
    b = ds.batch(rows)
    firsts = [s[0] for s in Suggester.load(ds.ruleset, args.model).suggest_prepared(b["images"], k=1)]
    drawer = SketchDrawer(rs, ds.image_size)
    rng = np.random.default_rng(args.seed)
    true, mask = b["continuous"].astype(np.float64), b["mask"].astype(bool)
    keys = ["true"] + [f"moved {lv:g}" for lv in args.levels] + ["network"]
    dist = {k: [] for k in keys}
    err = {k: [] for k in keys}
    for i, r in enumerate(rows):
        prov = ds.provenance(int(r))
        disc = {q.name: prov["params"][q.name] for q in rs.space.discrete}
        if firsts[i].discrete != disc:   # the network's estimate counts where its class is right
            continue
        direction = rng.normal(size=true.shape[1])
        ests = [true[i]] + [moved_by(true[i], mask[i], lv, direction) for lv in args.levels]
        ests.append(firsts[i].continuous_normalized)
        for k, x in zip(keys, ests):
            img = drawer.draw(rs.space.denormalize(np.clip(x, 0.0, 1.0), disc),
                              views=[row_view(prov["variant"])])[0]
            if img is None:
                img = np.full_like(b["images"][i], 255)
            dist[k].append(chamfer_distance(b["images"][i], img))
            err[k].append(float(np.abs(x - true[i])[mask[i]].mean()))
    out = {k: {"error": float(np.mean(err[k])), "chamfer_median": float(np.median(dist[k])),
               "chamfer_mean": float(np.mean(dist[k]))} for k in keys}
    print(json.dumps(out, indent=1))
    return {"ruleset": ds.ruleset, "data": str(args.data), "model": str(args.model or "shipped"),
            "sketches": int(len(rows)), "compared": len(dist["true"]), "size": int(ds.image_size),
            "seed": args.seed, "rows": out}


def cmd_far_lookalikes(args) -> dict:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    jobs = [(args.ruleset, i, args.evaluations, args.sigma, args.size, args.seed) for i in range(args.shapes)]
    with ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context("spawn")) as ex:
        rows = list(ex.map(_far_lookalike, jobs))
    for r in rows:
        print(r, flush=True)
    return {"ruleset": args.ruleset, "shapes": args.shapes, "evaluations": args.evaluations,
            "sigma": args.sigma, "size": args.size, "seed": args.seed, "rows": rows}


def doubled_strokes(image: np.ndarray, gap: int, scale: int = 4) -> np.ndarray:
    """A drawing with every stroke drawn twice, as a hand that goes over its lines: the image
    enlarged ``scale`` times (nearest) and its ink joined by the same ink shifted ``gap``
    enlarged pixels down and ``gap // 2`` right. 255 paper, 0 ink; gap 0 only enlarges."""
    import cv2

    side = image.shape[0] * scale
    ink = cv2.resize(image, (side, side), interpolation=cv2.INTER_NEAREST) < 128
    if gap:
        shifted = np.zeros_like(ink)
        shifted[gap:, gap // 2:] = ink[:side - gap, :side - gap // 2]
        ink = ink | shifted
    return np.where(ink, 0, 255).astype(np.uint8)


def cmd_doubled_strokes(args) -> dict:
    """Held-out drawings with every stroke drawn twice, prepared at the model's side and at a
    finer regression network's (both from the drawings of ``DATA/test_a_SIZE``, SIZE the
    network's side): how much each regression reading loses, per parameter."""
    import tempfile

    import torch

    from shapefam.procedural import get_ruleset
    from shapefam.sketch.shards import SketchDataset
    from shapefam.sketch2pm.predict import SketchPredictor
    from shapefam.sketch2pm.preprocess import preprocess_sketch
    from shapefam.sketch2pm.suggest import load_network, regression_checkpoint, shipped_models
    from shapefam.sketch2pm.train import images_to_input

    torch.set_num_threads(getattr(args, "threads", 1))
    model = load_network(args.model or shipped_models()[args.ruleset])
    path = Path(args.regressor)
    with tempfile.TemporaryDirectory() as tmp:
        if path.is_dir():  # a run folder: its regression branch alone
            path = regression_checkpoint(path / "checkpoints" / "best.pt", Path(tmp) / "r.pt")
        reg = load_network(path)
    side, fine_side = model.spec.image_size, reg.spec.image_size
    fine = SketchDataset(Path(args.data) / f"test_a_{fine_side}")
    b = fine.batch(np.arange(min(args.limit, len(fine))))
    pred = SketchPredictor(model, preprocess=False)
    names = [p.name for p in get_ruleset(args.ruleset).space.continuous]
    t, m = b["continuous"], np.asarray(b["mask"], bool)
    readings, rows = {}, []
    for gap in (0, args.gap):
        # drawn twice at four times the finer side: the gap is args.gap pixels there
        src = [doubled_strokes(im, 4 * gap) for im in b["images"]]
        coarse = np.stack([preprocess_sketch(s, side) for s in src])
        finer = np.stack([preprocess_sketch(s, fine_side) for s in src])
        with torch.no_grad():
            own = pred.read(images_to_input(coarse, side))[0].numpy()
            new = reg(images_to_input(finer, fine_side), branches=("regression",)).continuous.numpy()
        readings[gap] = (own, new)
        rows.append({"gap_px": gap, "model": float(np.abs(own - t)[m].mean()),
                     "regressor": float(np.abs(new - t)[m].mean())})
        print(rows[-1], flush=True)
    rises = {}
    for k, who in ((0, "model"), (1, "regressor")):
        err = [np.abs(readings[g][k] - t) for g in (0, args.gap)]
        rises[who] = {n: float(err[1][m[:, j], j].mean() - err[0][m[:, j], j].mean())
                      for j, n in enumerate(names) if m[:, j].any()}
    return {"ruleset": args.ruleset, "sketches": int(len(t)), "model_px": side,
            "regressor_px": fine_side, "regressor": str(args.regressor), "rows": rows,
            "rises": rises}


def cmd_floor(args) -> dict:
    from shapefam.sketch2pm.identifiability import regression_floor

    t0 = time.time()

    def progress(done, total):
        if done % 10 == 0 or done == total:
            print(f"{done}/{total} shapes, {time.time() - t0:.0f} s", flush=True)

    res = regression_floor(args.ruleset, shapes=args.shapes, size=args.size, grid=args.grid,
                           tolerances=args.tolerances, refine=args.refine, seed=args.seed, workers=args.workers,
                           slices=args.slices, progress=progress)
    from shapefam.procedural import get_ruleset

    out = res.to_dict()
    out["minutes"] = round((time.time() - t0) / 60, 1)
    out["ruleset_version"] = get_ruleset(args.ruleset).version
    acc = common.RESULTS / "sketch2pm.json"
    per = json.loads(acc.read_text()).get("accuracy", {}).get(args.ruleset, {}).get("_per_parameter", {}) \
        if acc.is_file() else {}
    out["shipped_error"] = {k: v["error"] for k, v in per.get("test_a", {}).items()}
    print({"pooled": {t: round(100 * v, 2) for t, v in res.pooled.items()}})
    return out


LOOKALIKE_INK = (5, 20, 50)   # differing ink pixels under which two drawings count alike


LOOKALIKE_TOLERANCE = INK_TOLERANCE   # pixels: ink this near the other drawing's ink is shared


_differing_ink = differing_ink        # at that tolerance


def cmd_lookalikes(args) -> dict:
    """Drawings whose class a line drawing cannot show: each sampled shape is drawn as the
    training sketches are (original variant, first canonical view), then again with only the
    discrete parameter ``args.swap`` changed to each other valid value; the ink that tells the
    original from its nearest such drawing says how far the class shows at all. The shipped
    network reads the original drawing; its top-1 is reported per band of differing ink."""
    from shapefam.procedural import get_ruleset
    from shapefam.sketch2pm.fit import SketchDrawer
    from shapefam.sketch2pm.suggest import Suggester, valid_combinations

    rs = get_ruleset(args.ruleset)
    space = rs.space
    names = [p.name for p in space.discrete]
    if args.swap not in names:
        raise SystemExit(f"--swap must be one of {names}, got {args.swap!r}")
    valid = [tuple(c[n] for n in names) for c in valid_combinations(rs)]
    sug = Suggester.load(args.ruleset)
    drawer = SketchDrawer(rs, sug.predictor.spec.image_size)
    rng = np.random.default_rng(args.seed)
    rows, t0 = [], time.time()
    while len(rows) < args.shapes:
        p = rs.sample(rng)
        own = drawer.draw(p, views=[0])[0]
        if own is None:
            continue
        alts = {}
        for v in space.parameter(args.swap).values:
            q = dict(p, **{args.swap: v})
            if v == p[args.swap] or tuple(q[n] for n in names) not in valid:
                continue
            alts[v] = _differing_ink(own, drawer.draw(q, views=[0])[0])
        pred = sug.suggest_prepared(own[None], k=1)[0][0].discrete
        rows.append({"value": p[args.swap], "alternatives": alts,
                     "correct": all(pred[n] == p[n] for n in names),
                     "params": {k: (float(v) if isinstance(v, (int, float)) else v) for k, v in p.items()}})
        if len(rows) % 50 == 0:
            print(f"{len(rows)} shapes, {time.time() - t0:.0f} s", flush=True)
    nearest = np.array([min(r["alternatives"].values()) for r in rows])
    correct = np.array([r["correct"] for r in rows])
    bands = []
    edges = (0, *LOOKALIKE_INK, np.inf)
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = (nearest >= lo) & (nearest < hi)
        bands.append({"from_ink": lo, "to_ink": None if np.isinf(hi) else hi, "shapes": int(m.sum()),
                      "top1": float(correct[m].mean()) if m.any() else None})
    # a reader that cannot tell drawings apart that differ in fewer than t ink pixels picks
    # one of the lookalikes at best
    bounds = {}
    for t in LOOKALIKE_INK:
        alike = [1 + sum(d < t for d in r["alternatives"].values()) for r in rows]
        bounds[str(t)] = float(np.mean([1.0 / m for m in alike]))
    per_value = {}
    alike_key = f"alike_below_{LOOKALIKE_INK[0]}_ink"
    for v in space.parameter(args.swap).values:
        m = np.array([r["value"] == v for r in rows])
        if m.any():
            per_value[v] = {"shapes": int(m.sum()), "top1": float(correct[m].mean()),
                            alike_key: float((nearest[m] < LOOKALIKE_INK[0]).mean())}
    # top-1 per quarter of each continuous parameter: where in the space the class is hard to read
    by_parameter = {}
    masks = np.array([space.mask(r["params"]) for r in rows], bool)
    for j, c in enumerate(space.continuous):
        m = masks[:, j]   # only the shapes the parameter applies to
        if m.sum() < 40:
            continue
        v, ok = np.array([r["params"][c.name] for r in rows])[m], correct[m]
        q = np.searchsorted(np.quantile(v, [0.25, 0.5, 0.75]), v, side="right")
        by_parameter[c.name] = [{"from": float(v[q == i].min()), "to": float(v[q == i].max()),
                                 "shapes": int((q == i).sum()), "top1": float(ok[q == i].mean())}
                                for i in range(4) if (q == i).any()]
    print({"bounds": bounds, "per_value": per_value})
    common.RESULTS.mkdir(parents=True, exist_ok=True)
    with open(common.RESULTS / f"sketch2pm_lookalikes_{args.ruleset}.jsonl", "w") as f:
        f.writelines(json.dumps(r) + "\n" for r in rows)
    return {"ruleset": args.ruleset, "swap": args.swap, "shapes": len(rows), "seed": args.seed,
            "image_size": drawer.size, "top1": float(correct.mean()), "bands": bands,
            "accuracy_bounds": bounds, "per_value": per_value, "by_parameter": by_parameter,
            "rows_file": f"sketch2pm_lookalikes_{args.ruleset}.jsonl"}


def _floor_rows(d: dict, names) -> list[str]:
    """A floor table's rows: each of ``names`` that applies, then the pooled row."""
    ts = d["tolerances"]
    rows = [f"| {name} | {d['applies'][name]} | " + " | ".join(_pct(d["floor"][str(t)][name]) for t in ts)
            + f" | {_pct(d['shipped_error'][name]) if name in d['shipped_error'] else '-'} |"
            for name in names if d["applies"].get(name)]
    return rows + ["| all (pooled, as the regression error) | - | "
                   + " | ".join(_pct(d["pooled"][str(t)]) for t in ts) + " | - |", ""]


def _md_scale_floor(res: dict) -> list[str]:
    lines: list[str] = []
    if "scale_floor" in res:
        s = res["scale_floor"]
        lines += ["## Scale-ambiguity floor, containers (`scale-floor`)", "",
                  f"Over {s['shapes']} sampled containers: the error of an oracle that knows every "
                  "ratio of the length parameters but not the overall scale (which a "
                  "scale-normalized sketch cannot show). Mean over length parameters: "
                  f"{_pct(s['mean'])}.", "", "| length parameter | floor |", "|---|---|"]
        lines += [f"| {k} | {_pct(v)} |" for k, v in s["rows"].items()]
        lines.append("")
    return lines


def _md_floor(res: dict) -> list[str]:
    lines: list[str] = []
    for r, d in res.get("floor", {}).items():
        ts = d["tolerances"]
        head = " | ".join("identical" if t == "0" or t == 0 else f"within {t} px" for t in ts)
        if d.get("slices") == "scale":
            from shapefam.procedural import get_ruleset
            lengths = get_ruleset(d["ruleset"]).lengths
            lines += [f"## What one drawing hides: the scale, {r} (`floor --slices scale`)", "",
                      f"{d['shapes']} sampled shapes (seed {d['seed']}), each drawn as the training "
                      f"sketches are ({d['size']} px, first view) and again with all its length "
                      f"parameters (`RuleSet.lengths`: {', '.join(lengths)}) multiplied by one "
                      f"scale s, every other parameter kept (a {d['grid']}-value grid of log s over "
                      f"the scales every length allows, walked outward from 1, {d['refine']} "
                      "bisections at each end). Floor: mean |x - s_m x| in units of the range, s_m "
                      "the median of the density s^(k-1) on the interval of scales whose drawings "
                      "match the shape's own (identical, or within t pixels of differing ink); "
                      "identical drawings bound the error of any reader that sees the drawing and "
                      f"knows every ratio of the lengths ({d['minutes']} min; rule set version "
                      f"{d.get('ruleset_version', '?')}). The other parameters do not move (0); the "
                      "pooled row counts them, as the regression error does.", "",
                      f"| length parameter | shapes | {head} | shipped network, test (a) |",
                      "|---|---|" + "---|" * len(ts) + "---|"]
            lines += _floor_rows(d, lengths)
            continue
        lines += [f"## What one drawing hides, {r} (`floor`)", "",
                  f"{d['shapes']} sampled shapes (seed {d['seed']}), each drawn as the training "
                  f"sketches are ({d['size']} px, first view) and again with one continuous "
                  f"parameter moved away from its value (a {d['grid']}-value grid walked outward, "
                  f"{d['refine']} bisections at each end). Floor: mean |x - midpoint(S)| in units "
                  "of the range, S the interval of values around x whose drawings match the "
                  "shape's own (identical, or within t pixels of differing ink); identical "
                  "drawings bound the error of any reader that sees the drawing and all the "
                  f"other parameters ({d['minutes']} min"
                  + (f"; rule set version {d['ruleset_version']}" if "ruleset_version" in d else "")
                  + ")." + (f" Note: {d['note']}." if "note" in d else ""), "",
                  f"| parameter | shapes | {head} | shipped network, test (a) |",
                  "|---|---|" + "---|" * len(ts) + "---|"]
        lines += _floor_rows(d, d["applies"])
    return lines


def _md_draw_distance(res: dict) -> list[str]:
    lines: list[str] = []
    for r, d in res.get("draw_distance", {}).items():
        lines += [f"## How near an estimate draws: {r} (`draw-distance`)", "",
                  f"The first {d['sketches']} sketches of `{d['data']}` ({d['size']} px), the "
                  f"{d['compared']} whose discrete values network {d['model']} read right; each "
                  "estimate drawn in the view the sketch was drawn in and compared with the sketch "
                  "by chamfer distance (units of the side; px at that size beside it). 'moved L': "
                  "the true parameters moved in a random direction (one per sketch) by a mean "
                  "|error| of L over the applicable ones, clipped to the ranges; 'true': the true "
                  "parameters drawn again.", "",
                  "| estimate | mean abs error | chamfer median | chamfer mean |", "|---|---|---|---|"]
        for k, v in d["rows"].items():
            lines.append(f"| {k} | {_pct(v['error'])} | {v['chamfer_median']:.4f} "
                         f"({v['chamfer_median'] * d['size']:.2f} px) | {v['chamfer_mean']:.4f} "
                         f"({v['chamfer_mean'] * d['size']:.2f} px) |")
        lines.append("")
    return lines


def _md_far_lookalikes(res: dict) -> list[str]:
    lines: list[str] = []
    for r, d in res.get("far_lookalikes", {}).items():
        lines += [f"## Alike drawings, parameters apart: {r} (`far-lookalikes`)", "",
                  f"{d['shapes']} sampled shapes (seed {d['seed']}), each drawn as the training "
                  f"sketches are ({d['size']} px, first view). Start: every applicable normalized "
                  f"parameter moved by a Gaussian step (sigma {d['sigma']}); then a compass search "
                  f"on the chamfer distance (`SketchFitter.fit`, {d['evaluations']} drawings) "
                  "looks for the shape's drawing. Parameter distance: mean |x - x_true| over "
                  "the applicable parameters (units of each range, as the regression error); "
                  "differing ink: pixels of either drawing farther than "
                  f"{INK_TOLERANCE} px from the other's ink.", "",
                  "| shape | discrete | ink pixels | distance, start | ink differing, start "
                  "| distance, found | ink differing, found |", "|---|---|---|---|---|---|---|"]
        for row in d["rows"]:
            lines.append(f"| {row['shape']} | {row['discrete']} | {row['ink_own']} | "
                         f"{_pct(row['error_start'])} | {row['ink_start']} | {_pct(row['error_end'])} | "
                         f"{row['ink_end']} |")
        lines.append("")
    return lines


def _md_doubled_strokes(res: dict) -> list[str]:
    lines: list[str] = []
    for r, d in res.get("doubled_strokes", {}).items():
        gap = d["rows"][-1]["gap_px"]
        lines += [f"## Doubled strokes: {r} (`doubled-strokes`)", "",
                  f"{d['sketches']} held-out drawings (test set (a) at {d['regressor_px']} px), "
                  f"every stroke drawn a second time {gap} px away (at {d['regressor_px']} px), "
                  f"prepared at {d['model_px']} px for the shipped model's own regression branch "
                  f"and at {d['regressor_px']} px for the regression network "
                  f"{d['regressor']}: a hand that goes over its lines.", "",
                  "| strokes | shipped branch | finer network |", "|---|---|---|"]
        for row in d["rows"]:
            what = "once" if row["gap_px"] == 0 else f"twice, {row['gap_px']} px apart"
            lines.append(f"| {what} | {_pct(row['model'])} | {_pct(row['regressor'])} |")
        top = sorted(d["rises"]["regressor"].items(), key=lambda kv: -kv[1])[:5]
        lines += ["", "Largest rises of the finer network's error (points of the range; the "
                  "shipped branch's beside): " + ", ".join(
                      f"`{n}` {100 * v:+.1f} ({100 * d['rises']['model'][n]:+.1f})" for n, v in top), ""]
    return lines


def _md_lookalikes(res: dict) -> list[str]:
    lines: list[str] = []
    for r, d in res.get("lookalikes", {}).items():
        lines += [f"## Can a drawing show the {d['swap']}? {r} (`lookalikes`)", "",
                  f"{d['shapes']} sampled shapes (seed {d['seed']}), each drawn as the training "
                  f"sketches are ({d['image_size']} px, original variant, first view) and again "
                  f"with only `{d['swap']}` changed to each other valid value. Differing ink: "
                  f"pixels of either drawing farther than {LOOKALIKE_TOLERANCE} px from the "
                  f"other's ink, for the nearest other value. The shipped network reads the "
                  f"original drawings: top-1 {_pct(d['top1'])} over all.", "",
                  "| differing ink (px) | shapes | shipped top-1 |", "|---|---|---|"]
        for b in d["bands"]:
            hi = "" if b["to_ink"] is None else b["to_ink"]
            top = "-" if b["top1"] is None else _pct(b["top1"])
            lines.append(f"| {b['from_ink']}-{hi} | {b['shapes']} | {top} |")
        lines += ["", "Best possible top-1 of a reader that cannot tell apart drawings differing "
                  "in fewer than t ink pixels (it picks one of the lookalikes): "
                  + ", ".join(f"t = {t}: {_pct(v)}" for t, v in d["accuracy_bounds"].items()) + ".", "",
                  f"| {d['swap']} | shapes | below {LOOKALIKE_INK[0]} px of differing ink | shipped top-1 |",
                  "|---|---|---|---|"]
        key = f"alike_below_{LOOKALIKE_INK[0]}_ink"
        lines += [f"| {v} | {x['shapes']} | {_pct(x[key])} | {_pct(x['top1'])} |"
                  for v, x in d["per_value"].items()]
        spread = sorted(d["by_parameter"].items(),
                        key=lambda kv: -(max(b["top1"] for b in kv[1]) - min(b["top1"] for b in kv[1])))
        lines += ["", "Shipped top-1 per quarter of the continuous parameters where it varies most "
                  "(over the shapes each applies to):", "",
                  "| parameter | 1st quarter | 2nd | 3rd | 4th |", "|---|---|---|---|---|"]
        for name, qs in spread[:4]:
            lines.append(f"| {name} | " + " | ".join(
                f"{_pct(b['top1'])} ({b['from']:.3g}-{b['to']:.3g}, {b['shapes']} shapes)"
                for b in qs) + " |")
        lines.append("")
    return lines


# markdown sections of this theme, in the order they are written
SECTIONS = [_md_scale_floor, _md_floor, _md_draw_distance, _md_far_lookalikes, _md_lookalikes,
            _md_doubled_strokes]
