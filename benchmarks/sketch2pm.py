"""Sketch -> procedural model: data, training, evaluation (thesis Tables 2.2-2.4, 2.4.3),
baselines, speed and the human-sketch gallery, for the three rule sets.

Steps (each resumable; WORK defaults to runs/sketch2pm):

    python benchmarks/sketch2pm.py data  --ruleset trees --shapes 2500 --variants 2 --minutes 25
    python benchmarks/sketch2pm.py train --ruleset trees [--arch two_branch|shared] [--epochs 8]
    python benchmarks/sketch2pm.py ship  --ruleset trees       # -> src/shapefam/data/models/trees
    python benchmarks/sketch2pm.py eval  [--rulesets ...] [--baselines] [--limit N]
    python benchmarks/sketch2pm.py speed                       # compact vs AlexNet-style, 2 threads
    python benchmarks/sketch2pm.py human --out out/human       # TU-Berlin gallery + agreement
    python benchmarks/sketch2pm.py pretraining [--epochs 12]   # none / TU-Berlin / ImageNet
    python benchmarks/sketch2pm.py quick                       # small fresh data, eval, speed

``eval`` writes benchmarks/results/sketch2pm.json and sketch2pm.md (speed and human results are
merged into the same files when present). The quick default of every step fits a few minutes
on this 2-core CPU; the sizes used for the shipped models are in their MODEL_CARD.md files.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import platform
import re
import shutil
import statistics
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
MODELS = ROOT / "src" / "shapefam" / "data" / "models"
RULESETS = ("containers", "jewelry", "trees")
MODEL_SIZE = 64          # network input side (a 2-core CPU trains 64 px ~2.5x faster than 96 px)
THESIS = {  # section 2.4.3 hold-out: "92.5% for containers, 90.8% for trees, 96.7% for pendants,
    # while the regression error was 1.7%, 2.3%, 1.2% respectively" (pendants = our jewelry)
    "containers": {"top1": 0.925, "regression_error": 0.017},
    "jewelry": {"top1": 0.967, "regression_error": 0.012},
    "trees": {"top1": 0.908, "regression_error": 0.023},
}
# how the data of the shipped models were made (a CPU-minute budget decided the sizes)
DATA_COMMANDS = {
    "containers": ["python -m shapefam.sketch2pm.evaluate containers WORK/containers --shapes 32000 "
                   "--variants 1 --human-shapes 150   (58.8 min, one worker, beside another job; "
                   "the kept regression branch learned from the first 20000 shapes of the same "
                   "seeds, made as --shapes 5000, 7.3 min, then resumed with --shapes 20000, "
                   "23.5 min)"],
    # a rule set's data at another input side than its usual one: (rule set, side)
    ("containers", 128): ["python -m shapefam.sketch2pm.evaluate containers WORK/containers "
                          "--shapes 32000 --variants 1 --human-shapes 150 --image-size 128   "
                          "(55.7 min, one worker, beside a training job; the 96 px network and "
                          "the kept regression branch learned from the same seeds drawn at "
                          "96 px: the same command without --image-size, 58.8 min; the "
                          "regression branch from their first 20000 shapes, made as --shapes "
                          "5000, 7.3 min, then resumed with --shapes 20000, 23.5 min)"],
    "jewelry": ["python -m shapefam.sketch2pm.evaluate jewelry WORK/jewelry --shapes 16000 --variants 1 "
                "--human-shapes 150 --front-view-only --image-size 224 --workers 2   (rule set "
                "version 3, 31.0 min on both cores beside other jobs; both branches retrained on "
                "it: the regression branch first, started from the version-2 network's "
                "classifier as the thesis does, then that classifier fine-tuned. The version-2 "
                "network learned from the same seeds and command at version 2 (one worker, "
                "31.4 min), its classifiers before from them drawn at 192 px (--image-size 192 "
                "--workers 2, 13.9 min on both cores) and 160 px (--image-size 160, one worker, "
                "30.9 min beside another job))"],
    ("trees", 160): ["python -m shapefam.sketch2pm.evaluate trees WORK/trees --shapes 100000 --variants "
                     "1 --human-shapes 150 --image-size 160 --workers 2 --frond-outlines 0.5 "
                     "--crown-outlines 0.3   (rule set version 7, half the palm drawings with each "
                     "frond outlined and 30 % of all drawings with the leaves closed into one crown "
                     "outline (a palm drawn frond by frond is not); 34.7 min on both cores; the "
                     "classifier it fine-tuned learned from the same command at rule set version 4, "
                     "24.3 min on both cores; that one from the same command without "
                     "--crown-outlines, 37.2 min on both cores, the "
                     "first 9 beside another job; that one from the same command with --shapes "
                     "64000 and no --frond-outlines: run "
                     "first with --shapes 40000, 12.9 min on both cores, for the classifier that one "
                     "fine-tuned (the same training command with --epochs 7, 27.8 min at 2 threads), "
                     "then resumed to 64000 with --parts train, 8.3 min; that classifier learned from "
                     "version 3's drawings of the first 40000 seeds: the same command, 14.1 min, and "
                     "the same training command with --epochs 5, 20.7 min at 2 threads; that one from "
                     "the first version-3 families', before bare tree, chestnut, maple and oak were "
                     "changed: 15.5 min, and 19.2 min of training; that one from version 2's drawings "
                     "of them at 160 px (41.6 min, one worker) and, before, at 128 px (37 min); the "
                     "regression branch was retrained on the version-4 drawings, started from the "
                     "classifier fine-tuned on them, as the thesis does, and kept for version 7)"],
    ("trees", 128): ["python -m shapefam.sketch2pm.evaluate trees WORK/trees --shapes 40000 "
                     "--variants 1 --human-shapes 150 --image-size 128   (37 min wall time, "
                     "interrupted once and resumed, beside a training job; the 96 px network "
                     "and the kept regression branch learned from the same seeds drawn at "
                     "96 px: the same command without --image-size, with --workers 2, 21.4 min "
                     "on both cores)"],
    "trees": ["python -m shapefam.sketch2pm.evaluate trees WORK/trees --shapes 40000 --variants 1 "
              "--human-shapes 150 --workers 2   (21.4 min on both cores; both branches were "
              "fine-tuned from a network trained on `--shapes 6000 --variants 2`, 11.2 min, one "
              "worker: the first 6000 shapes of the same seeds, each drawn once more as a half "
              "or thinned variant)"],
}
TARGETS = {"a_top1": 0.97, "a_regression_error": 0.015, "b_top3": 0.90}

log = logging.getLogger("sketch2pm-bench")


def work_dir(args) -> Path:
    return Path(args.work)


GENERATED_SIZE = 96      # the size `data` generates at; other sizes are resampled copies


def data_commands(ruleset: str, size: int) -> list[str]:
    """How a shipped network's data were made: the commands for that input side when the rule
    set has them, else its usual ones."""
    return DATA_COMMANDS.get((ruleset, size), DATA_COMMANDS[ruleset])


def data_dir(w: Path, part: str, size: int) -> Path:
    """The folder of a dataset part ("train", "test_a", "test_b") at an image size: the
    generated folder when it holds that size (``data`` generates 96 px unless told otherwise),
    else the resampled copy ``PART_SIZE``."""
    manifest = w / part / "manifest.json"
    if manifest.is_file():
        if json.loads(manifest.read_text()).get("image_size") == size:
            return w / part
    elif size == GENERATED_SIZE:
        return w / part
    return w / f"{part}_{size}"


# ---------------------------------------------------------------------------------------------
# data


def cmd_data(args) -> None:
    from shapefam.sketch2pm.evaluate import DatasetPlan, generate_datasets, resample_dataset

    w = work_dir(args) / args.ruleset
    plan = DatasetPlan(shapes=args.shapes, human_shapes=args.human_shapes, variants=args.variants,
                       image_size=96, front_view_only=args.ruleset == "jewelry")
    deadline = None if args.minutes is None else time.time() + 60 * args.minutes
    if not args.resample_only:
        counts = generate_datasets(args.ruleset, w, plan, deadline=deadline,
                                   parts=tuple(args.parts.split(",")))
        log.info("%s: %s", args.ruleset, counts)
    for part in ("train", "test_a", "test_b"):
        if (w / part / "manifest.json").is_file():
            dst = w / f"{part}_{MODEL_SIZE}"
            if dst.exists():
                shutil.rmtree(dst)
            resample_dataset(w / part, dst, MODEL_SIZE)
            log.info("resampled %s -> %s", w / part, dst)


# ---------------------------------------------------------------------------------------------
# training


def run_name(arch: str, size: int = MODEL_SIZE) -> str:
    name = {"two_branch": "two_branch", "shared": "single_cnn"}[arch]
    return name if size == MODEL_SIZE else f"{name}_{size}"


def train_config(args):
    """The TrainConfig of ``train`` (also how a model card spells its command)."""
    from shapefam.sketch2pm.augment import AugmentConfig
    from shapefam.sketch2pm.config import TrainConfig

    pretrain = {"pretrain": "tu-berlin", "pretrain_path": args.pretrain_path} if args.pretrain_path else {}
    if args.init_from:
        pretrain.update(init_checkpoint=args.init_from, phases=tuple(args.phases or ("regression",)))
    # one thread per run: two runs at once use both cores better than one run on two threads
    return TrainConfig.fast(ruleset=args.ruleset, architecture=args.arch, image_size=args.size,
                            epochs=args.epochs, patience=args.patience, num_threads=args.threads,
                            seed=args.seed, lr_classification=args.lr_classification,
                            lr_regression=args.lr_regression, batch_size=args.batch_size,
                            val_fraction=args.val_fraction,
                            select_classification_by=getattr(args, "select_classification_by",
                                                             "loss"),
                            regression_image_size=getattr(args, "regression_size", None),
                            regression_dropout=args.regression_dropout,
                            regression_pool=args.regression_pool,
                            classification_pool=args.classification_pool,
                            schedule=getattr(args, "schedule", "onecycle"),
                            augment=getattr(args, "augment", True),
                            average_every=getattr(args, "average_every", 0),
                            average_start=getattr(args, "average_start", 0),
                            augment_config=AugmentConfig(p_mirror=getattr(args, "mirror", 0.0)),
                            **pretrain)


def cmd_train(args) -> None:
    from shapefam.sketch2pm.train import train

    w = work_dir(args) / args.ruleset
    out = w / "runs" / run_name(args.arch, args.size)
    if out.exists() and not args.resume:
        shutil.rmtree(out)
    t = time.time()
    run = train(train_config(args), data_dir(w, "train", args.size), out, resume=args.resume)
    log.info("%s %s: %.0f s, %s", args.ruleset, args.arch, time.time() - t, run.final)


def network_label(arch: str, cfg: dict, size: int) -> str:
    """A table row's name for a trained network, from its training config."""
    pre = {"none": "no pre-training", "tu-berlin": "TU-Berlin pre-training",
           "imagenet": "ImageNet pre-training"}[cfg.get("pretrain", "none")]
    kind = "two-branch CNN" if arch == "two_branch" else "single CNN (shared trunk)"
    return f"{kind}, {pre}, {size} px"


def pretraining_note(path) -> str:
    """How the TU-Berlin backbone was made, with its time and accuracy read from its checkpoint
    (when the file is still there)."""
    text = ("backbone pre-trained on TU-Berlin sketch classification (`shapefam train tu-berlin "
            "--backbone compact --image-size 96 --epochs 5 --threads 1 --seed 0`")
    try:
        import torch

        m = torch.load(path, map_location="cpu", weights_only=False)["metrics"]
        last = m["epochs"][-1]
        return (text + f", {m['seconds'] / 60:.1f} min, {100 * last['val_accuracy']:.1f}% validation "
                f"accuracy over {m['categories']} categories)")
    except (OSError, KeyError, IndexError, TypeError):
        return text + ")"


