"""`shapefam demo`: the main job on the bundled defaults, written as one HTML page.

Part 1, sketch -> shape: the bundled example sketches go through the shipped sketch networks of
each rule set; each sketch is shown beside its top-3 suggestions. Part 2, the foundations: the
bundled example mesh rendered to shaded, depth, normal and line-drawing images, and the 36 local
views of one surface point. Part 3, learned point descriptors: the shipped descriptor network
matches the surface points of two generated chairs, each under its own random rotation; a
labeller learned on a few labelled airplanes labels held-out ones, and a partial scan is
matched on a complete airplane. Part 4,
the CRF deformation model: part templates learned from one labelled exemplar per group segment
and match a small generated collection of chairs. Part 5, the Beta Shape Machine: learned from
those correspondences, it samples new chairs, assembled from the collection's parts.
"""
from __future__ import annotations

import json
from importlib import resources
from pathlib import Path


def example_mesh_path() -> Path:
    """The bundled example mesh (an amphora of about 22k faces)."""
    return Path(str(resources.files("shapefam") / "data" / "examples" / "amphora.ply"))


def register(sub):
    p = sub.add_parser("demo", help="run the demo on the bundled defaults and write an HTML page",
                       description="Suggest shapes for the bundled example sketches with the shipped "
                                   "models, render the bundled example mesh (or FILE), and write "
                                   "OUT/index.html.")
    p.add_argument("file", nargs="?", help="a mesh to render instead of the bundled example")
    p.add_argument("--out", default="out/demo", help="output folder (default: out/demo)")
    p.add_argument("--size", type=int, default=384, help="render size in pixels")
    p.add_argument("-k", type=int, default=3, help="suggestions per sketch (default 3)")
    p.add_argument("--no-sketches", action="store_true", help="skip the sketch -> shape part")
    p.set_defaults(func=run)


def run(args):
    from shapefam.io import load_shape
    from shapefam.viz import write_gallery_page

    out = Path(args.out)
    sections = []
    note = []
    if not args.no_sketches:
        sketch_sections, agreement = sketch_part(out / "sketch", args.k)
        sections += sketch_sections
        note.append(agreement)
    path = Path(args.file) if args.file else example_mesh_path()
    shape = load_shape(path)
    sections += render_part(shape, out / "render", args.size)
    note.append(f"Rendered mesh: {path.name}, {len(shape.mesh.faces)} faces.")
    sections += descriptor_part(out / "descriptors")
    sections += segmentation_part(out / "segmentation")
    corr_sections, fitted = correspond_part(out / "correspond")
    sections += corr_sections
    sections += bsm_part(out / "bsm", *fitted)
    page = write_gallery_page(out / "index.html", "shapefam demo", sections, note=" ".join(note))
    print(f"wrote {page}")
    return 0


def sketch_part(out: Path, k: int) -> tuple[list, str]:
    """Top-k suggestions of the shipped models for the bundled example sketches."""
    from shapefam.sketch2pm.human_gallery import run_sketch_demo

    run_sketch_demo(out, k=k)
    data = json.loads((out / "agreement.json").read_text())
    sections: dict[str, list] = {}
    for rec in data["sketches"]:
        names = "; ".join(f"{s['rank']}. {'+'.join(s['discrete'].values())} (p={s['probability']:.2f})"
                          for s in rec["suggestions"])
        sections.setdefault(f"Sketch → {rec['ruleset']}", []).append(
            (str(out / "rows" / rec["row"]), f"{rec['group']}: {names}"))
    lines = [f"{r}: {v['ours']:.3f} (random shapes {v['random']:.3f})"
             for r, v in data["summary"]["rulesets"].items()]
    agreement = ("Each row: the sketch, then its top suggestions as line drawings (top) and shaded "
                 "previews (bottom). Sketch-to-suggestion chamfer distance, best of the top "
                 f"{k} (lower is better): " + "; ".join(lines) + ".")
    return list(sections.items()), agreement


def render_part(shape, out: Path, size: int) -> list:
    """Shaded, line, depth and normal images from three views, and a local-views sheet."""
    from shapefam.cli.progress import progress
    from shapefam.viz.previews import View, render_previews

    views = [View(az, 15.0) for az in (0.0, 45.0, 90.0)]
    results = render_previews(shape, out, views=views, size=size,
                              progress=lambda it: progress(it, total=len(views), desc="views", unit="view"))
    sections = []
    for kind, title in (("shaded", "Shaded (Phong, headlight)"),
                        ("lines", "Line drawings (contours, creases, suggestive contours)"),
                        ("depth", "Depth"), ("normal", "Normals")):
        sections.append((title, [(str(r[kind]), r["view"]) for r in results]))
    sections.append(("Local views around a surface point (thesis 3.1.3)",
                     [(str(local_views_sheet(shape, out)),
                       "36 views: 3 directions x 3 distances x 4 rotations")]))
    return sections


