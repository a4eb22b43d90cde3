"""How the network reads: confusions, mirror images, a second look, backends, real sketches paired."""
from __future__ import annotations

import itertools
import json
from collections import Counter
from pathlib import Path

import numpy as np

from .common import _pct
from .drawings import _differing_ink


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


def _md_confusions(res: dict) -> list[str]:
    lines: list[str] = []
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
    return lines


def _md_mirror(res: dict) -> list[str]:
    lines: list[str] = []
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
    return lines


def _md_real_pair(res: dict) -> list[str]:
    lines: list[str] = []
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
    return lines


def _md_second_look(res: dict) -> list[str]:
    lines: list[str] = []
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
    return lines


def _md_backends(res: dict) -> list[str]:
    lines: list[str] = []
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
    return lines


# markdown sections of this theme, in the order they are written
SECTIONS = [_md_confusions, _md_mirror, _md_real_pair, _md_second_look, _md_backends]
