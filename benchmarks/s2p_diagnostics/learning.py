"""Can the regression branch learn? Fitting, data, drawings, a linear model, warped copies."""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from . import common
from .common import _pct


def _regression_net(ds, width: float = 1.0, readout: str = "pooled"):
    """The compact regression trunk alone, no dropout, fresh weights (seeded); ``width``
    multiplies every convolution's channels (1: the shipped backbone); ``readout`` other than
    "pooled" hands it positions (``readouts.ReadoutNet``)."""
    import torch

    from shapefam.nn.blocks import mlp
    from shapefam.sketch2pm.networks import CompactBackbone, ModelSpec, build_model

    torch.manual_seed(0)
    if readout != "pooled":
        from .readouts import ReadoutNet

        if width != 1.0:
            raise ValueError("--width applies to the pooled readout only")
        return ReadoutNet(ds.num_continuous, readout)
    model = build_model(ModelSpec("shared", "compact", ds.num_continuous, tuple(ds.discrete_sizes),
                                  ds.image_size, (256,), 0.0))
    if width != 1.0:
        trunk = model.trunk
        trunk.backbone = CompactBackbone(tuple(max(8, int(round(w * width)))
                                               for w in (24, 32, 64, 128, 256)))
        trunk.fc, _ = mlp(trunk.backbone.out_features, (256,), 0.0)
    return model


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

    torch.set_num_threads(getattr(args, "threads", 1))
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
        runs.append({"train_sketches": len(x), "curve": curve, "steps": args.steps})
        print(f"{len(x)} sketches: test error {100 * curve[-1][1]:.1f}% after {args.steps} steps")
    return {"steps": args.steps, "test_sketches": len(xt), "runs": runs, "work": str(args.work)}


def merge_data_size(before: dict | None, new: dict) -> dict:
    """A named ``data-size`` entry with ``new``'s runs added to ``before``'s (a larger set
    measured later, perhaps for more steps; a size measured again replaces its row), sorted by
    size; only entries tested on the same number of test sketches merge."""
    if not before or before.get("test_sketches") != new.get("test_sketches"):
        return new
    sizes = {r["train_sketches"] for r in new["runs"]}
    kept = [dict(r, steps=r.get("steps", before["steps"]), work=r.get("work", before.get("work")))
            for r in before["runs"] if r["train_sketches"] not in sizes]
    runs = kept + [dict(r, work=new.get("work")) for r in new["runs"]]
    return dict(new, runs=sorted(runs, key=lambda r: r["train_sketches"]))


def power_law(sizes, errors) -> tuple[float, float]:
    """``(a, b)`` of ``error = a * sizes ** -b`` through the points (least squares in logs)."""
    b, log_a = np.polyfit(np.log(np.asarray(sizes, float)), np.log(np.asarray(errors, float)), 1)
    return float(np.exp(log_a)), float(-b)


def cmd_drawings(args) -> dict:
    """The regression trunk trained from scratch, alike, on datasets of the same shapes drawn
    different ways (e.g. binary and grey stroke edges); each tested on its own test_a."""
    import torch

    from shapefam.sketch.shards import SketchDataset

    torch.set_num_threads(args.threads)
    runs = []
    for folder in args.data:
        tr, te = SketchDataset(Path(folder) / "train"), SketchDataset(Path(folder) / "test_a")
        x, y, m = _tensors(tr, args.rows)
        xt, yt, mt = _tensors(te, args.test_rows)
        readout = getattr(args, "readout", "pooled")
        model, curve, t = _regression_net(tr, args.width, readout), [], time.time()

        def every(step, model=model, curve=curve, xt=xt, yt=yt, mt=mt, folder=folder):
            if step % args.every == 0 or step == args.steps:
                curve.append([step, _error(model, xt, yt, mt)])
                print(f"{folder} step {step}: test error {100 * curve[-1][1]:.2f}%", flush=True)

        _fit(model, x, y, m, steps=args.steps, batch=32, lr=args.lr, one_cycle=True, every=every)
        train_err = _error(model, x[:args.test_rows], y[:args.test_rows], m[:args.test_rows])
        runs.append({"data": str(folder), "plan": tr.manifest.get("metadata", {}).get("plan"),
                     "train_sketches": len(x), "test_sketches": len(xt), "curve": curve,
                     "train_error": train_err, "seconds": time.time() - t,
                     "width": args.width, "readout": readout})
        print(f"{folder}: test {100 * curve[-1][1]:.2f}%, own training sketches "
              f"{100 * train_err:.2f}%", flush=True)
    return {"steps": args.steps, "lr": args.lr, "rows": args.rows, "test_rows": args.test_rows,
            "runs": runs}