def with_second_look_note(card: str, look: dict) -> str:
    """The model card with an **Inference** line for a model that takes a second look at
    unsure sketches (shapefam.sketch2pm.views); its metrics are read that way."""
    turns = ", ".join(f"{a:+g}" for a in look["angles"])
    zooms = f" and zoomed by {', '.join(f'{z:g}' for z in look['zooms'])}" if look.get("zooms") else ""
    line = (f"* **Inference**: where the best reading's probability is under {look['below']:g}, "
            f"the classifier also reads the sketch turned by {turns} degrees{zooms} and the "
            "probabilities are averaged (a second look, `shapefam.sketch2pm.views`, stored in "
            "the checkpoint; the test-set metrics below are read that way, the validation row "
            "without it). Set at shipping with `--second-look "
            + " ".join(f"{a:g}" for a in look["angles"]) + f" --second-look-below {look['below']:g}`.")
    head, sep, rest = card.partition("\n\n## Metrics")
    return head + "\n" + line + sep + rest if sep else card + "\n" + line + "\n"


def cmd_ship(args) -> None:
    """Copy a run's best checkpoint into the package (int8 weights with per-channel scales:
    a quarter of the size; ``suggest.load_network`` reads them) and write its model card."""
    from shapefam.nn.checkpoint import load_checkpoint
    from shapefam.sketch.shards import SketchDataset
    from shapefam.sketch2pm.suggest import compress_checkpoint

    w = work_dir(args) / args.ruleset
    run = w / "runs" / run_name(args.arch, args.size)
    dst = MODELS / args.ruleset
    ck = load_checkpoint(run / "checkpoints" / "best.pt")
    init = ck["config"].get("init_checkpoint")
    # did the run start from the shipped network (or a member of it) rather than from the base
    # the shipped network's own retrain started from? Asked before the shipped file is replaced
    continues = bool(init) and Path(init).is_file() and (dst / "model.pt").is_file() \
        and starts_from(init, dst / "model.pt")
    member = None
    if getattr(args, "ensemble_with_shipped", False):
        from shapefam.sketch2pm.suggest import ensemble_checkpoint

        if not (dst / "model.pt").is_file():
            raise SystemExit(f"--ensemble-with-shipped: no shipped model in {dst}")
        member = run / "shipped_member.pt"  # the shipped network, before it is replaced
        shutil.copyfile(dst / "model.pt", member)
        shutil.copyfile(dst / "MODEL_CARD.md", dst / "MEMBER_CARD.md")
        ensemble_checkpoint([run / "checkpoints" / "best.pt", member], dst / "model.pt")
    else:
        compress_checkpoint(run / "checkpoints" / "best.pt", dst / "model.pt")
        (dst / "MEMBER_CARD.md").unlink(missing_ok=True)
    look = None
    if getattr(args, "second_look", None):
        from shapefam.sketch2pm.suggest import set_second_look
        from shapefam.sketch2pm.views import SecondLook

        look = SecondLook(tuple(args.second_look), (), args.second_look_below)
        set_second_look(dst / "model.pt", look)  # before the test sets are read: users get it
    if args.int8:
        export_graphs(dst / "model.pt", data_dir(w, "train", args.size))  # likewise
    else:
        shutil.rmtree(dst / "int8", ignore_errors=True)  # made from other weights
    metrics = json.loads((run / "metrics.json").read_text())
    if init:
        # a retrain of some phases: the kept ones took the time the previous card recorded
        prev = dst / "metrics.json"
        before = json.loads(prev.read_text()) if prev.is_file() else {}
        phases = list(ck["config"].get("phases") or ())
        metrics["retrained_phases"] = phases
        metrics.update(kept_phases_record(before, phases, continues_shipped=continues))
        card = dst / "MODEL_CARD.md"
        found = re.search(r" input, (.*?); weights stored", card.read_text()) if card.is_file() else None
        if found:  # how the kept weights were pre-trained, in the previous card's words
            metrics["kept_pretraining"] = _pretraining_words(found.group(1))
    ev = {}
    for part in ("test_a", "test_b"):
        data = data_dir(w, part, args.size)
        if (data / "manifest.json").is_file():
            ev[part] = _evaluate_checkpoint(dst / "model.pt", data, args.ruleset)
    ds = SketchDataset(data_dir(w, "train", args.size))
    metrics["ruleset_version"] = ck.get("ruleset_version")  # what the network itself records
    card = _model_card(args.ruleset, args.arch, ck, metrics, ev, ds,
                       (dst / "model.pt").stat().st_size, args)
    if member is not None:
        card = _with_ensemble_note(card, ck, member)
    if look is not None:
        card = with_second_look_note(card, look.to_dict())
    card = with_backend_note(card, dst / "model.pt", args.ruleset,
                             "" if args.int8 else "`ship --no-int8`")
    (dst / "MODEL_CARD.md").write_text(card)
    (dst / "metrics.json").write_text(json.dumps({"train": metrics.get("final", {}),
                                                  "seconds": metrics.get("seconds"),
                                                  "seconds_total": _total_seconds(metrics),
                                                  "kept_phases_seconds": metrics.get("kept_phases_seconds"),
                                                  "kept_phases_train_rows": metrics.get("kept_phases_train_rows"),
                                                  "kept_phases_ruleset_version": metrics.get("kept_phases_ruleset_version"),
                                                  "ruleset_version": metrics.get("ruleset_version"),
                                                  "retrained_phases": metrics.get("retrained_phases"),
                                                  "train_rows": metrics.get("train_rows"),
                                                  "val_rows": metrics.get("val_rows"),
                                                  "test": ev,
                                                  **({"second_look": look.to_dict()} if look else {})},
                                                 indent=1, default=float))
    log.info("shipped %s (%d bytes): %s", dst / "model.pt", (dst / "model.pt").stat().st_size, ev)


def cmd_ship_regressor(args) -> None:
    """Ship a run's regression branch as the shipped model's finer regression network
    (``MODELS/R/regression/model.pt``, int8 graphs beside it), measured against the model's
    own regression branch on the same test sketches, with its model card; a note on the main
    card says where the continuous parameters come from."""
    from shapefam.nn.checkpoint import load_checkpoint
    from shapefam.sketch.shards import SketchDataset
    from shapefam.sketch2pm.predict import REGRESSOR_DIR
    from shapefam.sketch2pm.suggest import load_network, regression_checkpoint

    w = work_dir(args) / args.ruleset
    run = Path(args.run)
    model_path = MODELS / args.ruleset / "model.pt"
    if not model_path.is_file():
        raise SystemExit(f"no shipped model in {model_path.parent}: ship one first")
    dst = MODELS / args.ruleset / REGRESSOR_DIR
    dst.mkdir(parents=True, exist_ok=True)
    ck = load_checkpoint(run / "checkpoints" / "best.pt")
    size = int(ck["spec"]["image_size"])
    regression_checkpoint(run / "checkpoints" / "best.pt", dst / "model.pt")
    export_graphs(dst / "model.pt", data_dir(w, "train", size))
    model = load_network(model_path)
    ev = regressor_metrics(w, args.ruleset, model, load_network(dst / "model.pt"))
    metrics = json.loads((run / "metrics.json").read_text())
    train = SketchDataset(data_dir(w, "train", size))
    (dst / "metrics.json").write_text(json.dumps(
        {"train": metrics.get("final", {}), "seconds": metrics.get("seconds"),
         "train_rows": metrics.get("train_rows"), "val_rows": metrics.get("val_rows"),
         "image_size": size, "test": ev}, indent=1, default=float))
    (dst / "MODEL_CARD.md").write_text(
        regressor_card(args.ruleset, ck, metrics, ev, train, (dst / "model.pt").stat().st_size,
                       args.data_command, args.train_command, model.spec.image_size,
                       getattr(model.spec, "regression_image_size", None),
                       (dst / "int8").is_dir()))
    card = MODELS / args.ruleset / "MODEL_CARD.md"
    if card.is_file():
        card.write_text(with_regressor_note(card.read_text(), size, ev))
    log.info("shipped %s: %s", dst / "model.pt", {p: e["with_regressor"] for p, e in ev.items()})


def regressor_metrics(w: Path, ruleset: str, model, reg) -> dict:
    """Test sets (a) and (b) read by ``model``'s classifiers with ``reg`` giving the continuous
    parameters (its drawings from WORK/R/PART_SIZE, rows paired by shape), beside ``model``
    alone on the same sketches."""
    from shapefam.procedural import get_ruleset
    from shapefam.sketch.shards import SketchDataset
    from shapefam.sketch2pm.evaluate import evaluate_model
    from shapefam.sketch2pm.predict import SketchPredictor

    rs, size = get_ruleset(ruleset), reg.spec.image_size
    ev = {}
    for part in ("test_a", "test_b"):
        coarse, fine = data_dir(w, part, model.spec.image_size), data_dir(w, part, size)
        if not ((coarse / "manifest.json").is_file() and (fine / "manifest.json").is_file()):
            continue
        cds, fds = SketchDataset(coarse), SketchDataset(fine)
        with_reg = evaluate_model(SketchPredictor(model, preprocess=False, regressor=reg), cds, rs,
                                  fine_dataset=fds)
        own = evaluate_model(SketchPredictor(model, preprocess=False), cds, rs)
        ev[part] = {"with_regressor": with_reg, "model_alone": own}
        log.info("%s %s (%d sketches): regression error %.4f with the %d px network, %.4f with "
                 "the model's own; top-1 %.4f", ruleset, part, own["n"], with_reg["regression_error"],
                 size, own["regression_error"], with_reg.get("top1", float("nan")))
    return ev


def cmd_measure_regressor(args) -> None:
    """A run's regression branch beside the shipped model, measured without shipping it."""
    import tempfile

    import torch

    torch.set_num_threads(args.threads)
    from shapefam.sketch2pm.suggest import load_network, regression_checkpoint

    with tempfile.TemporaryDirectory() as tmp:
        reg = load_network(regression_checkpoint(Path(args.run) / "checkpoints" / "best.pt",
                                                 Path(tmp) / "regression.pt"))
    model = load_network(MODELS / args.ruleset / "model.pt")
    ev = regressor_metrics(work_dir(args) / args.ruleset, args.ruleset, model, reg)
    print(json.dumps({p: {k: {m: round(v, 4) for m, v in e[k].items()} for k in e}
                      for p, e in ev.items()}, indent=1))


REGRESSOR_NOTE = "* **Continuous parameters**:"


def with_regressor_note(card: str, size: int, ev: dict) -> str:
    """The main card's line on where the continuous parameters come from (replaced when the
    regression network is shipped again)."""
    a = ev.get("test_a", {})
    figures = ""
    if a:
        figures = (f": on the {a['with_regressor']['n']} sketches of (a) regression error "
                   f"{_regr(a['with_regressor'])} against {_regr(a['model_alone'])} from this "
                   "network's own regression branch")
        b = ev.get("test_b")
        if b:
            figures += f"; (b) {_regr(b['with_regressor'])} against {_regr(b['model_alone'])}"
    line = (f"{REGRESSOR_NOTE} from the regression network in `regression/` (reading the "
            f"sketch at {size} x {size}; card: `regression/MODEL_CARD.md`), not from "
            f"this network's regression branch{figures}. The metrics table below is this "
            "network's own.")
    lines = [ln for ln in card.splitlines() if not ln.startswith(REGRESSOR_NOTE)]
    at = next((i for i, ln in enumerate(lines) if ln.startswith("* **Data**")), len(lines))
    return "\n".join(lines[:at] + [line] + lines[at:]) + "\n"


