"""What limits the sketch -> parameters accuracy? Fourteen measurements.

    python benchmarks/sketch2pm_diagnostics.py --work WORK step-rate   # can the branch fit at all?
    python benchmarks/sketch2pm_diagnostics.py --work WORK ridge       # a linear model on pixels
    python benchmarks/sketch2pm_diagnostics.py scale-floor             # error no sketch can avoid
    python benchmarks/sketch2pm_diagnostics.py floor --ruleset jewelry   # what one drawing hides
    python benchmarks/sketch2pm_diagnostics.py floor --ruleset trees --slices scale   # ... its size
    python benchmarks/sketch2pm_diagnostics.py far-lookalikes   # alike drawings, parameters apart
    python benchmarks/sketch2pm_diagnostics.py draw-distance --data W/R/test_a   # how near estimates draw
    python benchmarks/sketch2pm_diagnostics.py regression-views --ruleset R --data W/R/test_a
    python benchmarks/sketch2pm_diagnostics.py --work WORK data-size   # more sketches, less error?
    python benchmarks/sketch2pm_diagnostics.py lookalikes --ruleset jewelry   # can a drawing show the class?
    python benchmarks/sketch2pm_diagnostics.py --work WORK confusions --ruleset trees   # which classes?
    python benchmarks/sketch2pm_diagnostics.py --work WORK mirror --ruleset trees   # handedness?
    python benchmarks/sketch2pm_diagnostics.py real-pair --ruleset trees --a OLD.pt --b NEW.pt   # real sketches

* ``step-rate``: the regression trunk (compact backbone, no dropout, no augmentation) fitting the
  first 200 training sketches of WORK/containers/train for 1000 AdamW steps (batch 8) at several
  peak step rates; the mean regression error on those same sketches.
* ``ridge``: ridge regression per continuous parameter on 32 x 32 blurred ink (2304 numbers),
  trained on WORK/R/train, tested on WORK/R/test_a, beside predicting the training mean.
* ``data-size``: the regression trunk alone (compact backbone from scratch, no dropout or
  augmentation, AdamW one-cycle 5e-4, batch 32) trained on the first N sketches of
  WORK/containers/train, tested on 500 sketches of test_a after each 500 steps.
* ``scale-floor``: a sketch is normalized in scale (cropped and fitted to the square), so the
  overall size of a container is unknown. An oracle that knows every ratio of the length
  parameters and picks the posterior-median scale under the uniform prior still errs by this
  much per length parameter (in units of the parameter's range). It assumes the drawing shows
  no scale at all; ``floor --slices scale`` measures what it does show.
* ``far-lookalikes``: each of N sampled shapes drawn as the training sketches are; from
  parameters moved away from its own (a Gaussian step of ``--sigma`` on every applicable
  normalized parameter), a compass search on the chamfer distance (``SketchFitter.fit``)
  looks for a drawing like the shape's. Per shape: how far the parameters are from the truth
  (mean over the applicable ones, normalized) and how many pixels of ink differ, at the start
  and at the end.
* ``draw-distance``: on a test set, the chamfer distance between each sketch and the drawing
  of the network's first suggestion (where its discrete values are right), beside drawings of
  the true parameters moved in a random direction by given mean errors: what an estimate's
  error costs in the drawing.
* ``floor``: each sampled shape drawn again with one continuous parameter at a time moved over
  its range (``shapefam.sketch2pm.identifiability``); the interval of values around its own
  whose drawings match the shape's (identical pixels, or at most t pixels of differing ink)
  cannot be told apart, so the error of that interval's midpoint bounds any reader given the
  drawing and all the other parameters. Beside it, the shipped network's error per parameter (from
  benchmarks/results/sketch2pm.json, test set (a)).
* ``regression-views``: the shipped regression branch (or ``--model``) on a test set, its
  continuous outputs averaged over the drawing turned by +-3 degrees and zoomed by +-5 %.
* ``lookalikes``: how much ink tells a drawing from the drawing of the same shape with one
  discrete parameter changed (jewelry: the decoration); a bound on the top-1 of any reader, and
  the shipped network's top-1 on those drawings, per band and per parameter range. Per-shape
  rows go to benchmarks/results/sketch2pm_lookalikes_R.jsonl.
* ``confusions``: the shipped network (or ``--model``) on WORK/R/test_a: top-1 of each discrete
  parameter per true value, and the most frequent (true, read as) pairs; with ``--redraw N``,
  how much ink tells each of N mistaken shapes from the same shape with the values read.
* ``mirror``: does the network read a drawing and its mirror image alike? Top-1 of the discrete
  combination on WORK/R/test_a as drawn, mirrored left to right, and with the two readings'
  probabilities averaged; then on the rule set's TU-Berlin categories (all their sketches) the
  share whose top-1 changes under the mirror, beside a 3-degree tilt either way (a change no
  reader should care about either) for scale.
* ``real-pair``: two networks (``--a``, ``--b``) on the same TU-Berlin sketches of the rule
  set's categories (``--per-category`` each, the gallery's pick), each suggestion built and
  drawn at several build seeds and the agreement averaged (one seed's drawings move the score
  by about 0.001): the paired mean difference with a bootstrap interval, per category, and how
  many top-1 picks differ; what each network reads each category as (its most common top-1
  values) and, with ``--track KEY=V1,V2``, how many sketches are read as one of those values.
  The check a candidate network passes before it ships.

Writes benchmarks/results/sketch2pm_diagnostics.json and .md (each subcommand updates its part).
"""
from __future__ import annotations

import argparse
import itertools
import json
import time
from collections import Counter
from pathlib import Path

import numpy as np

from shapefam.sketch2pm.identifiability import INK_TOLERANCE, differing_ink

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"


def _load() -> dict:
    p = RESULTS / "sketch2pm_diagnostics.json"
    return json.loads(p.read_text()) if p.is_file() else {}


def _save(results: dict) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "sketch2pm_diagnostics.json").write_text(json.dumps(results, indent=1))
    (RESULTS / "sketch2pm_diagnostics.md").write_text(markdown(results))


def _regression_net(ds):
    """The compact regression trunk alone, no dropout, fresh weights (seeded)."""
    import torch

    from shapefam.sketch2pm.networks import ModelSpec, build_model

    torch.manual_seed(0)
    return build_model(ModelSpec("shared", "compact", ds.num_continuous, tuple(ds.discrete_sizes),
                                 ds.image_size, (256,), 0.0))


