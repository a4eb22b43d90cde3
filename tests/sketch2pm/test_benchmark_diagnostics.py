"""benchmarks/sketch2pm_diagnostics.py: the lookalikes measurement (differing ink, bounds, table)."""
import argparse
import json

import numpy as np
import pytest
from benchmark_scripts import load_benchmark


@pytest.fixture(scope="module")
def bench():
    return load_benchmark("sketch2pm_diagnostics")


def drawing(*boxes):
    img = np.full((32, 32), 255, np.uint8)
    for r0, r1, c0, c1 in boxes:
        img[r0:r1, c0:c1] = 0
    return img


def test_differing_ink_counts_only_ink_away_from_the_other_drawing(bench):
    a = drawing((10, 11, 4, 28))
    assert bench._differing_ink(a, a) == 0
    # a stroke one pixel lower is within the tolerance: the same drawing to a reader
    assert bench._differing_ink(a, drawing((11, 12, 4, 28))) == 0
    # an added 3 x 3 blob far from the stroke: its 9 pixels differ, in one direction only
    assert bench._differing_ink(a, drawing((10, 11, 4, 28), (20, 23, 10, 13))) == 9
    # no drawing at all: every ink pixel differs
    assert bench._differing_ink(a, None) == 24


def test_lookalikes_runs_the_shipped_network_and_writes_its_section(bench, tmp_path, monkeypatch):
    monkeypatch.setattr(bench, "RESULTS", tmp_path)
    args = argparse.Namespace(ruleset="jewelry", swap="decoration", shapes=3, seed=0)
    res = bench.cmd_lookalikes(args)
    assert res["shapes"] == 3 and 0.0 <= res["top1"] <= 1.0
    assert sum(b["shapes"] for b in res["bands"]) == 3
    bounds = list(res["accuracy_bounds"].values())
    # a looser notion of "alike" can only lower the best possible accuracy
    assert all(1.0 >= x >= y > 0 for x, y in zip(bounds, bounds[1:]))
    rows = [json.loads(line) for line in (tmp_path / res["rows_file"]).read_text().splitlines()]
    assert len(rows) == 3
    for r in rows:  # every other valid decoration of the outline was drawn, never the own one
        assert r["value"] not in r["alternatives"] and r["alternatives"]
        assert all(isinstance(v, int) and v >= 0 for v in r["alternatives"].values())
    text = bench.markdown({"lookalikes": {"jewelry": res}})
    assert "Can a drawing show the decoration? jewelry" in text
    assert text.count("| beads |") + text.count("| spikes |") + text.count("| loops |") + text.count("| rope |") >= 1


def test_lookalikes_refuses_an_unknown_parameter(bench):
    with pytest.raises(SystemExit, match="--swap must be one of"):
        bench.cmd_lookalikes(argparse.Namespace(ruleset="jewelry", swap="colour", shapes=1, seed=0))