REGRESSION_STARTS_WORDS = {"random": "trained from random weights",
                           "classifier": "started from the classifier of its run's init checkpoint",
                           "checkpoint": "fine-tuned from the regression branch of its run's "
                                         "init checkpoint"}


def regressor_card(ruleset, ck, metrics, ev, train, nbytes, data_command, train_command,
                   model_side: int = 128, model_regression_side: int | None = None,
                   int8_graphs: bool = True) -> str:
    """The regression network's card; ``model_side`` / ``model_regression_side``: the side the
    model's classifiers read and the one its own regression branch read; ``int8_graphs``:
    whether its int8 graph was exported."""
    spec, cfg = ck["spec"], ck["config"]
    size = spec["image_size"]
    start = REGRESSION_STARTS_WORDS.get(cfg.get("regression_start", "classifier"), "")
    backend = ("int8 graph in `int8/` (static QDQ quantization calibrated on 64 training "
               "sketches), run by onnxruntime" if int8_graphs else "run by torch (no int8 graph)")
    own = model_regression_side or model_side
    if size > model_side:
        reads = (f"its own drawing of the sketch, {size} x {size} (the classifiers read "
                 f"{model_side} x {model_side}, the model's own regression branch {own} x {own})")
    else:
        reads = (f"the classifiers' {size} x {size} drawing at full size (the model's own "
                 f"regression branch reads it reduced to {own} x {own})")
    rows = ["| set | sketches | regression error (this network) | the model's own regression branch |",
            "|---|---|---|---|"]
    names = {"test_a": "(a) held-out shapes", "test_b": "(b) human-like style"}
    for part, e in ev.items():
        rows.append(f"| {names[part]} | {e['with_regressor']['n']} | {_regr(e['with_regressor'])} | "
                    f"{_regr(e['model_alone'])} |")
    final = metrics.get("final", {})
    if "val_regression_error" in final:
        rows.insert(2, f"| validation (training split) | {metrics.get('val_rows')} | "
                       f"{_fmt(final['val_regression_error'])} | - |")
    return "\n".join([
        f"# Model card: sketch -> continuous parameters, rule set `{ruleset}` (regression network)",
        "",
        f"The continuous parameters of the shipped `{ruleset}` model come from this network; the "
        f"discrete ones from the classifiers in `../model.pt`. It reads {reads}: drawings that "
        "match to a stroke's width at a coarse side can lie several per cent of the ranges "
        "apart, and a finer drawing separates them (docs/sketch2pm.md, \"A finer drawing for the "
        "regression branch\").",
        "",
        f"* **Network**: the regression branch of a two-branch network (`{spec['backbone']}` "
        f"backbone, fully connected {spec.get('hidden') or 'default'}, sigmoid outputs, the "
        f"masked squared loss of Eq. 2.4), {size} x {size} input, {start}; weights stored as "
        f"int8 with per-channel scales ({nbytes / 1e6:.1f} MB); {backend}.",
        f"* **Data**: synthetic line drawings of `{ruleset}` shapes drawn at {size} px, "
        f"{len(train)} sketches of {train.manifest.get('num_shapes')} shapes (seeds % 5 == 0 held "
        "out as test set (a), the same shapes as the classifiers' test set (a)); test set (b): "
        "the human-like style drawn at the same size.",
        f"* **Command**: data: `{data_command}`; training: `{train_command}`.",
        f"* **Training**: {_training_settings(cfg)}{metrics.get('train_rows')} training / "
        f"{metrics.get('val_rows')} validation sketches, {_training_time(cfg, metrics)}",
        "",
        "## Metrics",
        "",
        *rows,
        "",
        "Both columns read the same sketches: this network its drawings at "
        f"{size} px, the model's own branch the same shapes drawn at {model_side} px (rows paired "
        "by shape). "
        "Regression error: mean |predicted - true| over the applicable continuous parameters, each "
        "normalized to [0, 1] by its range; 'visible' leaves out the parameters the sketch view "
        "cannot show. Issue target: (a) <= 1.5 %.",
        "",
        "Made by `python benchmarks/sketch2pm.py --work WORK ship-regressor --ruleset "
        f"{ruleset} --run RUN` (WORK/{ruleset}/PART_{size} hold the {size} px sets). Tested by "
        "`tests/sketch2pm/test_shipped_models.py`.",
        ""])


def export_graphs(checkpoint: Path, train_dir: Path) -> None:
    """The int8 graphs beside a shipped checkpoint, calibrated on its training sketches; without
    the exporter's packages the old graphs are removed (they were made from other weights)."""
    from shapefam.errors import InputError
    from shapefam.sketch2pm import int8
    from shapefam.sketch2pm.suggest import load_network

    model = load_network(checkpoint)
    try:
        x = int8.calibration_inputs(train_dir, model.spec.image_size)
        int8.export_int8(model, x, int8.graphs_dir(checkpoint))
    except InputError as exc:
        log.warning("no int8 graphs for %s (%s); it runs in torch", checkpoint, exc)
        shutil.rmtree(int8.graphs_dir(checkpoint), ignore_errors=True)


def with_backend_note(card: str, checkpoint: Path, ruleset: str, why_torch: str = "") -> str:
    """The card's line on who runs the network (the int8 graphs, where they were exported;
    ``why_torch`` says why they were not), after its Network line; an earlier such line is
    replaced."""
    from shapefam.sketch2pm import int8

    lines = [ln for ln in card.splitlines() if not ln.startswith("* **Backend**")]
    folder = int8.graphs_dir(checkpoint)
    if (folder / int8.MANIFEST).is_file():
        m = json.loads((folder / int8.MANIFEST).read_text())
        sizes = ", ".join(f"`{p.name}` {p.stat().st_size / 1e6:.1f} MB"
                          for p in sorted(folder.glob("*.onnx")))
        note = (f"* **Backend**: int8 graphs in `int8/` ({sizes}; static QDQ quantization: "
                f"per-channel int8 weights, uint8 activations calibrated on "
                f"{m['calibration_sketches']} training sketches) run by onnxruntime, about twice "
                f"as fast as torch (docs/sketch2pm.md, \"int8 inference\"); made by `python -m "
                f"shapefam.sketch2pm.int8 model.pt --calibration WORK/{ruleset}/train`. Torch reads "
                f"`model.pt` where onnxruntime is missing or `SHAPEFAM_BACKEND=torch` is set.")
    else:
        note = "* **Backend**: torch (no int8 graphs were exported" + (
            f": {why_torch})." if why_torch else ").")
    at = next((i + 1 for i, ln in enumerate(lines) if ln.startswith("* **Network**")), len(lines))
    return "\n".join(lines[:at] + [note] + lines[at:]) + ("\n" if card.endswith("\n") else "")


def _with_ensemble_note(card: str, ck: dict, member) -> str:
    """The card of an ensemble of a run's network with the network shipped before it."""
    from shapefam.nn.checkpoint import load_checkpoint

    shipped = load_checkpoint(member)
    # a shipped ensemble adds each of its networks (suggest.ensemble_checkpoint)
    sides = [m["spec"]["image_size"] for m in shipped.get("members", [shipped])]
    size = ck["spec"]["image_size"]
    if len(sides) == 1:
        what = f"the previously shipped one ({sides[0]} px; its card: `MEMBER_CARD.md`)"
        mean = (f"two networks' class probabilities, the second reading the {size} px drawing "
                f"area-reduced to {sides[0]} px")
    else:
        what = (f"the networks of the previously shipped ensemble ({' + '.join(map(str, sides))} "
                "px; its card: `MEMBER_CARD.md`)")
        mean = (f"{len(sides) + 1} networks' class probabilities, each reading the {size} px "
                "drawing area-reduced to its own side")
    note = (f"* **Ensemble**: the file holds this network and {what}. The discrete parameters "
            f"are the mean of the {mean}; the continuous parameters are this network's "
            "(`shapefam.sketch2pm.networks.ClassifierEnsemble`). The metrics below are the "
            "ensemble's; the validation row is this network's alone.")
    card = card.replace(f"ship --ruleset {ck['ruleset']} --size {size}`",
                        f"ship --ruleset {ck['ruleset']} --size {size} --ensemble-with-shipped` "
                        "(run while the earlier network was the shipped one)")
    lines = card.split("\n")
    at = next(i for i, line in enumerate(lines) if line.startswith("* **Data**"))
    return "\n".join(lines[:at] + [note] + lines[at:])


def _evaluate_checkpoint(path, data, ruleset, limit=None) -> dict:
    from shapefam.procedural import get_ruleset
    from shapefam.sketch.shards import SketchDataset
    from shapefam.sketch2pm.evaluate import evaluate_model
    from shapefam.sketch2pm.predict import SketchPredictor

    from shapefam.sketch2pm.suggest import load_network

    pred = SketchPredictor(load_network(path), preprocess=False)
    return evaluate_model(pred, SketchDataset(data), get_ruleset(ruleset), limit=limit)


def _fmt(v, pct=True):
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "-"
    return f"{100 * v:.1f}%" if pct else f"{v:.3g}"


def _regr(metrics: dict) -> str:
    """Regression error over all applicable parameters, and over the visible ones when some
    parameter cannot be drawn (ContinuousParameter.visible)."""
    text = _fmt(metrics.get("regression_error"))
    if "regression_error_visible" in metrics:
        text += f" (visible: {_fmt(metrics['regression_error_visible'])})"
    return text


def starts_from(init_checkpoint, shipped) -> bool:
    """Whether a run's ``init_checkpoint`` holds the weights of the shipped network ``shipped``
    or of one of its ensemble members (members after the first keep only their classifier, so
    the tensors a member has are compared; int8 storage rounds each weight by at most half a
    step of its channel's scale, so "the same" is within 1 % of each tensor's largest weight)."""
    import torch

    from shapefam.sketch2pm.suggest import load_network

    init = load_network(init_checkpoint).state_dict()
    net = load_network(shipped)

    def same(a, b):
        return a.shape == b.shape and (not b.is_floating_point() or b.numel() == 0 or torch.allclose(
            a.float(), b, rtol=0, atol=0.01 * float(b.abs().max()) + 1e-12))

    for candidate in list(getattr(net, "members", [])) or [net]:
        theirs = candidate.state_dict()
        if set(theirs) <= set(init) and any(k.startswith("classification") for k in theirs) \
                and all(same(v, init[k]) for k, v in theirs.items()):
            return True
    return False


def kept_phases_record(before: dict, phases: list, *, continues_shipped: bool) -> dict:
    """What a retrain of ``phases`` keeps from the network it started from, for the card:
    ``kept_phases_seconds`` (that network's training time), ``kept_phases_ruleset_version`` and
    ``kept_phases_train_rows`` (of the kept phases' data). ``before``: the shipped network's
    metrics.json; ``continues_shipped``: the run started from that network itself."""
    # cards before "retrained_phases" was recorded were all regression retrains
    earlier = before.get("retrained_phases",
                         ["regression"] if "kept_phases_seconds" in before else None)
    total = before.get("seconds_total", before.get("seconds"))
    if earlier == phases:  # the same phases retrained again: what it kept stays kept
        return {
            # from the shipped network: the previous retrain's time is part of this one's
            "kept_phases_seconds": total if continues_shipped else before.get("kept_phases_seconds"),
            "kept_phases_ruleset_version": before.get("kept_phases_ruleset_version"),
            # (cards before it was recorded: the retrain used its kept phase's data)
            "kept_phases_train_rows": before.get("kept_phases_train_rows") or before.get("train_rows"),
        }
    # everything the previous network took is kept
    return {"kept_phases_seconds": total,
            "kept_phases_ruleset_version": before.get("ruleset_version"),
            "kept_phases_train_rows": before.get("train_rows")}


