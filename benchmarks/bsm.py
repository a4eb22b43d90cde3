"""The Beta Shape Machine (thesis 3.3) on generated families: synthesis quality, fine-grained
classification with its top-layer descriptor, and running times.

Per family, ``make_collection(family, N, seed)`` gives the training shapes and
``make_collection(family, N, seed, first=N)`` as many held-out reference shapes. The training
shapes go through the CRF deformation model (``CollectionModel``, one labelled exemplar per
group; its predicted face labels cut the parts), whose high-level template points on every shape
are the BSM's training data (``shapefam.bsm.data.from_collection``). Nothing reads the training
shapes' own labels except the exemplars'; the reference shapes are only ever sampled.

Synthesis: each model samples N point clouds with part existences; each is turned into a mesh by
the thesis's part assembly with embedded deformation, the same for every model, so the rows differ
only in the generative model. Each mesh and each reference mesh is sampled with 1024 area-uniform
points, centred on their mean, and compared by MMD / COV / 1-NNA under the Chamfer distance
(``shapefam.eval.generative``, no further normalisation: the shapes share one frame and scale).
Rows:

* BSM, data start: top layer sampled from the posterior of a random training shape (thesis).
* BSM, prior start: top layer sampled from its mean activation over the training set.
* independent Beta: each coordinate its own Beta, each part's existence its own coin.
* PCA Gaussian: principal components of the point vectors (95 % of the variance), Gaussian
  coefficients, training existence patterns.
* training shapes: the training meshes themselves (what "as plausible as the training shapes"
  is measured against; the 1-NNA of two independent samples of one distribution is ~50 %).

Fine-grained classification (thesis 3.3.3): 1-nearest-neighbour under the L1 distance with
``--per-class`` training shapes per fine class, the rest tested, averaged over 20 random splits;
descriptors: the BSM's top layer Q(H3), the corresponded point positions themselves, and the D2
shape distribution (a 64-bin histogram of distances between random surface points).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bsm.py                 # chairs, airplanes x 40 shapes
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bsm.py --families chairs --shapes 20 --name bsm_small

The CRF fits (the slow part) are cached in ``--cache`` (default out/bench_cache/bsm).
"""
from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import shlex
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from shapefam.bsm.baselines import IndependentBeta, PCAGaussian
from shapefam.bsm.data import CorrespondedShapes, from_collection
from shapefam.bsm.model import BetaShapeMachine, BSMConfig
from shapefam.bsm.synthesis import assemble_samples, centred_meshes
from shapefam.correspond.collection import CollectionModel
from shapefam.correspond.model import DeformationConfig
from shapefam.correspond.samples import sample_shape
from shapefam.correspond.transfer import face_labels, graphcut_face_labels
from shapefam.datasets.families.generate import make_collection
from shapefam.eval.generative import generative_metrics
from shapefam.geometry.sampling import points_at, sample_faces

log = logging.getLogger("bsm")
RESULTS = Path(__file__).resolve().parent / "results"
FAMILIES = ("chairs", "airplanes")
CLOUD_POINTS = 1024
SPLITS = 20
# the BSMs compared: the default (one hidden layer) and the thesis's three layers
VARIANTS = {"1 layer": BSMConfig(), "3 layers": BSMConfig(layers=3)}


def surface_cloud(mesh, seed: int) -> np.ndarray:
    faces, bary = sample_faces(mesh, CLOUD_POINTS, np.random.default_rng(seed))
    x = points_at(mesh, faces, bary)
    return x - x.mean(axis=0)


def d2_histogram(mesh, seed: int, bins: int = 64, pairs: int = 20000) -> np.ndarray:
    rng = np.random.default_rng(seed)
    faces, bary = sample_faces(mesh, 2 * pairs, rng)
    x = points_at(mesh, faces, bary)
    d = np.linalg.norm(x[:pairs] - x[pairs:], axis=1)
    h, _ = np.histogram(d, bins=bins, range=(0, float(np.linalg.norm(np.ptp(x, axis=0)))))
    return h / h.sum()


def crf_data(family: str, n: int, seed: int, points: int, cache: Path, labels_kind: str = "vote"):
    """The training collection, its CRF-corresponded points and predicted face labels (cached):
    ``labels_kind`` "vote" (each face's 5 nearest samples) or "graphcut" (Q(S) by graph cuts,
    what ``shapefam correspond fit`` writes; cached apart, with its own CRF fit)."""
    coll = make_collection(family, n, seed)
    key = cache / f"{family}_{n}_{seed}_{points}{'' if labels_kind == 'vote' else '_' + labels_kind}"
    if (key / "corresponded.npz").exists():
        data = CorrespondedShapes.load(key / "corresponded.npz")
        labels = [np.load(key / f"labels_{i}.npy") for i in range(n)]
        info = json.loads((key / "info.json").read_text())
        return coll, data, labels, info
    key.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    samples = [sample_shape(s, points=points, seed=seed * 100003 + i) for i, s in enumerate(coll)]
    model = CollectionModel(DeformationConfig(template_points=points), seed=seed).fit(samples, coll.label_names)
    data = from_collection(model, samples, [s.name for s in coll])
    if labels_kind == "vote":
        labels = [face_labels(s.mesh, samples[i].points, model.point_labels(i), num_labels=len(coll.label_names))
                  for i, s in enumerate(coll)]
    else:
        labels = [graphcut_face_labels(s.mesh, samples[i].points, model.point_label_probabilities(i))
                  for i, s in enumerate(coll)]
    info = {"crf_seconds": time.perf_counter() - t0, "groups": int(model.clustering_.n_clusters)}
    for i, lab in enumerate(labels):
        np.save(key / f"labels_{i}.npy", lab)
    (key / "info.json").write_text(json.dumps(info))
    data.save(key / "corresponded.npz")
    return coll, data, labels, info


