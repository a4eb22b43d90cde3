"""``shapefam bsm``: the Beta Shape Machine of a corresponded collection (thesis 3.3).

    shapefam bsm fit CORRESPOND_RUN --out BSM_RUN [--layers 3] [--epochs 400] [--seed 0]
    shapefam bsm sample BSM_RUN -n 8 --out DIR [--start data|prior] [--format obj|glb|stl] [--no-deform]

``fit`` reads ``CORRESPOND_RUN/corresponded.npz`` (written by ``shapefam correspond fit``) and
writes ``BSM_RUN/bsm.npz`` (the model), ``config.json``, ``history.json`` (the error of every
epoch of every stage) and ``report.json``. ``sample`` draws new shapes and assembles each from the
collection's parts (cut by the correspond run's face labels) with embedded deformation: a mesh
per shape, ``samples.json`` (which training shape each part came from), ``points.npy`` (the
sampled points) and ``samples.png``.
"""
from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from shapefam.cli.progress import progress
from shapefam.errors import InputError

log = logging.getLogger(__name__)


def register(subparsers) -> None:
    p = subparsers.add_parser("bsm", help="Beta Shape Machine: learn a generative model and synthesize shapes",
                              description="A deep Boltzmann machine over corresponded points (docs/bsm.md).")
    sub = p.add_subparsers(dest="bsm_command", metavar="ACTION")
    f = sub.add_parser("fit", help="learn the BSM from a `shapefam correspond fit` run")
    f.add_argument("run", help="a folder written by `shapefam correspond fit`")
    f.add_argument("--out", required=True, help="BSM run folder")
    f.add_argument("--layers", type=int, default=3, choices=(1, 2, 3), help="hidden geometry layers (thesis: 3)")
    f.add_argument("--epochs", type=int, default=400, help="joint training epochs")
    f.add_argument("--pretrain-epochs", type=int, default=200, help="pre-training epochs per layer")
    f.add_argument("--seed", type=int, default=0)
    f.set_defaults(func=_fit)
    s = sub.add_parser("sample", help="synthesize new shapes from a fitted BSM")
    s.add_argument("model", help="a folder written by `shapefam bsm fit`")
    s.add_argument("-n", type=int, default=8, help="how many shapes")
    s.add_argument("--out", required=True, help="output folder")
    s.add_argument("--start", default="data", choices=("data", "prior"),
                   help="top layer from a random training shape's posterior (thesis) or the mean activation")
    s.add_argument("--format", default="obj", choices=("obj", "glb", "stl", "ply", "off"))
    s.add_argument("--no-deform", action="store_true", help="assemble the nearest parts without embedded deformation")
    s.add_argument("--seed", type=int, default=0)
    s.set_defaults(func=_sample)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _write_json(path: Path, obj) -> None:
    from shapefam.io.atomic import atomic_open

    with atomic_open(path, "w", encoding="utf-8") as fh:
        json.dump(obj, fh, indent=1, default=float)


def _fit(args) -> int:
    from dataclasses import asdict

    from shapefam.bsm.data import CorrespondedShapes
    from shapefam.bsm.model import BetaShapeMachine, BSMConfig, save_model

    run = Path(args.run)
    src = run / "corresponded.npz"
    if not src.is_file():
        raise InputError("has no corresponded.npz: run `shapefam correspond fit` on the collection first", path=run)
    data = CorrespondedShapes.load(src)
    config = BSMConfig(layers=args.layers, epochs=args.epochs, pretrain_epochs=args.pretrain_epochs)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    model = BetaShapeMachine(config, seed=args.seed).fit(data.points, data.exists, data.point_labels,
                                                         progress=progress)
    save_model(model, out / "bsm.npz")
    ok = data.exists[:, data.point_labels]
    rec = model.reconstruct(data.points, data.exists)
    mean_shape = np.nanmean(data.points, axis=0)
    report = {"shapes": len(data), "points": int(data.points.shape[1]), "units": model.units_,
              "reconstruction_error": float(np.linalg.norm(rec - data.points, axis=2)[ok].mean()),
              "mean_shape_error": float(np.linalg.norm(mean_shape - data.points, axis=2)[ok].mean())}
    _write_json(out / "config.json", {"correspond_run": str(run.resolve()), "seed": args.seed, "model": asdict(config)})
    _write_json(out / "history.json", model.history_)
    _write_json(out / "report.json", report)
    print(json.dumps({"out": str(out), **report}))
    return 0


def _sample(args) -> int:
    from shapefam.bsm.data import CorrespondedShapes
    from shapefam.bsm.model import load_model
    from shapefam.bsm.synthesis import synthesize
    from shapefam.datasets.collection_io import load_collection
    from shapefam.io.mesh import write_mesh

    folder = Path(args.model)
    cfg_path = folder / "config.json"
    if not cfg_path.is_file():
        raise InputError("has no config.json: not a `shapefam bsm fit` folder", path=folder)
    if args.n < 1:
        raise InputError(f"must be >= 1, got {args.n}", field="-n")
    model = load_model(folder / "bsm.npz")
    run = Path(json.loads(cfg_path.read_text())["correspond_run"])
    data = CorrespondedShapes.load(run / "corresponded.npz")
    coll_path = json.loads((run / "config.json").read_text())["collection"]
    coll = load_collection(coll_path)
    by_name = {s.name: s for s in coll}
    missing = [n for n in data.names if n not in by_name]
    if missing:
        raise InputError(f"the collection no longer has shapes {missing[:3]} of the correspond run", path=coll_path)
    meshes = [by_name[n].mesh for n in data.names]
    labels = []
    for n in data.names:
        p = run / "labels" / f"{n}.npy"
        if not p.is_file():
            raise InputError("missing: the correspond run has no face labels for this shape", path=p)
        labels.append(np.load(p))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    shapes, points, exists = synthesize(model, data, meshes, labels, args.n, seed=args.seed, start=args.start,
                                        deform=not args.no_deform, progress=progress)
    summary = []
    for i, s in enumerate(shapes):
        name = f"sample_{i:03d}.{args.format}"
        write_mesh(out / name, s.mesh)
        np.save(out / f"sample_{i:03d}_labels.npy", s.face_labels)
        summary.append({"mesh": name, "parts": [{"label": data.label_names[p.label], "from": data.names[p.shape],
                                                  "distance": p.distance} for p in s.sources]})
    np.save(out / "points.npy", points)
    _write_json(out / "samples.json", {"start": args.start, "seed": args.seed, "deform": not args.no_deform,
                                       "samples": summary})
    from shapefam.bsm.plots import samples_png

    samples_png(shapes, points, data.point_labels, out / "samples.png")
    print(json.dumps({"out": str(out), "samples": len(shapes)}))
    return 0
