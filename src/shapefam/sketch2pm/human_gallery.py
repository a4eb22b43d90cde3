"""Real human sketches -> suggestions: an HTML gallery and an agreement score (thesis 2.4.3).

:func:`human_gallery` runs the shipped models on the TU-Berlin categories that fit each rule set
and writes, per sketch, a picture of the sketch beside its top-3 suggestions drawn from the same
(first canonical) view, with their shaded previews. The agreement of a suggestion with the sketch
is the chamfer distance of :mod:`shapefam.sketch2pm.agreement` (normalized strokes; lower is
better); per sketch we report the best of the top 3 and compare it with two baselines:

* **random** - 3 random valid parameter sets of the rule set (drawn from a fixed pool);
* **NN retrieval** - the 3 training sketches nearest to the sketch in hand-crafted features
  (:func:`shapefam.sketch2pm.baselines.hand_crafted_features`), i.e. their shapes' drawings.

:func:`run_sketch_demo` does the same for the bundled example sketches (no TU-Berlin needed) and
is what ``shapefam demo`` calls; :func:`make_example_sketches` re-creates those examples from
our own synthetic pipeline (hand-drawn stroke style, shapes never used for training).
"""
from __future__ import annotations

import json
import logging
import os
import zlib
from pathlib import Path

import cv2
import numpy as np

from shapefam.errors import InputError
from shapefam.sketch2pm.agreement import chamfer_distance
from shapefam.sketch2pm.preprocess import preprocess_sketch

log = logging.getLogger(__name__)

CATEGORIES = {
    "containers": ("vase", "cup", "wineglass", "teacup", "mug", "wine-bottle", "candle"),
    "trees": ("tree", "palm tree", "potted plant"),
    # no pendants in TU-Berlin: the closest outlines (a drop/diamond, a round ring, a star-like sun)
    "jewelry": ("diamond", "donut", "sun"),
}
EXAMPLES_DIR = Path(__file__).resolve().parent.parent / "data" / "examples" / "sketches"
TILE = 160


def example_sketches() -> dict[str, list[Path]]:
    """``{rule set: [png paths]}`` of the bundled example sketches (``<ruleset>_<n>.png``)."""
    out: dict[str, list[Path]] = {}
    for p in sorted(EXAMPLES_DIR.glob("*.png")) if EXAMPLES_DIR.is_dir() else []:
        out.setdefault(p.stem.rsplit("_", 1)[0], []).append(p)
    return out


# ---------------------------------------------------------------------------------------------
# pictures


def _tile(img: np.ndarray, size: int = TILE) -> np.ndarray:
    """A (size, size, 3) uint8 tile of an image (gray or RGB), letterboxed on white."""
    img = np.asarray(img)
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, 2)
    img = img[..., :3].astype(np.uint8)
    h, w = img.shape[:2]
    s = size / max(h, w)
    small = cv2.resize(img, (max(1, round(w * s)), max(1, round(h * s))),
                       interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR)
    out = np.full((size, size, 3), 255, np.uint8)
    y, x = (size - small.shape[0]) // 2, (size - small.shape[1]) // 2
    out[y:y + small.shape[0], x:x + small.shape[1]] = small
    return out


_FONT = cv2.FONT_HERSHEY_SIMPLEX


def _label_layout(text: str, width: int) -> tuple[list[str], float, int]:
    """The lines of ``text`` (one per ``+``-joined value), the font scale that fits the longest
    into ``width`` and the line step in pixels."""
    lines = text.split("+")
    scale = 0.4
    widest = max(cv2.getTextSize(line, _FONT, scale, 1)[0][0] for line in lines)
    scale *= min(1.0, (width - 8) / max(widest, 1))
    step = max(8, int(round(cv2.getTextSize("Ag", _FONT, scale, 1)[0][1] * 1.6)))
    return lines, scale, step


def _label_height(text: str, width: int = TILE) -> int:
    """Rows of paper a label needs above a tile."""
    lines, _, step = _label_layout(text, width)
    return 14 + (len(lines) - 1) * step + 6


def _label(tile: np.ndarray, text: str) -> np.ndarray:
    """``text`` in the top-left corner of a band of paper, one line per ``+``-joined value (a
    suggestion's discrete values), the font shrunk until the longest line fits: a label is
    never cut off."""
    out = tile.copy()
    lines, scale, step = _label_layout(text, tile.shape[1])
    for i, line in enumerate(lines):
        cv2.putText(out, line, (4, 14 + i * step), _FONT, scale, (200, 40, 40), 1, cv2.LINE_AA)
    return out