def classification(desc: np.ndarray, fine: np.ndarray, per_class: int, seed: int) -> float:
    """Mean accuracy of 1-NN (L1) over random splits with ``per_class`` training shapes per class."""
    rng = np.random.default_rng(seed)
    classes = np.unique(fine)
    accs = []
    for _ in range(SPLITS):
        train = np.concatenate([rng.permutation(np.flatnonzero(fine == c))[:per_class] for c in classes])
        test = np.setdiff1d(np.arange(len(fine)), train)
        d = np.abs(desc[test][:, None] - desc[train][None]).sum(axis=2)
        accs.append(float((fine[train][np.argmin(d, axis=1)] == fine[test]).mean()))
    return float(np.mean(accs))


def run_family(family: str, n: int, seed: int, points: int, per_class: int, cache: Path, configs: dict,
               labels_kind: str = "vote") -> dict:
    coll, data, labels, info = crf_data(family, n, seed, points, cache, labels_kind)
    log.info("%s: %d shapes, %d points, CRF %.0f s", family, len(data), data.points.shape[1], info["crf_seconds"])
    ref = make_collection(family, n, seed, first=n)
    ref_clouds = [surface_cloud(s.mesh, 1000 + i) for i, s in enumerate(ref)]
    meshes = [s.mesh for s in coll]
    out = {"shapes": n, "points": int(data.points.shape[1]), "crf": info, "synthesis": {}}

    models, out["bsm"] = {}, {}
    ok = data.exists[:, data.point_labels]
    mean_shape = np.nanmean(data.points, axis=0)
    out["mean_shape_error"] = float(np.linalg.norm(mean_shape - data.points, axis=2)[ok].mean())
    for variant, config in configs.items():
        t0 = time.perf_counter()
        bsm = BetaShapeMachine(config, seed=seed).fit(data.points, data.exists, data.point_labels)
        fit_s = time.perf_counter() - t0
        rec = bsm.reconstruct(data.points, data.exists)
        t0 = time.perf_counter()
        bsm.sample(100, seed=seed)
        out["bsm"][variant] = {"fit_seconds": fit_s, "units": bsm.units_, "sample_ms_per_shape": (time.perf_counter() - t0) * 10.0,
                               "reconstruction_error": float(np.linalg.norm(rec - data.points, axis=2)[ok].mean())}
        models[f"BSM {variant}, data start"] = (bsm, {"start": "data"})
        models[f"BSM {variant}, prior start"] = (bsm, {"start": "prior"})
    models["independent Beta"] = (IndependentBeta().fit(data.points, data.exists, data.point_labels), {})
    models["PCA Gaussian"] = (PCAGaussian().fit(data.points, data.exists, data.point_labels), {})
    for name, (model, opts) in models.items():
        pts, ex = model.sample(n, seed=seed + 1, **opts)
        t0 = time.perf_counter()
        shapes = assemble_samples(pts, ex, data, meshes, labels)
        secs = (time.perf_counter() - t0) / n
        clouds = [surface_cloud(s.mesh, 2000 + i) for i, s in enumerate(shapes)]
        m = generative_metrics(clouds, ref_clouds, metrics=("chamfer",), normalize="none")
        m["assembly_seconds_per_shape"] = secs
        out["synthesis"][name] = m
        log.info("%s %s: %s", family, name, m)
        if name == f"BSM {next(iter(configs))}, data start":
            out["_gallery"] = [s for s in shapes[:12]]
    train_clouds = [surface_cloud(m, 3000 + i) for i, m in enumerate(centred_meshes(meshes, data))]
    out["synthesis"]["training shapes"] = generative_metrics(train_clouds, ref_clouds, metrics=("chamfer",),
                                                             normalize="none")

    fine = np.array([s.metadata["fine_class"] for s in coll])
    descs = {f"BSM {v} top layer": models[f"BSM {v}, data start"][0].transform(data.points, data.exists)
             for v in configs}
    descs.update({"corresponded points": np.nan_to_num(data.points).reshape(n, -1),
             "D2 distribution": np.stack([d2_histogram(s.mesh, i) for i, s in enumerate(coll)])})
    counts = {str(c): int((fine == c).sum()) for c in np.unique(fine)}
    per = min(per_class, min(counts.values()) - 1)
    out["classification"] = {"per_class": per, "classes": counts,
                             "accuracy": {k: classification(v, fine, per, seed) for k, v in descs.items()}}
    return out