def local_views_sheet(shape, out: Path) -> Path:
    """A contact sheet of the 36 local views of one surface point of ``shape``."""
    import numpy as np

    from shapefam.render import local_views
    from shapefam.viz import contact_sheet, save_png

    mesh = shape.mesh
    # a point on the belly, facing the +Z viewer: the face whose centre is most +Z
    face = int(np.argmax(mesh.triangles_center[:, 2]))
    point = mesh.triangles_center[face][None]
    views = local_views(mesh, point, resolution=96, seed=0)[0]
    return save_png(out / "local_views.png", contact_sheet(list(views), columns=12, background=160))


def descriptor_part(out: Path, family: str = "chairs", seeds=(2000, 2001), points: int = 256) -> list:
    """Dense matches of two held-out generated shapes by the shipped descriptor network."""
    import numpy as np

    from shapefam.datasets.families import make_shape
    from shapefam.descriptors.describe import load_describer, shipped_describers
    from shapefam.descriptors.plots import correspondence_png
    from shapefam.geometry.sampling import points_at, sample_faces
    from shapefam.eval.correspondence import nearest_in_descriptor_space

    if family not in shipped_describers():
        return []
    describer = load_describer(family)
    descs, unposed_pts, unposed = [], [], []
    for seed in seeds:
        posed = make_shape(family, seed, rotate="so3")
        faces, bary = sample_faces(posed.mesh, points, np.random.default_rng(seed))
        descs.append(describer.describe(posed.mesh, points_at(posed.mesh, faces, bary), faces))
        flat = make_shape(family, seed)  # the same shape unposed: easier to read in a picture
        unposed.append(flat)
        unposed_pts.append(points_at(flat.mesh, faces, bary))
    out.mkdir(parents=True, exist_ok=True)
    png = out / f"{family}_matches.png"
    correspondence_png(unposed[0], unposed_pts[0], unposed[1], unposed_pts[1],
                       nearest_in_descriptor_space(descs[1], descs[0]), png)
    caption = (f"Each point of the right {family[:-1]} takes the colour of its nearest point on the left one "
               f"in the {describer.dim}-D learned descriptor space; both were described under random "
               "3D rotations and are drawn upright")
    return [("Learned point descriptors (thesis 3.1)", [(str(png), caption)])]