def merge_drawings(before: dict | None, new: dict) -> dict:
    """A ``drawings`` entry with ``new``'s runs added to ``before``'s where both trained alike
    (a later run measures one more way of drawing beside the earlier ones); else ``new``."""
    same = ("steps", "lr", "rows", "test_rows")
    if not before or any(before.get(k) != new.get(k) for k in same):
        return new
    key = lambda r: (r["data"], r.get("width", 1.0), r.get("readout", "pooled"))  # noqa: E731
    fresh = {key(r) for r in new["runs"]}
    return dict(new, runs=[r for r in before["runs"] if key(r) not in fresh] + new["runs"])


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


REGRESSION_VIEWS = {"as drawn": [(0.0, 1.0)],
                    "turned +-3 deg": [(0.0, 1.0), (3.0, 1.0), (-3.0, 1.0)],
                    "zoomed +-5 %": [(0.0, 1.0), (0.0, 1.05), (0.0, 0.95)],
                    "both": [(0.0, 1.0), (3.0, 1.0), (-3.0, 1.0), (0.0, 1.05), (0.0, 0.95)]}


def _model_and_sketches(args):
    """``--model`` (default: the rule set's shipped network) in torch, ``--data`` and the rows
    of it to read (the first ``--limit``)."""
    from shapefam.sketch.shards import SketchDataset
    from shapefam.sketch2pm.predict import SketchPredictor

    model = args.model or str(common.ROOT / "src" / "shapefam" / "data" / "models" / args.ruleset / "model.pt")
    ds = SketchDataset(args.data, verify=False)
    return (model, SketchPredictor.load(model, backend="torch"), ds,
            np.arange(min(args.limit or len(ds), len(ds))))


def _model_intro(d: dict) -> str:
    return f"Model: {d['model']}; the first {d['sketches']} sketches of `{d['data']}`"


def cmd_regression_views(args) -> dict:
    """The regression branch's outputs averaged over turned and zoomed copies of each sketch
    (the warps of ``shapefam.sketch2pm.views``): the regression error of each set of views."""
    import torch

    from shapefam.sketch2pm.train import images_to_input
    from shapefam.sketch2pm.views import warp_batch

    model, pred, ds, rows = _model_and_sketches(args)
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


def rescaled_lengths(pred: np.ndarray, true: np.ndarray, mask: np.ndarray, low: np.ndarray,
                     high: np.ndarray, is_length: np.ndarray, scales: np.ndarray) -> np.ndarray:
    """``pred`` (B, C normalized) with each row's lengths multiplied by the one scale of
    ``scales`` that brings them nearest ``true`` (mean |difference| over the row's applicable
    lengths, in range units, clipped to the ranges); the other parameters kept. An oracle: it
    says how much of the error a known scale would remove."""
    span = high - low
    native = low + pred * span                                           # (B, C)
    moved = np.clip((scales[:, None, None] * native[None] - low) / span, 0.0, 1.0)  # (S, B, C)
    sel = mask & is_length[None, :]                                      # (B, C)
    cost = (np.abs(moved - true[None]) * sel[None]).sum(2)               # (S, B)
    best = moved[np.argmin(cost, axis=0), np.arange(len(pred))]          # (B, C)
    return np.where(is_length[None, :], best, pred)


