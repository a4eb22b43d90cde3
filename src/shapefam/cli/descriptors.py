"""``shapefam descriptors``: learned local shape descriptors (thesis 3.1).

    shapefam descriptors views --family chairs --shapes 60 --out DIR [--first 0] [--points 512]
    shapefam descriptors compute MESH --model MODEL.pt --out FILE.npz [--points 1024]
    shapefam descriptors match A.off B.off --model MODEL.pt --out match.png [--points 512]

Training is ``shapefam train descriptors`` (see ``shapefam train descriptors --help``).
"""
from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from shapefam.cli.progress import progress

log = logging.getLogger(__name__)


def register(subparsers) -> None:
    from shapefam.datasets.families import FAMILIES

    p = subparsers.add_parser("descriptors", help="learned local shape descriptors (views, compute, match)",
                              description="Multi-view learned point descriptors (docs/descriptors.md).")
    sub = p.add_subparsers(dest="descriptors_command", metavar="ACTION")
    v = sub.add_parser("views", help="render the local views of a generated collection (resumable)")
    v.add_argument("--family", required=True, choices=sorted(FAMILIES))
    v.add_argument("--shapes", type=int, required=True, help="number of shapes")
    v.add_argument("--first", type=int, default=0, help="seed of the first shape (shapes are seeds first..)")
    v.add_argument("--points", type=int, default=256, help="surface samples per shape")
    v.add_argument("--image-size", type=int, default=48, help="side of each view in pixels")
    v.add_argument("--rotate", default="so3", choices=("so3", "up", "none"), help="pose of the shapes")
    v.add_argument("--up", default="centroid", choices=("centroid", "world"),
                   help="the views' up: towards the shape's centroid (pose-independent, default) "
                        "or world +Y (the thesis's)")
    v.add_argument("--out", required=True, help="view-set folder")
    v.set_defaults(func=_views)

    c = sub.add_parser("compute", help="descriptors of surface samples of a mesh")
    c.add_argument("mesh")
    c.add_argument("--model", default="chairs",
                   help="a descriptor network (a run's model.pt) or the family of a shipped one "
                        "(default: chairs)")
    c.add_argument("--points", type=int, default=1024, help="area-uniform surface samples")
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--out", required=True, help=".npz with points, faces and descriptors")
    c.set_defaults(func=_compute)

    m = sub.add_parser("match", help="picture of the dense matches of A's samples on B")
    m.add_argument("a")
    m.add_argument("b")
    m.add_argument("--model", default="chairs", help="as for compute")
    m.add_argument("--points", type=int, default=512)
    m.add_argument("--seed", type=int, default=0)
    m.add_argument("--out", required=True, help="PNG path")
    m.set_defaults(func=_match)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _views(args) -> int:
    from shapefam.descriptors.views import ViewSetConfig, build_view_set

    config = ViewSetConfig(args.family, points=args.points, image_size=args.image_size, rotate=args.rotate,
                           up=args.up)
    paths = build_view_set(args.out, config, range(args.first, args.first + args.shapes), progress=progress)
    print(json.dumps({"folder": args.out, "shapes": len(paths), **config.to_dict()}))
    return 0


def _samples(mesh_path, count: int, seed: int):
    from shapefam.geometry.sampling import points_at, sample_faces
    from shapefam.io import read_mesh
    from shapefam.shape import Shape

    mesh = read_mesh(mesh_path)
    faces, bary = sample_faces(mesh, count, np.random.default_rng(seed))
    return Shape(mesh=mesh, name=Path(mesh_path).name), faces, points_at(mesh, faces, bary)


def _compute(args) -> int:
    from shapefam.descriptors.describe import load_describer
    from shapefam.io.atomic import atomic_open

    describer = load_describer(args.model)
    shape, faces, points = _samples(args.mesh, args.points, args.seed)
    desc = describer.describe(shape.mesh, points, faces, seed=args.seed)
    with atomic_open(args.out, "wb") as fh:
        np.savez(fh, points=points, faces=faces, descriptors=desc)
    print(json.dumps({"out": args.out, "points": len(points), "dim": int(desc.shape[1])}))
    return 0


def _match(args) -> int:
    from shapefam.descriptors.describe import load_describer
    from shapefam.descriptors.plots import correspondence_png
    from shapefam.eval.correspondence import nearest_in_descriptor_space

    describer = load_describer(args.model)
    a, fa, pa = _samples(args.a, args.points, args.seed)
    b, fb, pb = _samples(args.b, args.points, args.seed + 1)
    da = describer.describe(a.mesh, pa, fa, seed=args.seed)
    db = describer.describe(b.mesh, pb, fb, seed=args.seed)
    match_b = nearest_in_descriptor_space(db, da)
    correspondence_png(a, pa, b, pb, match_b, args.out,
                       title=f"nearest in descriptor space ({describer.dim}-D, {args.points} samples)")
    print(json.dumps({"out": args.out, "points": args.points}))
    return 0
