"""Fitting suggestions to the sketch (analysis by synthesis): the drawings, the search, re-ranking."""
from __future__ import annotations

import json

import numpy as np
import pytest

from shapefam.errors import InputError
from shapefam.procedural import get_ruleset
from shapefam.sketch2pm.fit import FitConfig, SketchDrawer, SketchFitter, sketch_views
from shapefam.sketch2pm.suggest import Suggester, Suggestion, line_drawing


@pytest.fixture(scope="module")
def containers():
    return get_ruleset("containers")


def vase_params(rs, **overrides):
    p = rs.sample(np.random.default_rng(7), {"type": "vase-solid-pedestal"})
    # no handles: a rotationally symmetric shape (one view), fast to draw
    p.update({"handle_count": 0.0, **overrides})
    return rs.space.validate(p)


def test_drawer_draws_like_the_training_pipeline(containers):
    p = vase_params(containers)
    # at 96 px both draw at 192 px before normalizing (the datasets draw at twice the size)
    ours = SketchDrawer(containers, 96).draw(p)
    assert len(ours) == 1  # rotationally symmetric: one canonical view
    assert np.array_equal(ours[0], line_drawing(containers, p, size=96))


def test_suggestions_draw_palms_with_frond_outlines():
    from shapefam.sketch.synthetic import SketchConfig, SketchGenerator
    from shapefam.sketch2pm.preprocess import preprocess_sketch

    trees = get_ruleset("trees")
    plain = SketchGenerator(trees, SketchConfig(image_size=192, render_size=256, variants_per_shape=1))
    for family, palm in (("palm", True), ("oak", False)):
        p = trees.sample(np.random.default_rng(5), {"family": family})
        ours = line_drawing(trees, p, seed=5, size=96)
        assert np.array_equal(ours, preprocess_sketch(plain.sketches(p, seed=5)[0].image, 96)) != palm
        # the fit draws what the suggestion's preview shows
        assert np.array_equal(SketchDrawer(trees, 96).draw(p, seed=5)[0], ours)


def test_fit_lowers_the_distance_and_moves_only_free_parameters(containers):
    space = containers.space
    truth = vase_params(containers)
    sketch = SketchDrawer(containers, 64).draw(truth)[0]
    start = space.normalize(truth)
    i = [p.name for p in space.continuous].index("belly_radius")
    start[i] = min(1.0, start[i] + 0.3)
    fitter = SketchFitter(containers, 64, FitConfig(steps=(0.1, 0.05), max_evaluations=30))
    r = fitter.fit(sketch, {"type": truth["type"]}, start)
    assert r.evaluations <= 30
    assert r.distance <= r.start_distance and r.start_distance > 0
    assert all(b <= a for a, b in zip(r.history, r.history[1:]))
    frozen = ~(space.mask(truth) & space.visible())
    assert np.array_equal(r.normalized[frozen], np.clip(start, 0, 1)[frozen])
    assert abs(r.normalized[i] - space.normalize(truth)[i]) < 0.3  # moved toward the truth
    assert space.validate(r.params) == r.params and r.params["type"] == truth["type"]


def test_rerank_puts_the_drawn_combination_first(containers):
    space = containers.space
    truth = vase_params(containers)
    sketch = SketchDrawer(containers, 64).draw(truth)[0]
    x = space.normalize(truth)
    wrong = {"type": "bowl-panels-koch"}
    suggestions = [Suggestion(1, 0.7, wrong, space.validate(space.denormalize(x, wrong)), x.copy()),
                   Suggestion(2, 0.3, {"type": truth["type"]}, truth, x.copy())]
    fitter = SketchFitter(containers, 64, FitConfig(max_evaluations=1))
    ranked = fitter.rerank(sketch, suggestions)
    assert [s.discrete["type"] for s, _ in ranked] == [truth["type"], "bowl-panels-koch"]
    assert [s.rank for s, _ in ranked] == [1, 2]
    assert ranked[0][0].drawing_distance == 0.0 < ranked[1][0].drawing_distance
    assert ranked[0][0].probability == 0.3  # the network's probability is kept
    assert "drawing_distance" in json.loads(json.dumps(ranked[0][0].to_dict()))


def test_suggester_fits_only_below_the_threshold(tmp_path, containers):
    from test_suggest import random_checkpoint

    s = Suggester.load("containers", random_checkpoint("containers", tmp_path / "m.pt"))
    p = vase_params(containers)
    sketch = line_drawing(containers, p, size=96)
    sug = s.suggest(sketch, k=2)
    assert s.fit(sketch, sug, FitConfig(max_evaluations=1), below=0.0) == sug  # never below 0
    fitted = s.fit(sketch, sug, FitConfig(max_evaluations=1, switch_margin=0.0))
    assert sorted(f.discrete["type"] for f in fitted) == sorted(x.discrete["type"] for x in sug)
    assert fitted[0].drawing_distance <= fitted[1].drawing_distance


