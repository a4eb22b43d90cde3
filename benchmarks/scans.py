"""Matching partial, noisy depth scans to complete shapes with point descriptors (thesis 3.1.6,
Fig. 3.14, where it is shown but not measured; here it is measured).

Each held-out generated shape is scanned from a random viewpoint (:func:`partial_scan`: one
depth camera, Gaussian depth noise), the scan is turned by a random 3D rotation, its normals are
estimated from the points (a scanner gives none) and every point becomes a small disc to render
(:mod:`shapefam.descriptors.scans`). The networks are not retrained on scans. Two protocols:

* **scan to its own shape**: random scan points are matched among the 256 surface samples of
  the same shape, complete and under another rotation; the error is the distance from the
  matched sample to the scan point's true position, over the bounding-box diagonal. A ceiling
  beside it: the sample nearest the truth.
* **scan to other shapes**: the feature points the scan sees (within 1.5 % of the diagonal of a
  scan point) are matched among the samples of every other complete shape (the true match: the
  same feature point there), as in benchmarks/descriptors.py.

Beside the scans, the same queries described on the complete mesh they came from: what the
scan costs. Mirror matches are accepted in a second column (the families are symmetric).

    .venv/bin/python benchmarks/scans.py --family chairs        # a few minutes on two cores

Writes benchmarks/results/scans_<family>.{json,md} and scans_<family>.png.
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

log = logging.getLogger("scans")
ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
THRESHOLDS = (0.05, 0.1, 0.2)


def _random_rotation(rng) -> np.ndarray:
    q = rng.standard_normal(4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _accuracy(errors) -> dict:
    e = np.asarray(errors)
    return {f"@{t:g}": float(np.mean(e <= t)) for t in THRESHOLDS} | {"mean": float(e.mean()), "n": int(e.size)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--family", default="chairs")
    ap.add_argument("--first", type=int, default=3000)
    ap.add_argument("--shapes", type=int, default=16)
    ap.add_argument("--queries", type=int, default=96, help="random scan points per scan (own-shape protocol)")
    ap.add_argument("--resolution", type=int, default=128, help="scan image side (pixels)")
    ap.add_argument("--noise", type=float, default=0.002, help="depth noise, fraction of the diagonal")
    ap.add_argument("--model", help="descriptor network (default: the one shipped for the family)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--name")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")

    import torch
    from scipy.spatial import cKDTree

    from shapefam.datasets.families import FAMILIES, make_shape
    from shapefam.datasets.families.scan import partial_scan
    from shapefam.descriptors.describe import load_describer
    from shapefam.descriptors.handcrafted import handcrafted_describer, handcrafted_descriptors
    from shapefam.descriptors.scans import describe_point_cloud, estimate_normals
    from shapefam.eval.correspondence import nearest_in_descriptor_space

    torch.set_num_threads(args.threads)
    describer = load_describer(args.model or args.family)
    _, shapes, posed = held_out_views(describer, args.family, args.first, args.shapes)
    seeds = [s.seed for s in shapes]
    symmetry = np.asarray(FAMILIES[args.family].feature_symmetry)
    hand = handcrafted_describer()

    # the complete shapes' descriptors of their samples, per method
    t0 = time.perf_counter()
    complete = {"learned": [describer.describe_views(s.views) for s in shapes]}
    complete["hand-crafted"] = [handcrafted_descriptors(p, s.points) for s, p in zip(shapes, posed)]
    log.info("complete shapes described (%.0f s)", time.perf_counter() - t0)

    own = {(m, src): [] for m in complete for src in ("scan", "mesh")}
    own_sym = {k: [] for k in own}
    other = {k: [] for k in own}
    other_sym = {k: [] for k in own}
    ceiling, scan_sizes, t_scan = [], [], {m: 0.0 for m in complete}
    picture = None
    for a, (sa, pa) in enumerate(zip(shapes, posed)):
        unposed = make_shape(args.family, sa.seed, name=sa.name)
        rot_pose = np.asarray(pa.metadata["rotation"])  # posed = unposed @ rot_pose.T
        scan = partial_scan(unposed, sa.seed, resolution=args.resolution, depth_noise=args.noise)
        rng = np.random.default_rng(sa.seed)
        turn = _random_rotation(rng)
        pts = scan.points @ turn.T
        normals = estimate_normals(pts, viewpoint=np.asarray(scan.metadata["eye"]) @ turn.T)
        scan_sizes.append(len(pts))
        q_own = rng.choice(len(pts), size=min(args.queries, len(pts)), replace=False)
        # feature points the scan sees, each queried at its nearest scan point
        fp = np.asarray(unposed.feature_points)
        valid = np.isfinite(fp).all(1)
        dist, near = cKDTree(scan.points).query(np.where(valid[:, None], fp, 0.0))
        seen = np.flatnonzero(valid & (dist <= 0.015 * sa.diagonal))
        queries = np.concatenate([q_own, near[seen]])
        truth_own = scan.points[q_own] @ rot_pose.T
        mirror_own = (scan.points[q_own] * [-1.0, 1.0, 1.0]) @ rot_pose.T
        ceiling.append(cKDTree(sa.points).query(truth_own)[0] / sa.diagonal)
        for m, described in complete.items():
            t1 = time.perf_counter()
            d_scan = describe_point_cloud(describer if m == "learned" else hand, pts, normals, query=queries)
            t_scan[m] += time.perf_counter() - t1
            posed_q = scan.points[queries] @ rot_pose.T
            d_mesh = (describer.describe(pa.mesh, posed_q) if m == "learned"
                      else handcrafted_descriptors(pa, posed_q))
            for src, dq in (("scan", d_scan), ("mesh", d_mesh)):
                match = nearest_in_descriptor_space(dq[:len(q_own)], described[a])
                got = sa.points[match]
                e = np.linalg.norm(got - truth_own, axis=1) / sa.diagonal
                em = np.linalg.norm(got - mirror_own, axis=1) / sa.diagonal
                own[m, src].append(e)
                own_sym[m, src].append(np.minimum(e, em))
                df = dq[len(q_own):]
                for b, sb in enumerate(shapes):
                    if b == a or not len(seen):
                        continue
                    ok = sb.feature_valid[seen] & sb.feature_valid[symmetry[seen]]
                    if not ok.any():
                        continue
                    got_b = sb.points[nearest_in_descriptor_space(df[ok], described[b])]
                    j = seen[ok]
                    e = np.linalg.norm(got_b - sb.feature_points[j], axis=1) / sb.diagonal
                    em = np.linalg.norm(got_b - sb.feature_points[symmetry[j]], axis=1) / sb.diagonal
                    other[m, src].append(e)
                    other_sym[m, src].append(np.minimum(e, em))
            if m == "learned" and picture is None:
                picture = (scan.points, queries[:len(q_own)], d_scan[:len(q_own)])
        log.info("%s: %d scan points, %d features seen", sa.name, len(pts), len(seen))

    rows = {}
    for key in own:
        rows[f"{key[0]}, {key[1]}"] = {
            "own": _accuracy(np.concatenate(own[key])), "own_symmetric": _accuracy(np.concatenate(own_sym[key])),
            "other": _accuracy(np.concatenate(other[key])),
            "other_symmetric": _accuracy(np.concatenate(other_sym[key]))}
    rows["ceiling: the sample nearest the truth"] = {"own": _accuracy(np.concatenate(ceiling))}

    stem = args.name or f"scans_{args.family}"
    RESULTS.mkdir(exist_ok=True)
    if picture is not None:
        from shapefam.descriptors.plots import correspondence_png
        from shapefam.shape import Shape

        # drawn upright: the first scan's query points coloured by position, the second complete
        # shape's samples by their nearest scan query in descriptor space
        scan_points, q, dq = picture
        sb = shapes[1]
        ub = make_shape(args.family, sb.seed, name=sb.name)
        samples_b = sb.points @ np.asarray(posed[1].metadata["rotation"])
        match = nearest_in_descriptor_space(complete["learned"][1], dq)
        correspondence_png(Shape(points=scan_points, name=f"{shapes[0].name} scan"), scan_points[q], ub,
                           samples_b, match, RESULTS / f"{stem}.png",
                           title="learned: each sample of a complete shape takes the colour of its nearest scan "
                                 "point in descriptor space")
    ms = {m: 1000 * t / sum(min(args.queries, n) for n in scan_sizes) for m, t in t_scan.items()}
    result = {"family": args.family, "seeds": [seeds[0], seeds[-1]], "scan_resolution": args.resolution,
              "depth_noise": args.noise, "scan_points_mean": float(np.mean(scan_sizes)), "rows": rows,
              "scan_ms_per_query": ms, "machine": f"{platform.machine()}, {args.threads} threads",
              "date": str(date.today()),
              "command": shlex.join(["python", "benchmarks/scans.py"] + (argv if argv is not None else sys.argv[1:]))}
    (RESULTS / f"{stem}.json").write_text(json.dumps(result, indent=2))

    def pct(r, k, t):
        return f"{100 * r[k][t]:.1f} %" if k in r else "-"

    md = [f"# Partial scans matched to complete shapes, `{args.family}` (thesis 3.1.6, Fig. 3.14)", "",
          f"Generated by `{result['command']}` on {result['machine']} ({result['date']}). {len(shapes)} held-out "
          f"shapes (seeds {seeds[0]}-{seeds[-1]}), one {args.resolution}x{args.resolution} depth scan each "
          f"(depth noise {args.noise:g} of the diagonal, {result['scan_points_mean']:.0f} points on average), "
          "turned by a random rotation, normals estimated from the points. Accuracy@t: share of queries whose "
          "match lies within t of the truth (over the bounding-box diagonal); 'mirror' accepts the mirrored "
          "point too. 'scan': the query described on the scan; 'mesh': the same query described on the "
          "complete mesh it was scanned from (what the scan costs).", "",
          "| descriptor, query on | own shape @0.05 | @0.1 | mirror @0.1 | other shapes @0.05 | @0.1 | mirror @0.1 |",
          "|---|---|---|---|---|---|---|"]
    for name, r in rows.items():
        md.append(f"| {name} | {pct(r, 'own', '@0.05')} | {pct(r, 'own', '@0.1')} | "
                  f"{pct(r, 'own_symmetric', '@0.1')} | {pct(r, 'other', '@0.05')} | {pct(r, 'other', '@0.1')} | "
                  f"{pct(r, 'other_symmetric', '@0.1')} |")
    first = next(iter(rows.values()))
    md += ["", f"Queries: {first['own']['n']} (own shape), {first['other']['n']} feature-point pairs (other "
           "shapes). Describing a scan point: " + "; ".join(f"{m} {t:.1f} ms" for m, t in ms.items())
           + " (disc mesh, views and network).", "", f"Picture: `{stem}.png`.", ""]
    (RESULTS / f"{stem}.md").write_text("\n".join(md))
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
