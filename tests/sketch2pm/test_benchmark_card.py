"""The model card's training sentence (benchmarks/sketch2pm.py) names what a retrain kept."""
import pytest
from benchmark_scripts import load_benchmark


@pytest.fixture(scope="module")
def bench():
    return load_benchmark("sketch2pm")


CFG = {"num_threads": 1, "init_checkpoint": "prev.pt", "phases": ["regression"]}


def test_card_names_the_kept_phase_rule_set_version_when_it_differs(bench):
    text = bench._training_time(CFG, {"seconds": 600, "kept_phases_seconds": 1200,
                                      "kept_phases_ruleset_version": "2", "ruleset_version": "3"})
    assert "rule-set version 2" in text and "version 3" in text
    assert "10.0 min" in text and "20.0 min of training in all" in text


def test_card_is_silent_on_versions_when_they_agree_or_are_unknown(bench):
    for kept, now in (("3", "3"), (None, "3"), ("2", None)):
        text = bench._training_time(CFG, {"seconds": 600, "kept_phases_seconds": 1200,
                                          "kept_phases_ruleset_version": kept,
                                          "ruleset_version": now})
        assert "rule-set version" not in text


def test_card_of_a_fresh_run_has_no_kept_phase(bench):
    text = bench._training_time({"num_threads": 1}, {"seconds": 90})
    assert text.endswith(".") and "kept" not in text