def _regression_outputs(args):
    """The regression branch's normalized outputs on the sketches of ``_model_and_sketches``,
    with their targets and masks: (model, rows, outputs, targets, applicable)."""
    import torch

    from shapefam.sketch2pm.train import images_to_input

    torch.set_num_threads(args.threads)
    model, pred, ds, rows = _model_and_sketches(args)
    outs, ys, ms = [], [], []
    with torch.inference_mode():
        for i in range(0, len(rows), 200):
            b = ds.batch(rows[i:i + 200])
            x = images_to_input(b["images"], pred.spec.image_size)
            outs.append(pred.model(x, branches=("regression",)).continuous.numpy().astype(np.float64))
            ys.append(b["continuous"])
            ms.append(b["mask"])
    return model, rows, np.concatenate(outs), np.concatenate(ys), np.concatenate(ms).astype(bool)


def cmd_scale_known(args) -> dict:
    """The shipped regression branch's error on held-out sketches as read, and with each
    sketch's lengths rescaled by the scale that fits the truth best (``rescaled_lengths``)."""
    from shapefam.procedural import get_ruleset

    rs = get_ruleset(args.ruleset)
    if not rs.lengths:
        raise SystemExit(f"{args.ruleset} fixes its scale (no lengths): nothing to rescale")
    model, rows, out, y, m = _regression_outputs(args)
    params = rs.space.continuous
    low, high = np.array([q.low for q in params]), np.array([q.high for q in params])
    is_length = np.array([q.name in rs.lengths for q in params])
    scales = np.exp(np.linspace(np.log(0.5), np.log(2.0), 281))
    known = np.concatenate([rescaled_lengths(out[i:i + 500], y[i:i + 500], m[i:i + 500], low, high,
                                             is_length, scales) for i in range(0, len(out), 500)])
    sel_len = m & is_length[None, :]

    def err(p, sel):
        return float(np.abs(p - y)[sel].mean())

    res = {"model": model, "data": str(args.data), "sketches": int(len(rows)),
           "lengths": list(rs.lengths),
           "as_read": err(out, m), "scale_known": err(known, m),
           "lengths_as_read": err(out, sel_len), "lengths_scale_known": err(known, sel_len)}
    print({k: (round(100 * v, 2) if isinstance(v, float) else v) for k, v in res.items()
           if k not in ("model", "lengths")})
    return res


def error_readings(pred: np.ndarray, true: np.ndarray, mask: np.ndarray, low: np.ndarray,
                   high: np.ndarray, near_zero: float = 0.01) -> dict:
    """Three readings of "the relative difference between the predicted and reference values"
    (thesis 2.4.2) over the applicable entries of normalized ``pred`` / ``true``: in units of
    each parameter's range (ours), in units of the reference value (mean over references more
    than ``near_zero`` of the range away from 0, where it is finite, and median over all), and
    in units of the two values' mean magnitude (symmetric)."""
    span = high - low
    p, t = low + pred * span, low + true * span
    diff = np.abs(p - t)
    away = mask & (np.abs(t) > near_zero * span)
    with np.errstate(divide="ignore", invalid="ignore"):
        of_value = np.where(diff > 0, diff / np.abs(t), 0.0)   # equal values agree, 0 or not
        mag = (np.abs(p) + np.abs(t)) / 2
        symmetric = np.where(mag > 0, diff / mag, 0.0)
    return {"range": float(np.abs(pred - true)[mask].mean()),
            "value_mean": float(of_value[away].mean()),
            "value_median": float(np.median(of_value[mask])),
            "value_excluded": float(1 - away.sum() / mask.sum()),
            "symmetric": float(symmetric[mask].mean())}


