"""``shapefam suggest SKETCH.png --ruleset R -k 3 --out DIR``: ranked shape suggestions."""
from __future__ import annotations

from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "suggest", help="ranked shape suggestions from a sketch (meshes, previews, JSON)",
        description="Run a sketch -> parameters network on SKETCH and write the top-k suggestions "
                    "(valid discrete combinations ranked by probability, continuous parameters "
                    "from the regression branch) to OUT: meshes, preview PNGs and summary.json.")
    p.add_argument("sketch", help="the sketch image (PNG/JPEG/...; any size, colour, stroke width)")
    p.add_argument("--ruleset", required=True, help="containers, jewelry or trees")
    p.add_argument("-k", type=int, default=3, help="number of suggestions (default 3)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--model", help="a checkpoint (default: the shipped model of the rule set)")
    p.add_argument("--regressor", default="beside", metavar="PATH",
                   help="a network whose regression branch reads a finer drawing of the sketch "
                        "and gives the continuous parameters; default: the one stored beside "
                        "the model (regression/model.pt), if any; "
                        "'none': the model's own regression branch")
    p.add_argument("--formats", default="obj,glb,stl",
                   help="comma-separated mesh formats (obj, glb, stl, ply, off; default obj,glb,stl)")
    p.add_argument("--seed", type=int, default=0, help="seed of the built shapes")
    p.add_argument("--backend", choices=("auto", "torch", "int8"), default="auto",
                   help="who runs the network: int8 graphs (onnxruntime, about 2x faster) or "
                        "torch; auto (default): int8 where the model has graphs")
    p.add_argument("--fit", type=int, default=0, metavar="N",
                   help="re-rank the suggestions by how well their drawings match the sketch, "
                        "fitting each one's continuous parameters with up to N drawings "
                        "(1: compare the network's drawings only, well under a second; "
                        "80: a full fit, ~8 s per suggestion for a 3D rule set; default 0: off)")
    p.add_argument("--fit-below", type=float, default=1.0, metavar="P",
                   help="with --fit: only when the first suggestion's probability is below P "
                        "(default 1: always)")
    p.add_argument("--refine", type=int, default=0, metavar="N",
                   help="correct the continuous parameters with N steps of the rule set's "
                        "refiner (each draws the suggestion and compares it with the sketch; "
                        "~0.15 s per step and suggestion; default 0: off)")
    p.add_argument("--refiner", help="a refiner checkpoint (default: the shipped one)")
    p.set_defaults(func=run)


def run(args) -> int:
    from shapefam.errors import InputError
    from shapefam.sketch2pm.suggest import Suggester, suggest_to_folder

    if args.k < 1:
        raise InputError(f"must be at least 1, got {args.k}", field="-k")
    if args.fit < 0:
        raise InputError(f"must be >= 0, got {args.fit}", field="--fit")
    if args.refine < 0:
        raise InputError(f"must be >= 0, got {args.refine}", field="--refine")
    if not 0.0 <= args.fit_below <= 1.0:
        raise InputError(f"must be in [0, 1], got {args.fit_below}", field="--fit-below")
    formats = tuple(f.strip() for f in args.formats.split(",") if f.strip())
    if not Path(args.sketch).is_file():
        raise InputError("sketch file not found", path=args.sketch)
    regressor = None if args.regressor == "none" else args.regressor
    if regressor not in (None, "beside") and not Path(regressor).is_file():
        raise InputError("regression network file not found", path=regressor, field="--regressor")
    suggester = Suggester.load(args.ruleset, args.model, backend=args.backend, regressor=regressor)
    fit = None
    if args.fit:
        from shapefam.sketch2pm.fit import FitConfig

        fit = FitConfig(max_evaluations=args.fit)
    entries = suggest_to_folder(suggester, args.sketch, args.out, k=args.k, formats=formats,
                                seed=args.seed, fit=fit, fit_below=args.fit_below,
                                refine=args.refine, refiner=args.refiner)
    for e in entries:
        disc = ", ".join(f"{k}={v}" for k, v in e["discrete"].items())
        dist = f"  drawing distance {e['drawing_distance']:.4f}" if "drawing_distance" in e else ""
        print(f"{e['rank']}. p={e['probability']:.3f}  {disc}{dist}  -> {Path(args.out) / e['files']['preview']}")
    print(f"wrote {Path(args.out) / 'summary.json'}")
    return 0
