"""Learned point descriptors against hand-crafted ones and the floors (thesis 3.1.5, Figs. 3.5-3.8).

On a test view set (held-out generated shapes, each under its own random 3D rotation: the
thesis's protocol), every method describes each shape's candidates (its surface samples and
feature points), and :func:`shapefam.descriptors.evaluate.score_descriptors` scores them: CMC
(rank of the true feature point among the candidates of the other shape) and correspondence
accuracy (3D error of the nearest candidate in descriptor space, over the unposed bounding-box
diagonal), over all ordered pairs, plain and with mirror matches accepted. Floors beside them:
bounding-box-normalized nearest point (not a descriptor: it only has the accuracy curve) and
random descriptors. Times are per point, measured in the same run on this machine.

    .venv/bin/python benchmarks/descriptors.py --test W/chairs_test \
        --model registration=runs/chairs_reg/model.pt --model truth=runs/chairs_truth/model.pt

Writes benchmarks/results/descriptors_<family>.{json,md}, the CMC and accuracy curves as PNG and
a picture of the dense matches of the first learned model.
"""
from __future__ import annotations

import argparse
import json
import logging
import platform
import shlex
import sys
import time
from datetime import date
from pathlib import Path

import numpy as np

log = logging.getLogger("descriptors")
RESULTS = Path(__file__).resolve().parent / "results"


VIEW_KEYS = ("image_size", "num_directions", "k", "distances", "up")


def _learned(path, test_config):
    from shapefam.descriptors.describe import load_describer
    from shapefam.descriptors.evaluate import candidate_views

    describer = load_describer(path)
    want = {k: describer.views.get(k, "world" if k == "up" else None) for k in VIEW_KEYS}
    have = {k: v for k, v in test_config.to_dict().items() if k in VIEW_KEYS}
    if {k: list(v) if isinstance(v, tuple) else v for k, v in want.items()} != have:
        raise SystemExit(f"{path} was trained on views made with {want}; the test view set has {have}")

    def run(shape_views, posed):
        return describer.describe_views(candidate_views(shape_views))

    return describer, run


def _handcrafted(kinds):
    from shapefam.descriptors.handcrafted import handcrafted_descriptors
    from shapefam.descriptors.evaluate import candidate_points

    def run(shape_views, posed):
        return handcrafted_descriptors(posed, candidate_points(shape_views), kinds=kinds)

    return run


def _random(dim=128, seed=0):
    rng = np.random.default_rng(seed)

    def run(shape_views, posed):
        from shapefam.descriptors.evaluate import candidate_points

        return rng.standard_normal((len(candidate_points(shape_views)), dim)).astype(np.float32)

    return run


def _bbox_floor(shapes, posed, feature_symmetry):
    from shapefam.eval.baselines import bbox_nearest_predictor
    from shapefam.eval.correspondence import collection_correspondence_errors, correspondence_accuracy
    from shapefam.descriptors.evaluate import REPORT_THRESHOLDS

    diag = {p.name: s.diagonal for s, p in zip(shapes, posed)}
    res = collection_correspondence_errors(posed, bbox_nearest_predictor(), feature_symmetry=feature_symmetry,
                                           normaliser=lambda s: diag[s.name])
    out = {}
    for suffix, errs in (("", res.errors), ("_symmetric", res.symmetric_errors)):
        acc = correspondence_accuracy(errs, list(REPORT_THRESHOLDS))
        out.update({f"accuracy{suffix}@{t:g}": float(a) for t, a in zip(REPORT_THRESHOLDS, acc)})
    curve = res.accuracy(np.linspace(0, 0.25, 26), symmetric=True)
    return out, curve


def _ceiling(shapes, feature_symmetry):
    """Accuracy of the sample nearest the truth: no descriptor over these candidates does better.
    Computed from the ground truth, as a reference line only."""
    from scipy.spatial import cKDTree

    from shapefam.descriptors.evaluate import REPORT_THRESHOLDS
    from shapefam.eval.correspondence import correspondence_accuracy

    errs = []
    for a, sa in enumerate(shapes):
        for b, sb in enumerate(shapes):
            j = np.flatnonzero(sa.feature_valid & sb.feature_valid) if a != b else []
            if len(j):
                errs.append(cKDTree(sb.points).query(sb.feature_points[j])[0] / sb.diagonal)
    acc = correspondence_accuracy(np.concatenate(errs), list(REPORT_THRESHOLDS))
    return {f"accuracy@{t:g}": float(x) for t, x in zip(REPORT_THRESHOLDS, acc)}