def cmd_error_readings(args) -> dict:
    """The shipped regression branch's held-out error under each reading of ``error_readings``,
    pooled and per parameter: is the 1.5 % target easier under the thesis's wording?"""
    from shapefam.procedural import get_ruleset

    params = get_ruleset(args.ruleset).space.continuous
    low, high = np.array([q.low for q in params]), np.array([q.high for q in params])
    model, rows, out, y, m = _regression_outputs(args)
    res = {"model": model, "data": str(args.data), "sketches": int(len(rows)),
           "pooled": error_readings(out, y, m, low, high),
           "per_parameter": {q.name: error_readings(out[:, [j]], y[:, [j]], m[:, [j]], low[[j]], high[[j]])
                             for j, q in enumerate(params) if m[:, j].any()}}
    print({k: round(100 * v, 2) for k, v in res["pooled"].items()})
    return res


def _md_error_readings(res: dict) -> list[str]:
    lines: list[str] = []
    for r, d in res.get("error_readings", {}).items():
        def row(name, e):
            return (f"| {name} | {_pct(e['range'])} | {_pct(e['value_mean'])} | "
                    f"{_pct(e['value_median'])} | {_pct(e['symmetric'])} |")
        lines += [f"## Readings of the regression error: {r} (`error-readings`)", "",
                  f"{_model_intro(d)}. The thesis reports \"the relative difference between the "
                  "predicted and reference values\"; relative to each parameter's range (ours), "
                  "to the reference value (mean over references more than 1 % of the range from "
                  f"0, {_pct(d['pooled']['value_excluded'])} of the entries left out; and the "
                  "median of all), or to the two values' mean magnitude (symmetric).", "",
                  "| parameters | range | reference (mean) | reference (median) | symmetric |",
                  "|---|---|---|---|---|", row("all applicable", d["pooled"])]
        lines += [row(k, e) for k, e in d["per_parameter"].items()]
        lines.append("")
    return lines


def _md_scale_known(res: dict) -> list[str]:
    lines: list[str] = []
    for r, d in res.get("scale_known", {}).items():
        lines += [f"## If the drawing's scale were known: {r} (`scale-known`)", "",
                  f"{_model_intro(d)}. The regression branch's outputs as read, and with each "
                  f"sketch's lengths ({', '.join(d['lengths'])}) multiplied by the one scale that "
                  "brings them nearest the truth (an oracle; a sketch fitted to its square shows "
                  "no size).", "",
                  "| parameters | as read | scale known |", "|---|---|---|",
                  f"| all applicable | {_pct(d['as_read'])} | {_pct(d['scale_known'])} |",
                  f"| the lengths | {_pct(d['lengths_as_read'])} | {_pct(d['lengths_scale_known'])} |", ""]
    return lines


def _md_step_rate(res: dict) -> list[str]:
    lines: list[str] = []
    if "step_rate" in res:
        s = res["step_rate"]
        lines += ["## Can the regression branch fit its training sketches? (`step-rate`)", "",
                  f"{s['sketches']} containers sketches, {s['steps']} AdamW steps (batch 8), no "
                  "dropout or augmentation; mean regression error on those same sketches.", "",
                  "| peak step rate | error on its own training sketches |", "|---|---|"]
        lines += [f"| {r['lr']:g} | {_pct(r['train_error'])} |" for r in s["rows"]]
        lines.append("")
    return lines


def _data_size_table(s: dict) -> list[str]:
    return (["| training sketches | " + " | ".join(f"step {c[0]}" for c in s["runs"][0]["curve"]) + " |",
             "|---|" + "---|" * len(s["runs"][0]["curve"])]
            + [f"| {r['train_sketches']} | " + " | ".join(_pct(c[1]) for c in r["curve"]) + " |"
               for r in s["runs"]])


