"""``shapefam descriptors``: learned local shape descriptors (thesis 3.1).

    shapefam descriptors views --family chairs --shapes 60 --out DIR [--first 0] [--points 512]
    shapefam descriptors compute MESH --model MODEL.pt --out FILE.npz [--points 1024]
    shapefam descriptors match A.off B.off --model MODEL.pt --out match.png [--points 512]
    shapefam descriptors segmenter COLLECTION --model chairs --out seg.npz [--points 256]
    shapefam descriptors segment MESH --segmenter seg.npz --out labels.seg [--picture P.png]
    shapefam descriptors match-scan SCAN.ply MESH --model chairs --out match.png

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
    from shapefam.descriptors.segment import DESCRIPTOR_KINDS

    p = subparsers.add_parser("descriptors", help="learned local shape descriptors (views, compute, match, segment, scans)",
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

    t = sub.add_parser("segmenter", help="train a mesh labeller (JointBoost + graph cuts) on a labelled collection")
    t.add_argument("collection", help="a collection folder (shapefam collection make) whose meshes carry labels")
    t.add_argument("--model", default="chairs", help="descriptor network file, or a shipped family name")
    t.add_argument("--descriptor", default="learned", choices=DESCRIPTOR_KINDS,
                   help="what describes the points: learned segmented real meshes (the PSB) best, both "
                        "labelled held-out generated shapes best (docs/descriptors.md)")
    t.add_argument("--points", type=int, default=256, help="surface samples per training shape (thesis: 256)")
    t.add_argument("--rounds", type=int, default=300, help="JointBoost rounds")
    t.add_argument("--smoothness", type=float, default=8.0, help="graph-cut smoothness")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--out", required=True, help=".npz segmenter file")
    t.set_defaults(func=_segmenter)

    g = sub.add_parser("segment", help="label the faces of a mesh with a trained segmenter")
    g.add_argument("mesh")
    g.add_argument("--segmenter", required=True,
                   help="file written by 'shapefam descriptors segmenter', or a shipped family name (chairs, airplanes)")
    g.add_argument("--points", type=int, default=256, help="surface samples to describe")
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--out", required=True, help=".seg file: one label per face")
    g.add_argument("--picture", help="also draw the labelled mesh to this PNG")
    g.set_defaults(func=_segment)

    s = sub.add_parser("match-scan", help="dense matches of a partial scan (point cloud) on a complete mesh")
    s.add_argument("scan", help="point cloud (.ply with or without normals, .pts)")
    s.add_argument("mesh")
    s.add_argument("--model", default="chairs", help="as for compute")
    s.add_argument("--queries", type=int, default=400, help="scan points to describe (random subset)")
    s.add_argument("--points", type=int, default=512, help="samples of the mesh")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--out", required=True, help="PNG path")
    s.add_argument("--matches", help="also write the matches: .npz with scan_points, mesh_points, match")
    s.set_defaults(func=_match_scan)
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


def _describe_with(kind: str, model: str):
    """A ``describe(shape, faces, points, seed)`` for the segmenter's descriptor kind."""
    from shapefam.descriptors.describe import load_describer
    from shapefam.descriptors.segment import point_descriptors

    describer = load_describer(model) if kind in ("learned", "both") else None

    def describe(shape, faces, points, seed):
        if describer is not None:  # rendered with this seed, as `descriptors compute` does
            views = describer.render(shape.mesh, points, faces, seed=seed)
            return point_descriptors(kind, shape, points, describer=describer, views=views)
        return point_descriptors(kind, shape, points)

    return describe