@pytest.mark.parametrize("distances, margin, order", [
    ((0.010, 0.007, 0.009), 0.2, [1, 2, 0]),   # 30 % nearer: all by distance
    ((0.010, 0.009, 0.008), 0.2, [0, 2, 1]),   # 20 % is not clearly nearer: the first stays
    ((0.010, 0.009, 0.008), 0.0, [2, 1, 0]),   # no margin: plain order by distance
])
def test_rerank_keeps_the_first_unless_another_is_clearly_nearer(containers, distances, margin, order):
    from shapefam.sketch2pm.fit import FitResult

    space = containers.space
    p = vase_params(containers)
    x = space.normalize(p)
    types = ["vase-solid-pedestal", "jar-solid-pedestal", "bowl-solid-pedestal"]
    sug = [Suggestion(i + 1, 0.5 - 0.1 * i, {"type": t}, space.validate({**p, "type": t}), x.copy())
           for i, t in enumerate(types)]
    fitter = SketchFitter(containers, 64, FitConfig(switch_margin=margin))
    by_type = dict(zip(types, distances))
    fitter.fit = lambda image, discrete, start, seed=0: FitResult(
        space.validate({**p, **discrete}), start, by_type[discrete["type"]], 0.02, 0, 1)
    ranked = fitter.rerank(SketchDrawer(containers, 64).draw(p)[0], sug)
    assert [s.discrete["type"] for s, _ in ranked] == [types[i] for i in order]
    assert [s.rank for s, _ in ranked] == [1, 2, 3]


def test_views_and_bad_input(containers):
    assert sketch_views(get_ruleset("jewelry")) == [0] and sketch_views(containers) is None
    fitter = SketchFitter(containers, 64, FitConfig(max_evaluations=1))
    p = vase_params(containers)
    x = containers.space.normalize(p)
    with pytest.raises(InputError, match="no strokes|blank|empty"):
        fitter.fit(np.full((64, 64), 255, np.uint8), {"type": p["type"]}, x)
    with pytest.raises(InputError, match="start"):
        fitter.fit(SketchDrawer(containers, 64).draw(p)[0], {"type": p["type"]}, x[:3])
    with pytest.raises(InputError, match="steps"):
        FitConfig(steps=(0.0,))
    with pytest.raises(InputError, match="max_evaluations"):
        FitConfig(max_evaluations=0)
    with pytest.raises(InputError, match="switch_margin"):
        FitConfig(switch_margin=1.0)


def test_cli_suggest_fit(tmp_path, containers, capsys):
    from PIL import Image
    from test_suggest import random_checkpoint

    from shapefam.cli.main import main

    model = random_checkpoint("containers", tmp_path / "m.pt")
    Image.fromarray(SketchDrawer(containers, 96).draw(vase_params(containers))[0]).save(tmp_path / "v.png")
    rc = main(["suggest", str(tmp_path / "v.png"), "--ruleset", "containers", "-k", "2", "--out",
               str(tmp_path / "out"), "--model", str(model), "--formats", "obj", "--fit", "1"])
    assert rc == 0 and "drawing distance" in capsys.readouterr().out
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["fit"]["applied"] and summary["fit"]["max_evaluations"] == 1
    assert summary["fit"]["switch_margin"] == FitConfig().switch_margin
    d = [e["drawing_distance"] for e in summary["suggestions"]]
    assert all(v > 0 for v in d) and [e["rank"] for e in summary["suggestions"]] == [1, 2]
    assert main(["suggest", str(tmp_path / "v.png"), "--ruleset", "containers", "--out",
                 str(tmp_path / "o2"), "--model", str(model), "--fit", "-1"]) == 2
    assert "--fit" in capsys.readouterr().err


def test_ray_caster_draws_the_same_lines(containers):
    # the web app fits from pool threads, where only the ray-caster backend can render
    p = vase_params(containers, handle_count=2.0)
    egl = SketchDrawer(containers, 64).draw(p)
    embree = SketchDrawer(containers, 64, backend="embree").draw(p)
    assert len(egl) == len(embree) == 3
    for a, b in zip(egl, embree):
        assert (a == b).mean() > 0.995


def test_fitting_trees_warns_that_it_measured_worse(tmp_path, caplog):
    from test_suggest import random_checkpoint

    s = Suggester.load("trees", random_checkpoint("trees", tmp_path / "t.pt"))
    img = np.full((64, 64), 255, np.uint8)
    img[10:54, 30:34] = 0
    sug = s.suggest(img, k=1)
    with caplog.at_level("WARNING"):
        assert s.fit(img, sug, FitConfig(max_evaluations=1), below=0.0) == sug  # not fitted
    assert "no better" not in caplog.text
    with caplog.at_level("WARNING"):
        fitted = s.fit(img, sug, FitConfig(max_evaluations=1))
    assert "no better than the network" in caplog.text and fitted[0].drawing_distance is not None