def _md_data_size(res: dict) -> list[str]:
    lines: list[str] = []
    if "data_size" in res:
        s = res["data_size"]
        lines += ["## More training sketches, less regression error? (`data-size`)", "",
                  f"Containers regression trunk alone, from scratch, no dropout or augmentation; "
                  f"mean regression error on {s['test_sketches']} test (a) sketches.", "",
                  *_data_size_table(s), ""]
    for name, s in res.get("data_size_named", {}).items():
        lines += [f"## More training sketches, less regression error? {name} (`data-size --name`)", "",
                  "The same measurement, each size run on its own (its WORK and steps in the "
                  "row; the first N training sketches of one set drawn in one order); mean "
                  f"regression error on the first {s['test_sketches']} test (a) sketches.", "",
                  "| training sketches | steps | WORK | test error at the end | lowest along the way |",
                  "|---|---|---|---|---|"]
        lines += [f"| {r['train_sketches']} | {r.get('steps', s['steps'])} | `{r.get('work', s.get('work'))}` | "
                  f"{_pct(r['curve'][-1][1])} | {_pct(min(c[1] for c in r['curve']))} |" for r in s["runs"]]
        if len(s["runs"]) > 1:
            a, b = power_law([r["train_sketches"] for r in s["runs"]], [r["curve"][-1][1] for r in s["runs"]])
            lines += ["", f"A power law through the errors at the end: error = {a:.3g} N^-{b:.3f}; "
                      f"at that rate 1.5 % would take {(a / 0.015) ** (1 / b):.2g} training sketches "
                      "(an extrapolation, blind to any floor)."]
        lines.append("")
    return lines


READOUT_NAMES = {"coords": "x, y input channels (CoordConv)",
                 "keypoints": "64 soft-argmax keypoints beside the pooled features"}


def _md_drawings(res: dict) -> list[str]:
    lines: list[str] = []
    for name, s in res.get("drawings", {}).items():
        lines += [f"## One set of shapes drawn different ways: {name} (`drawings`)", "",
                  f"The regression trunk alone, from scratch, no dropout or augmentation, AdamW "
                  f"one-cycle {s['lr']:g}, batch 32, {s['steps']} steps, trained alike on each "
                  "dataset and tested on its own test (a) (the same shapes in each).", "",
                  "| drawings | training sketches | " + " | ".join(
                      f"test, step {c[0]}" for c in s["runs"][0]["curve"]) +
                  " | own training sketches |",
                  "|---|---|" + "---|" * (len(s["runs"][0]["curve"]) + 1)]
        for r in s["runs"]:
            plan = r.get("plan") or {}
            how = (f"{'grey' if plan.get('antialias') else 'binary'} strokes, drawn at "
                   f"{plan.get('render_size', '?')} px, stored at {plan.get('image_size', '?')} px")
            if r.get("width", 1.0) != 1.0:
                how += f"; trunk {r['width']:g}x as wide"
            if r.get("readout", "pooled") != "pooled":
                how += f"; {READOUT_NAMES[r['readout']]}"
            lines.append(f"| {how} | {r['train_sketches']} | " + " | ".join(
                _pct(c[1]) for c in r["curve"]) + f" | {_pct(r['train_error'])} |")
        lines.append("")
    return lines


def _md_regression_views(res: dict) -> list[str]:
    lines: list[str] = []
    for r, d in res.get("regression_views", {}).items():
        lines += [f"## The regression branch over turned and zoomed copies, {r} (`regression-views`)", "",
                  f"{_model_intro(d)}; the continuous outputs of each set of views averaged.", "",
                  "| views | regression error |", "|---|---|"]
        lines += [f"| {k} | {v:.2%} |" for k, v in d["errors"].items()]
        lines.append("")
    return lines


def _md_ridge(res: dict) -> list[str]:
    lines: list[str] = []
    if "ridge" in res:
        for r, d in res["ridge"].items():
            lines += [f"## Ridge regression on 32 x 32 ink, {r} (`ridge`)", "",
                      f"{d['train']} training / {d['test']} test (a) sketches.", "",
                      "| parameter | test sketches | ridge | training mean |", "|---|---|---|---|"]
            lines += [f"| {k} | {v['n']} | {_pct(v['ridge'])} | {_pct(v['mean_baseline'])} |"
                      for k, v in d["rows"].items()]
            lines.append("")
    return lines


# markdown sections of this theme, in the order they are written
SECTIONS = [_md_step_rate, _md_data_size, _md_drawings, _md_regression_views, _md_scale_known,
            _md_error_readings, _md_ridge]
