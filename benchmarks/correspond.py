"""The CRF deformation model (thesis 3.2) on generated families: point correspondences and labelling.

For each family, ``make_collection(family, N, seed)`` is sampled (P area-uniform points per shape)
and every method below predicts (a) where each feature point of shape A lies on shape B, for all
ordered pairs (BHCP protocol: error / B's bounding-box diagonal), and (b) a part label per face
of every shape that is not an exemplar (area-weighted labelling accuracy, thesis Table 3.4).
Only the exemplars' labels are given to the CRF methods.

* CRF, automatic groups: ``CollectionModel`` with its defaults (affinity propagation groups,
  one exemplar per group, high-level templates across groups).
* CRF, automatic groups, exemplars with the most parts: the thesis's modified affinity
  propagation, each group's exemplar a member with the most parts. The thesis counts parts
  under an automatic co-segmentation; here the counts come from the true labels (the number of
  labels on each shape, nothing else of them), so this row is told a little more than the first.
* CRF, one group: every shape in one group, one exemplar.
* CRF, automatic groups, learned descriptors: as the first, with the shipped descriptor network
  of the family (chairs, airplanes) in phi_3 and phi_5, its term scaled by ``DESCRIPTOR_WEIGHT``.
* CRF, fine-class groups: the generator's fine classes as the groups (a reference: it is told
  the structure the clustering has to find).
* ablations (``--ablations``): automatic groups without the deformation smoothness factor,
  without the segmentation factors (thesis Fig. 3.19c).
* affine init: the initialisation alone: labels from the group exemplar's nearest sample after
  the affine alignment; correspondences by pairwise affine ICP of A onto B and B's nearest sample.
* bbox nearest: bounding-box normalisation and B's nearest surface point (no method).
* registration, all labels: the part-based registration of 3.1.4, which needs *both* shapes'
  true part labels; a reference that the CRF methods are not given.

Writes benchmarks/results/correspond.json and correspond.md (``--name`` changes the file name).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/correspond.py                       # 4 families x 12 shapes
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/correspond.py --families chairs --ablations --skip-descriptors \
        --skip-registration --name correspond_ablations
"""
from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from shapefam.correspond import meanfield as mf
from shapefam.correspond.align import affine_icp, apply_affine
from shapefam.correspond.collection import CollectionModel
from shapefam.correspond.model import DeformationConfig
from shapefam.correspond.samples import sample_shape
from shapefam.correspond.transfer import collection_predictor, face_labels, graphcut_face_labels
from shapefam.eval.baselines import bbox_nearest_predictor
from shapefam.eval.correspondence import collection_correspondence_errors
from shapefam.eval.labeling import shape_labeling_accuracy

log = logging.getLogger("correspond")
RESULTS = Path(__file__).resolve().parent / "results"
FAMILIES = ("chairs", "airplanes", "tables", "lamps")
DESCRIPTOR_WEIGHT = 0.1   # the phi_3 scaling for the learned-descriptor runs (meanfield.Factors)


def correspondence_summary(errors: np.ndarray) -> dict:
    return {"mean": float(errors.mean()), "at_0.05": float((errors <= 0.05).mean()),
            "at_0.1": float((errors <= 0.1).mean()), "num_errors": int(errors.size)}


def crf_method(coll, samples, config, groups, part_counts=None):
    t0 = time.perf_counter()
    model = CollectionModel(config, groups=groups, part_counts=part_counts).fit(samples, coll.label_names)
    fit_s = time.perf_counter() - t0
    ex = set(model.clustering_.exemplars.tolist())
    labels = {i: face_labels(s.mesh, samples[i].points, model.point_labels(i), num_labels=len(coll.label_names))
              for i, s in enumerate(coll) if i not in ex}
    nearest = {i: face_labels(s.mesh, samples[i].points, model.point_labels(i, "nearest"),
                              num_labels=len(coll.label_names))
               for i, s in enumerate(coll) if i not in ex}
    cut = {i: graphcut_face_labels(s.mesh, samples[i].points, model.point_label_probabilities(i))
           for i, s in enumerate(coll) if i not in ex}
    errs = collection_correspondence_errors(coll, collection_predictor(model, list(coll)))
    groups = model.clustering_.labels.tolist()
    return {"groups": groups, "exemplars": sorted(ex), "fit_seconds": fit_s,
            "labels": labels, "nearest_labels": nearest, "graphcut_labels": cut, "errors": errs.errors,
            "init_labels": affine_init_labels(coll, samples, groups, dict(enumerate(model.clustering_.exemplars))),
            "init_graphcut_labels": affine_init_labels(coll, samples, groups,
                                                       dict(enumerate(model.clustering_.exemplars)), graph_cuts=True)}


