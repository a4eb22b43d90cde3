"""The models shipped in shapefam/data/models: small, documented, loadable, and they suggest
valid, buildable shapes for the bundled example sketches right after set-up."""
from __future__ import annotations

import json

import numpy as np
import pytest

from shapefam.sketch2pm.human_gallery import example_sketches
from shapefam.sketch2pm.suggest import MODEL_FILE, MODELS_DIR, Suggester, shipped_models

RULESETS = ("containers", "jewelry", "trees")


def test_every_rule_set_has_a_small_documented_model():
    models = shipped_models()
    assert set(models) == set(RULESETS)
    for r, path in models.items():
        assert path == MODELS_DIR / r / MODEL_FILE
        assert path.stat().st_size < 8_000_000
        card = (path.parent / "MODEL_CARD.md").read_text()
        for section in ("**Data**", "**Command**", "**Training**", "## Metrics", "(a) held-out"):
            assert section in card, (r, section)
        metrics = json.loads((path.parent / "metrics.json").read_text())
        assert 0 <= metrics["test"]["test_a"]["top1"] <= metrics["test"]["test_a"]["top3"] <= 1


@pytest.mark.parametrize("ruleset", RULESETS)
def test_shipped_model_suggests_for_bundled_examples(ruleset):
    from PIL import Image

    s = Suggester.load(ruleset)
    assert s.predictor.meta["ruleset"] == ruleset
    # a rule set whose parameters change (a new version) needs its model retrained
    assert str(s.predictor.meta["ruleset_version"]) == str(s.ruleset.version)
    paths = example_sketches()[ruleset]
    for p in paths:  # the bundled examples are drawings of the current rule set's shapes
        drawn_from = json.loads(p.with_suffix(".json").read_text())
        assert str(drawn_from["ruleset_version"]) == str(s.ruleset.version), p.name
        assert s.ruleset.space.validate(drawn_from["params"]) == drawn_from["params"]
    images = [np.asarray(Image.open(p)) for p in paths]
    batch = s.suggest_many(images, k=3)
    for img, out in zip(images, batch):
        assert [x.rank for x in out] == [1, 2, 3]
        assert len({tuple(x.discrete.values()) for x in out}) == 3
        assert s.ruleset.space.validate(out[0].params) == out[0].params
        # the batch path and the single-sketch path agree
        single = s.suggest(img, k=3)
        assert [x.discrete for x in single] == [x.discrete for x in out]
        np.testing.assert_allclose(single[0].continuous_normalized, out[0].continuous_normalized,
                                   atol=1e-5)
    shape = s.build(batch[0][0])
    assert len(shape.mesh.faces) > 0


def test_shipped_refiners_load_and_keep_suggestions_valid():
    from PIL import Image

    from shapefam.sketch2pm.refine import load_refiner

    refiners = sorted(MODELS_DIR.glob("*/refiner.pt"))
    assert refiners, "no refiner shipped"
    for path in refiners:
        assert path.stat().st_size < 8_000_000
        assert "## Refiner" in (path.parent / "MODEL_CARD.md").read_text()
        ruleset = path.parent.name
        net = load_refiner(path)
        s = Suggester.load(ruleset)
        assert net.spec.ruleset == ruleset
        assert net.spec.num_continuous == s.ruleset.space.num_continuous
        for p in example_sketches()[ruleset]:
            img = np.asarray(Image.open(p))
            first = s.suggest(img, k=1)
            refined = s.refine(img, first, 2)  # the shipped refiner by default
            assert refined[0].discrete == first[0].discrete
            assert s.ruleset.space.validate(refined[0].params) == refined[0].params
            assert len(s.build(refined[0]).mesh.faces) > 0


def test_a_rule_set_without_a_shipped_refiner_says_which_have_one():
    from shapefam.errors import InputError
    from shapefam.sketch2pm.refine import shipped_refiner

    shipped = sorted(p.parent.name for p in MODELS_DIR.glob("*/refiner.pt"))
    missing = [r for r in ("containers", "jewelry", "trees") if r not in shipped]
    for ruleset in missing:
        with pytest.raises(InputError, match=f"shipped for: {', '.join(shipped)}"):
            shipped_refiner(ruleset)
