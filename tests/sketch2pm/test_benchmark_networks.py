"""benchmarks/sketch2pm_networks.py: the regression-branch timing per input side."""
from benchmark_scripts import load_benchmark


def test_regression_sizes_times_each_side_against_the_first(capsys):
    bench = load_benchmark("sketch2pm_networks")
    rows = bench.regression_sizes([64, 128], threads=1, quick=True)
    assert [r["image_size"] for r in rows] == [64, 128]
    assert rows[0]["ratio"] == 1.0 and all(r["regression_ms_batch1"] > 0 for r in rows)
    # four times the pixels cost more than the smaller drawing (on any CPU, by a wide margin)
    assert rows[1]["ratio"] > 1.2
    bench.main(["--regression-sizes", "64", "96", "--quick", "--threads", "1"])
    assert "| 96 |" in capsys.readouterr().out