def segmentation_part(out: Path, family: str = "airplanes", train=range(3000, 3006), test=(3020, 3023, 3024),
                      points: int = 192) -> list:
    """Thesis 3.1.6 in small: a labeller learned on a few labelled shapes, held-out meshes
    labelled by it, and a partial scan matched on a complete shape."""
    from dataclasses import replace

    import numpy as np

    from shapefam.datasets.families import make_shape
    from shapefam.datasets.families.scan import partial_scan
    from shapefam.descriptors.describe import load_describer, shipped_describers
    from shapefam.descriptors.plots import correspondence_png, labelled_shapes_png
    from shapefam.descriptors.scans import describe_point_cloud
    from shapefam.descriptors.segment import DescriptorSegmenter, point_descriptors
    from shapefam.eval.correspondence import nearest_in_descriptor_space
    from shapefam.geometry.sampling import points_at, sample_faces

    if family not in shipped_describers():
        return []
    describer = load_describer(family)

    def described(seed):
        posed = make_shape(family, seed, rotate="so3")
        faces, bary = sample_faces(posed.mesh, points, np.random.default_rng(seed))
        pts = points_at(posed.mesh, faces, bary)
        return posed, faces, pts, point_descriptors("both", posed, pts, faces, describer=describer)

    train_data = [described(s) for s in train]
    seg = DescriptorSegmenter(label_names=train_data[0][0].label_names).fit(
        [d for *_, d in train_data], [p.labels[f] for p, f, _, _ in train_data])
    truth, predicted = [], []
    for seed in test:
        posed, _, pts, d = described(seed)
        upright = replace(make_shape(family, seed), feature_points=None)  # the same faces, drawn upright
        truth.append(upright)
        predicted.append(replace(upright, labels=seg.segment(posed.mesh, pts, d)))
    out.mkdir(parents=True, exist_ok=True)
    labels_png = out / f"{family}_labels.png"
    labelled_shapes_png({"truth": truth, "predicted": predicted}, labels_png)
    shape = make_shape(family, test[0])
    scan = partial_scan(make_shape(family, test[1]), 1, resolution=128, depth_noise=0.002)
    q = np.arange(0, len(scan.points), max(1, len(scan.points) // 200))
    d_scan = describe_point_cloud(describer, scan.points, query=q)
    faces, bary = sample_faces(shape.mesh, 400, np.random.default_rng(0))
    pts = points_at(shape.mesh, faces, bary)
    scan_png = out / f"{family}_scan_match.png"
    correspondence_png(scan, scan.points[q], shape, pts,
                       nearest_in_descriptor_space(describer.describe(shape.mesh, pts, faces), d_scan), scan_png)
    return [("Segmentation and scans with the descriptors (thesis 3.1.6)", [
        (str(labels_png), f"Face labels of held-out {family} by JointBoost on learned + hand-crafted point "
                          f"descriptors and graph cuts, learned from {len(train)} labelled {family} (left: the "
                          "generator's labels)"),
        (str(scan_png), f"A noisy partial depth scan of one {family[:-1]} (points drawn as discs to be described) "
                        f"and another complete {family[:-1]}: each sample of the complete one takes the colour of "
                        "its nearest scan point in descriptor space")])]


def correspond_part(out: Path, family: str = "chairs", shapes: int = 8, points: int = 800) -> tuple[list, tuple]:
    """Segmentations and fuzzy correspondences of a small generated collection (thesis 3.2); also
    returns ``(collection, samples, model, face labels)`` for the BSM part."""
    from dataclasses import replace

    from shapefam.correspond import CollectionModel, DeformationConfig, graphcut_face_labels, sample_shape
    from shapefam.correspond.plots import matches_png, segmentation_png
    from shapefam.datasets.families import make_collection

    coll = make_collection(family, shapes, 0)
    samples = [sample_shape(s, points=points, seed=i) for i, s in enumerate(coll)]
    model = CollectionModel(DeformationConfig(template_points=600, outer_iterations=4)).fit(samples, coll.label_names)
    exemplars = set(model.clustering_.exemplars.tolist())
    labelled = [replace(s, labels=graphcut_face_labels(s.mesh, samples[i].points, model.point_label_probabilities(i)))
                for i, s in enumerate(coll)]
    out.mkdir(parents=True, exist_ok=True)
    seg = segmentation_png(labelled, model.clustering_.labels, exemplars, out / "segmentation.png")
    groups = model.clustering_.labels
    a = int(model.clustering_.exemplars[0])
    b = next((j for j in range(len(coll)) if j != a and groups[j] == groups[a]), (a + 1) % len(coll))
    c = next((j for j in range(len(coll)) if groups[j] != groups[a]), b)
    same = matches_png(model, coll, samples, a, b, out / "matches_same_group.png")
    cross = matches_png(model, coll, samples, a, c, out / "matches_across_groups.png")
    sections = [("CRF deformation model (thesis 3.2)", [
        (str(seg), f"{shapes} generated {family}, grouped by affinity propagation; only each group's exemplar "
                   "came with part labels, every other shape was labelled by the learned part templates"),
        (str(same), "fuzzy point correspondences within a group"),
        (str(cross), "and across groups, through the high-level part templates")])]
    return sections, (coll, samples, model, [s.labels for s in labelled])


def bsm_part(out: Path, coll, samples, model, face_labels, n: int = 6) -> list:
    """A Beta Shape Machine learned from the CRF's correspondences of the same collection, and new
    shapes sampled from it and assembled from the collection's parts (thesis 3.3)."""
    from shapefam.bsm import BSMConfig, BetaShapeMachine, from_collection, synthesize
    from shapefam.bsm.plots import samples_png

    data = from_collection(model, samples, [s.name for s in coll])
    bsm = BetaShapeMachine(BSMConfig(pretrain_epochs=300), seed=0).fit(data.points, data.exists, data.point_labels)
    shapes, points, _ = synthesize(bsm, data, [s.mesh for s in coll], face_labels, n, seed=1)
    out.mkdir(parents=True, exist_ok=True)
    png = samples_png(shapes, points, data.point_labels, out / "samples.png")
    return [("Beta Shape Machine (thesis 3.3)", [
        (str(png), f"{n} new shapes: points sampled from a BSM trained on the {len(coll)} chairs' corresponded "
                   "points (top, coloured by part), each assembled from the nearest training parts bent towards "
                   "them by embedded deformation (bottom)")])]