def _segmenter(args) -> int:
    from shapefam.datasets.collection_io import load_collection
    from shapefam.descriptors.segment import DescriptorSegmenter, SegmenterConfig
    from shapefam.errors import InputError
    from shapefam.geometry.sampling import points_at, sample_faces

    collection = load_collection(args.collection)
    if not len(collection.shapes):
        raise InputError("the collection holds no shapes", field=str(args.collection))
    describe = _describe_with(args.descriptor, args.model)
    rng = np.random.default_rng(args.seed)
    descs, labels = [], []
    for shape in progress(collection.shapes, desc="describing", unit="shape"):
        faces, bary = sample_faces(shape.mesh, args.points, rng)
        descs.append(describe(shape, faces, points_at(shape.mesh, faces, bary), args.seed))
        labels.append(shape.labels[faces])
    config = SegmenterConfig(rounds=args.rounds, smoothness=args.smoothness)
    seg = DescriptorSegmenter(config, collection.label_names, descriptor=f"{args.descriptor}:{args.model}")
    bar = progress(total=args.rounds, desc="JointBoost", unit="round")
    seg.fit(descs, labels, progress=lambda r, total: bar.update(1))
    bar.close()
    seg.save(args.out)
    print(json.dumps({"out": args.out, "shapes": len(descs), "labels": list(collection.label_names),
                      "descriptor": seg.descriptor}))
    return 0


def _segment(args) -> int:
    from shapefam.descriptors.segment import DESCRIPTOR_KINDS, load_segmenter
    from shapefam.errors import InputError
    from shapefam.io import write_seg

    seg = load_segmenter(args.segmenter)
    kind, _, model = (seg.descriptor or "").partition(":")
    if kind not in DESCRIPTOR_KINDS:
        raise InputError(f"the segmenter does not say what described its points ({seg.descriptor!r})",
                         path=args.segmenter, field="descriptor")
    shape, faces, points = _samples(args.mesh, args.points, args.seed)
    labels = seg.segment(shape.mesh, points, _describe_with(kind, model)(shape, faces, points, args.seed))
    write_seg(args.out, labels)
    if args.picture:
        _labels_png(shape, labels, seg.label_names, args.picture)
    counts = np.bincount(labels, minlength=seg.num_labels_)
    names = seg.label_names or tuple(str(i) for i in range(seg.num_labels_))
    print(json.dumps({"out": args.out, "faces": int(len(labels)),
                      "faces_per_label": {n: int(c) for n, c in zip(names, counts)}}))
    return 0


def _labels_png(shape, labels, names, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    from shapefam.datasets.families.gallery import PALETTE, draw_shape
    from shapefam.shape import Shape

    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    ax.axis("off")
    draw_shape(ax, Shape(mesh=shape.mesh, labels=np.asarray(labels), name=shape.name), title=shape.name)
    present = np.unique(labels)
    ax.legend(handles=[Patch(color=PALETTE[i % len(PALETTE)], label=names[i] if names else str(i)) for i in present],
              loc="lower left", fontsize=7, frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _match_scan(args) -> int:
    from shapefam.descriptors.describe import load_describer
    from shapefam.descriptors.plots import correspondence_png
    from shapefam.descriptors.scans import describe_point_cloud
    from shapefam.eval.correspondence import nearest_in_descriptor_space
    from shapefam.io import read_point_cloud
    from shapefam.io.atomic import atomic_open
    from shapefam.shape import Shape

    describer = load_describer(args.model)
    cloud = read_point_cloud(args.scan)
    rng = np.random.default_rng(args.seed)
    q = np.sort(rng.choice(len(cloud.points), size=min(args.queries, len(cloud.points)), replace=False))
    d_scan = describe_point_cloud(describer, cloud.points, cloud.normals, query=q, seed=args.seed)
    shape, faces, points = _samples(args.mesh, args.points, args.seed)
    d_mesh = describer.describe(shape.mesh, points, faces, seed=args.seed)
    match = nearest_in_descriptor_space(d_mesh, d_scan)
    correspondence_png(Shape(points=cloud.points, name=Path(args.scan).name), cloud.points[q], shape, points,
                       match, args.out, title="each sample of the mesh takes the colour of its nearest scan point "
                                              f"in descriptor space ({describer.dim}-D)")
    if args.matches:
        with atomic_open(args.matches, "wb") as fh:
            np.savez(fh, scan_points=cloud.points[q], mesh_points=points, match=match)
    print(json.dumps({"out": args.out, "scan_points": int(len(cloud.points)), "queries": int(len(q)),
                      "mesh_samples": int(len(points))}))
    return 0
