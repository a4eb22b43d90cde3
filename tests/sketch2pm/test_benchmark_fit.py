"""benchmarks/sketch2pm_fit.py: per-sketch records, resuming, reuse across thresholds, the table."""
import json

import numpy as np
import pytest
from benchmark_scripts import load_benchmark

from shapefam.procedural import get_ruleset
from shapefam.sketch2pm.fit import FitConfig
from shapefam.sketch2pm.suggest import Suggestion

TYPES = ["vase-solid-pedestal", "jar-solid-pedestal", "bowl-solid-pedestal"]


@pytest.fixture(scope="module")
def bench():
    return load_benchmark("sketch2pm_fit")


class FakeSuggester:
    """The network says TYPES in order with top-1 probability image[0, 0] / 255; the 'fit'
    reverses the order. Counts its fits."""

    def __init__(self):
        self.ruleset = get_ruleset("containers")
        self.fits = 0

    def suggest_prepared(self, images, k=3):
        space = self.ruleset.space
        x = np.full(space.num_continuous, 0.5)
        p1 = images[0][0, 0] / 255.0
        probs = [p1, (1 - p1) * 0.6, (1 - p1) * 0.4]
        return [[Suggestion(i + 1, probs[i], {"type": t}, {}, x.copy()) for i, t in enumerate(TYPES)]]

    def fit(self, image, net, cfg, below=1.0, prepared=False):
        assert prepared  # dataset rows are in the network's format
        if net[0].probability >= below:
            return net
        self.fits += 1
        return [Suggestion(r, s.probability, s.discrete, s.params, s.continuous_normalized, 0.01 * r)
                for r, s in enumerate(reversed(net), start=1)]


def rows(p1s, truth_type):
    space = get_ruleset("containers").space
    out = []
    for p in p1s:
        img = np.full((8, 8), 255, np.uint8)
        img[0, 0] = int(round(p * 255))
        out.append({"image": img, "discrete": np.array([space.discrete[0].index(truth_type)]),
                    "continuous": np.full(space.num_continuous, 0.6), "mask": np.ones(space.num_continuous, bool)})
    return out


def test_records_resume_and_are_reused_across_thresholds(bench, tmp_path):
    sug = FakeSuggester()
    ds = rows([0.5, 0.95, 0.6, 0.99], TYPES[2])  # the fit's first (bowl) is right
    cfg = FitConfig()
    p9 = tmp_path / "fit_records_a_from0_below0.9_evals80_margin0.2.jsonl"
    recs = bench.run_set(sug, ds, p9, cfg, 0.9, limit=2)
    assert [r["index"] for r in recs] == [0, 1] and [r["fitted"] for r in recs] == [True, False]
    assert sug.fits == 1
    recs = bench.run_set(sug, ds, p9, cfg, 0.9, limit=None)  # resumes after the first two
    assert [r["index"] for r in recs] == [0, 1, 2, 3] and sug.fits == 2
    # a higher threshold reuses the sketches that fall on the same side of it
    p99 = tmp_path / "fit_records_a_from0_below0.999_evals80_margin0.2.jsonl"
    recs = bench.run_set(sug, ds, p99, cfg, 0.999, limit=None)
    assert sug.fits == 4  # sketches 1 and 3 are fitted now; 0 and 2 come from the other file
    assert all(r["fitted"] for r in recs)
    s = bench.summarize(recs)
    assert s["n"] == 4 and s["net"]["top1"] == 0.0 and s["fit"]["top1"] == 1.0
    assert s["net"]["regression_error"] == pytest.approx(0.1)
    # a first index leaves the earlier sketches out
    recs = bench.run_set(sug, ds, tmp_path / "fit_records_a_from2_below0.9_evals80_margin0.2.jsonl",
                         cfg, 0.9, limit=None, start=2)
    assert [r["index"] for r in recs] == [2, 3]


def test_markdown_table_has_a_row_per_set(bench, tmp_path):
    sug = FakeSuggester()
    recs = bench.run_set(sug, rows([0.5, 0.95], TYPES[0]), tmp_path / "fit_records_b_from0_below0.9_evals80_margin0.2.jsonl",
                         FitConfig(), 0.9, limit=None)
    cfg = {"below": 0.9, "evaluations": 80, "steps": [0.16], "margin": 0.2, "start": {},
           "shapes": 10, "human_shapes": 2, "limit": None}
    text = bench._markdown({"rulesets": {"containers": {"b": {**bench.summarize(recs), "config": cfg}}}})
    row = [line for line in text.splitlines() if line.startswith("| containers | (b) | 2 | 1 |")]
    assert row and "| 100.0% | 50.0% |" in row[0]  # network right on both, the fit on one
    json.dumps(recs)
