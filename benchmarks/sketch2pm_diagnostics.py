"""What limits the sketch -> parameters accuracy? Seventeen measurements.

    python benchmarks/sketch2pm_diagnostics.py --work WORK step-rate   # can the branch fit at all?
    python benchmarks/sketch2pm_diagnostics.py --work WORK ridge       # a linear model on pixels
    python benchmarks/sketch2pm_diagnostics.py scale-floor             # error no sketch can avoid
    python benchmarks/sketch2pm_diagnostics.py floor --ruleset jewelry   # what one drawing hides
    python benchmarks/sketch2pm_diagnostics.py floor --ruleset trees --slices scale   # ... its size
    python benchmarks/sketch2pm_diagnostics.py far-lookalikes   # alike drawings, parameters apart
    python benchmarks/sketch2pm_diagnostics.py draw-distance --data W/R/test_a   # how near estimates draw
    python benchmarks/sketch2pm_diagnostics.py regression-views --ruleset R --data W/R/test_a
    python benchmarks/sketch2pm_diagnostics.py --work WORK data-size   # more sketches, less error?
    python benchmarks/sketch2pm_diagnostics.py drawings --data W1 W2   # same shapes, drawn two ways
    python benchmarks/sketch2pm_diagnostics.py scale-known --ruleset R --data W/R/test_a   # size known?
    python benchmarks/sketch2pm_diagnostics.py error-readings --ruleset R --data W/R/test_a   # "relative"?
    python benchmarks/sketch2pm_diagnostics.py lookalikes --ruleset jewelry   # can a drawing show the class?
    python benchmarks/sketch2pm_diagnostics.py --work WORK confusions --ruleset trees   # which classes?
    python benchmarks/sketch2pm_diagnostics.py --work WORK mirror --ruleset trees   # handedness?
    python benchmarks/sketch2pm_diagnostics.py real-pair --ruleset trees --a OLD.pt --b NEW.pt   # real sketches

* ``step-rate``: the regression trunk (compact backbone, no dropout, no augmentation) fitting the
  first 200 training sketches of WORK/containers/train for 1000 AdamW steps (batch 8) at several
  peak step rates; the mean regression error on those same sketches.
* ``ridge``: ridge regression per continuous parameter on 32 x 32 blurred ink (2304 numbers),
  trained on WORK/R/train, tested on WORK/R/test_a, beside predicting the training mean.
* ``data-size``: the regression trunk alone (compact backbone from scratch, no dropout or
  augmentation, AdamW one-cycle 5e-4, batch 32) trained on the first N sketches of
  WORK/containers/train, tested on 500 sketches of test_a after each 500 steps.
* ``drawings``: the same regression trunk, trained alike from scratch on datasets of the same
  shapes drawn different ways (``--data``: folders with train/ and test_a/, e.g. binary and
  grey stroke edges, ``python -m shapefam.sketch2pm.evaluate ... --antialias``), each tested on
  its own test_a; also its error on its own training sketches. A later run with the same
  training settings adds its rows to the entry's table (``--name``). ``--readout coords`` or
  ``keypoints`` hands the trunk positions (``s2p_diagnostics/readouts.py``).
* ``scale-known``: the shipped regression branch on held-out sketches, its error as read and
  with each sketch's lengths (``RuleSet.lengths``) multiplied by the one scale that fits the
  truth best: how much of the error is the size a sketch fitted to its square cannot show.
* ``error-readings``: the shipped regression branch's held-out error read three ways: relative
  to each parameter's range (ours), to the reference value (the thesis's wording), and to the
  two values' mean magnitude; pooled and per parameter.
* ``scale-floor``: a sketch is normalized in scale (cropped and fitted to the square), so the
  overall size of a container is unknown. An oracle that knows every ratio of the length
  parameters and picks the posterior-median scale under the uniform prior still errs by this
  much per length parameter (in units of the parameter's range). It assumes the drawing shows
  no scale at all; ``floor --slices scale`` measures what it does show.
* ``doubled-strokes``: held-out drawings with every stroke drawn twice, a few pixels apart,
  read by the shipped regression branch and by a finer regression network (``--regressor``):
  how fragile each reading is to a hand that goes over its lines.
* ``far-lookalikes``: each of N sampled shapes drawn as the training sketches are; from
  parameters moved away from its own (a Gaussian step of ``--sigma`` on every applicable
  normalized parameter), a compass search on the chamfer distance (``SketchFitter.fit``)
  looks for a drawing like the shape's. Per shape: how far the parameters are from the truth
  (mean over the applicable ones, normalized) and how many pixels of ink differ, at the start
  and at the end.
* ``draw-distance``: on a test set, the chamfer distance between each sketch and the drawing
  of the network's first suggestion (where its discrete values are right), beside drawings of
  the true parameters moved in a random direction by given mean errors: what an estimate's
  error costs in the drawing.
* ``floor``: each sampled shape drawn again with one continuous parameter at a time moved over
  its range (``shapefam.sketch2pm.identifiability``); the interval of values around its own
  whose drawings match the shape's (identical pixels, or at most t pixels of differing ink)
  cannot be told apart, so the error of that interval's midpoint bounds any reader given the
  drawing and all the other parameters. Beside it, the shipped network's error per parameter (from
  benchmarks/results/sketch2pm.json, test set (a)).
* ``regression-views``: the shipped regression branch (or ``--model``) on a test set, its
  continuous outputs averaged over the drawing turned by +-3 degrees and zoomed by +-5 %.
* ``lookalikes``: how much ink tells a drawing from the drawing of the same shape with one
  discrete parameter changed (jewelry: the decoration); a bound on the top-1 of any reader, and
  the shipped network's top-1 on those drawings, per band and per parameter range. Per-shape
  rows go to benchmarks/results/sketch2pm_lookalikes_R.jsonl.
* ``confusions``: the shipped network (or ``--model``) on WORK/R/test_a: top-1 of each discrete
  parameter per true value, and the most frequent (true, read as) pairs; with ``--redraw N``,
  how much ink tells each of N mistaken shapes from the same shape with the values read.
* ``mirror``: does the network read a drawing and its mirror image alike? Top-1 of the discrete
  combination on WORK/R/test_a as drawn, mirrored left to right, and with the two readings'
  probabilities averaged; then on the rule set's TU-Berlin categories (all their sketches) the
  share whose top-1 changes under the mirror, beside a 3-degree tilt either way (a change no
  reader should care about either) for scale.
* ``real-pair``: two networks (``--a``, ``--b``) on the same TU-Berlin sketches of the rule
  set's categories (``--per-category`` each, the gallery's pick), each suggestion built and
  drawn at several build seeds and the agreement averaged (one seed's drawings move the score
  by about 0.001): the paired mean difference with a bootstrap interval, per category, and how
  many top-1 picks differ; what each network reads each category as (its most common top-1
  values) and, with ``--track KEY=V1,V2``, how many sketches are read as one of those values.
  The check a candidate network passes before it ships.

Writes benchmarks/results/sketch2pm_diagnostics.json and .md (each subcommand updates its part).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the s2p_diagnostics package beside us

from s2p_diagnostics import common, drawings, learning, readings  # noqa: E402
from s2p_diagnostics.drawings import *  # noqa: E402,F401,F403  (the commands, for tests and reuse)
from s2p_diagnostics.drawings import _differing_ink, _far_lookalike  # noqa: E402,F401
from s2p_diagnostics.learning import *  # noqa: E402,F401,F403
from s2p_diagnostics.readings import *  # noqa: E402,F401,F403
from s2p_diagnostics.readings import _redraw_mistakes  # noqa: E402,F401

THEMES = (learning, drawings, readings)


def _load() -> dict:
    p = common.RESULTS / "sketch2pm_diagnostics.json"
    return json.loads(p.read_text()) if p.is_file() else {}


def _save(results: dict) -> None:
    common.RESULTS.mkdir(parents=True, exist_ok=True)
    (common.RESULTS / "sketch2pm_diagnostics.json").write_text(json.dumps(results, indent=1))
    (common.RESULTS / "sketch2pm_diagnostics.md").write_text(markdown(results))


def markdown(res: dict) -> str:
    lines = ["# sketch2pm diagnostics: what limits the accuracy", "",
             "Generated by `benchmarks/sketch2pm_diagnostics.py` (see its docstring for each "
             "measurement).", ""]
    for theme in THEMES:
        for section in theme.SECTIONS:
            lines += section(res)
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", default=str(common.ROOT / "runs" / "sketch2pm"))
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("step-rate")
    p.add_argument("--rates", type=float, nargs="+", default=[3e-4, 1e-3, 3e-3])
    p.add_argument("--steps", type=int, default=1000)
    p.set_defaults(func=cmd_step_rate, key="step_rate")
    p = sub.add_parser("ridge")
    p.add_argument("--rulesets", nargs="+", default=["containers", "jewelry"])
    p.set_defaults(func=cmd_ridge, key="ridge")
    p = sub.add_parser("data-size")
    p.add_argument("--sizes", type=int, nargs="+", default=[2000, 6160])
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--name", help="an entry of its own (default: the one data-size table)")
    p.set_defaults(func=cmd_data_size, key="data_size")
    p = sub.add_parser("lookalikes")
    p.add_argument("--ruleset", default="jewelry")
    p.add_argument("--swap", default="decoration", help="the discrete parameter to swap")
    p.add_argument("--shapes", type=int, default=300)
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=cmd_lookalikes, key="lookalikes")
    p = sub.add_parser("confusions")
    p.add_argument("--ruleset", default="trees")
    p.add_argument("--model", default=None, help="a network checkpoint (default: the shipped one)")
    p.add_argument("--redraw", type=int, default=0, metavar="N",
                   help="redraw up to N mistaken shapes with the class read: how much ink tells them apart")
    p.set_defaults(func=cmd_confusions, key="confusions")
    p = sub.add_parser("mirror")
    p.add_argument("--ruleset", default="trees")
    p.add_argument("--model", default=None, help="a network checkpoint (default: the shipped one)")
    p.add_argument("--limit", type=int, default=None, help="read only the first N test (a) sketches")
    p.add_argument("--data", default=None,
                   help="data folder holding tu-berlin/ (default $SHAPEFAM_DATA or ../shared/data)")
    p.set_defaults(func=cmd_mirror, key="mirror")
    p = sub.add_parser("real-pair", help="two networks on the same TU-Berlin sketches, paired")
    p.add_argument("--ruleset", default="trees")
    p.add_argument("--a", required=True, help="the first network checkpoint (e.g. the shipped one)")
    p.add_argument("--b", required=True, help="the second network checkpoint")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3],
                   help="build seeds the suggestions are drawn at (the score is averaged)")
    p.add_argument("--backend-a", choices=("auto", "torch", "int8"), default="auto",
                   help="who runs network A (shapefam.sketch2pm.int8; default auto)")
    p.add_argument("--backend-b", choices=("auto", "torch", "int8"), default="auto")
    p.add_argument("--refine-a", type=int, default=0, metavar="N",
                   help="refine network A's suggestions N steps (Suggester.refine; default 0)")
    p.add_argument("--refine-b", type=int, default=0, metavar="N")
    p.add_argument("--refiner-a", help="refiner checkpoint for --refine-a (default: the shipped one)")
    p.add_argument("--refiner-b", help="refiner checkpoint for --refine-b (default: the shipped one)")
    p.add_argument("--label-a", help="what the report calls network A (default: its path)")
    p.add_argument("--label-b", help="what the report calls network B (default: its path)")
    p.add_argument("--name", help="the report's entry (default: the rule set; give another to "
                                  "keep an earlier comparison of the same rule set)")
    p.add_argument("--per-category", type=int, default=80)
    p.add_argument("--track", metavar="KEY=V1,V2",
                   help="also count, per category, the sketches read as one of these values of a "
                        "discrete parameter (top-1 and in the top 3), e.g. family=palm,coconut_palm")
    p.add_argument("--data", default=None,
                   help="data folder holding tu-berlin/ (default $SHAPEFAM_DATA or ../shared/data)")
    p.set_defaults(func=cmd_real_pair, key="real_pair")
    p = sub.add_parser("second-look", help="top-1 with a second look at unsure sketches")
    p.add_argument("--ruleset", required=True)
    p.add_argument("--model", help="checkpoint (default: the shipped model)")
    p.add_argument("--data", nargs="+", required=True, metavar="NAME=DIR",
                   help="datasets to score, e.g. tune=DIR plain=DIR")
    p.add_argument("--angles", type=float, nargs="*", default=[4.0, -4.0])
    p.add_argument("--zooms", type=float, nargs="*", default=[])
    p.add_argument("--below", type=float, nargs="+", default=[0.9, 0.95, 0.99, 1.0],
                   help="thresholds on the best reading's probability (1.0: every sketch)")
    p.add_argument("--name", help="entry name (default: the rule set)")
    p.set_defaults(func=cmd_second_look, key="second_look")
    p = sub.add_parser("backends", help="the torch and int8 backends on the same sketches")
    p.add_argument("--ruleset", required=True)
    p.add_argument("--model", help="checkpoint with int8 graphs beside it (default: the shipped model)")
    p.add_argument("--data", nargs="+", required=True, metavar="NAME=DIR")
    p.add_argument("--limit", type=int, default=None, help="read only the first N sketches of each")
    p.add_argument("--name", help="entry name (default: the rule set)")
    p.set_defaults(func=cmd_backends, key="backends")
    p = sub.add_parser("regression-views", help="the regression branch averaged over warped copies")
    p.add_argument("--ruleset", required=True)
    p.add_argument("--model", help="checkpoint (default: the shipped model)")
    p.add_argument("--data", required=True, help="a dataset folder, e.g. WORK/R/test_a")
    p.add_argument("--limit", type=int, default=None, help="read only the first N sketches")
    p.add_argument("--name", help="entry name (default: the rule set)")
    p.set_defaults(func=cmd_regression_views, key="regression_views")
    p = sub.add_parser("floor", help="what one drawing hides: the regression-error floor by slices")
    p.add_argument("--ruleset", required=True)
    p.add_argument("--shapes", type=int, default=40)
    p.add_argument("--size", type=int, default=None,
                   help="drawing size (default: the shipped network's input size)")
    p.add_argument("--grid", type=int, default=11, help="values per parameter slice")
    p.add_argument("--refine", type=int, default=3, help="bisections at each end of a slice's match")
    p.add_argument("--tolerances", type=int, nargs="+", default=[0, 20],
                   help="differing-ink pixels under which two drawings count alike (0: identical)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--slices", choices=("parameters", "scale"), default="parameters",
                   help="one parameter at a time, or all the rule set's lengths together")
    p.add_argument("--name", help="entry name (default: the rule set)")
    p.set_defaults(func=cmd_floor, key="floor")
    p = sub.add_parser("far-lookalikes", help="alike drawings of parameters far apart")
    p.add_argument("--ruleset", default="containers")
    p.add_argument("--shapes", type=int, default=8)
    p.add_argument("--evaluations", type=int, default=200, help="drawings per search")
    p.add_argument("--sigma", type=float, default=0.12, help="start: Gaussian step per normalized parameter")
    p.add_argument("--size", type=int, default=128)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--name", help="entry name (default: the rule set)")
    p.set_defaults(func=cmd_far_lookalikes, key="far_lookalikes")
    p = sub.add_parser("doubled-strokes", help="regression readings of drawings whose strokes "
                       "are drawn twice: the shipped branch against a finer network")
    p.add_argument("--ruleset", default="containers")
    p.add_argument("--data", required=True, help="WORK/R holding test_a_SIZE (test set (a) "
                                                 "drawn at the finer network's side)")
    p.add_argument("--regressor", required=True, help="a run folder or a regression network file")
    p.add_argument("--model", help="checkpoint (default: the shipped model)")
    p.add_argument("--gap", type=int, default=2, help="pixels between the two strokes at the "
                                                      "finer side (default 2)")
    p.add_argument("--limit", type=int, default=400)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--name", help="entry name (default: the rule set)")
    p.set_defaults(func=cmd_doubled_strokes, key="doubled_strokes")
    p = sub.add_parser("draw-distance", help="how near the network's estimates draw to the sketch")
    p.add_argument("--data", required=True, help="a dataset folder, e.g. WORK/R/test_a")
    p.add_argument("--model", help="checkpoint (default: the shipped model)")
    p.add_argument("--limit", type=int, default=200)
    p.add_argument("--levels", type=float, nargs="+", default=[0.015, 0.05, 0.13],
                   help="mean errors the true parameters are moved by (normalized units)")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--name", help="entry name (default: the rule set)")
    p.set_defaults(func=cmd_draw_distance, key="draw_distance", ruleset=None)
    p = sub.add_parser("drawings", help="the regression trunk on one set of shapes drawn different ways")
    p.add_argument("--data", nargs="+", required=True,
                   help="dataset folders with train/ and test_a/, the same shapes in each")
    p.add_argument("--rows", type=int, default=100000, help="training sketches (at most)")
    p.add_argument("--test-rows", type=int, default=1000)
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--every", type=int, default=500)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--width", type=float, default=1.0,
                   help="channels of every convolution, times the shipped backbone's")
    p.add_argument("--readout", choices=("pooled", "coords", "keypoints"), default="pooled",
                   help="how positions reach the fully connected layer (pooled: as shipped)")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--name", default="containers")
    p.set_defaults(func=cmd_drawings, key="drawings")
    p = sub.add_parser("scale-known", help="the regression error if each sketch's scale were known")
    p.add_argument("--ruleset", choices=("containers", "trees"), default="containers")
    p.add_argument("--data", required=True, help="a held-out dataset (test_a)")
    p.add_argument("--model", help="checkpoint (default: the shipped model)")
    p.add_argument("--limit", type=int, help="at most this many sketches")
    p.add_argument("--threads", type=int, default=2)
    p.set_defaults(func=cmd_scale_known, key="scale_known")
    p = sub.add_parser("error-readings", help="the regression error relative to range, value, both")
    p.add_argument("--ruleset", choices=("containers", "jewelry", "trees"), default="containers")
    p.add_argument("--data", required=True, help="a held-out dataset (test_a)")
    p.add_argument("--model", help="checkpoint (default: the shipped model)")
    p.add_argument("--limit", type=int, help="at most this many sketches")
    p.add_argument("--threads", type=int, default=2)
    p.set_defaults(func=cmd_error_readings, key="error_readings")
    p = sub.add_parser("scale-floor")
    p.add_argument("--shapes", type=int, default=3000)
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=cmd_scale_floor, key="scale_floor")
    args = ap.parse_args(argv)
    if args.cmd == "floor" and args.size is None:
        from shapefam.sketch2pm.suggest import Suggester
        args.size = Suggester.load(args.ruleset).predictor.spec.image_size
    result = args.func(args)
    results = _load()  # read after the (long) measurement: another run may have saved meanwhile
    if args.key == "draw_distance" and args.ruleset is None:
        args.ruleset = result["ruleset"]
    if args.key == "data_size" and getattr(args, "name", None):
        entries = results.setdefault("data_size_named", {})
        entries[args.name] = merge_data_size(entries.get(args.name), result)
    elif args.key == "drawings":
        entries = results.setdefault(args.key, {})
        entries[args.name] = merge_drawings(entries.get(args.name), result)
    elif args.key in ("floor", "far_lookalikes", "draw_distance", "regression_views", "lookalikes", "confusions", "mirror", "real_pair", "second_look",
                    "backends", "scale_known", "error_readings", "doubled_strokes"):   # one entry per rule set (or --name)
        results.setdefault(args.key, {})[getattr(args, "name", None) or args.ruleset] = result
    else:
        results[args.key] = result
    _save(results)



if __name__ == "__main__":
    main()