def affine_init_labels(coll, samples, groups, exemplars, *, graph_cuts: bool = False) -> dict:
    """Face labels of every non-exemplar from its group exemplar's nearest sample after the affine
    alignment (the CRF's start); ``exemplars`` maps group -> exemplar. ``graph_cuts``: the
    samples' labels (as certain probabilities) go through the same graph cuts as the CRF's Q(S)."""
    labels = {}
    for i, s in enumerate(coll):
        if i in set(int(e) for e in exemplars.values()):
            continue
        e = int(exemplars[groups[i]])
        a, b = affine_icp(samples[e].points, samples[i].points)
        _, nk = cKDTree(apply_affine(samples[e].points, a, b)).query(samples[i].points)
        if graph_cuts:
            onehot = np.eye(len(coll.label_names))[samples[e].labels[nk]]
            labels[i] = graphcut_face_labels(s.mesh, samples[i].points, onehot)
        else:
            labels[i] = face_labels(s.mesh, samples[i].points, samples[e].labels[nk],
                                    num_labels=len(coll.label_names))
    return labels


def affine_init_correspondence(coll, samples):
    """Pairwise affine ICP of A onto B and B's nearest sample (see module docstring)."""
    index = {id(s): i for i, s in enumerate(coll)}
    trees = [cKDTree(s.points) for s in samples]
    cache = {}

    def predict(sa, sb, q):
        i, j = index[id(sa)], index[id(sb)]
        if (i, j) not in cache:
            cache[(i, j)] = affine_icp(samples[i].points, samples[j].points)
        a, b = cache[(i, j)]
        _, nb = trees[j].query(apply_affine(q, a, b))
        return samples[j].points[nb]

    return collection_correspondence_errors(coll, predict).errors


def labelling_summary(coll, labels: dict) -> dict:
    acc = [shape_labeling_accuracy(coll[i], lab) for i, lab in labels.items()]
    return {"mean": float(np.mean(acc)) if acc else float("nan"), "shapes": len(acc)}


def run_family(fam, n, seed, points, ablations, with_registration, descriptors):
    from shapefam.datasets.families import make_collection

    coll = make_collection(fam, n, seed)
    samples = [sample_shape(s, points=points, seed=seed * 1000 + i) for i, s in enumerate(coll)]
    cfg = DeformationConfig()
    fine = sorted({s.metadata["fine_class"] for s in coll})
    fine_groups = [fine.index(s.metadata["fine_class"]) for s in coll]
    methods = {"CRF, automatic groups": (cfg, None),
               "CRF, automatic groups, exemplars with the most parts": (cfg, None),
               "CRF, one group": (cfg, [0] * n),
               "CRF, fine-class groups": (cfg, fine_groups)}
    counts = [len(np.unique(s.labels)) for s in coll]
    learned = None
    if descriptors:
        from shapefam.correspond.samples import learned_features
        from shapefam.descriptors.describe import load_describer, shipped_describers

        if fam in shipped_describers():
            describe = learned_features(load_describer(fam))
            learned = [replace(s, features=describe(shape, s.points, s.faces)) for s, shape in zip(samples, coll)]
            methods[f"CRF, automatic groups, learned descriptors (weight {DESCRIPTOR_WEIGHT:g})"] = (
                replace(cfg, factors=replace(cfg.factors, descriptor_weight=DESCRIPTOR_WEIGHT)), None)
    if ablations:
        methods["CRF, no deformation smoothness"] = (replace(cfg, factors=replace(cfg.factors, smoothness=False)), None)
        methods["CRF, no segmentation factors"] = (replace(cfg, factors=replace(cfg.factors, segmentation=False)), None)
    out = {}
    auto = None
    for name, (c, groups) in methods.items():
        t0 = time.perf_counter()
        r = crf_method(coll, learned if "learned" in name else samples, c, groups,
                       counts if "most parts" in name else None)
        if auto is None:
            auto = r
        out[name] = {"correspondence": correspondence_summary(r["errors"]),
                     "labelling": labelling_summary(coll, r["labels"]),
                     "labelling_nearest": labelling_summary(coll, r["nearest_labels"]),
                     "labelling_graphcut": labelling_summary(coll, r["graphcut_labels"]),
                     "labelling_init": labelling_summary(coll, r["init_labels"]),
                     "labelling_init_graphcut": labelling_summary(coll, r["init_graphcut_labels"]),
                     "groups": r["groups"], "exemplars": r["exemplars"],
                     "seconds": time.perf_counter() - t0}
        log.info("%s / %s: @0.05 %.3f, labels %.3f, groups %s, %.0f s", fam, name,
                 out[name]["correspondence"]["at_0.05"], out[name]["labelling"]["mean"], r["groups"],
                 out[name]["seconds"])
    t0 = time.perf_counter()
    # labels: the automatic groups' start, already computed beside that row
    out["affine init"] = {"correspondence": correspondence_summary(affine_init_correspondence(coll, samples)),
                          "labelling": labelling_summary(coll, auto["init_labels"]),
                          "seconds": time.perf_counter() - t0}
    t0 = time.perf_counter()
    out["bbox nearest"] = {"correspondence": correspondence_summary(
        collection_correspondence_errors(coll, bbox_nearest_predictor()).errors), "seconds": time.perf_counter() - t0}
    if with_registration:
        from shapefam.descriptors.registration import registration_predictor

        t0 = time.perf_counter()
        out["registration, all labels"] = {"correspondence": correspondence_summary(
            collection_correspondence_errors(coll, registration_predictor()).errors),
            "seconds": time.perf_counter() - t0}
    for name in ("affine init", "bbox nearest", "registration, all labels"):
        if name in out:
            log.info("%s / %s: @0.05 %.3f", fam, name, out[name]["correspondence"]["at_0.05"])
    out["_fine_classes"] = [s.metadata["fine_class"] for s in coll]
    return out