def _table(rows: dict, keys: list[str]) -> list[str]:
    lines = ["| method | " + " | ".join(keys) + " | ms / point |", "|---" * (len(keys) + 2) + "|"]
    for name, r in rows.items():
        cells = [f"{100 * r[k]:.1f}%" if k in r else "-" for k in keys]
        ms = f"{r['ms_per_point']:.2f}" if r.get("ms_per_point") is not None else "-"
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {ms} |")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--test", required=True, help="test view set (shapefam descriptors views)")
    ap.add_argument("--model", action="append", default=[], metavar="NAME=PATH",
                    help="a learned descriptor network to score (repeatable)")
    ap.add_argument("--handcrafted", nargs="*", default=["spin", "pca", "sdf"],
                    help="hand-crafted kinds to score alone and together (none: skip)")
    ap.add_argument("--max-shapes", type=int, help="score only the first N test shapes")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--name", help="results name (default descriptors_<family>)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")

    import torch

    from shapefam.datasets.families import FAMILIES, make_shape
    from shapefam.descriptors.evaluate import REPORT_RANKS, REPORT_THRESHOLDS, score_descriptors, summary
    from shapefam.descriptors.views import load_view_set
    from shapefam.eval.plots import plot_cmc, plot_correspondence_accuracy

    torch.set_num_threads(args.threads)
    config, shapes = load_view_set(args.test)
    if args.max_shapes:
        shapes = shapes[:args.max_shapes]
    family = config.family
    symmetry = FAMILIES[family].feature_symmetry
    posed = [make_shape(family, s.seed, rotate=config.rotate, name=s.name) for s in shapes]
    n_cand = sum(len(s.points) + int(s.feature_valid.sum()) for s in shapes)

    methods = {}
    learned = []
    for spec in args.model:
        name, _, path = spec.partition("=")
        if not path:
            raise SystemExit(f"--model wants NAME=PATH, got {spec!r}")
        describer, run = _learned(path, config)
        methods[f"learned: {name}"] = run
        learned.append((name, describer))
    kinds = [k for k in args.handcrafted if k != "none"]
    if kinds:
        for k in kinds:
            methods[f"hand-crafted: {k}"] = _handcrafted((k,))
        if len(kinds) > 1:
            methods["hand-crafted: " + " + ".join(kinds)] = _handcrafted(tuple(kinds))
    methods["random descriptors (floor)"] = _random()

    rows, cmc_curves, acc_curves = {}, {}, {}
    for name, run in methods.items():
        t0 = time.perf_counter()
        descs = [run(s, p) for s, p in zip(shapes, posed)]
        dt = time.perf_counter() - t0
        scores = score_descriptors(shapes, descs, feature_symmetry=symmetry)
        row = summary(scores)
        # the biased protocol beside it: the exact feature points among the candidates
        with_features = summary(score_descriptors(shapes, descs, candidates="samples+features"))
        row["cmc@1 with feature points"] = with_features["cmc@1"]
        row["ms_per_point"] = 1000 * dt / n_cand
        row["dim"] = int(descs[0].shape[1])
        rows[name] = row
        cmc_curves[name] = scores["cmc_symmetric"]
        acc_curves[name] = scores["accuracy_symmetric"]
        log.info("%s: cmc@1 %.3f cmc@10 %.3f acc@0.1 %.3f (symmetric %.3f / %.3f), %.2f ms/point", name,
                 row["cmc@1"], row["cmc@10"], row["accuracy@0.1"], row["cmc_symmetric@1"],
                 row["accuracy_symmetric@0.1"], row["ms_per_point"])
    floor, floor_curve = _bbox_floor(shapes, posed, symmetry)
    rows["bbox-normalized nearest point (floor)"] = dict(floor, ms_per_point=None)
    rows["ceiling: the sample nearest the truth (from the ground truth)"] = dict(_ceiling(shapes, symmetry),
                                                                                 ms_per_point=None)
    acc_curves["bbox-normalized nearest point (floor)"] = floor_curve

    # what a new mesh costs with a learned model: render the views, then the network
    timing = {}
    for name, describer in learned:
        mesh = posed[0].mesh
        pts = np.asarray(posed[0].mesh.triangles_center[:128])
        t0 = time.perf_counter()
        views = describer.render(mesh, pts, np.arange(128))
        t1 = time.perf_counter()
        describer.describe_views(views)
        t2 = time.perf_counter()
        timing[name] = {"render_ms_per_point": 1000 * (t1 - t0) / 128, "network_ms_per_point": 1000 * (t2 - t1) / 128}

    stem = args.name or f"descriptors_{family}"
    RESULTS.mkdir(exist_ok=True)
    plot_cmc(cmc_curves, RESULTS / f"{stem}_cmc.png",
             title=f"CMC, {family}, {len(shapes)} rotated shapes, mirror matches accepted")
    plot_correspondence_accuracy(acc_curves, RESULTS / f"{stem}_accuracy.png", thresholds=np.linspace(0, 0.25, 26),
                                 title=f"Accuracy, {family}, {len(shapes)} rotated shapes, mirror matches accepted")
    if learned:
        from shapefam.descriptors.plots import correspondence_png
        from shapefam.eval.correspondence import nearest_in_descriptor_space

        name, describer = learned[0]
        a, b = shapes[0], shapes[1]
        da, db = describer.describe_views(a.views), describer.describe_views(b.views)
        # drawn unposed, so the colour field reads as parts of an upright shape
        ua, ub = make_shape(family, a.seed, name=a.name), make_shape(family, b.seed, name=b.name)
        from shapefam.geometry.sampling import points_at

        correspondence_png(ua, points_at(ua.mesh, a.faces, a.bary), ub, points_at(ub.mesh, b.faces, b.bary),
                           nearest_in_descriptor_space(db, da), RESULTS / f"{stem}_match.png",
                           title=f"learned ({name}): each point of the right shape takes the colour of its "
                                 "nearest point in descriptor space")

    result = {"family": family, "test": str(args.test), "shapes": len(shapes), "candidates": n_cand,
              "views": config.to_dict(), "methods": rows, "learned_timing": timing,
              "machine": f"{platform.machine()}, {args.threads} threads", "date": str(date.today()),
              "command": shlex.join(["python", "benchmarks/descriptors.py"] + (argv if argv is not None else sys.argv[1:]))}
    (RESULTS / f"{stem}.json").write_text(json.dumps(result, indent=2, default=float))
    keys = ([f"cmc@{r}" for r in REPORT_RANKS[:3]] + [f"accuracy@{t:g}" for t in REPORT_THRESHOLDS[:2]]
            + ["cmc@1 with feature points"])
    skeys = [f"cmc_symmetric@{r}" for r in REPORT_RANKS[:3]] + [f"accuracy_symmetric@{t:g}" for t in REPORT_THRESHOLDS[:2]]
    md = [f"# Point descriptors on `{family}` (thesis 3.1.5)", "",
          f"Generated by `{result['command']}` on {result['machine']} ({result['date']}). "
          f"{len(shapes)} held-out shapes, each under its own random rotation ({config.rotate}); "
          f"queries at each shape's feature points, {config.points} surface samples per shape as "
          "candidates; all ordered pairs. CMC@k: share of feature points whose true match ranks in the top k of "
          "the other shape's candidates by descriptor distance; accuracy@t: share whose nearest "
          "candidate lies within t of the truth (over the unposed bounding-box diagonal). Candidates: "
          "the other shape's surface samples (a hit: the sample nearest the truth or one within 2 % "
          "of the diagonal of it); the last column puts the exact feature points among the "
          "candidates instead (docs/descriptors.md says why that protocol misleads).", "",
          "## Plain (mirror matches are errors)", ""] + _table(rows, keys) + [
          "", "## Symmetric (mirror matches accepted)", ""] + _table(rows, skeys)
    if timing:
        md += ["", "A new mesh with a learned model, per point: " + "; ".join(
            f"{n}: rendering the 9 views {t['render_ms_per_point']:.1f} ms + network {t['network_ms_per_point']:.1f} ms"
            for n, t in timing.items()) + " (thesis: 0.57 s per point on a GPU, Table 3.2)."]
    md += ["", f"Curves: `{stem}_cmc.png`, `{stem}_accuracy.png`; matches: `{stem}_match.png`.", ""]
    (RESULTS / f"{stem}.md").write_text("\n".join(md))
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