def _total_seconds(metrics: dict) -> float | None:
    """Training time of the shipped network: this run plus the phases it kept from its
    ``init_checkpoint`` (None when that is unknown)."""
    if "kept_phases_seconds" not in metrics:
        return metrics.get("seconds")
    kept = metrics["kept_phases_seconds"]
    return None if kept is None or metrics.get("seconds") is None else kept + metrics["seconds"]


def _training_time(cfg: dict, metrics: dict) -> str:
    threads = cfg["num_threads"]
    # one thread per run leaves the other core to a second job; two threads take both
    where = ("1 thread; another job ran on the other core" if threads == 1
             else f"{threads} threads")  # what else ran is the shipper's to add
    this = f"{(metrics.get('seconds') or 0) / 60:.1f} min on a shared 2-core CPU ({where})"
    if not cfg.get("init_checkpoint"):
        return this + "."
    phases = ", ".join(cfg.get("phases") or ())
    kept = metrics.get("kept_phases_seconds")
    kept_text = f"{kept / 60:.1f} min of training in all" if kept else "time unknown"
    rows = metrics.get("kept_phases_train_rows")
    rows_text = (f"; the kept phase was trained on {rows} sketches of an earlier, smaller version "
                 "of the dataset (so the kept branch's validation figures below include shapes it "
                 "was trained on; test sets (a) and (b) hold no training shape)"
                 if rows and rows != metrics.get("train_rows") else "")
    kept_version, version = metrics.get("kept_phases_ruleset_version"), metrics.get("ruleset_version")
    version_text = (f"; the kept phase learned from drawings of rule-set version {kept_version}, "
                    f"this run from version {version} (the same shape seeds, so the same "
                    "held-out shapes)" if kept_version and version and kept_version != version else "")
    return (f"{this} for the retrained phase(s) ({phases}); the run started from the previous "
            f"shipped network ({kept_text}, per its model card) and kept its other phase"
            f"{rows_text}{version_text}.")


def _training_settings(cfg: dict) -> str:
    """The optimizer settings of a run, for its model card; a retrain of some phases names only
    the step rates of those (the kept branch was trained as the previous card recorded)."""
    schedule = ("one-cycle, peak step rate" if cfg.get("schedule", "onecycle") == "onecycle"
                else "constant step rate")
    phases = cfg.get("phases") if cfg.get("init_checkpoint") else None
    rates = [f"{cfg['lr_' + ph]} ({ph})" for ph in ("classification", "regression")
             if not phases or ph in phases]
    kept = [ph for ph in ("classification", "regression") if phases and ph not in phases]
    return (f"AdamW, {schedule} {' / '.join(rates)}, weight decay {cfg['weight_decay']}, dropout "
            f"{cfg['dropout']}"
            + (f" (regression branch: {cfg['regression_dropout']})"
               if cfg.get("regression_dropout") is not None and "regression" not in kept else "")
            + f", batch {cfg['batch_size']}, augmentation {'on' if cfg.get('augment', True) else 'off'}"
            + (f" (mirrored drawings {_mirror_share(cfg):.0%})" if _mirror_share(cfg) else "")
            + (f", weights averaged every {cfg['average_every']} steps from epoch "
               f"{cfg.get('average_start', 0) + 1} of a phase (stochastic weight averaging; each "
               "epoch judged by the mean)" if cfg.get("average_every") else "") + ", "
            f"up to {cfg['epochs']} epochs per phase (patience {cfg['patience']}"
            + (f"; the kept {' and '.join(kept)} branch: as trained for the previous network"
               if kept else "") + "), ")


def _mirror_share(cfg: dict) -> float:
    """The share of training drawings mirrored by augmentation (0 when off)."""
    return float((cfg.get("augment_config") or {}).get("p_mirror", 0.0)) if cfg.get("augment", True) else 0.0


def _pretraining_words(network_line: str) -> str:
    """A card's network line after its input side, without the notes this card writes anew
    (the regression branch's side, the output grids)."""
    text = re.sub(r"^read by the regression branch reduced to \d+ x \d+ \(area averaging\), ", "",
                  network_line)
    return re.sub(r"^backbone output pooled to .*? \(classification branch\), ", "", text)


def _grid_note(spec: dict) -> str:
    """How each branch's backbone output is pooled, when not the default 2 x 2 of both."""
    grids = [spec.get("regression_pool") or 2, spec.get("classification_pool") or 2]
    if grids == [2, 2]:
        return ""
    return (f"backbone output pooled to {grids[0]} x {grids[0]} (regression branch) and "
            f"{grids[1]} x {grids[1]} (classification branch), ")


def drawing_options(plan: dict) -> list[str]:
    """The drawing choices of a dataset plan (its manifest's ``metadata.plan``) that change what
    its sketches look like, in words: a figure measured on such drawings is not comparable with
    one on plain drawings."""
    words = []
    if plan.get("crown_outline_p"):
        words.append(f"{100 * plan['crown_outline_p']:.0f} % of the drawings with their leaves "
                     "closed into one crown outline")
    if plan.get("frond_outline_p"):
        words.append(f"{100 * plan['frond_outline_p']:.0f} % of the palm drawings with each frond "
                     "closed into its own outline")
    return words


def _model_card(ruleset, arch, ck, metrics, ev, ds, nbytes, args) -> str:
    cfg = ck["config"]
    final = metrics.get("final", {})
    meta = ds.manifest.get("metadata", {})
    plan = meta.get("plan", {})
    lines = [
        f"# Model card: sketch -> parameters, rule set `{ruleset}`",
        "",
        f"* **Network**: {arch.replace('_', '-')} ({'thesis Fig. 2.1: separate regression and classification sub-networks' if arch == 'two_branch' else 'one shared trunk'}), "
        f"`{cfg['backbone']}` backbone, {ck['spec']['image_size']} x {ck['spec']['image_size']} input, "
        + (f"read by the regression branch reduced to {ck['spec']['regression_image_size']} x "
           f"{ck['spec']['regression_image_size']} (area averaging), "
           if ck["spec"].get("regression_image_size") else "")
        + _grid_note(ck["spec"])
        + (metrics["kept_pretraining"] if "kept_pretraining" in metrics
           else pretraining_note(cfg.get("pretrain_path"))
           if cfg.get("pretrain") == "tu-berlin" else f"pre-training: {cfg.get('pretrain', 'none')}")
        + f"; weights stored as int8 with per-channel scales ({nbytes / 1e6:.1f} MB).",
        f"* **Data**: synthetic line drawings of `{ruleset}` shapes from "
        f"`shapefam.sketch2pm.evaluate.generate_datasets` ({ds.manifest['num_shapes']} training "
        f"shapes, {len(ds)} sketches, {plan.get('variants', '?')} variant(s) per shape, "
        f"{'front view only' if plan.get('front_view_only') else 'canonical views'}"
        + "".join(f", {words}" for words in drawing_options(plan))
        + "), every image "
        "normalized by `preprocess_sketch` (the function user sketches go through). "
        "Shape seeds % 5 == 0 are held out as test set (a); test set (b) is new shapes drawn with "
        "the hand-drawn stroke style and a perspective tilt that training never used.",
        "* **Command**: data: " + "; ".join(f"`{c}`" for c in data_commands(ruleset, ck["spec"]["image_size"]))
        + f"; then `python benchmarks/sketch2pm.py --work WORK data --ruleset {ruleset} "
        f"--resample-only` (64 px copies); training: `python benchmarks/sketch2pm.py --work WORK "
        f"train --ruleset {ruleset} --arch {arch} --size {ck['spec']['image_size']}"
        + (f" --regression-size {ck['spec']['regression_image_size']}"
           if ck['spec'].get('regression_image_size') else "")
        + " --epochs "
        f"{cfg['epochs']} --patience {cfg['patience']} --batch-size {cfg['batch_size']} "
        f"--val-fraction {cfg['val_fraction']} --lr-classification {cfg['lr_classification']} "
        f"--lr-regression {cfg['lr_regression']}"
        + (f" --regression-dropout {cfg['regression_dropout']}"
           if cfg.get("regression_dropout") is not None else "")
        + (f" --regression-pool {cfg['regression_pool']}" if cfg.get("regression_pool") else "")
        + (f" --classification-pool {cfg['classification_pool']}"
           if cfg.get("classification_pool") else "")
        + (" --schedule constant" if cfg.get("schedule") == "constant" else "")
        + (" --select-classification-by top1"
           if cfg.get("select_classification_by") == "top1" else "")
        + ("" if cfg.get("augment", True) else " --no-augment")
        + (f" --mirror {_mirror_share(cfg)}" if _mirror_share(cfg) else "")
        + (f" --average-every {cfg['average_every']} --average-start {cfg.get('average_start', 0)}"
           if cfg.get("average_every") else "")
        + (" --init-from PREVIOUS_MODEL.pt --phases " + " ".join(cfg.get("phases") or ())
           if cfg.get("init_checkpoint") else "")
        + (" --pretrain-path TU_BERLIN.pt" if cfg.get("pretrain") == "tu-berlin" else "")
        + "` (equivalently `shapefam train sketch2pm` with the same options); shipping: "
        "`python benchmarks/sketch2pm.py "
        f"--work WORK ship --ruleset {ruleset} --size {ck['spec']['image_size']}`.",
        "* **Training**: " + _training_settings(cfg)
        + (f"{metrics.get('train_rows')} training / {metrics.get('val_rows')} validation sketches, "
           if metrics.get("val_rows") else
           f"{metrics.get('train_rows')} training sketches and no validation split (every "
           "epoch run, the one of lowest training loss kept; judged on the test sets below), ")
        + _training_time(cfg, metrics),
        "",
        "## Metrics",
        "",
        "| set | sketches | top-1 | top-3 | regression error |",
        "|---|---|---|---|---|",
    ]
    if metrics.get("val_rows"):
        lines.append(f"| validation (training split) | {metrics.get('val_rows')} | "
                     f"{_fmt(final.get('val_top1'))} | {_fmt(final.get('val_top3'))} | "
                     f"{_fmt(final.get('val_regression_error'))} |")
    for part, name in (("test_a", "(a) held-out shapes"), ("test_b", "(b) human-like style")):
        if part in ev:
            e = ev[part]
            lines.append(f"| {name} | {e['n']} | {_fmt(e.get('top1'))} | {_fmt(e.get('top3'))} | "
                         f"{_regr(e)} |")
    th = THESIS[ruleset]
    lines += ["", f"Thesis (its own data, AlexNet pre-trained on ImageNet, GPU): top-1 "
              f"{100 * th['top1']:.1f}%, regression error {100 * th['regression_error']:.1f}%. "
              "Issue targets: (a) top-1 >= 97%, regression error <= 1.5%; (b) top-3 >= 90%.",
              "", "Regression error: mean |predicted - true| over the applicable continuous "
              "parameters, each normalized to [0, 1] by its range (relative to the range); "
              "'visible' leaves out the parameters the sketch view cannot show "
              "(`ContinuousParameter.visible`). "
              "Top-k: the true discrete combination among the k most probable valid ones.",
              "", "Tested by `tests/sketch2pm/test_shipped_models.py` (loads the model and "
              "predicts on the bundled example sketches)."]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------------------------
# evaluation table