def sketch_row(sketch: np.ndarray, drawings: list[np.ndarray], previews: list[np.ndarray],
               labels: list[str]) -> np.ndarray:
    """The sketch, then per suggestion its line drawing over its preview, each drawing under
    its label on a band of paper (so no label covers a line): (2T + band, (1+k)T, 3)."""
    k = len(drawings)
    texts = ["sketch", *labels]
    band = max(_label_height(t) for t in texts)
    heads = [_label(np.full((band, TILE, 3), 255, np.uint8), t) for t in texts]
    top = [np.vstack([h, _tile(d)]) for h, d in zip(heads, [sketch, *drawings])]
    bottom = [np.full((TILE, TILE, 3), 255, np.uint8)] + [_tile(p) for p in previews]
    grid = np.vstack([np.hstack(top), np.hstack(bottom)])
    for i in range(1, k + 1):  # thin separators
        grid[:, i * TILE] = 200
    grid[band + TILE, :] = 220
    return grid


# ---------------------------------------------------------------------------------------------
# the core loop


class _Drawings:
    """Line drawings and previews of parameter sets, cached per (params, seed)."""

    def __init__(self, ruleset, size: int):
        self.rs, self.size, self._cache = ruleset, size, {}

    def get(self, params: dict, seed: int = 0, preview: bool = True):
        from shapefam.sketch2pm.suggest import line_drawing, preview_image

        key = (json.dumps(params, sort_keys=True), seed, preview)
        if key not in self._cache:
            raw = line_drawing(self.rs, params, seed, None)
            p = preview_image(self.rs, self.rs.build(params, seed), 192) if preview else None
            self._cache[key] = (preprocess_sketch(raw, self.size), p, raw)
        return self._cache[key]


def _retrieval_index(root: Path | None, ruleset: str):
    """Hand-crafted features of a training set (``root/<ruleset>/train_*``), or None."""
    if root is None:
        return None
    from shapefam.sketch.shards import SketchDataset
    from shapefam.sketch2pm.baselines import hand_crafted_features

    cands = sorted(Path(root, ruleset).glob("train_*"))
    cands = [c for c in cands if (c / "manifest.json").is_file()]
    if not cands:
        return None
    ds = SketchDataset(cands[0])
    images = ds.batch(np.arange(len(ds)))["images"]
    feats = hand_crafted_features(images)
    mu, sd = feats.mean(0), feats.std(0) + 1e-6
    return {"images": images, "features": (feats - mu) / sd, "mu": mu, "sd": sd}


def _nearest_training(index, sketch_img: np.ndarray, k: int = 3) -> list[np.ndarray]:
    from shapefam.sketch2pm.baselines import hand_crafted_features

    s = index["images"].shape[1]
    f = (hand_crafted_features(preprocess_sketch(sketch_img, s)[None]) - index["mu"]) / index["sd"]
    order = np.argsort(((index["features"] - f) ** 2).sum(1))[:k]
    return [index["images"][i] for i in order]


