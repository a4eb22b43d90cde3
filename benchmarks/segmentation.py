"""Mesh labelling with point descriptors: JointBoost + graph cuts (thesis 3.1.6, Table 3.3).

Held-out generated shapes of one family (seeds ``--first`` on, each under its own random 3D
rotation, 256 surface samples each: the thesis's setting) are split in two halves by seed: a
JointBoost classifier learns the samples' part labels from their descriptors on the first
half, and labels the faces of the second half's meshes (per-point probabilities carried to the
faces, then graph cuts). Every descriptor is scored the same way; the labelling accuracy is
the share of the surface area whose face label is right (thesis Table 3.3 reports the share of
faces; both are printed).

    .venv/bin/python benchmarks/segmentation.py --family chairs          # ~10 min on two cores

Writes benchmarks/results/segmentation_<family>.{json,md,png}. The views are rendered once into
out/bench_cache/ (resumable).
"""
from __future__ import annotations

import argparse
import copy
import json
import logging
import platform
import shlex
import sys
import time
from dataclasses import replace
from datetime import date
from pathlib import Path

import numpy as np
from heldout_views import held_out_views

log = logging.getLogger("segmentation")
ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"


# the table's names for the segmenter's descriptor kinds
METHODS = {"learned": "learned", "hand-crafted (spin + PCA + SDF)": "hand-crafted", "learned + hand-crafted": "both"}


def _descriptors(method, shapes, posed, describer):
    from shapefam.descriptors.segment import point_descriptors

    return [point_descriptors(METHODS[method], p, s.points, describer=describer, views=s.views)
            for s, p in zip(shapes, posed)]