def outputs_in_chunks(model, images: np.ndarray, chunk: int = 256):
    """The network's output on a whole test set, a chunk at a time: one forward pass over
    20000 sketches at 160 px holds about 16 GB of activations."""
    import torch

    from shapefam.sketch2pm.networks import ModelOutput
    from shapefam.sketch2pm.train import images_to_input

    parts = []
    with torch.inference_mode():
        for i in range(0, len(images), chunk):
            parts.append(model(images_to_input(images[i:i + chunk], model.spec.image_size)))
    return ModelOutput(torch.cat([o.continuous for o in parts]),
                       [torch.cat([o.discrete[r] for o in parts]) for r in range(len(parts[0].discrete))])


def readings_in_chunks(model, images: np.ndarray, chunk: int = 256, *, regressor=None,
                       fine: np.ndarray | None = None):
    """What a user gets from the network on a whole test set, a chunk at a time: continuous
    outputs and discrete probabilities as :meth:`SketchPredictor.read` gives them (the model's
    second look included, where its checkpoint sets one). With a finer ``regressor``, ``fine``
    holds the same sketches drawn at its side, row for row."""
    import torch

    from shapefam.sketch2pm.predict import SketchPredictor
    from shapefam.sketch2pm.train import images_to_input

    pred = SketchPredictor(model, preprocess=False, regressor=regressor)
    conts, probs = [], []
    for i in range(0, len(images), chunk):
        f = None if regressor is None else images_to_input(fine[i:i + chunk], pred.regression_side)
        c, p = pred.read(images_to_input(images[i:i + chunk], model.spec.image_size), f)
        conts.append(c)
        probs.append(p)
    return (torch.cat(conts).numpy(),
            [torch.cat([p[r] for p in probs]).numpy() for r in range(len(probs[0]))])


def per_parameter_errors(rs, model, test_sets: dict, train_dir: Path) -> dict:
    """Mean |pred - true| per continuous parameter (in range units) on each test set, beside
    the error of always predicting the parameter's training mean (what a network that learned
    nothing about it would score). ``model``: the network whose regression branch is read
    (a finer regression network with its own test sets)."""
    from shapefam.sketch.shards import SketchDataset

    tr = SketchDataset(train_dir)
    tb = tr.batch(np.arange(len(tr)))
    tm = np.asarray(tb["mask"], bool)
    mean = np.array([tb["continuous"][tm[:, j], j].mean() if tm[:, j].any() else 0.5
                     for j in range(tm.shape[1])])
    out = {}
    for part, b in test_sets.items():
        pred = outputs_in_chunks(model, b["images"]).continuous.numpy()
        m = np.asarray(b["mask"], bool)
        rows = {}
        for j, p in enumerate(rs.space.continuous):
            if m[:, j].any():
                t = b["continuous"][m[:, j], j]
                rows[p.name] = {"n": int(m[:, j].sum()),
                                "error": float(np.abs(pred[m[:, j], j] - t).mean()),
                                "mean_baseline": float(np.abs(mean[j] - t).mean())}
        out[part] = rows
    return out


def cmd_eval(args) -> None:
    from shapefam.procedural import get_ruleset
    from shapefam.sketch.shards import SketchDataset
    from shapefam.sketch2pm.baselines import FeatureBaseline, cnn_features, hand_crafted_features
    from shapefam.sketch2pm.evaluate import evaluate_predictions
    from shapefam.sketch2pm.suggest import valid_combination_table
    from shapefam.sketch2pm.suggest import load_network
    from shapefam.sketch2pm.evaluate import positions_of
    from shapefam.sketch2pm.predict import regressor_beside

    import torch
    torch.set_num_threads(args.threads)
    results = _load_results()
    rows = results.setdefault("accuracy", {})
    for r in args.rulesets:
        w = work_dir(args) / r
        rs = get_ruleset(r)
        table = valid_combination_table(rs)
        visible = rs.space.visible()
        loaded: dict = {}

        def test_sets(size):
            """Test sets (first ``limit`` rows) at one image size, loaded once."""
            if size not in loaded:
                sets = {p: SketchDataset(data_dir(w, p, size)) for p in ("test_a", "test_b")
                        if (data_dir(w, p, size) / "manifest.json").is_file()}
                loaded[size] = {p: d.batch(np.arange(min(len(d), args.limit or len(d))))
                                for p, d in sets.items()}
            return loaded[size]

        def fine_images(part: str, b: dict, size: int) -> np.ndarray:
            """The sketches of test batch ``b`` drawn at ``size`` (the shipped regression
            network's side: folder PART_SIZE), row for row."""
            ds = SketchDataset(data_dir(w, part, size))
            return ds.batch(positions_of(b["shape_id"], b["variant"], ds))["images"]

        previous = rows.get(r, {})
        out = rows[r] = {}
        nets, trained_on = {}, {}
        regressor = None
        if (MODELS / r / "model.pt").is_file():  # the shipped (int8) model is what users get
            nets["two-branch CNN (ours, shipped)"] = load_network(MODELS / r / "model.pt")
            beside = regressor_beside(MODELS / r / "model.pt")
            regressor = load_network(beside) if beside is not None else None
            mj = MODELS / r / "metrics.json"
            if mj.is_file():
                trained_on["two-branch CNN (ours, shipped)"] = json.loads(mj.read_text()).get("train_rows")
        shipped_size = nets["two-branch CNN (ours, shipped)"].spec.image_size if nets else None
        from shapefam.nn.checkpoint import load_checkpoint
        for arch, run in (("two_branch", "two_branch"), ("shared", "single_cnn")):
            ck = w / "runs" / run / "checkpoints" / "best.pt"
            if ck.is_file() and not (run == "two_branch" and shipped_size == MODEL_SIZE):
                name = network_label(arch, load_checkpoint(ck)["config"], MODEL_SIZE)
                nets[name] = load_network(ck)
                mj = ck.parent.parent / "metrics.json"
                if mj.is_file():
                    trained_on[name] = json.loads(mj.read_text()).get("train_rows")
        from shapefam.sketch2pm.suggest import rank_combinations
        for name, model in nets.items():
            t0 = time.time()
            res = {}
            fine_net = regressor if name == "two-branch CNN (ours, shipped)" else None
            for p, b in test_sets(model.spec.image_size).items():
                fine = None if fine_net is None else fine_images(p, b, fine_net.spec.image_size)
                cont, probs = readings_in_chunks(model, b["images"], regressor=fine_net, fine=fine)
                combos, _ = rank_combinations(probs, table, 3)
                res[p] = evaluate_predictions(combos, cont, b, visible=visible)
            res["input_px"] = model.spec.image_size
            if getattr(model.spec, "regression_image_size", None):
                res["regression_px"] = model.spec.regression_image_size
            if fine_net is not None:
                res["regression_px"] = fine_net.spec.image_size
            if hasattr(model, "members"):  # a ClassifierEnsemble: every classifier's side
                res["classifier_px"] = [m.spec.image_size for m in model.members]
            res["train_sketches"] = trained_on.get(name)
            look = (getattr(model, "meta", None) or {}).get("second_look")
            if look:
                res["second_look"] = look
            if name == "two-branch CNN (ours, shipped)":
                reader = fine_net or model
                side = reader.spec.image_size
                out["_per_parameter"] = per_parameter_errors(rs, reader, test_sets(side),
                                                             data_dir(w, "train", side))
            out[name] = res
            log.info("%s %s: %s (%.0f s)", r, name, res, time.time() - t0)
        if args.keep_missing:  # comparison rows whose runs are not in WORK: keep, marked
            for name, res in previous.items():
                if "no pre-training" in name and name not in nets:
                    out[name] = {**res, "carried_over": True}
        if args.baselines:
            size = nets["two-branch CNN (ours, shipped)"].spec.image_size if nets else MODEL_SIZE
            test = test_sets(size)
            train = SketchDataset(data_dir(w, "train", size))
            pick = np.arange(len(train))
            if args.baseline_train and len(pick) > args.baseline_train:
                pick = np.sort(np.random.default_rng(0).choice(len(pick), args.baseline_train, replace=False))
            tb = train.batch(pick)
            feats = {"hand-crafted (HOG + distance field)": hand_crafted_features}
            if "two-branch CNN (ours, shipped)" in nets:
                m = nets["two-branch CNN (ours, shipped)"]
                feats["CNN features (ours, penultimate)"] = lambda im, m=m: cnn_features(m, im)
            for fname, fn in feats.items():
                t0 = time.time()
                ftr = fn(tb["images"])
                fte = {p: fn(b["images"]) for p, b in test.items()}
                for method in ("knn", "svm"):
                    est = FeatureBaseline(method).fit(ftr, tb["discrete"], tb["continuous"], tb["mask"], table)
                    res = {"input_px": size, "train_sketches": len(pick)}
                    for p, b in test.items():
                        combos, cont = est.predict(fte[p], k=3)
                        res[p] = evaluate_predictions(combos, cont, b, visible=visible)
                    label = ("nearest neighbour" if method == "knn" else "SVM + RBF") + f" on {fname}"
                    out[label] = res
                    log.info("%s %s: %s (%.0f s)", r, label, res, time.time() - t0)
        data_size = shipped_size or MODEL_SIZE
        out["_data"] = {p: len(b["discrete"]) for p, b in test_sets(data_size).items()}
        if (data_dir(w, "train", data_size) / "manifest.json").is_file():
            tr = SketchDataset(data_dir(w, "train", data_size))
            out["_data"]["train"] = len(tr)
            out["_data"]["train_shapes"] = tr.manifest["num_shapes"]
        test_a = data_dir(w, "test_a", data_size) / "manifest.json"
        if test_a.is_file():
            plan = json.loads(test_a.read_text()).get("metadata", {}).get("plan", {})
            out["_data"]["drawing"] = drawing_options(plan)
    results["meta"] = {"machine": platform.processor() or platform.machine(),
                       "python": platform.python_version(), "torch": torch.__version__,
                       "threads": args.threads, "limit": args.limit}
    _save_results(results)


# ---------------------------------------------------------------------------------------------
# speed


