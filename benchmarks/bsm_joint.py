"""The BSM as a surface prior for the CRF's correspondences (thesis 3.3.2 Eq. 3.5, Fig. 3.25a).

Per family, ``make_collection(family, N, seed)`` is sampled (P points per shape) and fitted by the
CRF (``CollectionModel``, one labelled exemplar per group). Then, from that same fit:

* CRF: the fit as it is.
* CRF, re-inferred without a prior: ``rounds`` passes of the joint inference with the prior's
  weight 0 (what the extra inference passes alone do).
* CRF x BSM: ``rounds`` alternations of BSM training on the current correspondences and joint
  mean-field inference with the BSM factor (``shapefam.bsm.JointModel``), for each prior weight.

Scored as benchmarks/correspond.py: every feature point of A predicted on B for all ordered pairs,
error / B's bounding-box diagonal (BHCP protocol), fraction within 0.05.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bsm_joint.py      # chairs, airplanes x 40 shapes, ~40 min
"""
from __future__ import annotations

import argparse
import copy
import json
import logging
import os
import platform
import pickle
import sys
import time
from pathlib import Path

from shapefam.bsm.joint import JointModel
from shapefam.correspond.collection import CollectionModel
from shapefam.correspond.model import DeformationConfig
from shapefam.correspond.samples import sample_shape
from shapefam.correspond.transfer import collection_predictor
from shapefam.datasets.families.generate import make_collection
from shapefam.eval.correspondence import collection_correspondence_errors

log = logging.getLogger("bsm_joint")
RESULTS = Path(__file__).resolve().parent / "results"


def score(coll, model) -> dict:
    e = collection_correspondence_errors(coll, collection_predictor(model, list(coll))).errors
    return {"mean": float(e.mean()), "at_0.05": float((e <= 0.05).mean()), "at_0.1": float((e <= 0.1).mean())}


def run_family(family, n, seed, points, rounds, weights, cache: Path) -> dict:
    coll = make_collection(family, n, seed)
    samples = [sample_shape(s, points=points, seed=seed * 100003 + i) for i, s in enumerate(coll)]
    path = cache / f"crf_{family}_{n}_{seed}_{points}.pkl"
    t0 = time.perf_counter()
    if path.exists():
        with open(path, "rb") as fh:
            crf = pickle.load(fh)
    else:
        crf = CollectionModel(DeformationConfig(template_points=points), seed=seed).fit(samples, coll.label_names)
        cache.mkdir(parents=True, exist_ok=True)
        with open(path, "wb") as fh:
            pickle.dump(crf, fh)
    rows = {"CRF": dict(score(coll, crf), seconds=time.perf_counter() - t0)}
    log.info("%s CRF %s", family, rows["CRF"])
    for w in [0.0] + list(weights):
        t0 = time.perf_counter()
        joint = JointModel(copy.deepcopy(crf), rounds=rounds, prior_weight=w, seed=seed).fit(
            samples, coll.label_names, fitted=True)
        name = "CRF, re-inferred without a prior" if w == 0 else f"CRF x BSM, prior weight {w:g}"
        rows[name] = dict(score(coll, joint.collection_), seconds=time.perf_counter() - t0)
        log.info("%s %s %s", family, name, rows[name])
    return rows


def markdown(result) -> str:
    s = result["settings"]
    lines = ["# The BSM as a surface prior for correspondences (thesis Eq. 3.5)", "",
             f"{result['date']}, {result['machine']}. {s['shapes']} shapes per family (seed {s['seed']}), "
             f"{s['points']} samples per shape, {s['rounds']} rounds; OMP_NUM_THREADS={s['omp_threads']}.",
             "Command: `OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bsm_joint.py`. Seconds: on top of the CRF fit "
             "(the CRF row: the fit, or 0 when read from the cache).", "",
             "| family | method | error mean | @0.05 | @0.1 | s |", "|---|---|---|---|---|---|"]
    for fam, rows in result["families"].items():
        for name, r in rows.items():
            lines.append(f"| {fam} | {name} | {r['mean']:.4f} | {100 * r['at_0.05']:.1f} % | {100 * r['at_0.1']:.1f} % "
                         f"| {r['seconds']:.0f} |")
    lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--families", default="chairs,airplanes")
    ap.add_argument("--shapes", type=int, default=40)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--points", type=int, default=1000)
    ap.add_argument("--rounds", type=int, default=3, help="BSM training / joint inference alternations (thesis: 3)")
    ap.add_argument("--weights", default="1", help="comma-separated prior weights")
    ap.add_argument("--cache", default="out/bench_cache/bsm_joint")
    ap.add_argument("--out", default=str(RESULTS))
    ap.add_argument("--name", default="bsm_joint")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s", stream=sys.stderr)
    logging.getLogger("shapefam.correspond.model").setLevel(logging.WARNING)
    weights = [float(w) for w in args.weights.split(",") if w.strip()]
    result = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
              "machine": f"{platform.machine()} {platform.python_implementation()} {platform.python_version()}",
              "settings": {"shapes": args.shapes, "seed": args.seed, "points": args.points, "rounds": args.rounds,
                           "weights": weights, "omp_threads": os.environ.get("OMP_NUM_THREADS", "unset")},
              "families": {f.strip(): run_family(f.strip(), args.shapes, args.seed, args.points, args.rounds, weights,
                                                 Path(args.cache))
                           for f in args.families.split(",") if f.strip()}}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{args.name}.json").write_text(json.dumps(result, indent=1))
    (out / f"{args.name}.md").write_text(markdown(result))
    print(markdown(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
