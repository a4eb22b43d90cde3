"""``shapefam correspond``: the CRF deformation model of a collection (thesis 3.2).

    shapefam correspond fit COLLECTION_DIR --out RUN [--points 2000] [--groups auto|one|fine]
                            [--descriptors none|handcrafted|learned] [--model chairs]

COLLECTION_DIR is a folder written by ``shapefam collection make``. Only the part labels of the
exemplar chosen for each group are read. RUN receives the groups, a face labelling of every shape
(``labels/<name>.npy``), pictures of the segmentation and of point correspondences, a report
scoring them against the collection's own labels and feature points where it has them, and
``corresponded.npz``: the high-level template points on every shape, which ``shapefam bsm fit``
learns from.
Samples (and their descriptors, the slow part) are kept in ``RUN/samples/``, so a second run on
the same folder and settings reuses them.
"""
from __future__ import annotations

import json
import logging
from dataclasses import replace
from pathlib import Path

import numpy as np

from shapefam.cli.progress import progress
from shapefam.errors import InputError

log = logging.getLogger(__name__)


def register(subparsers) -> None:
    p = subparsers.add_parser("correspond", help="fuzzy correspondences and segmentations of a collection (CRF)",
                              description="Part templates learned by mean-field inference (docs/correspond.md).")
    sub = p.add_subparsers(dest="correspond_command", metavar="ACTION")
    f = sub.add_parser("fit", help="learn part templates; segment every shape and match its points")
    f.add_argument("collection", help="a folder written by `shapefam collection make`")
    f.add_argument("--out", required=True, help="run folder")
    f.add_argument("--points", type=int, default=2000, help="surface samples per shape (thesis: 5000)")
    f.add_argument("--groups", default="auto", choices=("auto", "one", "fine"),
                   help="structural groups: affinity propagation (default), one group, or the "
                        "collection's fine classes")
    f.add_argument("--descriptors", default="none", choices=("none", "handcrafted", "learned"),
                   help="point descriptors for the correspondence and boundary factors")
    f.add_argument("--model", default="chairs", help="descriptor network for --descriptors learned "
                   "(a model.pt or a shipped family name)")
    f.add_argument("--template-points", type=int, default=2000, help="points on all part templates of a group")
    f.add_argument("--iterations", type=int, default=8, help="outer iterations at most (thesis: 5-10)")
    f.add_argument("--labels", default="graphcut", choices=("graphcut", "posterior", "nearest"),
                   help="face labels: Q(S) smoothed by graph cuts (the thesis's), or the faces' vote among "
                        "their nearest samples labelled by the most probable Q(S) or by the nearest deformed "
                        "template point")
    f.add_argument("--seed", type=int, default=0)
    f.add_argument("--workers", type=int, default=2,
                   help="processes for the shape-to-shape dissimilarities (used from 24 shapes on)")
    f.set_defaults(func=_fit)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _describe(kind: str, model: str):
    from shapefam.correspond.samples import handcrafted_features, learned_features

    if kind == "none":
        return None
    if kind == "handcrafted":
        return handcrafted_features()
    from shapefam.descriptors.describe import load_describer

    return learned_features(load_describer(model))


def _cached_samples(run: Path, coll, points: int, seed: int, kind: str, model: str):
    """Samples per shape, read from RUN/samples when made with the same settings."""
    from shapefam.correspond.meanfield import ShapeSamples
    from shapefam.correspond.samples import sample_shape
    from shapefam.io.atomic import atomic_open

    folder = run / "samples"
    folder.mkdir(parents=True, exist_ok=True)
    settings = {"points": points, "seed": seed, "descriptors": kind, "model": model if kind == "learned" else None}
    stamp = folder / "settings.json"
    if stamp.exists() and json.loads(stamp.read_text()) != settings:
        raise InputError(f"holds samples made with other settings ({stamp.read_text().strip()}); "
                         "use another --out or remove it", path=folder)
    stamp.write_text(json.dumps(settings))
    describe = None
    out = []
    for i, shape in enumerate(progress(list(coll), total=len(coll), desc="samples")):
        path = folder / f"{shape.name}.npz"
        if path.exists():
            z = np.load(path)
            feats = z["features"] if "features" in z.files else None
            lo, hi = z["points"].min(axis=0), z["points"].max(axis=0)
            out.append(ShapeSamples(points=z["points"], features=feats, neighbours=z["neighbours"],
                                    scale=float(np.linalg.norm(hi - lo)), faces=z["faces"], bary=z["bary"],
                                    labels=z["labels"] if "labels" in z.files else None, name=shape.name))
            continue
        if describe is None and kind != "none":
            describe = _describe(kind, model)
        s = sample_shape(shape, points=points, seed=seed * 100003 + i, describe=describe)
        arrays = {"points": s.points, "neighbours": s.neighbours, "faces": s.faces, "bary": s.bary}
        if s.features is not None:
            arrays["features"] = s.features
        if s.labels is not None:
            arrays["labels"] = s.labels
        with atomic_open(path, "wb") as fh:
            np.savez(fh, **arrays)
        out.append(s)
    return out