def cmd_speed(args) -> None:
    import torch

    from shapefam.procedural import get_ruleset
    from shapefam.sketch2pm.networks import BACKBONES, ModelSpec, build_model
    from shapefam.sketch2pm.predict import SketchPredictor, regressor_beside
    from shapefam.sketch2pm.suggest import Suggester, load_network, shipped_models

    torch.set_num_threads(args.threads)
    results = _load_results()
    old = results.get("speed", {})
    speed = {"rows": [r for r in old.get("rows", []) if r.get("threads") != args.threads]}
    sketches = _example_sketches()
    shipped = shipped_models()
    for r in RULESETS:
        rs = get_ruleset(r)
        sizes = tuple(len(p.values) for p in rs.space.discrete)
        variants = {}
        if r in shipped:
            # what users get (int8 graphs where they were exported), and torch on the same
            # weights; the slowest case of each: every sketch unsure, so the second look is taken
            net = load_network(shipped[r])
            beside = regressor_beside(shipped[r])  # a finer regression network, where shipped
            reg = load_network(beside) if beside is not None else None
            for backend in ("auto", "torch"):
                pred = SketchPredictor(net, backend=backend, regressor=reg)
                if backend == "torch" and variants["compact two-branch (shipped)"].backend == "torch":
                    break  # what users get is torch already (no int8 graphs)
                tag = "" if backend == "auto" else ", torch backend"
                variants[f"compact two-branch (shipped{tag})"] = pred
                if pred.second_look is not None:
                    variants[f"compact two-branch (shipped{tag}), second look at every sketch"] = \
                        SketchPredictor(net, backend=backend, regressor=reg,
                                        second_look=dataclasses.replace(pred.second_look, below=1.0))
        for backbone in ("compact", "alexnet"):
            size = MODEL_SIZE if backbone == "compact" else BACKBONES[backbone].default_image_size
            torch.manual_seed(0)
            model = build_model(ModelSpec("two_branch", backbone, rs.space.num_continuous, sizes, size)).eval()
            model.meta = {"ruleset": r}
            variants[f"{backbone} two-branch ({size} px, random weights)"] = SketchPredictor(model)
        imgs = sketches.get(r) or sketches[next(iter(sketches))]
        sugs = {name: Suggester(rs, pred, threads=args.threads) for name, pred in variants.items()}
        # the variants take turns within each repeat, so a slow spell of the shared machine
        # slows them alike and their ratios stay fair
        timings, outs = {name: [] for name in sugs}, {name: {} for name in sugs}
        for rep in range(args.repeats + 2):
            for name, sug in sugs.items():
                t = time.perf_counter()
                outs[name][rep % len(imgs)] = sug.suggest(imgs[rep % len(imgs)], k=3)
                timings[name].append(time.perf_counter() - t)
        for name, pred in variants.items():
            sug = sugs[name]
            pre = [_timed(lambda: prepare_all(pred, imgs[i % len(imgs)])) for i in range(args.repeats)]
            row = {"ruleset": r, "model": name, "threads": args.threads, "backend": pred.backend,
                   "sketch_to_top3_ms": 1000 * statistics.median(timings[name][2:]),
                   "preprocess_ms": 1000 * statistics.median(pre)}
            if ("shipped" in name and "every sketch" not in name and "torch backend" not in name
                    or "random" in name and "compact" in name and r not in shipped):
                # a shape's build time depends on what was suggested (a tree's leaf count),
                # so every example sketch's top-3 is built: the median and the slowest sketch
                per_sketch = []
                for out in outs[name].values():
                    builds = []
                    for rep in range(max(2, args.repeats // 8)):
                        t = time.perf_counter()
                        for s in out:
                            sug.build(s)
                        builds.append(time.perf_counter() - t)
                    per_sketch.append(statistics.median(builds))
                row["build_top3_ms"] = 1000 * statistics.median(per_sketch)
                row["build_top3_slowest_ms"] = 1000 * max(per_sketch)
                row["build_sketches"] = len(per_sketch)
            speed["rows"].append(row)
            log.info("%s", row)
    speed["photo"] = ([r for r in old.get("photo", []) if r.get("threads") != args.threads]
                      + _photo_speed(shipped, sketches, args.threads, args.repeats))
    results["speed"] = speed
    _save_results(results)


PHOTO_SIDE = 3000


def prepare_all(pred, image) -> None:
    """Every drawing a predictor makes of a sketch: the classifiers' and, where it has a
    finer regression network, that network's."""
    pred.prepare(image)
    if pred.regressor is not None:
        pred.prepare_regression(image)


def _photo_speed(shipped: dict, sketches: dict, threads: int, repeats: int) -> list[dict]:
    """A photo-sized sketch (an example enlarged to PHOTO_SIDE px, its strokes widened and soft
    as a photographed pen's): preparing it as shipped (area-reduced first) beside reading it at
    full size, and sketch -> top-3 with the shipped network, interleaved."""
    import cv2

    from shapefam.procedural import get_ruleset
    from shapefam.sketch2pm.predict import SketchPredictor, regressor_beside
    from shapefam.sketch2pm.preprocess import preprocess_sketch
    from shapefam.sketch2pm.suggest import Suggester, load_network

    rows = []
    for r in RULESETS:
        if r not in shipped or not sketches.get(r):
            continue
        small = sketches[r][0]
        photo = cv2.resize(small, (PHOTO_SIDE, PHOTO_SIDE), interpolation=cv2.INTER_LINEAR)
        beside = regressor_beside(shipped[r])
        pred = SketchPredictor(load_network(shipped[r]),
                               regressor=None if beside is None else load_network(beside))
        sug = Suggester(get_ruleset(r), pred, threads=threads)
        size, width = pred.spec.image_size, pred.stroke_width
        runs = {"bounded": lambda: preprocess_sketch(photo, size, stroke_width=width),
                "full size": lambda: preprocess_sketch(photo, size, stroke_width=width, bound_input=False),
                "top-3": lambda: sug.suggest(photo, k=3)}
        times = {name: [] for name in runs}
        for rep in range(repeats + 1):
            for name, fn in runs.items():
                t = _timed(fn)
                if rep:
                    times[name].append(t)
        med = {name: 1000 * statistics.median(v) for name, v in times.items()}
        rows.append({"ruleset": r, "threads": threads, "input_px": PHOTO_SIDE, "image_size": size,
                     "prepare_ms": med["bounded"], "prepare_full_size_ms": med["full size"],
                     "sketch_to_top3_ms": med["top-3"], "backend": pred.backend})
        log.info("%s", rows[-1])
    return rows


def _timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def _example_sketches() -> dict:
    from PIL import Image

    d = ROOT / "src" / "shapefam" / "data" / "examples" / "sketches"
    out = {}
    for p in sorted(d.glob("*.png")) if d.is_dir() else []:
        out.setdefault(p.name.split("_")[0], []).append(np.asarray(Image.open(p).convert("L")))
    if not out:
        import cv2
        img = np.full((400, 400), 255, np.uint8)
        cv2.ellipse(img, (200, 80), (80, 20), 0, 0, 360, 0, 3)
        cv2.polylines(img, [np.array([[120, 80], [90, 250], [150, 350], [250, 350], [310, 250],
                                      [280, 80]], np.int32).reshape(-1, 1, 2)], False, 0, 3)
        out["any"] = [img]
    return out


# ---------------------------------------------------------------------------------------------
# human sketches


def cmd_human(args) -> None:
    from shapefam.sketch2pm.human_gallery import human_gallery

    results = _load_results()
    only = getattr(args, "rulesets", None)
    summary = human_gallery(args.out, per_category=args.per_category, seed=args.seed,
                            retrieval_root=work_dir(args), rulesets=only)
    if only and "rulesets" in results.get("human", {}):
        # the other rule sets' rows stay as measured (their retrieval baseline needs their data)
        kept = {r: v for r, v in results["human"]["rulesets"].items() if r not in only}
        summary = {**summary, "rulesets": {**kept, **summary["rulesets"]}}
    results["human"] = summary
    _save_results(results)
    log.info("wrote %s", Path(args.out) / "index.html")


# ---------------------------------------------------------------------------------------------
# everything, small


def cmd_quick(args) -> None:
    """Small fresh test sets for every rule set (the same held-out seeds as the shipped models'
    data: seed % 5 == 0, and the human-like seeds), the table with baselines, and the speed."""
    for r in RULESETS:
        cmd_data(argparse.Namespace(work=args.work, ruleset=r, shapes=args.shapes,
                                    human_shapes=args.human_shapes, variants=2 if r == "trees" else 1,
                                    minutes=None, parts="train,human", resample_only=False))
    cmd_eval(argparse.Namespace(work=args.work, threads=args.threads, rulesets=list(RULESETS),
                                baselines=True, baseline_train=3000, limit=None,
                                keep_missing=False))
    cmd_speed(argparse.Namespace(work=args.work, threads=1, repeats=20))


# ---------------------------------------------------------------------------------------------
# pre-training comparison (issue 4, item 1; thesis Tables 2.2-2.4 "No pretraining" rows)

PRETRAIN_VARIANTS = {  # name -> (backbone, pretrain)
    "compact-none": ("compact", "none"),
    "compact-tu-berlin": ("compact", "tu-berlin"),
    "efficientnet-imagenet": ("efficientnet_lite0", "imagenet"),
}
# thesis Tables 2.2 (top-1), 2.3 (top-3), 2.4 (regression error), containers column; their 15
# user-study drawings per rule set and AlexNet ("our method" = pre-trained on ImageNet)
THESIS_PRETRAIN_ROWS = {
    "containers": {"No pretraining": {"top1": 0.067, "top3": 0.200, "regression_error": 0.352},
                   "Our method (AlexNet, ImageNet pre-training)":
                       {"top1": 0.533, "top3": 0.800, "regression_error": 0.127}},
    "trees": {"No pretraining": {"top1": 0.067, "top3": 0.133, "regression_error": 0.403},
              "Our method (AlexNet, ImageNet pre-training)":
                  {"top1": 0.533, "top3": 0.733, "regression_error": 0.156}},
    "jewelry": {"No pretraining": {"top1": 0.133, "top3": 0.200, "regression_error": 0.305},
                "Our method (AlexNet, ImageNet pre-training)":
                    {"top1": 0.733, "top3": 0.867, "regression_error": 0.087}},
}


def tu_berlin_checkpoint(w: Path, backbone: str, size: int, epochs: int) -> Path:
    return w / "pretraining" / f"tu_berlin_{backbone}_{size}px_{epochs}ep.pt"


def pretraining_run_dir(w: Path, ruleset: str, variant: str, size: int, epochs: int) -> Path:
    return w / ruleset / "runs" / "pretraining" / f"{variant}_{size}px_{epochs}ep"


def _same_config(run: Path, cfg) -> bool:
    """A finished run made with exactly ``cfg`` (then it is reused instead of retrained)."""
    try:
        done = json.loads((run / "metrics.json").read_text())
        old = json.loads((run / "config.json").read_text())
    except (OSError, ValueError):
        return False
    return "final" in done and (run / "checkpoints" / "best.pt").is_file() and \
        old == json.loads(json.dumps(cfg.to_dict()))


def cmd_pretraining(args) -> None:
    """Pre-train on TU-Berlin (when a variant needs it), train the rule set's network once per
    variant with the same data, epochs and seed, evaluate each on test sets (a) and (b) with
    the code ``ship`` uses, and write sketch2pm_pretraining.{json,md}. Finished runs with the
    same configuration are reused (``--force`` retrains)."""
    from shapefam.nn.checkpoint import load_checkpoint
    from shapefam.sketch2pm.config import TrainConfig
    from shapefam.sketch2pm.pretrain import PretrainConfig, pretrain_tu_berlin
    from shapefam.sketch2pm.train import train

    w = work_dir(args)
    variants = args.variants.split(",")
    unknown = set(variants) - set(PRETRAIN_VARIANTS)
    if unknown:
        raise SystemExit(f"unknown variants {sorted(unknown)}; choose from {sorted(PRETRAIN_VARIANTS)}")
    path = RESULTS / "sketch2pm_pretraining.json"
    results = json.loads(path.read_text()) if path.is_file() else {}
    results.setdefault("rows", {})
    pre = None
    if any(PRETRAIN_VARIANTS[v][1] == "tu-berlin" for v in variants):
        pre = tu_berlin_checkpoint(w, "compact", args.size, args.pretrain_epochs)
        pcfg = PretrainConfig(backbone="compact", image_size=args.size, epochs=args.pretrain_epochs,
                              seed=args.seed, num_threads=args.threads)
        if args.force or not pre.is_file() or load_checkpoint(pre)["config"] != \
                json.loads(json.dumps(asdict_(pcfg))):
            pre.parent.mkdir(parents=True, exist_ok=True)
            pretrain_tu_berlin(pcfg, pre)
        m = load_checkpoint(pre)["metrics"]
        results["tu_berlin"] = {
            "checkpoint": str(pre), "backbone": "compact", "image_size": args.size,
            "epochs": m["epochs"], "seconds": m["seconds"], "categories": m["categories"],
            "train_rows": m["train_rows"], "val_rows": m["val_rows"],
            "val_accuracy": m["epochs"][-1].get("val_accuracy"),
            "command": f"shapefam train tu-berlin --out {pre} --backbone compact --image-size "
                       f"{args.size} --epochs {args.pretrain_epochs} --threads {args.threads} "
                       f"--seed {args.seed}"}
        log.info("TU-Berlin: %s", results["tu_berlin"])
    for r in args.rulesets:
        for v in variants:
            backbone, how = PRETRAIN_VARIANTS[v]
            cfg = TrainConfig.fast(ruleset=r, backbone=backbone, architecture="two_branch",
                                   pretrain=how, pretrain_path=str(pre) if how == "tu-berlin" else None,
                                   image_size=args.size, epochs=args.epochs,
                                   patience=args.patience or args.epochs,
                                   num_threads=args.threads, seed=args.seed)
            run = pretraining_run_dir(w, r, v, args.size, args.epochs)
            if args.force or not _same_config(run, cfg):
                if run.exists():
                    shutil.rmtree(run)
                train(cfg, data_dir(w / r, "train", args.size), run)
            metrics = json.loads((run / "metrics.json").read_text())
            row = {"ruleset": r, "variant": v, "backbone": backbone, "pretrain": how,
                   "input_px": args.size, "epochs_per_phase": args.epochs,
                   "patience": cfg.patience, "seed": args.seed, "threads": args.threads,
                   "train_rows": metrics.get("train_rows"), "val_rows": metrics.get("val_rows"),
                   "train_seconds": metrics.get("seconds"), "val": metrics.get("final", {}),
                   "run": str(run),
                   "command": f"shapefam train sketch2pm --ruleset {r} --data "
                              f"{data_dir(w / r, 'train', args.size)} --out {run} --image-size "
                              f"{args.size} --backbone {backbone} --pretrain {how}"
                              + (f" --pretrain-path {pre}" if how == "tu-berlin" else "")
                              + f" --epochs {args.epochs} --patience {cfg.patience} --threads "
                              f"{args.threads} --seed {args.seed}"}
            for part in ("test_a", "test_b"):
                data = data_dir(w / r, part, args.size)
                if (data / "manifest.json").is_file():
                    row[part] = _evaluate_checkpoint(run / "checkpoints" / "best.pt", data, r)
            results["rows"][f"{r}/{v}/{args.size}px/{args.epochs}ep"] = row
            log.info("%s %s: %s", r, v, {p: row.get(p) for p in ("test_a", "test_b")})
        shipped = MODELS / r / "model.pt"
        if shipped.is_file():  # the shipped model on the same test sets, same code
            sz = json.loads((MODELS / r / "metrics.json").read_text()) if (MODELS / r / "metrics.json").is_file() else {}
            from shapefam.sketch2pm.suggest import load_network
            net = load_network(shipped)
            px = net.spec.image_size
            row = {"ruleset": r, "variant": "shipped", "input_px": px,
                   "label": shipped_label(net.meta.get("config", {})),
                   "train_rows": sz.get("train_rows"), "train_seconds": sz.get("seconds"),
                   "val": sz.get("train", {})}
            for part in ("test_a", "test_b"):
                data = data_dir(w / r, part, px)
                if (data / "manifest.json").is_file():
                    row[part] = _evaluate_checkpoint(shipped, data, r)
            results.setdefault("shipped", {})[r] = row
    results["thesis"] = THESIS_PRETRAIN_ROWS
    command = ("python benchmarks/sketch2pm.py --work WORK --threads "
               f"{args.threads} pretraining --rulesets {' '.join(args.rulesets)} "
               f"--variants {args.variants} --size {args.size} --epochs "
               f"{args.epochs} --pretrain-epochs {args.pretrain_epochs}")
    commands = results.get("meta", {}).get("commands", [])
    results["meta"] = {"machine": platform.processor() or platform.machine(),
                       "python": platform.python_version(), "work": str(w),
                       "commands": commands + [c for c in [command] if c not in commands]}
    RESULTS.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(results, indent=1, default=float))
    (RESULTS / "sketch2pm_pretraining.md").write_text(pretraining_markdown(results))


def asdict_(cfg) -> dict:
    from dataclasses import asdict
    return asdict(cfg)


def shipped_label(cfg: dict) -> str:
    """How the pre-training table names the shipped model, from its training config."""
    return (f"shipped model ({cfg.get('backbone', '?')} / {cfg.get('pretrain', '?')}, "
            f"{cfg.get('epochs', '?')} epochs per phase, patience {cfg.get('patience', '?')}, int8)")


def pretraining_markdown(results: dict) -> str:
    lines = ["# sketch2pm: pre-training comparison", "",
             "Generated by `python benchmarks/sketch2pm.py pretraining` (issue 4, item 1). Every "
             "row of one rule set and epoch budget trains the two-branch network (thesis Fig. 2.1) "
             "on the same training sketches with the same seed, epochs per phase and AdamW "
             "one-cycle settings (`TrainConfig.fast()` of the day: the containers rows date from before "
             "the regression step rate was lowered to 3e-4, so they regress at 2e-3); only the backbone and its initialisation "
             "differ. Test sets and metrics are those of `sketch2pm.md`: (a) held-out shapes, "
             "clean synthetic drawings; (b) new shapes in a hand-drawn stroke style with a "
             "perspective tilt training never used. Times: a shared 2-core CPU, 1 torch thread "
             "per run, two runs at once (noisy). Compare rows with the same epochs per phase: "
             "EfficientNet-Lite0 trains ~5-6x slower per epoch here, so it has no 12-epoch row.", ""]
    tu = results.get("tu_berlin")
    if tu:
        lines += ["## TU-Berlin sketch-classification pre-training", "",
                  f"`compact` backbone at {tu['image_size']} px, {tu['categories']} categories, "
                  f"{tu['train_rows']} training / {tu['val_rows']} validation sketches, "
                  f"{len(tu['epochs'])} epochs, {tu['seconds'] / 60:.1f} min. Validation accuracy "
                  "per epoch: " + ", ".join(f"{100 * e['val_accuracy']:.1f}%" for e in tu["epochs"]
                                            if "val_accuracy" in e)
                  + f" (chance: {100 / tu['categories']:.1f}%).", "", f"Command: `{tu['command']}`", ""]
    rows = results.get("rows", {})
    for r in RULESETS:
        mine = [v for v in rows.values() if v["ruleset"] == r]
        if not mine:
            continue
        lines += [f"## {r}", "",
                  "| backbone / pre-training | input px | epochs per phase | train min | val top-1 | (a) top-1 | (a) top-3 | (a) regr. error | (b) top-1 | (b) top-3 | (b) regr. error |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]

        def line(name, row):
            a, b = row.get("test_a", {}), row.get("test_b", {})
            secs = row.get("train_seconds")
            return (f"| {name} | {row.get('input_px', '-')} | {row.get('epochs_per_phase', '-')} | "
                    f"{'-' if secs is None else f'{secs / 60:.1f}'} | "
                    f"{_fmt(row.get('val', {}).get('val_top1'))} | {_fmt(a.get('top1'))} | "
                    f"{_fmt(a.get('top3'))} | {_fmt(a.get('regression_error'))} | "
                    f"{_fmt(b.get('top1'))} | {_fmt(b.get('top3'))} | {_fmt(b.get('regression_error'))} |")

        for row in sorted(mine, key=lambda q: (-q["epochs_per_phase"], q["variant"])):
            lines.append(line(f"{row['backbone']} / {row['pretrain']}", row))
        sh = results.get("shipped", {}).get(r)
        if sh:
            # rows written before labels were stored describe session 1's shipped model
            lines.append(line(sh.get("label", "shipped model then (compact / none, 24 epochs, "
                                          "patience 6, int8)"), sh))
        th = results.get("thesis", {}).get(r, {})
        lines += [""]
        if th:
            lines += ["Thesis, same rule set (Tables 2.2-2.4: its 15 user-study drawings, AlexNet; "
                      "not our test sets):", "",
                      "| thesis row | top-1 | top-3 | regression error |", "|---|---|---|---|"]
            lines += [f"| {k} | {_fmt(v['top1'])} | {_fmt(v['top3'])} | {_fmt(v['regression_error'])} |"
                      for k, v in th.items()]
            lines.append("")
        lines += ["Commands:", ""] + [f"* `{row['command']}`" for row in mine] + [""]
    meta = results.get("meta", {})
    if meta:
        lines += ["Reproduce (each reuses finished runs with the same configuration; "
                  "`--force` retrains):", ""] + [f"* `{c}`" for c in meta["commands"]] + [""]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------------------------
# results files


def _load_results() -> dict:
    p = RESULTS / "sketch2pm.json"
    return json.loads(p.read_text()) if p.is_file() else {}


def _save_results(results: dict) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "sketch2pm.json").write_text(json.dumps(results, indent=1, default=float))
    (RESULTS / "sketch2pm.md").write_text(markdown(results))


def markdown(results: dict) -> str:
    lines = ["# sketch2pm: sketch -> procedural parameters", "",
             "Generated by `benchmarks/sketch2pm.py`. (a) held-out 20% of the shapes (split by "
             "shape), clean synthetic line drawings; (b) new shapes drawn with a hand-drawn "
             "stroke style and a perspective tilt training never used. Top-k: the true discrete "
             "combination among the k most probable valid combinations. Regression error: mean "
             "|pred - true| of the applicable continuous parameters, normalized by each "
             "parameter's range; (visible: ...) leaves out the parameters the sketch view cannot "
             "show (`ContinuousParameter.visible`, e.g. a pendant's thickness).", ""]
    acc = results.get("accuracy", {})
    for r in RULESETS:
        if r not in acc:
            continue
        d = acc[r].get("_data", {})
        th = THESIS[r]
        lines += [f"## {r}", "",
                  f"Training set in WORK: {d.get('train', '?')} sketches ({d.get('train_shapes', '?')} "
                  "shapes; each row's own count is in its 'train sketches' column); "
                  f"test (a): {d.get('test_a', '?')}, test (b): {d.get('test_b', '?')} sketches"
                  + (f"; the sets drawn with {' and '.join(d['drawing'])}" if d.get("drawing") else "")
                  + ". "
                  f"Thesis: top-1 {100 * th['top1']:.1f}%, regression error "
                  f"{100 * th['regression_error']:.1f}%. Targets: (a) top-1 >= 97%, error <= 1.5%; "
                  "(b) top-3 >= 90%.", "",
                  "| method | input px | train sketches | (a) top-1 | (a) top-3 | (a) regr. error | (b) top-1 | (b) top-3 | (b) regr. error |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for name, res in acc[r].items():
            if name.startswith("_"):
                continue
            a, b = res.get("test_a", {}), res.get("test_b", {})
            if res.get("carried_over"):
                name += (" (measured by an earlier eval run, on the test sets of that time; "
                         "its run is not in WORK)")
            px = res.get("input_px", "-")
            if res.get("classifier_px"):
                px = " + ".join(str(v) for v in res["classifier_px"]) + " averaged"
            if res.get("regression_px"):
                px = f"{px} (regression {res['regression_px']})"
            if res.get("second_look"):
                look = res["second_look"]
                name += (f" (reads a sketch again turned by "
                         f"{', '.join(f'{a:+g}' for a in look['angles'])} degrees"
                         + (f" and zoomed by {', '.join(f'{z:g}' for z in look['zooms'])}"
                            if look.get("zooms") else "")
                         + f" where its best reading is under {look['below']:g})")
            lines.append(f"| {name} | {px} | {res.get('train_sketches') or '-'} | "
                         f"{_fmt(a.get('top1'))} | {_fmt(a.get('top3'))} | "
                         f"{_regr(a)} | {_fmt(b.get('top1'))} | "
                         f"{_fmt(b.get('top3'))} | {_regr(b)} |")
        lines.append("")
        per = acc[r].get("_per_parameter", {})
        if per.get("test_a"):
            lines += ["Per continuous parameter, shipped model: mean |pred - true| in units of "
                      "the parameter's range, beside always predicting the training mean.", "",
                      "| parameter | (a) sketches | (a) error | (a) mean baseline | (b) error | (b) mean baseline |",
                      "|---|---|---|---|---|---|"]
            pb = per.get("test_b", {})
            for name, e in per["test_a"].items():
                f = pb.get(name, {})
                lines.append(f"| {name} | {e['n']} | {_fmt(e['error'])} | {_fmt(e['mean_baseline'])} | "
                             f"{_fmt(f.get('error'))} | {_fmt(f.get('mean_baseline'))} |")
            lines.append("")
    sp = results.get("speed")
    if sp:
        lines += ["## Speed", "", "Batch 1, median over repeats, "
                  "on the shared 2-core CPU (noisy; rerun on a quiet machine). Sketch -> top-3 "
                  "includes preprocessing (crop, centre, thin, re-stroke), the network and the "
                  "ranking; backend int8: the int8 graphs run by onnxruntime, torch: the same "
                  "weights in float. Targets: <= 20 ms per sketch, top-3 meshes <= 300 ms. Meshes: the "
                  "top-3 of each bundled example sketch built, median over the sketches "
                  "(slowest sketch in brackets).", "",
                  "| rule set | model | backend | threads | sketch -> top-3 (ms) | of which preprocessing (ms) | build top-3 meshes (ms) |",
                  "|---|---|---|---|---|---|---|"]
        for row in sorted(sp["rows"], key=lambda q: (q["ruleset"], q.get("threads", 0))):
            build = f"{row['build_top3_ms']:.0f}" if "build_top3_ms" in row else "-"
            if "build_top3_slowest_ms" in row:
                build += f" ({row['build_top3_slowest_ms']:.0f})"
            lines.append(f"| {row['ruleset']} | {row['model']} | {row.get('backend', 'torch')} | "
                         f"{row.get('threads', '?')} | "
                         f"{row['sketch_to_top3_ms']:.1f} | {row['preprocess_ms']:.1f} | {build} |")
        lines.append("")
        if sp.get("photo"):
            lines += [f"Photo-sized sketches: the first example sketch enlarged to "
                      f"{PHOTO_SIDE} x {PHOTO_SIDE} px (strokes about 12 px wide and soft). "
                      "`preprocess_sketch` area-reduces an input larger than "
                      "4x the network's side and 1024 px before finding its ink, and thins a "
                      "reduced photo's wide strokes at a coarser side (`bound_input`); 'at full "
                      "size': `bound_input=False`, the same code otherwise. Same run, "
                      "interleaved; sketch -> top-3 with the shipped network.", "",
                      "| rule set | threads | network px | prepare (ms) | prepare at full size (ms) | ratio | sketch -> top-3 (ms) |",
                      "|---|---|---|---|---|---|---|"]
            for row in sp["photo"]:
                lines.append(f"| {row['ruleset']} | {row['threads']} | {row['image_size']} | "
                             f"{row['prepare_ms']:.1f} | {row['prepare_full_size_ms']:.1f} | "
                             f"{row['prepare_full_size_ms'] / row['prepare_ms']:.1f}x | "
                             f"{row['sketch_to_top3_ms']:.1f} |")
            lines.append("")
    hu = results.get("human")
    if hu:
        lines += ["## Real human sketches (TU-Berlin)", "",
                  "Agreement: symmetric chamfer distance between the normalized stroke points of "
                  "the sketch and of the suggestion's line drawing from the same view (fraction "
                  "of the image side; lower is better), best of the top 3. Baselines: 3 random "
                  "valid suggestions; 3 nearest training sketches by hand-crafted features.", "",
                  "| rule set | categories | sketches | ours top-3 | random | NN retrieval |",
                  "|---|---|---|---|---|---|"]
        for r, row in hu.get("rulesets", {}).items():
            lines.append(f"| {r} | {', '.join(row['categories'])} | {row['n']} | "
                         f"{row['ours']:.4f} | {row['random']:.4f} | {row['retrieval']:.4f} |")
        gallery = Path(hu.get("gallery", ""))
        if gallery.is_absolute() and ROOT in gallery.parents:
            gallery = gallery.relative_to(ROOT)
        lines += ["", f"Gallery: `{gallery}` (written by `python benchmarks/sketch2pm.py human`)", ""]
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", default=str(ROOT / "runs" / "sketch2pm"))
    ap.add_argument("--threads", type=int, default=1)
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("data")
    p.add_argument("--ruleset", required=True, choices=RULESETS)
    p.add_argument("--shapes", type=int, default=300)
    p.add_argument("--human-shapes", type=int, default=60)
    p.add_argument("--variants", type=int, default=1)
    p.add_argument("--minutes", type=float)
    p.add_argument("--parts", default="train,human")
    p.add_argument("--resample-only", action="store_true")
    p.set_defaults(func=cmd_data)
    p = sub.add_parser("train")
    p.add_argument("--ruleset", required=True, choices=RULESETS)
    p.add_argument("--arch", default="two_branch", choices=("two_branch", "shared"))
    p.add_argument("--epochs", type=int, default=8)
    p.add_argument("--patience", type=int, default=3)
    p.add_argument("--lr-classification", type=float, default=2e-3)
    p.add_argument("--lr-regression", type=float, default=3e-3)
    p.add_argument("--batch-size", type=int, default=32)
    p.add_argument("--val-fraction", type=float, default=0.1)
    p.add_argument("--select-classification-by", default="loss", choices=("loss", "top1"),
                   help="validation figure that picks the classifier's best epoch")
    p.add_argument("--regression-size", type=int,
                   help="side the regression branch reads (default: --size); e.g. --size 128 "
                        "--regression-size 96 --phases classification keeps a 96 px regression "
                        "branch beside a new 128 px classifier")
    p.add_argument("--pretrain-path", help="TU-Berlin backbone (shapefam train tu-berlin); default: none")
    p.add_argument("--regression-dropout", type=float, default=0.0)
    p.add_argument("--regression-pool", type=int,
                   help="output grid of the regression branch's backbone (default 2 x 2)")
    p.add_argument("--classification-pool", type=int,
                   help="output grid of the classification branch's backbone (default 2 x 2)")
    p.add_argument("--init-from", help="start from this trained network; with --phases "
                   "(default: regression) retrain only those phases")
    p.add_argument("--phases", nargs="+", choices=("classification", "regression"))
    p.add_argument("--schedule", default="onecycle", choices=("onecycle", "constant"),
                   help="step-rate schedule (constant: no warm-up, for fine-tuning with --init-from)")
    p.add_argument("--no-augment", dest="augment", action="store_false",
                   help="train on the drawings as they are (no affine, stroke or gap jitter)")
    p.add_argument("--average-every", type=int, default=0, metavar="STEPS",
                   help="stochastic weight averaging: average the weights every STEPS steps and "
                        "judge and keep each epoch by the mean (0: off)")
    p.add_argument("--average-start", type=int, default=0, metavar="EPOCH",
                   help="first epoch (0-based, per phase) whose weights join the mean")
    p.add_argument("--mirror", type=float, default=0.0,
                   help="share of training drawings mirrored left to right (rule sets whose "
                        "shapes are mirror-symmetric in distribution: those with RuleSet.mirror_sided; no built-in one yet)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--resume", action="store_true")
    p.add_argument("--size", type=int, default=MODEL_SIZE,
                   help="network input side in pixels (the data folder at that size: generated, "
                        "or a resampled copy PART_SIZE)")
    p.set_defaults(func=cmd_train)
    p = sub.add_parser("ship")
    p.add_argument("--ruleset", required=True, choices=RULESETS)
    p.add_argument("--arch", default="two_branch", choices=("two_branch", "shared"))
    p.add_argument("--size", type=int, default=MODEL_SIZE)
    p.add_argument("--ensemble-with-shipped", action="store_true",
                   help="ship the run's network together with the one shipped now (class "
                        "probabilities averaged; the run's network gives the continuous ones)")
    p.add_argument("--second-look", type=float, nargs="+", metavar="DEGREES",
                   help="store a second look at unsure sketches in the shipped model: the "
                        "classifier also reads them turned by these angles (trees: 4 -4; choose "
                        "with sketch2pm_diagnostics.py second-look on a tuning set)")
    p.add_argument("--no-int8", dest="int8", action="store_false",
                   help="ship no int8 graphs: the model runs in torch (jewelry: its int8 graphs "
                        "read test (a) 96.8 %% against torch's 97.2 %%)")
    p.add_argument("--second-look-below", type=float, default=0.95,
                   help="the best reading's probability under which a sketch is read again")
    p.set_defaults(func=cmd_ship)
    p = sub.add_parser("ship-regressor", help="ship a run's regression branch as the shipped "
                       "model's finer regression network (regression/model.pt)")
    p.add_argument("--ruleset", required=True, choices=RULESETS)
    p.add_argument("--run", required=True, help="the run folder (checkpoints/best.pt)")
    p.add_argument("--data-command", required=True, help="how its data were made (for the card)")
    p.add_argument("--train-command", required=True, help="how it was trained (for the card)")
    p.set_defaults(func=cmd_ship_regressor)
    p = sub.add_parser("measure-regressor", help="a run's regression branch beside the shipped "
                       "model on test sets (a) and (b), without shipping it")
    p.add_argument("--ruleset", required=True, choices=RULESETS)
    p.add_argument("--run", required=True, help="the run folder (checkpoints/best.pt)")
    p.set_defaults(func=cmd_measure_regressor)
    p = sub.add_parser("eval")
    p.add_argument("--rulesets", nargs="+", default=list(RULESETS))
    p.add_argument("--baselines", action="store_true")
    p.add_argument("--baseline-train", type=int, default=3000, help="cap on baseline training sketches")
    p.add_argument("--limit", type=int, help="at most this many test sketches per set")
    p.add_argument("--keep-missing", action="store_true",
                   help="keep the previous results' no-pre-training comparison rows whose runs "
                        "are not in WORK (marked as such in the table)")
    p.set_defaults(func=cmd_eval)
    p = sub.add_parser("speed")
    p.add_argument("--repeats", type=int, default=20)
    p.set_defaults(func=cmd_speed)
    p = sub.add_parser("quick", help="small data + eval with baselines + speed (a few minutes)")
    p.add_argument("--shapes", type=int, default=150)
    p.add_argument("--human-shapes", type=int, default=30)
    p.set_defaults(func=cmd_quick)
    p = sub.add_parser("pretraining", help="no / TU-Berlin / ImageNet pre-training, same data")
    p.add_argument("--rulesets", nargs="+", default=["containers"], choices=RULESETS)
    p.add_argument("--variants", default="compact-none,compact-tu-berlin,efficientnet-imagenet",
                   help=f"comma-separated, from {', '.join(PRETRAIN_VARIANTS)}")
    p.add_argument("--size", type=int, default=GENERATED_SIZE, help="network input side")
    p.add_argument("--epochs", type=int, default=12, help="epochs per phase, every variant")
    p.add_argument("--patience", type=int, help="default: --epochs (no early stop)")
    p.add_argument("--pretrain-epochs", type=int, default=5, help="TU-Berlin epochs")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--force", action="store_true", help="retrain finished runs")
    p.set_defaults(func=cmd_pretraining)
    p = sub.add_parser("human")
    p.add_argument("--out", default=str(ROOT / "out" / "sketch2pm_human"))
    p.add_argument("--per-category", type=int, default=6)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--rulesets", nargs="+", choices=RULESETS,
                   help="run only these; the other rule sets' rows in the results stay as they were")
    p.set_defaults(func=cmd_human)
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    import cv2
    cv2.setNumThreads(1)
    args.func(args)


if __name__ == "__main__":
    main()