def suggestions_page(items: list[tuple[str, str, np.ndarray]], out_dir: str | os.PathLike, *,
                     title: str, k: int = 3, size: int = 96, retrieval_root=None,
                     random_pool: int = 24, seed: int = 0, models: dict | None = None,
                     note: str = "", build_seed: int = 0, backend: str = "auto",
                     refine: int = 0, refiners: dict | None = None) -> dict:
    """Suggestions for ``items`` = [(rule set, group name, sketch image), ...]: writes row
    pictures and ``index.html`` to ``out_dir`` and returns the agreement summary. ``backend``
    runs the networks (as in :class:`~shapefam.sketch2pm.predict.SketchPredictor`).

    ``build_seed`` is the seed each suggestion is built and drawn with (a tree's growth
    depends on it): averaging the agreement over a few tells a network's change from the
    drawings' own variation, which moves the score by about 0.001 for trees. The random
    baseline's pool stays at seed 0."""
    from shapefam.sketch2pm.suggest import Suggester
    from shapefam.viz import write_gallery_page
    from shapefam.viz.images import save_png

    out = Path(out_dir)
    (out / "rows").mkdir(parents=True, exist_ok=True)
    sections: dict[str, list] = {}
    per_rs: dict[str, dict] = {}
    records = []
    cache: dict[str, tuple] = {}
    for i, (r, group, img) in enumerate(items):
        if r not in cache:
            sug = Suggester.load(r, (models or {}).get(r), backend=backend)
            draw = _Drawings(sug.ruleset, size)
            pool_rng = np.random.default_rng([seed, 0xBA5E])
            pool = []
            for _ in range(random_pool):  # random baseline: valid random shapes
                try:
                    pool.append(draw.get(sug.ruleset.sample(pool_rng), 0, preview=False)[0])
                except InputError:
                    continue
            cache[r] = (sug, draw, pool, _retrieval_index(Path(retrieval_root) if retrieval_root else None, r))
        sug, draw, pool, index = cache[r]
        try:
            sketch = preprocess_sketch(img, size)
        except InputError as exc:
            log.warning("%s/%s sketch %d skipped: %s", r, group, i, exc)
            continue
        suggestions = sug.suggest(img, k)
        if refine:
            suggestions = sug.refine(img, suggestions, refine, refiner=(refiners or {}).get(r))
        drawings, previews, labels, scores = [], [], [], []
        for s in suggestions:
            d, p, raw = draw.get(s.params, build_seed)
            drawings.append(raw)
            previews.append(p)
            scores.append(chamfer_distance(sketch, d))
            labels.append(f"{s.rank}. {s.probability:.2f}+" + "+".join(s.discrete.values()))
        # the random baseline's picks depend on the sketch only, not on what ran before it
        pick = np.random.default_rng([seed, zlib.crc32(sketch.tobytes())])
        rand = [chamfer_distance(sketch, pool[j]) for j in pick.choice(len(pool), min(k, len(pool)), replace=False)]
        retr = ([chamfer_distance(sketch, preprocess_sketch(t, size)) for t in _nearest_training(index, img, k)]
                if index is not None else [])
        row = sketch_row(img, drawings, previews, labels)
        path = save_png(out / "rows" / f"{r}_{i:03d}.png", row)
        caption = (f"{group}: " + "; ".join(f"{s.rank}. {', '.join(f'{k_}={v}' for k_, v in s.discrete.items())} "
                                            f"(p={s.probability:.2f}, chamfer {c:.3f})"
                                            for s, c in zip(suggestions, scores)))
        sections.setdefault(f"{r}: {group}", []).append((str(path), caption))
        rec = {"ruleset": r, "group": group, "best_of_k": min(scores), "top1": scores[0],
               "random_best_of_k": min(rand), "retrieval_best_of_k": min(retr) if retr else None,
               "suggestions": [s.to_dict() for s in suggestions], "row": path.name}
        records.append(rec)
        agg = per_rs.setdefault(r, {"categories": [], "ours": [], "ours_top1": [], "random": [], "retrieval": []})
        if group not in agg["categories"]:
            agg["categories"].append(group)
        agg["ours"].append(rec["best_of_k"])
        agg["ours_top1"].append(rec["top1"])
        agg["random"].append(rec["random_best_of_k"])
        if retr:
            agg["retrieval"].append(rec["retrieval_best_of_k"])
    summary = {"rulesets": {r: {"categories": a["categories"], "n": len(a["ours"]),
                                "ours": float(np.mean(a["ours"])), "ours_top1": float(np.mean(a["ours_top1"])),
                                "random": float(np.mean(a["random"])),
                                "retrieval": float(np.mean(a["retrieval"])) if a["retrieval"] else float("nan"),
                                "ours_beats_random": float(np.mean(np.array(a["ours"]) < np.array(a["random"])))}
                            for r, a in per_rs.items()}}
    # without training sketches to retrieve from (the demo) there is no retrieval baseline
    lines = [f"{r}: ours {v['ours']:.3f} (top-1 {v['ours_top1']:.3f}), random {v['random']:.3f}"
             + (f", NN retrieval {v['retrieval']:.3f}" if np.isfinite(v["retrieval"]) else "")
             + f" over {v['n']} sketches"
             for r, v in summary["rulesets"].items()]
    page = write_gallery_page(out / "index.html", title, list(sections.items()),
                              note=(note + " Agreement (chamfer distance of normalized strokes, "
                                    "fraction of the side, best of top 3; lower is better): "
                                    + "; ".join(lines) + "."))
    summary["gallery"] = str(page)
    (out / "agreement.json").write_text(json.dumps({"summary": summary, "sketches": records},
                                                   indent=1, default=float))
    return summary


