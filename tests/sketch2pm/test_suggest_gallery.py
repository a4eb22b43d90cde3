"""Galleries of suggestions: bundled examples, TU-Berlin sketches, agreement summary."""
from __future__ import annotations

import json

import numpy as np
import pytest

from shapefam.sketch2pm.human_gallery import (CATEGORIES, example_sketches, human_gallery,
                                              sketch_row, suggestions_page)

from test_suggest import random_checkpoint, vase_sketch


@pytest.fixture(scope="module")
def tree_model(tmp_path_factory):
    return random_checkpoint("trees", tmp_path_factory.mktemp("m") / "trees.pt")


def test_bundled_examples_cover_every_rule_set():
    ex = example_sketches()
    assert set(ex) == set(CATEGORIES)
    assert all(len(v) >= 2 for v in ex.values())


def test_sketch_row_layout_puts_each_label_on_paper_above_its_drawing():
    from shapefam.sketch2pm.human_gallery import TILE, _label_height

    white = np.full((40, 40), 255, np.uint8)
    labels = ["1. 0.90+vase+rods", "2. 0.05+jar+panels", "3. 0.01+bowl+solid"]
    row = sketch_row(white, [white] * 3, [np.full((20, 20), 128, np.uint8)] * 3, labels)
    band = max(_label_height(t) for t in labels)
    assert band > _label_height("sketch")          # three lines need more paper than one
    assert row.shape == (2 * TILE + band, 4 * TILE, 3)
    inside = row[band:band + TILE - 1, :, :]        # the drawings' tiles, under the labels
    assert (inside[:, [c for c in range(4 * TILE) if c % TILE], :] == 255).all()  # no label ink
    heads = row[:band]
    assert all((heads[:, i * TILE + 1:(i + 1) * TILE] != 255).any() for i in range(4))


def test_a_long_suggestion_label_is_never_cut_off():
    from shapefam.sketch2pm.human_gallery import TILE, _label

    white = np.full((TILE, TILE, 3), 255, np.uint8)
    ink = lambda tile: np.argwhere((tile != 255).any(2))  # noqa: E731
    long = ink(_label(white, "1. 0.83+vase-solid-pedestal-with-a-rather-long-name+handle_two"))
    assert long[:, 1].max() < TILE - 2 and long[:, 0].max() < TILE // 2
    # one line per value: the label is taller than a single line's
    one = ink(_label(white, "sketch"))
    assert long[:, 0].max() > one[:, 0].max() + 8


def test_suggestions_page_writes_rows_and_agreement(tmp_path, tree_model):
    from PIL import Image

    items = [("trees", "example", np.asarray(Image.open(p).convert("L")))
             for p in example_sketches()["trees"][:2]]
    items.append(("trees", "blank", np.full((50, 50), 255, np.uint8)))  # skipped, not fatal
    summary = suggestions_page(items, tmp_path, title="t", models={"trees": tree_model},
                               random_pool=4)
    s = summary["rulesets"]["trees"]
    assert s["n"] == 2 and 0 <= s["ours"] <= s["ours_top1"] and s["random"] > 0
    assert np.isnan(s["retrieval"])  # no training set given
    data = json.loads((tmp_path / "agreement.json").read_text())
    assert len(data["sketches"]) == 2 and all(len(r["suggestions"]) == 3 for r in data["sketches"])
    html = (tmp_path / "index.html").read_text()
    assert html.count("<img") == 2 and "rows/trees_000.png" in html
    assert "NN retrieval" not in html and "nan" not in html  # no baseline to report
    # the backend reaches the suggesters: a network without int8 graphs cannot run as int8
    from shapefam.errors import InputError

    with pytest.raises(InputError, match="backend 'int8'"):
        suggestions_page(items[:1], tmp_path / "int8", title="t", models={"trees": tree_model},
                         random_pool=4, backend="int8")


def test_random_baseline_does_not_depend_on_sketch_order(tmp_path, tree_model):
    from PIL import Image

    items = [("trees", p.stem, np.asarray(Image.open(p).convert("L")))
             for p in example_sketches()["trees"][:2]]

    def random_scores(order, out):
        suggestions_page(order, out, title="t", models={"trees": tree_model}, random_pool=6)
        rows = json.loads((out / "agreement.json").read_text())["sketches"]
        return {r["group"]: r["random_best_of_k"] for r in rows}

    forward = random_scores(items, tmp_path / "a")
    backward = random_scores(items[::-1], tmp_path / "b")
    assert forward == backward


def test_human_gallery_on_tu_berlin_trees(tmp_path, tree_model, shared_data):
    summary = human_gallery(tmp_path, per_category=1, rulesets=["trees"],
                            models={"trees": tree_model}, data_root=shared_data)
    assert summary["rulesets"]["trees"]["categories"] == list(CATEGORIES["trees"])
    assert (tmp_path / "index.html").is_file()


def test_build_seed_redraws_the_suggestions_but_not_the_random_baseline(tmp_path, tree_model):
    from PIL import Image

    items = [("trees", p.stem, np.asarray(Image.open(p).convert("L")))
             for p in example_sketches()["trees"][:2]]

    def rows(out, **kw):
        suggestions_page(items, out, title="t", models={"trees": tree_model}, random_pool=3, **kw)
        return json.loads((out / "agreement.json").read_text())["sketches"]

    def scores(rows_, key="best_of_k"):
        return np.array([r[key] for r in rows_])

    default, zero, one = rows(tmp_path / "d"), rows(tmp_path / "0", build_seed=0), rows(tmp_path / "1", build_seed=1)
    # (scores agree to float32 rounding: the network's arithmetic may run in another order)
    assert np.allclose(scores(default), scores(zero), rtol=0, atol=1e-6)
    # the same parameters grown from another seed: another tree, another score
    picks = [[(s["discrete"], s["rank"]) for s in r["suggestions"]] for r in zero]
    assert picks == [[(s["discrete"], s["rank"]) for s in r["suggestions"]] for r in one]
    assert np.abs(scores(zero) - scores(one)).max() > 1e-4
    assert np.allclose(scores(zero, "random_best_of_k"), scores(one, "random_best_of_k"), rtol=0, atol=1e-6)