def _tensors(ds, rows: int):
    """The first ``rows`` sketches of a dataset as network input, targets and masks."""
    import torch

    from shapefam.sketch2pm.train import images_to_input

    b = ds.batch(np.arange(min(rows, len(ds))))
    return (images_to_input(b["images"], ds.image_size), torch.from_numpy(b["continuous"]),
            torch.from_numpy(b["mask"]))


def _error(model, x, y, m) -> float:
    import torch

    model.eval()
    with torch.no_grad():
        p = model(x, branches=("regression",)).continuous
    model.train()
    return float((p - y).abs()[m].mean())


def _fit(model, x, y, m, *, steps: int, batch: int, lr: float, one_cycle: bool, every=None):
    """AdamW on the masked squared loss for ``steps`` steps; ``every(step)`` after each step."""
    import torch

    from shapefam.sketch2pm.losses import masked_squared_loss

    opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=5e-4)
    sched = (torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps, pct_start=0.1)
             if one_cycle else None)
    step = 0
    while step < steps:
        for idx in torch.randperm(len(x)).split(batch):
            if len(idx) < 2:  # batch norm needs two sketches
                continue
            loss = masked_squared_loss(model(x[idx], branches=("regression",)).continuous,
                                       y[idx], m[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            if sched is not None:
                sched.step()
            step += 1
            if every is not None:
                every(step)
            if step == steps:
                return


def cmd_step_rate(args) -> dict:
    import torch

    from shapefam.sketch.shards import SketchDataset

    torch.set_num_threads(1)
    ds = SketchDataset(Path(args.work) / "containers" / "train")
    x, y, m = _tensors(ds, 200)
    rows = []
    for lr in args.rates:
        model, t = _regression_net(ds), time.time()
        _fit(model, x, y, m, steps=args.steps, batch=8, lr=lr, one_cycle=False)
        err = _error(model, x, y, m)
        rows.append({"lr": lr, "train_error": err, "seconds": time.time() - t})
        print(f"step rate {lr:g}: mean error on its own training sketches {100 * err:.1f}%")
    return {"sketches": len(x), "steps": args.steps, "rows": rows}


def cmd_data_size(args) -> dict:
    import torch

    from shapefam.sketch.shards import SketchDataset

    torch.set_num_threads(1)
    w = Path(args.work) / "containers"
    tr, te = SketchDataset(w / "train"), SketchDataset(w / "test_a")
    xt, yt, mt = _tensors(te, 500)
    runs = []
    for n in args.sizes:
        x, y, m = _tensors(tr, n)
        model, curve = _regression_net(tr), []

        def every(step, model=model, curve=curve):
            if step % 500 == 0 or step == args.steps:
                curve.append([step, _error(model, xt, yt, mt)])

        _fit(model, x, y, m, steps=args.steps, batch=32, lr=5e-4, one_cycle=True, every=every)
        runs.append({"train_sketches": len(x), "curve": curve})
        print(f"{len(x)} sketches: test error {100 * curve[-1][1]:.1f}% after {args.steps} steps")
    return {"steps": args.steps, "test_sketches": len(xt), "runs": runs}


def _ink_features(images: np.ndarray) -> np.ndarray:
    import cv2

    out = np.empty((len(images), 32 * 32), np.float32)
    for i, im in enumerate(images):
        ink = cv2.GaussianBlur(1.0 - im.astype(np.float32) / 255.0, (0, 0), 1.5)
        out[i] = cv2.resize(ink, (32, 32), interpolation=cv2.INTER_AREA).ravel()
    return out


def cmd_ridge(args) -> dict:
    from shapefam.sketch.shards import SketchDataset

    out = {}
    for r in args.rulesets:
        tr, te = (SketchDataset(Path(args.work) / r / p) for p in ("train", "test_a"))
        b, bt = tr.batch(np.arange(len(tr))), te.batch(np.arange(len(te)))
        x, xt = _ink_features(b["images"]), _ink_features(bt["images"])
        mu = x.mean(0)
        x, xt = x - mu, xt - mu
        rows = {}
        for j, p in enumerate(tr.space["continuous"]):
            m, mt = b["mask"][:, j].astype(bool), bt["mask"][:, j].astype(bool)
            if m.sum() < 50 or not mt.any():
                continue
            a, t = x[m], b["continuous"][m, j]
            w = np.linalg.solve(a.T @ a + 0.01 * len(a) * np.eye(a.shape[1]), a.T @ (t - t.mean()))
            truth = bt["continuous"][mt, j]
            pred = np.clip(xt[mt] @ w + t.mean(), 0, 1)
            rows[p["name"]] = {"n": int(mt.sum()), "ridge": float(np.abs(pred - truth).mean()),
                               "mean_baseline": float(np.abs(t.mean() - truth).mean())}
        out[r] = {"train": len(tr), "test": len(te), "rows": rows}
        print(r, {k: round(100 * v["ridge"], 1) for k, v in rows.items()})
    return out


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


REGRESSION_VIEWS = {"as drawn": [(0.0, 1.0)],
                    "turned +-3 deg": [(0.0, 1.0), (3.0, 1.0), (-3.0, 1.0)],
                    "zoomed +-5 %": [(0.0, 1.0), (0.0, 1.05), (0.0, 0.95)],
                    "both": [(0.0, 1.0), (3.0, 1.0), (-3.0, 1.0), (0.0, 1.05), (0.0, 0.95)]}


def cmd_regression_views(args) -> dict:
    """The regression branch's outputs averaged over turned and zoomed copies of each sketch
    (the warps of ``shapefam.sketch2pm.views``): the regression error of each set of views."""
    import torch

    from shapefam.sketch.shards import SketchDataset
    from shapefam.sketch2pm.predict import SketchPredictor
    from shapefam.sketch2pm.train import images_to_input
    from shapefam.sketch2pm.views import warp_batch

    model = args.model or str(ROOT / "src" / "shapefam" / "data" / "models" / args.ruleset / "model.pt")
    pred = SketchPredictor.load(model, backend="torch")
    ds = SketchDataset(args.data, verify=False)
    rows = np.arange(min(args.limit or len(ds), len(ds)))
    warps = sorted({w for v in REGRESSION_VIEWS.values() for w in v})
    outs = {k: [] for k in REGRESSION_VIEWS}
    ys, ms = [], []
    with torch.inference_mode():
        for i in range(0, len(rows), 200):
            b = ds.batch(rows[i:i + 200])
            x = images_to_input(b["images"], pred.spec.image_size)
            read = {(d, z): pred.model(x if (d, z) == (0.0, 1.0) else warp_batch(x, d, z),
                                       branches=("regression",)).continuous for d, z in warps}
            for k, views in REGRESSION_VIEWS.items():
                outs[k].append(torch.stack([read[w] for w in views]).mean(0).numpy())
            ys.append(b["continuous"])
            ms.append(b["mask"])
    y, m = np.concatenate(ys), np.concatenate(ms).astype(bool)
    errors = {k: float(np.abs(np.concatenate(o) - y)[m].mean()) for k, o in outs.items()}
    print({k: round(100 * v, 2) for k, v in errors.items()})
    return {"model": model, "data": str(args.data), "sketches": int(len(rows)), "errors": errors}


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
    acc = RESULTS / "sketch2pm.json"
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
    RESULTS.mkdir(parents=True, exist_ok=True)
    with open(RESULTS / f"sketch2pm_lookalikes_{args.ruleset}.jsonl", "w") as f:
        f.writelines(json.dumps(r) + "\n" for r in rows)
    return {"ruleset": args.ruleset, "swap": args.swap, "shapes": len(rows), "seed": args.seed,
            "image_size": drawer.size, "top1": float(correct.mean()), "bands": bands,
            "accuracy_bounds": bounds, "per_value": per_value, "by_parameter": by_parameter,
            "rows_file": f"sketch2pm_lookalikes_{args.ruleset}.jsonl"}


CONFUSION_PAIRS = 12   # most frequent mistakes listed per discrete parameter
REDRAW_INK = (5, 20, 50, 100)   # differing-ink thresholds (px) reported for redrawn mistakes


def _redraw_mistakes(ds, guess, truth, size: int, limit: int) -> dict:
    """Is a mistake readable at all? Each mistaken sketch's shape (its provenance parameters)
    is drawn again as the training sketches are, once as it is and once with the discrete
    values the network read; the differing ink between the two drawings says how much a
    reader had to tell them apart by. Mistakes are taken in row order, up to ``limit``."""
    from shapefam.procedural import get_ruleset
    from shapefam.sketch2pm.fit import SketchDrawer
    from shapefam.sketch2pm.suggest import valid_combinations

    rs = get_ruleset(ds.ruleset)
    params = rs.space.discrete
    drawer = SketchDrawer(rs, size)
    valid = {tuple(c[d.name] for d in params) for c in valid_combinations(rs)}
    ink = []
    for row in np.nonzero((guess != truth).any(1))[0][:limit]:
        p = ds.provenance(int(row))["params"]
        q = dict(p, **{d.name: d.values[guess[row, r]] for r, d in enumerate(params)})
        if tuple(q[d.name] for d in params) not in valid:
            ink.append(None)    # an invalid combination the network should not have read
            continue
        own, read = drawer.draw(p, views=[0])[0], drawer.draw(q, views=[0])[0]
        ink.append(None if own is None else _differing_ink(own, read))
    d = np.array([v for v in ink if v is not None])
    return {"mistakes": int((guess != truth).any(1).sum()), "redrawn": len(ink), "drawn": int(d.size),
            "below": {str(t): float((d < t).mean()) if d.size else None for t in REDRAW_INK},
            "median_ink": float(np.median(d)) if d.size else None}


def cmd_confusions(args) -> dict:
    """Per-value top-1 and the most frequent confusions of each discrete parameter (its own
    most probable value, so a rule set with several discrete parameters is read per parameter)."""
    import collections

    import torch

    from shapefam.sketch.shards import SketchDataset
    from shapefam.sketch2pm.networks import discrete_probabilities
    from shapefam.sketch2pm.suggest import load_network, shipped_models
    from shapefam.sketch2pm.train import images_to_input

    data = Path(args.work) / args.ruleset / "test_a"
    ds = SketchDataset(data)
    model = load_network(args.model or shipped_models()[args.ruleset]).eval()
    size = model.meta["spec"].image_size
    guess, truth = [], []
    with torch.inference_mode():
        for i in range(0, len(ds), 256):
            b = ds.batch(np.arange(i, min(i + 256, len(ds))))
            probs = discrete_probabilities(model(images_to_input(b["images"], size)))
            guess.append(np.stack([p.numpy().argmax(1) for p in probs], 1))
            truth.append(b["discrete"])
    guess, truth = np.concatenate(guess), np.concatenate(truth)
    out = {"ruleset": args.ruleset, "data": f"WORK/{args.ruleset}/test_a", "sketches": len(ds),
           "model": str(args.model or "shipped"), "image_size": size, "parameters": {}}
    if args.redraw:
        out["redrawn"] = _redraw_mistakes(ds, guess, truth, size, args.redraw)
    # a dataset without a described space (hand-made ones) names values by their index
    params = ds.space.get("discrete") or [{"name": f"discrete_{r}", "values": [str(v) for v in range(n)]}
                                          for r, n in enumerate(ds.discrete_sizes)]
    for r, param in enumerate(params):
        names = param["values"]
        t, g = truth[:, r], guess[:, r]
        per_value = {names[v]: {"sketches": int((t == v).sum()), "top1": float((g[t == v] == v).mean())}
                     for v in range(len(names)) if (t == v).any()}
        pairs = collections.Counter((names[a], names[b]) for a, b in zip(t, g) if a != b)
        out["parameters"][param["name"]] = {
            "top1": float((t == g).mean()), "per_value": per_value,
            "confusions": [{"true": a, "read_as": b, "sketches": n}
                           for (a, b), n in pairs.most_common(CONFUSION_PAIRS)]}
        worst = sorted(per_value.items(), key=lambda kv: kv[1]["top1"])[:5]
        print(param["name"], {k: round(v["top1"], 2) for k, v in worst})
    return out


def cmd_second_look(args) -> dict:
    """Top-1 / top-3 with a second look (shapefam.sketch2pm.views) at each threshold, on test
    sets and on a tuning set of shapes no network trained or was tested on (choose there)."""
    import torch

    from shapefam.errors import InputError
    from shapefam.procedural import get_ruleset
    from shapefam.sketch.shards import SketchDataset
    from shapefam.sketch2pm.predict import SketchPredictor
    from shapefam.sketch2pm.suggest import (load_network, rank_combinations, shipped_models,
                                            valid_combination_table)
    from shapefam.sketch2pm.train import images_to_input
    from shapefam.sketch2pm.views import SecondLook, warp_batch

    torch.set_num_threads(2)
    look = SecondLook(tuple(args.angles), tuple(args.zooms), 1.0)
    pred = SketchPredictor(load_network(args.model or shipped_models()[args.ruleset]),
                           preprocess=False, second_look=None)
    try:
        table = valid_combination_table(get_ruleset(args.ruleset))
    except InputError:  # a dataset of no registered rule set: every combination is valid
        sizes = pred.spec.discrete_sizes
        table = np.array(list(itertools.product(*[range(n) for n in sizes])), dtype=np.int64)
    out = {"ruleset": args.ruleset, "model": str(args.model or "shipped"), "views": look.to_dict(),
           "backend": pred.backend, "sets": {}}
    for spec in args.data:
        name, _, folder = spec.partition("=")
        ds = SketchDataset(folder)
        readings, truth = [], []
        with torch.inference_mode():
            for i in range(0, len(ds), 256):
                b = ds.batch(np.arange(i, min(i + 256, len(ds))))
                x = images_to_input(b["images"], pred.spec.image_size)
                views = [x] + [warp_batch(x, d, z) for d, z in look.warps]
                readings.append([[p.numpy() for p in pred.classify(v)] for v in views])
                truth.append(b["discrete"])
        truth = np.concatenate(truth)
        n_params = len(readings[0][0])
        per_view = [[np.concatenate([r[v][j] for r in readings]) for j in range(n_params)]
                    for v in range(len(readings[0]))]
        first = per_view[0]
        best = np.prod([p.max(1) for p in first], 0)
        mean = [np.mean([pv[j] for pv in per_view], 0) for j in range(n_params)]
        rows = []
        for below in [0.0] + list(args.below):
            unsure = (np.zeros(len(best), bool) if below == 0.0
                      else SecondLook(look.angles, look.zooms, below).unsure(best))
            probs = [np.where(unsure[:, None], m, f) for m, f in zip(mean, first)]
            combos, _ = rank_combinations(probs, table, 3)
            hit = (combos == truth[:, None, :]).all(2)
            rows.append({"below": below, "looked": float(unsure.mean()),
                         "top1": float(hit[:, 0].mean()), "top3": float(hit.any(1).mean())})
            print(name, rows[-1])
        out["sets"][name] = {"folder": folder, "sketches": len(ds), "rows": rows}
    return out


def cmd_backends(args) -> dict:
    """The torch and int8 backends (shapefam.sketch2pm.int8) on the same sketches, paired: top-1
    and top-3 (valid-only ranking), regression error, and where their readings differ; as drawn
    and with the model's second look."""
    import torch

    from shapefam.procedural import get_ruleset
    from shapefam.sketch.shards import SketchDataset
    from shapefam.sketch2pm.evaluate import evaluate_predictions
    from shapefam.sketch2pm.predict import SketchPredictor
    from shapefam.sketch2pm.suggest import load_network, rank_combinations, shipped_models, valid_combination_table
    from shapefam.sketch2pm.train import images_to_input

    torch.set_num_threads(2)
    rs = get_ruleset(args.ruleset)
    table = valid_combination_table(rs)
    path = args.model or shipped_models()[args.ruleset]
    model = load_network(path)
    preds = {(b, look): SketchPredictor(model, preprocess=False, backend=b,
                                        **({} if look else {"second_look": None}))
             for b in ("torch", "int8") for look in (False, True)}
    out = {"ruleset": args.ruleset, "model": str(args.model or "shipped"),
           "second_look": preds["torch", True].second_look and preds["torch", True].second_look.to_dict(),
           "sets": {}}
    for spec in args.data:
        name, _, folder = spec.partition("=")
        ds = SketchDataset(folder)
        n = len(ds) if args.limit is None else min(args.limit, len(ds))
        got = {k: {"combos": [], "cont": []} for k in preds}
        rows = {"discrete": [], "continuous": [], "mask": []}
        with torch.inference_mode():
            for i in range(0, n, 256):
                b = ds.batch(np.arange(i, min(i + 256, n)))
                x = images_to_input(b["images"], model.spec.image_size)
                for k, pred in preds.items():
                    cont, probs = pred.read(x)
                    got[k]["combos"].append(rank_combinations([p.numpy() for p in probs], table, 3)[0])
                    got[k]["cont"].append(cont.numpy())
                for key in rows:
                    rows[key].append(b[key])
        rows = {k: np.concatenate(v) for k, v in rows.items()}
        entry = {"folder": folder, "sketches": int(n)}
        for look in (False, True):
            reading = "second look" if look else "as drawn"
            r = {}
            hits = {}
            for b in ("torch", "int8"):
                combos = np.concatenate(got[b, look]["combos"])
                cont = np.concatenate(got[b, look]["cont"])
                got[b, look] = {"combos": combos, "cont": cont}
                r[b] = evaluate_predictions(combos, cont, rows, visible=rs.space.visible())
                hits[b] = (combos[:, 0] == rows["discrete"]).all(1)
            same = (got["torch", look]["combos"][:, 0] == got["int8", look]["combos"][:, 0]).all(1)
            dc = np.abs(got["torch", look]["cont"] - got["int8", look]["cont"])[rows["mask"].astype(bool)]
            r["top1_agreement"] = float(same.mean())
            r["only_torch_right"] = int((hits["torch"] & ~hits["int8"]).sum())
            r["only_int8_right"] = int((hits["int8"] & ~hits["torch"]).sum())
            r["continuous_abs_diff_mean"] = float(dc.mean()) if dc.size else float("nan")
            r["continuous_abs_diff_p99"] = float(np.quantile(dc, 0.99)) if dc.size else float("nan")
            entry[reading] = r
            print(name, reading, {b: {k: round(v, 4) for k, v in r[b].items()} for b in ("torch", "int8")},
                  {k: v for k, v in r.items() if k not in ("torch", "int8")})
        out["sets"][name] = entry
    return out


def cmd_mirror(args) -> dict:
    """Top-1 on test (a) as drawn / mirrored / averaged, and real sketches' top-1 stability."""
    import torch
    from PIL import Image, ImageOps

    from shapefam.datasets import tu_berlin
    from shapefam.errors import InputError
    from shapefam.sketch.shards import SketchDataset
    from shapefam.sketch2pm.human_gallery import CATEGORIES
    from shapefam.sketch2pm.networks import discrete_probabilities
    from shapefam.sketch2pm.predict import SketchPredictor
    from shapefam.sketch2pm.suggest import load_network, shipped_models
    from shapefam.sketch2pm.train import images_to_input

    model = load_network(args.model or shipped_models()[args.ruleset]).eval()
    size = model.meta["spec"].image_size
    ds = SketchDataset(Path(args.work) / args.ruleset / "test_a")
    n = len(ds) if args.limit is None else min(args.limit, len(ds))
    hits = {"drawn": 0, "mirrored": 0, "averaged": 0}

    def joint_argmax(probs):  # the most probable combination (per-parameter argmax: independent)
        return np.stack([p.argmax(1) for p in probs], 1)

    with torch.inference_mode():
        for i in range(0, n, 256):
            b = ds.batch(np.arange(i, min(i + 256, n)))
            x = images_to_input(b["images"], size)
            p0 = [p.numpy() for p in discrete_probabilities(model(x))]
            p1 = [p.numpy() for p in discrete_probabilities(model(torch.flip(x, dims=[-1])))]
            for key, probs in (("drawn", p0), ("mirrored", p1),
                               ("averaged", [a + c for a, c in zip(p0, p1)])):
                hits[key] += int((joint_argmax(probs) == b["discrete"]).all(1).sum())
    out = {"ruleset": args.ruleset, "model": str(args.model or "shipped"),
           "ruleset_version": model.meta.get("ruleset_version"), "sketches": n,
           "top1": {k: v / max(n, 1) for k, v in hits.items()}}
    try:
        tub = tu_berlin(args.data)
    except InputError as exc:  # the real sketches are optional; the synthetic part stands alone
        out["tu_berlin"] = {"skipped": str(exc)}
        return out
    pred = SketchPredictor(model)
    changed = {"mirror": 0, "tilt +3": 0, "tilt -3": 0}
    count = 0
    for cat in CATEGORIES.get(args.ruleset, ()):
        if cat not in tub:
            continue
        for j in range(tub.count(cat)):
            im = Image.fromarray(tub.image(cat, j)).convert("L")
            variants = [im, ImageOps.mirror(im), im.rotate(3, fillcolor=255, expand=True),
                        im.rotate(-3, fillcolor=255, expand=True)]
            tops = [r.top_k[0][0] for r in pred.predict_batch(variants)]
            for key, t in zip(changed, tops[1:]):
                changed[key] += t != tops[0]
            count += 1
    out["tu_berlin"] = {"categories": list(CATEGORIES.get(args.ruleset, ())), "sketches": count,
                        "top1_changed": {k: v / max(count, 1) for k, v in changed.items()}}
    print(out)
    return out


def paired_agreement(a: np.ndarray, b: np.ndarray, *, rounds: int = 10000, seed: int = 0) -> dict:
    """Paired comparison of two networks' agreement scores on the same sketches (rows: sketches,
    lower is better): mean of each, mean difference b - a with a 95% bootstrap interval, and
    how many sketches got worse or better."""
    d = np.asarray(b, float) - np.asarray(a, float)
    rng = np.random.default_rng(seed)
    boots = d[rng.integers(0, len(d), (rounds, len(d)))].mean(1)
    return {"a": float(np.mean(a)), "b": float(np.mean(b)), "diff": float(d.mean()),
            "interval": [float(np.percentile(boots, 2.5)), float(np.percentile(boots, 97.5))],
            "worse": int((d > 0).sum()), "better": int((d < 0).sum()), "sketches": int(len(d))}


def cmd_real_pair(args) -> dict:
    """Two networks on the same TU-Berlin sketches: agreement (best of top 3) averaged over
    build seeds, paired, per category, and how often the top-1 family differs."""
    import tempfile

    from shapefam.sketch2pm.human_gallery import human_gallery

    scores, reads, groups = {}, {}, None
    track = parse_track(getattr(args, "track", None))
    with tempfile.TemporaryDirectory() as tmp:
        for name, model in (("a", args.a), ("b", args.b)):
            runs = []
            backend = getattr(args, f"backend_{name}", None) or "auto"
            refine = getattr(args, f"refine_{name}", 0) or 0
            refiner = getattr(args, f"refiner_{name}", None)
            for s in args.seeds:
                out = Path(tmp) / f"{name}{s}"
                human_gallery(out, per_category=args.per_category, rulesets=[args.ruleset],
                              models={args.ruleset: model}, data_root=args.data, build_seed=s,
                              backend=backend, refine=refine,
                              refiners={args.ruleset: refiner} if refiner else None)
                runs.append(json.loads((out / "agreement.json").read_text())["sketches"])
            scores[name] = np.mean([[r["best_of_k"] for r in run] for run in runs], 0)
            reads[name] = [[s["discrete"] for s in r["suggestions"]] for r in runs[0]]
            groups = [r["group"] for r in runs[0]]
    res = {"ruleset": args.ruleset, "model_a": getattr(args, "label_a", None) or str(args.a),
           "model_b": getattr(args, "label_b", None) or str(args.b), "seeds": list(args.seeds),
           "backend_a": getattr(args, "backend_a", None) or "auto",
           "backend_b": getattr(args, "backend_b", None) or "auto",
           "refine_a": getattr(args, "refine_a", 0) or 0, "refine_b": getattr(args, "refine_b", 0) or 0,
           **paired_agreement(scores["a"], scores["b"]),
           "top1_changed": int(sum(x[0] != y[0] for x, y in zip(reads["a"], reads["b"]))),
           "categories": {g: {"sketches": int(sum(x == g for x in groups)),
                              "a": float(np.mean([v for v, x in zip(scores["a"], groups) if x == g])),
                              "b": float(np.mean([v for v, x in zip(scores["b"], groups) if x == g]))}
                          for g in dict.fromkeys(groups)}}
    for g, c in res["categories"].items():  # what each network reads the category's sketches as
        rows = [i for i, x in enumerate(groups) if x == g]
        for name in ("a", "b"):
            firsts = Counter("+".join(reads[name][i][0].values()) for i in rows)
            c[f"read_{name}"] = dict(firsts.most_common(4))
            if track:
                key, values = track
                hits = [[d.get(key) in values for d in reads[name][i]] for i in rows]
                c[f"tracked_{name}"] = {"top1": int(sum(h[0] for h in hits)),
                                        "top3": int(sum(any(h) for h in hits))}
    if track:
        res["track"] = f"{track[0]}={','.join(track[1])}"
    print(res)
    return res


def parse_track(text: str | None):
    """``KEY=V1,V2``: a discrete parameter and the values whose readings ``real-pair`` counts."""
    if not text:
        return None
    key, sep, values = text.partition("=")
    if not sep or not key or not values:
        raise SystemExit(f"--track: expected KEY=VALUE[,VALUE...], got {text!r}")
    return key, values.split(",")


def _pct(v) -> str:
    return f"{100 * v:.1f}%"


def _floor_rows(d: dict, names) -> list[str]:
    """A floor table's rows: each of ``names`` that applies, then the pooled row."""
    ts = d["tolerances"]
    rows = [f"| {name} | {d['applies'][name]} | " + " | ".join(_pct(d["floor"][str(t)][name]) for t in ts)
            + f" | {_pct(d['shipped_error'][name]) if name in d['shipped_error'] else '-'} |"
            for name in names if d["applies"].get(name)]
    return rows + ["| all (pooled, as the regression error) | - | "
                   + " | ".join(_pct(d["pooled"][str(t)]) for t in ts) + " | - |", ""]


def markdown(res: dict) -> str:
    lines = ["# sketch2pm diagnostics: what limits the accuracy", "",
             "Generated by `benchmarks/sketch2pm_diagnostics.py` (see its docstring for each "
             "measurement).", ""]
    if "step_rate" in res:
        s = res["step_rate"]
        lines += ["## Can the regression branch fit its training sketches? (`step-rate`)", "",
                  f"{s['sketches']} containers sketches, {s['steps']} AdamW steps (batch 8), no "
                  "dropout or augmentation; mean regression error on those same sketches.", "",
                  "| peak step rate | error on its own training sketches |", "|---|---|"]
        lines += [f"| {r['lr']:g} | {_pct(r['train_error'])} |" for r in s["rows"]]
        lines.append("")
    if "data_size" in res:
        s = res["data_size"]
        lines += ["## More training sketches, less regression error? (`data-size`)", "",
                  f"Containers regression trunk alone, from scratch, no dropout or augmentation; "
                  f"mean regression error on {s['test_sketches']} test (a) sketches.", "",
                  "| training sketches | " + " | ".join(f"step {c[0]}" for c in s["runs"][0]["curve"]) + " |",
                  "|---|" + "---|" * len(s["runs"][0]["curve"])]
        lines += [f"| {r['train_sketches']} | " + " | ".join(_pct(c[1]) for c in r["curve"]) + " |"
                  for r in s["runs"]]
        lines.append("")
    if "scale_floor" in res:
        s = res["scale_floor"]
        lines += ["## Scale-ambiguity floor, containers (`scale-floor`)", "",
                  f"Over {s['shapes']} sampled containers: the error of an oracle that knows every "
                  "ratio of the length parameters but not the overall scale (which a "
                  "scale-normalized sketch cannot show). Mean over length parameters: "
                  f"{_pct(s['mean'])}.", "", "| length parameter | floor |", "|---|---|"]
        lines += [f"| {k} | {_pct(v)} |" for k, v in s["rows"].items()]
        lines.append("")
    for r, d in res.get("regression_views", {}).items():
        lines += [f"## The regression branch over turned and zoomed copies, {r} (`regression-views`)", "",
                  f"Model: {d['model']}; the first {d['sketches']} sketches of `{d['data']}`; the "
                  "continuous outputs of each set of views averaged.", "",
                  "| views | regression error |", "|---|---|"]
        lines += [f"| {k} | {v:.2%} |" for k, v in d["errors"].items()]
        lines.append("")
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
    for r, d in res.get("confusions", {}).items():
        lines += [f"## Which classes are confused? {r} (`confusions`)", "",
                  f"Network: {d['model']}; {d['sketches']} sketches of test (a) (`{d['data']}`). "
                  "Each discrete parameter read as its own most probable value.", ""]
        for name, p in d["parameters"].items():
            lines += [f"`{name}`: top-1 {_pct(p['top1'])}. Per true value, lowest first:", "",
                      "| value | sketches | top-1 |", "|---|---|---|"]
            lines += [f"| {v} | {x['sketches']} | {_pct(x['top1'])} |" for v, x in
                      sorted(p["per_value"].items(), key=lambda kv: kv[1]["top1"])]
            lines += ["", "Most frequent mistakes:", "", "| true | read as | sketches |", "|---|---|---|"]
            lines += [f"| {c['true']} | {c['read_as']} | {c['sketches']} |" for c in p["confusions"]]
            lines.append("")
        if d.get("redrawn", {}).get("drawn"):   # none drawn: nothing to say
            m = d["redrawn"]
            lines += [f"Readable mistakes? {m['drawn']} of the {m['mistakes']} mistaken sketches' shapes "
                      f"drawn again ({d.get('image_size', '?')} px, first view) as they are and with the "
                      "discrete values read; share whose two drawings differ in fewer than t ink "
                      "pixels (median " + f"{m['median_ink']:.0f} px): "
                      + ", ".join(f"t = {t}: {_pct(v)}" for t, v in m["below"].items()) + ".", ""]
    for r, d in res.get("mirror", {}).items():
        t = d["top1"]
        lines += [f"## Does a mirror image read alike? {r} (`mirror`)", "",
                  f"Network: {d['model']} (rule set version {d.get('ruleset_version')}); "
                  f"{d['sketches']} test (a) sketches.", "",
                  "| test (a) as drawn | mirrored | both readings averaged |", "|---|---|---|",
                  f"| {_pct(t['drawn'])} | {_pct(t['mirrored'])} | {_pct(t['averaged'])} |", ""]
        tb = d.get("tu_berlin", {})
        if "top1_changed" in tb:
            c = tb["top1_changed"]
            lines += [f"TU-Berlin ({', '.join(tb['categories'])}; {tb['sketches']} sketches): the "
                      f"top-1 changes for {_pct(c['mirror'])} of them when mirrored, "
                      f"{_pct(c['tilt +3'])} / {_pct(c['tilt -3'])} when tilted by 3 degrees either way.", ""]
        elif tb:
            lines += [f"TU-Berlin skipped: {tb['skipped']}", ""]
    for r, d in res.get("real_pair", {}).items():
        lo, hi = d["interval"]
        lines += [f"## Two networks on real sketches, {r} (`real-pair`)", "",
                  f"A: {d['model_a']}; B: {d['model_b']}. {d['sketches']} TU-Berlin sketches, each suggestion "
                  f"built at seeds {', '.join(map(str, d['seeds']))} and the agreement (best of top 3, "
                  "lower is better) averaged.", "",
                  "| category | sketches | A | B |", "|---|---|---|---|"]
        lines += [f"| {g} | {c['sketches']} | {c['a']:.4f} | {c['b']:.4f} |" for g, c in d["categories"].items()]
        lines += [f"| all | {d['sketches']} | {d['a']:.4f} | {d['b']:.4f} |", "",
                  f"B - A: {d['diff']:+.4f} (95% bootstrap interval {lo:+.4f} to {hi:+.4f}); B worse on "
                  f"{d['worse']}, better on {d['better']}; top-1 (build seed {d['seeds'][0]}) differs on "
                  f"{d['top1_changed']}.", ""]
        cats = d["categories"]
        if all("read_a" in c for c in cats.values()):
            words = lambda m: ", ".join(f"{k} {v}" for k, v in m.items())  # noqa: E731
            lines += ["Most common top-1 readings (the networks' own; no build seed changes them):", "",
                      "| category | A | B |", "|---|---|---|"]
            lines += [f"| {g} | {words(c['read_a'])} | {words(c['read_b'])} |" for g, c in cats.items()]
            lines.append("")
        if "track" in d:
            lines += [f"Sketches read as {d['track']} (top-1 / in the top 3): "
                      + "; ".join(f"{g} A {c['tracked_a']['top1']} / {c['tracked_a']['top3']}, "
                                  f"B {c['tracked_b']['top1']} / {c['tracked_b']['top3']}"
                                  for g, c in cats.items()) + ".", ""]
    for r, d in res.get("second_look", {}).items():
        views = d["views"]
        lines += [f"## A second look at unsure sketches, {r} (`second-look`)", "",
                  f"Model: {d['model']} (backend: {d.get('backend', 'torch')}). Extra readings turned by "
                  f"{views['angles']} degrees and zoomed by "
                  f"{views['zooms'] or 'none'}; their probabilities averaged with the drawing's where "
                  "its best reading is under the threshold (0: never, 1: always).", "",
                  "| set | sketches | threshold | looked again | top-1 | top-3 |", "|---|---|---|---|---|---|"]
        for name, st in d["sets"].items():
            lines += [f"| {name} | {st['sketches']} | {row['below']:g} | {row['looked']:.1%} | "
                      f"{row['top1']:.2%} | {row['top3']:.2%} |" for row in st["rows"]]
        lines.append("")
    for r, d in res.get("backends", {}).items():
        look = d.get("second_look")
        lines += [f"## torch and int8 backends on the same sketches, {r} (`backends`)", "",
                  f"Model: {d['model']}. Top-1 / top-3 with valid-only ranking and the regression "
                  "error; agreement: the same top-1 combination; discordant: sketches only one "
                  "backend read right. Second look: "
                  + (f"turned {look['angles']} degrees below {look['below']}" if look else "none")
                  + ".", "",
                  "| set | sketches | reading | torch top-1 | int8 top-1 | torch top-3 | int8 top-3 | "
                  "torch regression | int8 regression | agreement | only torch right | only int8 right | "
                  "mean abs. continuous difference |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for name, st in d["sets"].items():
            for reading in ("as drawn", "second look"):
                q = st[reading]
                t, i = q["torch"], q["int8"]
                lines.append(f"| {name} | {st['sketches']} | {reading} | {t['top1']:.2%} | {i['top1']:.2%} | "
                             f"{t['top3']:.2%} | {i['top3']:.2%} | {_pct(t['regression_error'])} | "
                             f"{_pct(i['regression_error'])} | {q['top1_agreement']:.2%} | "
                             f"{q['only_torch_right']} | {q['only_int8_right']} | "
                             f"{q['continuous_abs_diff_mean']:.4f} |")
        lines.append("")
    if "ridge" in res:
        for r, d in res["ridge"].items():
            lines += [f"## Ridge regression on 32 x 32 ink, {r} (`ridge`)", "",
                      f"{d['train']} training / {d['test']} test (a) sketches.", "",
                      "| parameter | test sketches | ridge | training mean |", "|---|---|---|---|"]
            lines += [f"| {k} | {v['n']} | {_pct(v['ridge'])} | {_pct(v['mean_baseline'])} |"
                      for k, v in d["rows"].items()]
            lines.append("")
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", default=str(ROOT / "runs" / "sketch2pm"))
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("step-rate")
    p.add_argument("--rates", type=float, nargs="+", default=[3e-4, 1e-3, 3e-3])
    p.add_argument("--steps", type=int, default=1000)
    p.set_defaults(func=cmd_step_rate, key="step_rate")
    p = sub.add_parser("ridge")
    p.add_argument("--rulesets", nargs="+", default=["containers", "jewelry"])
    p.set_defaults(func=cmd_ridge, key="ridge")
    p = sub.add_parser("data-size")
    p.add_argument("--sizes", type=int, nargs="+", default=[2000, 6160])
    p.add_argument("--steps", type=int, default=3000)
    p.set_defaults(func=cmd_data_size, key="data_size")
    p = sub.add_parser("lookalikes")
    p.add_argument("--ruleset", default="jewelry")
    p.add_argument("--swap", default="decoration", help="the discrete parameter to swap")
    p.add_argument("--shapes", type=int, default=300)
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=cmd_lookalikes, key="lookalikes")
    p = sub.add_parser("confusions")
    p.add_argument("--ruleset", default="trees")
    p.add_argument("--model", default=None, help="a network checkpoint (default: the shipped one)")
    p.add_argument("--redraw", type=int, default=0, metavar="N",
                   help="redraw up to N mistaken shapes with the class read: how much ink tells them apart")
    p.set_defaults(func=cmd_confusions, key="confusions")
    p = sub.add_parser("mirror")
    p.add_argument("--ruleset", default="trees")
    p.add_argument("--model", default=None, help="a network checkpoint (default: the shipped one)")
    p.add_argument("--limit", type=int, default=None, help="read only the first N test (a) sketches")
    p.add_argument("--data", default=None,
                   help="data folder holding tu-berlin/ (default $SHAPEFAM_DATA or ../shared/data)")
    p.set_defaults(func=cmd_mirror, key="mirror")
    p = sub.add_parser("real-pair", help="two networks on the same TU-Berlin sketches, paired")
    p.add_argument("--ruleset", default="trees")
    p.add_argument("--a", required=True, help="the first network checkpoint (e.g. the shipped one)")
    p.add_argument("--b", required=True, help="the second network checkpoint")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3],
                   help="build seeds the suggestions are drawn at (the score is averaged)")
    p.add_argument("--backend-a", choices=("auto", "torch", "int8"), default="auto",
                   help="who runs network A (shapefam.sketch2pm.int8; default auto)")
    p.add_argument("--backend-b", choices=("auto", "torch", "int8"), default="auto")
    p.add_argument("--refine-a", type=int, default=0, metavar="N",
                   help="refine network A's suggestions N steps (Suggester.refine; default 0)")
    p.add_argument("--refine-b", type=int, default=0, metavar="N")
    p.add_argument("--refiner-a", help="refiner checkpoint for --refine-a (default: the shipped one)")
    p.add_argument("--refiner-b", help="refiner checkpoint for --refine-b (default: the shipped one)")
    p.add_argument("--label-a", help="what the report calls network A (default: its path)")
    p.add_argument("--label-b", help="what the report calls network B (default: its path)")
    p.add_argument("--name", help="the report's entry (default: the rule set; give another to "
                                  "keep an earlier comparison of the same rule set)")
    p.add_argument("--per-category", type=int, default=80)
    p.add_argument("--track", metavar="KEY=V1,V2",
                   help="also count, per category, the sketches read as one of these values of a "
                        "discrete parameter (top-1 and in the top 3), e.g. family=palm,coconut_palm")
    p.add_argument("--data", default=None,
                   help="data folder holding tu-berlin/ (default $SHAPEFAM_DATA or ../shared/data)")
    p.set_defaults(func=cmd_real_pair, key="real_pair")
    p = sub.add_parser("second-look", help="top-1 with a second look at unsure sketches")
    p.add_argument("--ruleset", required=True)
    p.add_argument("--model", help="checkpoint (default: the shipped model)")
    p.add_argument("--data", nargs="+", required=True, metavar="NAME=DIR",
                   help="datasets to score, e.g. tune=DIR plain=DIR")
    p.add_argument("--angles", type=float, nargs="*", default=[4.0, -4.0])
    p.add_argument("--zooms", type=float, nargs="*", default=[])
    p.add_argument("--below", type=float, nargs="+", default=[0.9, 0.95, 0.99, 1.0],
                   help="thresholds on the best reading's probability (1.0: every sketch)")
    p.add_argument("--name", help="entry name (default: the rule set)")
    p.set_defaults(func=cmd_second_look, key="second_look")
    p = sub.add_parser("backends", help="the torch and int8 backends on the same sketches")
    p.add_argument("--ruleset", required=True)
    p.add_argument("--model", help="checkpoint with int8 graphs beside it (default: the shipped model)")
    p.add_argument("--data", nargs="+", required=True, metavar="NAME=DIR")
    p.add_argument("--limit", type=int, default=None, help="read only the first N sketches of each")
    p.add_argument("--name", help="entry name (default: the rule set)")
    p.set_defaults(func=cmd_backends, key="backends")
    p = sub.add_parser("regression-views", help="the regression branch averaged over warped copies")
    p.add_argument("--ruleset", required=True)
    p.add_argument("--model", help="checkpoint (default: the shipped model)")
    p.add_argument("--data", required=True, help="a dataset folder, e.g. WORK/R/test_a")
    p.add_argument("--limit", type=int, default=None, help="read only the first N sketches")
    p.add_argument("--name", help="entry name (default: the rule set)")
    p.set_defaults(func=cmd_regression_views, key="regression_views")
    p = sub.add_parser("floor", help="what one drawing hides: the regression-error floor by slices")
    p.add_argument("--ruleset", required=True)
    p.add_argument("--shapes", type=int, default=40)
    p.add_argument("--size", type=int, default=None,
                   help="drawing size (default: the shipped network's input size)")
    p.add_argument("--grid", type=int, default=11, help="values per parameter slice")
    p.add_argument("--refine", type=int, default=3, help="bisections at each end of a slice's match")
    p.add_argument("--tolerances", type=int, nargs="+", default=[0, 20],
                   help="differing-ink pixels under which two drawings count alike (0: identical)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--slices", choices=("parameters", "scale"), default="parameters",
                   help="one parameter at a time, or all the rule set's lengths together")
    p.add_argument("--name", help="entry name (default: the rule set)")
    p.set_defaults(func=cmd_floor, key="floor")
    p = sub.add_parser("far-lookalikes", help="alike drawings of parameters far apart")
    p.add_argument("--ruleset", default="containers")
    p.add_argument("--shapes", type=int, default=8)
    p.add_argument("--evaluations", type=int, default=200, help="drawings per search")
    p.add_argument("--sigma", type=float, default=0.12, help="start: Gaussian step per normalized parameter")
    p.add_argument("--size", type=int, default=128)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--name", help="entry name (default: the rule set)")
    p.set_defaults(func=cmd_far_lookalikes, key="far_lookalikes")
    p = sub.add_parser("draw-distance", help="how near the network's estimates draw to the sketch")
    p.add_argument("--data", required=True, help="a dataset folder, e.g. WORK/R/test_a")
    p.add_argument("--model", help="checkpoint (default: the shipped model)")
    p.add_argument("--limit", type=int, default=200)
    p.add_argument("--levels", type=float, nargs="+", default=[0.015, 0.05, 0.13],
                   help="mean errors the true parameters are moved by (normalized units)")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--name", help="entry name (default: the rule set)")
    p.set_defaults(func=cmd_draw_distance, key="draw_distance", ruleset=None)
    p = sub.add_parser("scale-floor")
    p.add_argument("--shapes", type=int, default=3000)
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=cmd_scale_floor, key="scale_floor")
    args = ap.parse_args(argv)
    if args.cmd == "floor" and args.size is None:
        from shapefam.sketch2pm.suggest import Suggester
        args.size = Suggester.load(args.ruleset).predictor.spec.image_size
    result = args.func(args)
    results = _load()  # read after the (long) measurement: another run may have saved meanwhile
    if args.key == "draw_distance" and args.ruleset is None:
        args.ruleset = result["ruleset"]
    if args.key in ("floor", "far_lookalikes", "draw_distance", "regression_views", "lookalikes", "confusions", "mirror", "real_pair", "second_look",
                    "backends"):   # one entry per rule set (or --name)
        results.setdefault(args.key, {})[getattr(args, "name", None) or args.ruleset] = result
    else:
        results[args.key] = result
    _save(results)


if __name__ == "__main__":
    main()