def human_gallery(out_dir: str | os.PathLike, *, per_category: int = 6, seed: int = 0,
                  data_root=None, retrieval_root=None, rulesets=None, models=None,
                  build_seed: int = 0, backend: str = "auto", refine: int = 0,
                  refiners: dict | None = None) -> dict:
    """Run the shipped models on TU-Berlin sketches of the categories in :data:`CATEGORIES`
    (``per_category`` random sketches each) and write ``out_dir/index.html``; ``build_seed``
    ``backend``, ``refine`` and ``refiners`` as in :func:`suggestions_page`."""
    from shapefam.datasets import tu_berlin
    from shapefam.sketch2pm.suggest import shipped_models

    ds = tu_berlin(data_root)
    available = set(models or {}) | set(shipped_models())
    items = []
    for r in rulesets or CATEGORIES:
        if r not in available:
            log.warning("no model for %s: skipped", r)
            continue
        for cat in CATEGORIES[r]:
            if cat not in ds:
                log.warning("TU-Berlin has no category %r", cat)
                continue
            n = ds.count(cat)
            # one generator per category: the same sketches whichever rule sets run
            rng = np.random.default_rng([seed, zlib.crc32(f"{r}/{cat}".encode())])
            for j in sorted(rng.choice(n, min(per_category, n), replace=False)):
                items.append((r, cat, ds.image(cat, int(j))))
    if not items:
        raise InputError("no sketches to run (no models or no matching categories)")
    return suggestions_page(items, out_dir, title="Human sketches (TU-Berlin) -> shape suggestions",
                            retrieval_root=retrieval_root, seed=seed, models=models,
                            build_seed=build_seed, backend=backend, refine=refine,
                            refiners=refiners,
                            note="Each row: a TU-Berlin sketch, then the top-3 suggestions as line "
                                 "drawings from the same view (top) and shaded previews (bottom).")


def run_sketch_demo(out_dir: str | os.PathLike, *, k: int = 3, models: dict | None = None) -> Path:
    """The sketch-to-shape demo on the bundled example sketches with the shipped models:
    writes ``out_dir/index.html`` (each sketch beside its top-3 suggestions) and returns it."""
    from PIL import Image

    examples = example_sketches()
    if not examples:
        raise InputError("no bundled example sketches", path=EXAMPLES_DIR)
    items = [(r, p.stem, np.asarray(Image.open(p).convert("L")))
             for r, paths in examples.items() for p in paths]
    summary = suggestions_page(items, out_dir, title="shapefam: sketch -> shape suggestions", k=k,
                               models=models, random_pool=8,
                               note="Bundled example sketches (drawn by shapefam's synthetic "
                                    "pipeline with a hand-drawn stroke style, from shapes never "
                                    "used in training) and the top-3 suggestions of the shipped "
                                    "models: line drawing from the same view over a shaded "
                                    "preview.")
    return Path(summary["gallery"])


def make_example_sketches(out_dir: str | os.PathLike = EXAMPLES_DIR, per_ruleset: int = 3,
                          size: int = 256, rulesets=None) -> list[Path]:
    """Draw the bundled example sketches: shapes of seeds never used for training, drawn with
    the hand-drawn stroke style (``<ruleset>_<n>.png``, ``size`` pixels, beside a JSON of the
    rule set version and parameters they were drawn from). ``rulesets`` limits which."""
    from shapefam.procedural import get_ruleset
    from shapefam.sketch.synthetic import SketchConfig, SketchGenerator
    from shapefam.sketch2pm.suggest import FrontView
    from shapefam.viz.images import save_png

    out = Path(out_dir)
    paths = []
    for r in CATEGORIES if rulesets is None else rulesets:
        rs = get_ruleset(r)
        gen = SketchGenerator(FrontView(rs), SketchConfig(image_size=size, render_size=max(size, 256),
                                                          line_width=2.0, variants_per_shape=1,
                                                          style_strength=0.8))
        rng = np.random.default_rng([2_000_000, len(r)])
        n = 0
        while n < per_ruleset:
            seed = 2_000_000 + int(rng.integers(1 << 20))
            params = rs.sample(np.random.default_rng(seed))
            sketches = gen.sketches(params, seed=seed)
            if not sketches:
                continue
            n += 1
            paths.append(save_png(out / f"{r}_{n}.png", sketches[0].image))
            meta = out / f"{r}_{n}.json"
            meta.write_text(json.dumps({"ruleset": r, "ruleset_version": rs.version, "seed": seed,
                                        "params": params}, indent=1))
    return paths