def _pictures(family, shapes, predictions, path, count=5):
    from shapefam.datasets.families import make_shape
    from shapefam.descriptors.plots import labelled_shapes_png

    unposed = [make_shape(family, s.seed, name=s.name) for s in shapes[:count]]  # same faces, drawn upright
    columns = {"truth": [replace(u, feature_points=None) for u in unposed]}
    for name, labels in predictions.items():
        columns[name] = [replace(u, labels=np.asarray(lab), feature_points=None) for u, lab in zip(unposed, labels)]
    labelled_shapes_png(columns, path, title=f"{family}: face labels of held-out shapes (JointBoost + graph cuts)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--family", default="chairs")
    ap.add_argument("--first", type=int, default=3000, help="first seed (the shipped networks trained on 0-59)")
    ap.add_argument("--shapes", type=int, default=40, help="shapes in all; the first half trains")
    ap.add_argument("--model", help="descriptor network (default: the one shipped for the family)")
    ap.add_argument("--rounds", type=int, default=300)
    ap.add_argument("--smoothness", type=float, nargs="+", default=[1.0, 2.0, 4.0, 8.0, 16.0],
                    help="graph-cut smoothness values to score (the picture uses the default)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--name", help="results name (default segmentation_<family>)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")

    import torch

    from shapefam.descriptors.describe import load_describer
    from shapefam.descriptors.segment import DescriptorSegmenter, SegmenterConfig
    from shapefam.eval.labeling import labeling_accuracy

    torch.set_num_threads(args.threads)
    describer = load_describer(args.model or args.family)
    t0 = time.perf_counter()
    config, shapes, posed = held_out_views(describer, args.family, args.first, args.shapes)
    seeds = [s.seed for s in shapes]
    log.info("views of %d shapes ready (%.0f s)", len(shapes), time.perf_counter() - t0)
    half = len(shapes) // 2
    names = posed[0].label_names

    methods = list(METHODS)
    rows, pictures = {}, {}
    for method in methods:
        t0 = time.perf_counter()
        descs = _descriptors(method, shapes, posed, describer)
        t_desc = (time.perf_counter() - t0) / sum(len(s.points) for s in shapes)
        t0 = time.perf_counter()
        seg = DescriptorSegmenter(SegmenterConfig(rounds=args.rounds), names).fit(
            descs[:half], [s.labels for s in shapes[:half]])
        t_fit = time.perf_counter() - t0
        row = {"dim": int(descs[0].shape[1]), "ms_per_point": 1000 * t_desc, "fit_s": t_fit}
        point_acc, area, faces = [], {}, {}
        t_cut = 0.0
        for s, p, d in zip(shapes[half:], posed[half:], descs[half:]):
            prob = seg.point_probabilities(d)
            point_acc.append(float(np.mean(np.argmax(prob, 1) == s.labels)))
            w = np.asarray(p.mesh.area_faces)
            for sm in [0.0] + list(args.smoothness):
                t1 = time.perf_counter()
                pred = _with_smoothness(seg, sm).segment(p.mesh, s.points, d)
                if sm:
                    t_cut += time.perf_counter() - t1
                area.setdefault(sm, []).append(labeling_accuracy(pred, p.labels, w))
                faces.setdefault(sm, []).append(labeling_accuracy(pred, p.labels))
                if sm == SegmenterConfig().smoothness:
                    pictures.setdefault(method, []).append(pred)
        row["point_accuracy"] = float(np.mean(point_acc))
        row["area_accuracy"] = {f"{k:g}": float(np.mean(a)) for k, a in area.items()}
        row["face_accuracy"] = {f"{k:g}": float(np.mean(a)) for k, a in faces.items()}
        row["segment_ms_per_mesh"] = 1000 * t_cut / (len(shapes) - half) / len(args.smoothness)
        rows[method] = row
        log.info("%s: points %.3f, faces by area: argmax %.3f, graph cuts %s (fit %.1f s)", method,
                 row["point_accuracy"], row["area_accuracy"]["0"],
                 {k: round(a, 3) for k, a in row["area_accuracy"].items() if k != "0"}, t_fit)

    stem = args.name or f"segmentation_{args.family}"
    RESULTS.mkdir(exist_ok=True)
    _pictures(args.family, shapes[half:], {m: pictures[m] for m in methods}, RESULTS / f"{stem}.png")
    result = {"family": args.family, "seeds": [seeds[0], seeds[-1]], "train_shapes": half,
              "test_shapes": len(shapes) - half, "points_per_shape": config.points, "rounds": args.rounds,
              "model": str(args.model or f"shipped {args.family}"), "methods": rows,
              "machine": f"{platform.machine()}, {args.threads} threads", "date": str(date.today()),
              "command": shlex.join(["python", "benchmarks/segmentation.py"] + (argv if argv is not None else sys.argv[1:]))}
    (RESULTS / f"{stem}.json").write_text(json.dumps(result, indent=2))
    sms = [f"{k:g}" for k in args.smoothness]
    md = [f"# Mesh labelling from point descriptors, `{args.family}` (thesis 3.1.6, Table 3.3)", "",
          f"Generated by `{result['command']}` on {result['machine']} ({result['date']}). Seeds "
          f"{seeds[0]}-{seeds[-1]}, each under its own random rotation, {config.points} surface samples "
          f"each; JointBoost ({args.rounds} rounds) trained on the first {half} shapes, scored on the other "
          f"{len(shapes) - half}. Points: share of the test samples labelled right by the classifier alone. "
          "Faces: share of the test meshes' surface area labelled right (in brackets: share of faces), by "
          "each face's most probable label (argmax) and after graph cuts at each smoothness.", "",
          "| descriptor | dim | points | faces, argmax | " + " | ".join(f"graph cuts {k}" for k in sms) + " |",
          "|---" * (4 + len(sms)) + "|"]
    for m, r in rows.items():
        cells = [f"{100 * r['area_accuracy'][k]:.1f} % ({100 * r['face_accuracy'][k]:.1f})" for k in ["0"] + sms]
        md.append(f"| {m} | {r['dim']} | {100 * r['point_accuracy']:.1f} % | " + " | ".join(cells) + " |")
    md += ["", "Time: " + "; ".join(
        f"{m}: describing {r['ms_per_point']:.2f} ms a point, JointBoost fit {r['fit_s']:.0f} s, "
        f"labelling a mesh {r['segment_ms_per_mesh']:.0f} ms" for m, r in rows.items()) + ".",
           "", f"Picture: `{stem}.png` (truth, then each descriptor at the default smoothness, "
           f"{SegmenterConfig().smoothness:g}).", ""]
    (RESULTS / f"{stem}.md").write_text("\n".join(md))
    print("\n".join(md))
    return 0


def _with_smoothness(seg, smoothness):
    """The trained segmenter with another graph-cut smoothness (the classifier is shared)."""
    other = copy.copy(seg)
    other.config = replace(seg.config, smoothness=smoothness)
    return other


if __name__ == "__main__":
    sys.exit(main())