def _fit(args) -> int:
    from shapefam.correspond.collection import CollectionModel
    from shapefam.correspond.model import DeformationConfig
    from shapefam.correspond.plots import segmentation_png, matches_png
    from shapefam.correspond.transfer import collection_predictor, face_labels, graphcut_face_labels
    from shapefam.datasets.collection_io import load_collection
    from shapefam.io.atomic import atomic_open

    coll = load_collection(args.collection)
    if len(coll) < 2:
        raise InputError(f"needs at least two shapes, has {len(coll)}", path=args.collection)
    run = Path(args.out)
    run.mkdir(parents=True, exist_ok=True)
    samples = _cached_samples(run, coll, args.points, args.seed, args.descriptors, args.model)
    groups = None
    if args.groups == "one":
        groups = [0] * len(coll)
    elif args.groups == "fine":
        fine = [s.metadata.get("fine_class") for s in coll]
        if any(f is None for f in fine):
            raise InputError("--groups fine needs a fine class on every shape", path=args.collection)
        names = sorted(set(fine))
        groups = [names.index(f) for f in fine]
    config = DeformationConfig(template_points=args.template_points, outer_iterations=args.iterations)
    model = CollectionModel(config, groups=groups, seed=args.seed, workers=args.workers).fit(
        samples, coll.label_names, progress=progress)
    ex = set(model.clustering_.exemplars.tolist())

    (run / "labels").mkdir(exist_ok=True)
    labelled = []
    report = {"shapes": len(coll), "groups": int(model.clustering_.n_clusters), "labelling": {}}
    for i, shape in enumerate(coll):
        if args.labels == "graphcut":
            lab = graphcut_face_labels(shape.mesh, samples[i].points, model.point_label_probabilities(i))
        else:
            lab = face_labels(shape.mesh, samples[i].points, model.point_labels(i, args.labels),
                              num_labels=len(coll.label_names))
        with atomic_open(run / "labels" / f"{shape.name}.npy", "wb") as fh:
            np.save(fh, lab)
        labelled.append(replace(shape, labels=lab))
        if i not in ex and shape.labels is not None:
            from shapefam.eval.labeling import shape_labeling_accuracy

            report["labelling"][shape.name] = shape_labeling_accuracy(shape, lab)
    if report["labelling"]:
        report["labelling_mean"] = float(np.mean(list(report["labelling"].values())))
    if all(s.feature_points is not None for s in coll):
        from shapefam.eval.correspondence import collection_correspondence_errors

        errs = collection_correspondence_errors(coll, collection_predictor(model, list(coll))).errors
        report["correspondence"] = {"mean": float(errs.mean()), "at_0.05": float((errs <= 0.05).mean()),
                                    "at_0.1": float((errs <= 0.1).mean()), "errors": int(errs.size)}
    groups_out = [{"name": s.name, "group": int(model.clustering_.labels[i]), "exemplar": i in ex}
                  for i, s in enumerate(coll)]
    with atomic_open(run / "groups.json", "w", encoding="utf-8") as fh:
        json.dump(groups_out, fh, indent=1)
    with atomic_open(run / "config.json", "w", encoding="utf-8") as fh:
        json.dump({"collection": str(args.collection), "points": args.points, "groups": args.groups,
                   "labels": args.labels,
                   "descriptors": args.descriptors, "seed": args.seed, "model": config.to_dict()}, fh, indent=1,
                  default=str)
    with atomic_open(run / "report.json", "w", encoding="utf-8") as fh:
        json.dump(report, fh, indent=1)
    from shapefam.bsm.data import from_collection

    from_collection(model, samples, [s.name for s in coll]).save(run / "corresponded.npz")
    segmentation_png(labelled, model.clustering_.labels, ex, run / "segmentation.png")
    b = next((j for j in range(1, len(coll)) if model.clustering_.labels[j] != model.clustering_.labels[0]), 1)
    matches_png(model, coll, samples, 0, b, run / "matches.png")
    print(json.dumps({"out": str(run), "groups": report["groups"],
                      "labelling_mean": report.get("labelling_mean"),
                      "correspondence_at_0.05": report.get("correspondence", {}).get("at_0.05")}))
    return 0