def markdown(result: dict) -> str:
    s = result["settings"]
    lines = ["# CRF deformation model (thesis 3.2) on generated families", "",
             f"Generated by `benchmarks/correspond.py` on {result['machine']} ({result['date']}); rerun to refresh.", "",
             f"{s['shapes']} shapes per family (`make_collection(family, {s['shapes']}, {s['seed']})`), "
             f"{s['points']} samples per shape, no descriptors (phi_3 off, phi_5 uniform) except where a row says so. "
             "Correspondence: all ordered pairs, feature-point error / target bounding-box diagonal. "
             "Labelling: area-weighted fraction of faces of the non-exemplar shapes with the true label "
             "(faces vote among their 5 nearest samples), samples labelled by the most probable Q(S) or by "
             "the nearest deformed template point ('affine init': nearest exemplar sample after the affine); "
             "'Q(S), graph cuts': Q(S) carried to the faces and smoothed by graph cuts (as the thesis, "
             "shapefam.correspond.transfer.graphcut_face_labels; 'its start, graph cuts': the start's sample labels "
             "through the same graph cuts); "
             "'its start' labels the same shapes from the same exemplars by the affine start alone. Only the exemplars' labels are given to the CRF "
             "methods and to 'affine init'; 'registration, all labels' is given every shape's labels. "
             f"Seconds: the whole method on one family (OMP_NUM_THREADS={s['omp_threads']}).", "",
             "| family | method | corr. mean | @0.05 | @0.1 | labelling Q(S) | labelling nearest | Q(S), graph cuts | its start | its start, graph cuts | groups | s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for fam, rows in result["families"].items():
        for name, r in rows.items():
            if name.startswith("_"):
                continue
            c = r["correspondence"]
            lab = r.get("labelling")
            lab_s = f"{100 * lab['mean']:.1f} %" if lab else ""
            for key in ("labelling_nearest", "labelling_graphcut", "labelling_init", "labelling_init_graphcut"):
                extra = r.get(key)
                lab_s += f" | {100 * extra['mean']:.1f} %" if extra else " | "
            grp = f"{len(set(r['groups']))}" if "groups" in r else ""
            lines.append(f"| {fam} | {name} | {c['mean']:.4f} | {100 * c['at_0.05']:.1f} % | {100 * c['at_0.1']:.1f} % "
                         f"| {lab_s} | {grp} | {r['seconds']:.0f} |")
    lines += ["", "Groups found by affinity propagation, against the generator's fine classes:", ""]
    for fam, rows in result["families"].items():
        auto = rows["CRF, automatic groups"]
        lines.append(f"- {fam}: groups {auto['groups']}, exemplars {auto['exemplars']}; fine classes "
                     f"{rows['_fine_classes']}")
    lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--families", default=",".join(FAMILIES), help="comma-separated")
    ap.add_argument("--shapes", type=int, default=12)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--points", type=int, default=2000, help="surface samples per shape")
    ap.add_argument("--ablations", action="store_true", help="also run the factor ablations")
    ap.add_argument("--skip-registration", action="store_true", help="leave out the all-labels reference")
    ap.add_argument("--skip-descriptors", action="store_true",
                    help="leave out the runs with the shipped learned descriptors")
    ap.add_argument("--out", default=str(RESULTS))
    ap.add_argument("--name", default="correspond", help="result file name (NAME.json, NAME.md)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s", stream=sys.stderr)
    logging.getLogger("shapefam.correspond.model").setLevel(logging.WARNING)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fams = [f.strip() for f in args.families.split(",") if f.strip()]
    result = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
              "machine": f"{platform.machine()} {platform.python_implementation()} {platform.python_version()}",
              "settings": {"shapes": args.shapes, "seed": args.seed, "points": args.points,
                           "config": DeformationConfig().to_dict(),
                           "omp_threads": os.environ.get("OMP_NUM_THREADS", "unset")},
              "families": {f: run_family(f, args.shapes, args.seed, args.points, args.ablations,
                                         not args.skip_registration, not args.skip_descriptors) for f in fams}}
    (out / f"{args.name}.json").write_text(json.dumps(result, indent=1, default=float))
    (out / f"{args.name}.md").write_text(markdown(result))
    print(markdown(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
