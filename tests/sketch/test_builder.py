"""The sharded dataset builder: content, resume after a kill, Dask, stats."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from shapefam.errors import InputError
from shapefam.parallel import SerialExecutor
from shapefam.procedural import get_ruleset
from shapefam.sketch.builder import BuildConfig, BuildInterrupted, build_dataset, dataset_stats
from shapefam.sketch.shards import SketchDataset, read_manifest, sha256_file
from shapefam.sketch.synthetic import SketchConfig, SketchGenerator

SMALL = SketchConfig(image_size=64, render_size=128, line_width=1.5)


def _check_complete(directory, n_shapes, variants=4):
    ds = SketchDataset(directory, verify=True)          # every shard's SHA-256 checks out
    m = read_manifest(directory)
    ids = ds.shape_id
    assert sorted(np.unique(ids)) == list(range(n_shapes))
    # no duplicate: each (shape, variant) once; all rows of a shape in one shard
    pairs = list(zip(ids.tolist(), ds.variant.tolist()))
    assert len(pairs) == len(set(pairs)) == n_shapes * variants
    seen = {}
    for e in m["shards"]:
        assert sha256_file(Path(directory) / e["file"]) == e["sha256"]
    for k, sh in enumerate(ds._shards):
        for sid in np.unique(ids[sh.start:sh.start + sh.rows]):
            assert seen.setdefault(int(sid), k) == k
    return ds


def test_build_interrupted_then_resumed(tmp_path):
    cfg = BuildConfig("trees", 10, seed=3, sketch=SMALL, redundancy_factor=0.0, shard_size=8, chunk_size=2)
    with pytest.raises(BuildInterrupted):
        build_dataset(tmp_path, cfg, executor=SerialExecutor(), stop_after_shards=1)
    m = read_manifest(tmp_path)
    assert len(m["shards"]) == 1 and 0 < m["num_shapes"] < 10
    assert not json.loads((tmp_path / "build.json").read_text())["complete"]
    info = build_dataset(tmp_path, cfg, executor=SerialExecutor())
    assert info["complete"] and info["runs"] == 2 and info["num_shapes"] == 10
    ds = _check_complete(tmp_path, 10)
    # rows hold what the generator draws for the planned parameters and seed (deterministic)
    rs = get_ruleset("trees")
    row = ds.provenance(0)
    assert row["ruleset_version"] == rs.version and row["variant"] == ds.variant[0]
    again = {sk.variant.name: sk.image for sk in SketchGenerator(rs, SMALL).sketches(row["params"], row["seed"])}
    np.testing.assert_array_equal(ds[0]["image"], again[ds.variant[0]])
    np.testing.assert_allclose(ds.continuous[0], rs.space.normalize(row["params"]), atol=1e-6)
    np.testing.assert_array_equal(ds.mask[0], rs.space.mask(row["params"]))
    # a third run has nothing to do; other settings in the same folder are refused
    assert build_dataset(tmp_path, cfg, executor=SerialExecutor())["num_rows"] == 40
    with pytest.raises(InputError):
        build_dataset(tmp_path, BuildConfig("trees", 11, seed=3, sketch=SMALL, redundancy_factor=0.0),
                      executor=SerialExecutor())
    rows = dict(dataset_stats(tmp_path))
    assert rows["# training shapes"] == "10" and rows["# training sketches"] == "40"
    assert rows["# continuous parameters"] == "20" and rows["# discrete parameters"] == "1"
    assert rows["# discrete parameter values/classes"] == "34/34"


def test_cli_build_killed_and_rerun(tmp_path):
    out = tmp_path / "ds"
    cmd = [sys.executable, "-m", "shapefam.cli.main", "-q", "dataset", "build", "--ruleset", "trees",
           "--shapes", "16", "--out", str(out), "--workers", "0", "--shard-size", "8", "--chunk-size", "2",
           "--image-size", "64"]
    env = {**os.environ, "SHAPEFAM_PROGRESS": "0"}
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.time() + 120
        while time.time() < deadline and proc.poll() is None:
            if (out / "manifest.json").is_file() and read_manifest(out)["shards"]:
                break
            time.sleep(0.05)
        killed = proc.poll() is None
        if killed:
            proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert killed, "the build finished before it could be killed"
    assert read_manifest(out)["num_shapes"] < 16
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    _check_complete(out, 16)
    stats = subprocess.run([sys.executable, "-m", "shapefam.cli.main", "dataset", "stats", str(out)],
                           capture_output=True, text=True, timeout=60)
    assert stats.returncode == 0 and "# training sketches" in stats.stdout and "64" in stats.stdout


def test_build_on_a_dask_cluster(tmp_path):
    distributed = pytest.importorskip("distributed")
    from shapefam.parallel import DaskExecutor

    cfg = BuildConfig("trees", 4, seed=1, sketch=SMALL, redundancy_factor=0.0, chunk_size=1)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        with DaskExecutor(cluster.scheduler_address) as ex:
            info = build_dataset(tmp_path, cfg, executor=ex)
    assert info["executor"] == "dask" and info["complete"]
    _check_complete(tmp_path, 4)


def test_a_failing_shape_is_reported_not_fatal():
    from shapefam.sketch.builder import _sketch_chunk

    rs = get_ruleset("trees")
    good = {"shape_id": 0, "params": rs.sample(0), "seed": 0}
    bad = {"shape_id": 1, "params": {**rs.sample(1), "family": "no-such-family"}, "seed": 0}
    out = _sketch_chunk(("trees", SMALL.to_dict(), [good, bad]))
    assert [sid for sid, _, _ in out] == [0, 1]
    assert len(out[0][1]) == 4 and out[0][2] is None
    assert out[1][1] == [] and "no-such-family" in out[1][2]


def test_training_on_a_built_set_warns_that_its_drawings_are_not_prepared(tmp_path, caplog):
    from shapefam.sketch2pm.config import TrainConfig
    from shapefam.sketch2pm.train import train

    build_dataset(tmp_path / "data", BuildConfig("trees", 6, seed=0, sketch=SMALL, redundancy_factor=0.0),
                  executor=SerialExecutor())
    cfg = TrainConfig.fast(ruleset="trees", image_size=32, hidden=(8,), epochs=1, batch_size=4,
                           num_threads=1, val_fraction=0.0)
    with caplog.at_level("WARNING", logger="shapefam.sketch2pm.train"):
        train(cfg, tmp_path / "data", tmp_path / "run")
    assert any("dataset build" in r.getMessage() and "resample_dataset" in r.getMessage()
               for r in caplog.records)
    # the prepared copy the warning names trains without it
    from shapefam.sketch2pm.evaluate import resample_dataset

    resample_dataset(tmp_path / "data", tmp_path / "prepared", 32)
    caplog.clear()
    with caplog.at_level("WARNING", logger="shapefam.sketch2pm.train"):
        train(cfg, tmp_path / "prepared", tmp_path / "run2")
    assert not any("dataset build" in r.getMessage() for r in caplog.records)