def gallery_png(shapes, path: Path, title: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from shapefam.datasets.families.gallery import draw_shape
    from shapefam.shape import Shape

    cols = 6
    rows = int(np.ceil(len(shapes) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(2.0 * cols, 2.0 * rows + 0.3), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for i, (ax, s) in enumerate(zip(axes.ravel(), shapes)):
        draw_shape(ax, Shape(mesh=s.mesh, labels=s.face_labels, name=f"sample {i}"), title=f"sample {i}")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def markdown(result: dict) -> str:
    s = result["settings"]
    lines = ["# Beta Shape Machine (thesis 3.3) on generated families", "",
             f"{result['date']}, {result['machine']}. {s['shapes']} training and {s['shapes']} held-out shapes "
             f"per family (seed {s['seed']}), {s['points']} CRF samples per shape; OMP_NUM_THREADS={s['omp_threads']}.",
             f"Command: `OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bsm.py{result.get('arguments', '')}` "
             f"(see its docstring). Face labels of the training shapes (the parts are cut by them): "
             f"{s.get('labels', 'vote')}.", "",
             "## Synthesis against held-out shapes (Chamfer; MMD lower, COV higher, 1-NNA nearer 50 % better)", "",
             "| family | model | MMD-CD | COV-CD | 1-NNA-CD | assembly s/shape |", "|---|---|---|---|---|---|"]
    for fam, r in result["families"].items():
        for name, m in r["synthesis"].items():
            sec = m.get("assembly_seconds_per_shape")
            lines.append(f"| {fam} | {name} | {m['mmd_chamfer']:.5f} | {100 * m['cov_chamfer']:.1f} % "
                         f"| {100 * m['1nna_chamfer']:.1f} % | {'' if sec is None else f'{sec:.2f}'} |")
    lines += ["", "## Fine-grained classification (1-NN, L1)", "",
              "| family | training shapes per class | classes | descriptor | accuracy |", "|---|---|---|---|---|"]
    for fam, r in result["families"].items():
        c = r["classification"]
        for name, acc in c["accuracy"].items():
            lines.append(f"| {fam} | {c['per_class']} | {c['classes']} | {name} | {100 * acc:.1f} % |")
    lines += ["", "## Fit and times", "",
              "| family | BSM | points K | hidden units | CRF fit s | BSM fit s | sample ms/shape | recon. error (BSM / mean shape) |",
              "|---|---|---|---|---|---|---|---|"]
    for fam, r in result["families"].items():
        for v, b in r["bsm"].items():
            lines.append(f"| {fam} | {v} | {r['points']} | {'/'.join(map(str, b['units']))} | {r['crf']['crf_seconds']:.0f} "
                         f"| {b['fit_seconds']:.0f} | {b['sample_ms_per_shape']:.1f} "
                         f"| {b['reconstruction_error']:.4f} / {r['mean_shape_error']:.4f} |")
    lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--families", default=",".join(FAMILIES), help="comma-separated")
    ap.add_argument("--shapes", type=int, default=40)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--points", type=int, default=1000, help="CRF surface samples per shape")
    ap.add_argument("--per-class", type=int, default=5, help="training shapes per fine class")
    ap.add_argument("--cache", default="out/bench_cache/bsm")
    ap.add_argument("--config", default="", help="one BSMConfig instead of VARIANTS, as JSON, e.g. '{\"layers\": 2}'")
    ap.add_argument("--out", default=str(RESULTS))
    ap.add_argument("--name", default="bsm", help="result file name (NAME.json, NAME.md, NAME_<family>.png)")
    ap.add_argument("--labels", default="vote", choices=("vote", "graphcut"),
                    help="the training shapes' face labels the parts are cut by (see crf_data)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s", stream=sys.stderr)
    logging.getLogger("shapefam.correspond.model").setLevel(logging.WARNING)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    configs = dict(VARIANTS)
    if args.config:
        configs = {"custom": BSMConfig(**json.loads(args.config))}
    fams = [f.strip() for f in args.families.split(",") if f.strip()]
    result = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
              "arguments": "".join(" " + shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:])),
              "machine": f"{platform.machine()} {platform.python_implementation()} {platform.python_version()}",
              "settings": {"shapes": args.shapes, "seed": args.seed, "points": args.points, "labels": args.labels, "configs": {k: asdict(c) for k, c in configs.items()},
                           "omp_threads": os.environ.get("OMP_NUM_THREADS", "unset")},
              "families": {}}
    for fam in fams:
        r = run_family(fam, args.shapes, args.seed, args.points, args.per_class, Path(args.cache), configs, args.labels)
        gallery_png(r.pop("_gallery"), out / f"{args.name}_{fam}.png", f"{fam}: BSM samples assembled from parts")
        result["families"][fam] = r
    (out / f"{args.name}.json").write_text(json.dumps(result, indent=1, default=float))
    (out / f"{args.name}.md").write_text(markdown(result))
    print(markdown(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
