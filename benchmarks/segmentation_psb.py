"""Real meshes: the Princeton Segmentation Benchmark labelled by segmenters learned on generated shapes.

A segmenter (benchmarks/segmentation.py's recipe: JointBoost on 256 point descriptors, graph
cuts) learns the part labels of 40 generated shapes of a family (seeds 3000-3039, under random
rotations) and labels the PSB meshes of the matching category (real meshes made by other
people, in their own poses and tessellations; nothing of the PSB is used to train). The PSB's
human segments are per mesh, not shared labels, so the labelling is scored as a segmentation:
each connected piece of one label is a segment (a chair's four legs: four segments, as people
cut them), against every human segmentation of the mesh, with the benchmark's scores (Chen et
al. 2009; lower is better). Beside it, on the same meshes: the floors of benchmarks/floors.py
and the benchmark's human reference, each person's segmentation scored against the others'.

    .venv/bin/python benchmarks/segmentation_psb.py --family airplanes       # ~5 min on two cores

Writes benchmarks/results/segmentation_psb_<family>.{json,md,png}.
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
from heldout_views import held_out_views

log = logging.getLogger("segmentation_psb")
ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
CATEGORY = {"airplanes": "Airplane", "chairs": "Chair"}
SCORES = ("cut_discrepancy", "hamming", "rand_index", "gce", "lce")
HEAD = ("CD", "HD", "1-RI", "GCE", "LCE")


# the table's names for the segmenter's descriptor kinds
KINDS = {"learned": "learned", "hand-crafted": "hand-crafted", "learned + hand-crafted": "both"}


def _picture(rows, path):
    """rows: (name, mesh, {column: segment ids}); segments coloured by id, largest first."""
    from shapefam.descriptors.plots import labelled_shapes_png
    from shapefam.shape import Shape

    def shape(name, mesh, seg):
        # ids renumbered by area, largest first, so the same colours go to the big pieces
        area = np.bincount(seg, weights=np.asarray(mesh.area_faces))
        rank = np.empty(len(area), np.int64)
        rank[np.argsort(-area)] = np.arange(len(area))
        return Shape(mesh=mesh, labels=rank[seg], name=name)

    columns = {}
    for name, mesh, segs in rows:
        for column, seg in segs.items():
            columns.setdefault(column, []).append(shape(name, mesh, seg))
    labelled_shapes_png(columns, path, title="PSB meshes segmented by segmenters learned on generated shapes "
                                             "(connected pieces of one label)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--family", default="airplanes", choices=sorted(CATEGORY))
    ap.add_argument("--data", help="data folder (default: SHAPEFAM_DATA or ../shared/data)")
    ap.add_argument("--meshes", type=int, help="first N meshes of the category (default: all 20)")
    ap.add_argument("--points", type=int, default=256)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--save", help="also write the learned-descriptor segmenter here (the shipped one is made so)")
    ap.add_argument("--name")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")

    import torch

    from shapefam.datasets import psb
    from shapefam.descriptors.describe import load_describer
    from shapefam.descriptors.segment import DescriptorSegmenter, label_components, point_descriptors
    from shapefam.eval.segmentation import (SegmentationScorer, aggregate_psb_scores, every_face_segmentation,
                                            single_segment)
    from shapefam.geometry.sampling import points_at, sample_faces
    from shapefam.shape import Shape

    torch.set_num_threads(args.threads)
    describer = load_describer(args.family)
    _, train, posed = held_out_views(describer, args.family, 3000, 40)  # benchmarks/segmentation.py's shapes
    kinds = tuple(KINDS)
    segmenters = {}
    for kind in kinds:
        descs = [point_descriptors(KINDS[kind], p, s.points, describer=describer, views=s.views)
                 for s, p in zip(train, posed)]
        segmenters[kind] = DescriptorSegmenter(label_names=posed[0].label_names,
                                               descriptor=f"{KINDS[kind]}:{args.family}").fit(
            descs, [s.labels for s in train])
    log.info("segmenters trained on %d generated %s", len(train), args.family)
    if args.save:
        Path(args.save).parent.mkdir(parents=True, exist_ok=True)
        segmenters["learned"].save(args.save)

    ds = psb(args.data, cache_size=2)
    category = CATEGORY[args.family]
    ids = ds.categories[category][:args.meshes] if args.meshes else ds.categories[category]
    methods = [f"{k}: labels as segments" for k in kinds] + [f"{k}: connected pieces" for k in kinds] + [
        "every face its own segment (floor)", "one segment for the whole mesh (floor)",
        "another person (each human against the others)"]
    rows = {m: [] for m in methods}
    picture, t_label = [], 0.0
    for mesh_id in ids:
        mesh = ds.mesh(mesh_id)
        humans = ds.segmentations(mesh_id)
        shape = Shape(mesh=mesh, name=f"psb {mesh_id}")
        faces, bary = sample_faces(mesh, args.points, np.random.default_rng(int(mesh_id)))
        points = points_at(mesh, faces, bary)
        scorer = SegmentationScorer(np.asarray(mesh.vertices), np.asarray(mesh.faces))
        segs = {"a person's segments": humans[0]}
        for kind in kinds:
            t0 = time.perf_counter()
            labels = segmenters[kind].segment(mesh, points, point_descriptors(KINDS[kind], shape, points, faces,
                                                                              describer=describer))
            pieces = label_components(mesh, labels)
            t_label += time.perf_counter() - t0
            rows[f"{kind}: labels as segments"].append((category, scorer.scores(labels, humans)))
            rows[f"{kind}: connected pieces"].append((category, scorer.scores(pieces, humans)))
            segs[kind] = pieces
        if len(picture) < 5:
            picture.append((shape.name, mesh, segs))
        rows[methods[-3]].append((category, scorer.scores(every_face_segmentation(len(mesh.faces)), humans)))
        rows[methods[-2]].append((category, scorer.scores(single_segment(len(mesh.faces)), humans)))
        if len(humans) > 1:  # the benchmark's human reference: how much people disagree
            each = [scorer.scores(h, humans[:i] + humans[i + 1:]) for i, h in enumerate(humans)]
            rows[methods[-1]].append((category, {k: float(np.mean([e[k] for e in each])) for k in each[0]}))
        log.info("psb %s: %d faces, %d people; %d pieces (%s)", mesh_id, len(mesh.faces), len(humans),
                 len(np.unique(pieces)), kinds[-1])

    agg = {m: aggregate_psb_scores(r)[category] for m, r in rows.items()}
    stem = args.name or f"segmentation_psb_{args.family}"
    RESULTS.mkdir(exist_ok=True)
    _picture(picture, RESULTS / f"{stem}.png")
    ms = 1000 * t_label / len(ids) / len(kinds)
    result = {"family": args.family, "category": category, "meshes": len(ids), "train_shapes": len(train),
              "points": args.points, "scores": agg, "label_ms_per_mesh": ms,
              "machine": f"{platform.machine()}, {args.threads} threads", "date": str(date.today()),
              "command": shlex.join(["python", "benchmarks/segmentation_psb.py"]
                                    + (argv if argv is not None else sys.argv[1:]))}
    (RESULTS / f"{stem}.json").write_text(json.dumps(result, indent=2, default=float))
    md = [f"# PSB `{category}` labelled by a segmenter learned on generated {args.family}", "",
          f"Generated by `{result['command']}` on {result['machine']} ({result['date']}). Trained on "
          f"{len(train)} generated {args.family} (seeds 3000-3039, random rotations, 256 samples each; "
          f"nothing of the PSB), applied to the {len(ids)} PSB {category} meshes ({args.points} samples "
          "each). Scores of Chen et al. 2009 against every human segmentation of a mesh, averaged over the "
          "people, then over the meshes; area-weighted; lower is better. 'labels as segments': each part "
          "label one segment; 'connected pieces': each connected piece of one label its own segment.", "",
          "| method | " + " | ".join(HEAD) + " |", "|---" * (len(HEAD) + 1) + "|"]
    for m, s in agg.items():
        md.append(f"| {m} | " + " | ".join("n/a" if not np.isfinite(s[c]) else f"{s[c]:.3f}" for c in SCORES) + " |")
    md += ["", f"Labelling a PSB mesh (describing 256 samples, JointBoost, graph cuts): {ms / 1000:.1f} s on "
           "average over the three descriptors.", "", f"Picture: `{stem}.png`.", ""]
    (RESULTS / f"{stem}.md").write_text("\n".join(md))
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
