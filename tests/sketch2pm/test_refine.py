"""Learned refinement: perturbed training pairs, the two-image network, training, refining."""
from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from shapefam.errors import InputError
from shapefam.procedural import get_ruleset
from shapefam.sketch.shards import SketchDataset
from shapefam.sketch2pm.evaluate import DatasetPlan, generate_datasets
from shapefam.sketch2pm.networks import ModelSpec, build_model
from shapefam.sketch2pm.refine import (SIGMA_RANGE, Refiner, RefinerNet, RefinerSpec, load_refiner,
                                       make_pairs, perturb, read_pairs, row_view, train_refiner)


def test_perturb_moves_only_applicable_parameters_and_stays_in_range():
    rng = np.random.default_rng(0)
    c = rng.random((400, 5))
    mask = rng.random((400, 5)) < 0.6
    moved = perturb(c, mask, rng)
    assert moved.shape == c.shape and moved.dtype == np.float32
    assert np.allclose(moved[~mask], c[~mask])
    assert moved.min() >= 0.0 and moved.max() <= 1.0
    step = np.abs(moved - c)[mask]
    # the mean |N(0, sigma)| over log-uniform sigma, less what clipping takes
    assert SIGMA_RANGE[0] < step.mean() < SIGMA_RANGE[1]
    assert (step > 0).mean() > 0.95


def test_row_view_reads_the_camera_of_a_variant_name():
    from shapefam.sketch.synthetic import VariantSpec

    assert row_view(VariantSpec("original", 2, 1).name) == 1  # not the contraction
    assert row_view(VariantSpec("half", 0, 2).name) == 2
    assert row_view("original-c2-v0") == 0
    assert row_view("width2") == 0


def test_a_refiner_starts_from_an_ensembles_regression_branch():
    from shapefam.sketch2pm.networks import ClassifierEnsemble

    spec = ModelSpec(architecture="two_branch", backbone="compact", num_continuous=4,
                     discrete_sizes=(3,), image_size=64)
    members = [build_model(spec).eval(), build_model(spec).eval()]
    net = RefinerNet(RefinerSpec(ruleset="x", num_continuous=4, image_size=64, draw_size=64))
    net.init_from_regression(ClassifierEnsemble(members))
    assert torch.equal(net.fc[0].weight, members[0].regression_trunk.fc[0].weight)
    with pytest.raises(InputError, match="regression branch"):
        net.init_from_regression(torch.nn.Linear(2, 2))


def test_refiner_started_from_a_regression_branch_sees_only_differences():
    spec = ModelSpec(architecture="two_branch", backbone="compact", num_continuous=4,
                     discrete_sizes=(3,), image_size=64)
    model = build_model(spec).eval()
    net = RefinerNet(RefinerSpec(ruleset="x", num_continuous=4, image_size=64, draw_size=64))
    net.init_from_regression(model)
    net.eval()
    a, b = torch.rand(1, 1, 64, 64), torch.rand(1, 1, 64, 64)
    with torch.no_grad():
        same_a = net(torch.cat([a, a], 1))
        same_b = net(torch.cat([b, b], 1))
        differ = net(torch.cat([a, b], 1))
    # the stem weighs the drawing with the sketch's filters negated: equal images cancel
    assert torch.allclose(same_a, same_b, atol=1e-6)
    assert not torch.allclose(same_a, differ, atol=1e-6)
    assert differ.abs().max() <= net.spec.max_step


@pytest.fixture(scope="module")
def pendants(tmp_path_factory):
    out = tmp_path_factory.mktemp("pendants")
    generate_datasets("jewelry", out, DatasetPlan(shapes=8, human_shapes=0, image_size=64,
                                                   front_view_only=True), parts=("train",))
    return out


def test_pairs_train_resume_and_refine(pendants, tmp_path):
    ds = SketchDataset(pendants / "train")
    pairs_dir = make_pairs(pendants / "train", tmp_path / "pairs", per_row=2, workers=1)
    pairs = read_pairs(pairs_dir)
    n = len(ds)
    assert len(pairs["row"]) == 2 * n and sorted(set(pairs["row"])) == list(range(n))
    labels = ds.batch(pairs["row"])
    # not-applicable parameters keep the row's value; the drawing is the moved estimate's
    assert np.allclose(pairs["start"][~labels["mask"]], labels["continuous"][~labels["mask"]])
    assert pairs["render"].shape == (2 * n, 64, 64)
    assert (pairs["render"] != labels["images"]).any(axis=(1, 2)).mean() > 0.5
    # a rerun keeps the finished chunks
    mtime = sorted((tmp_path / "pairs").glob("chunk-*.npz"))[0].stat().st_mtime_ns
    make_pairs(pendants / "train", tmp_path / "pairs", per_row=2, workers=1)
    assert sorted((tmp_path / "pairs").glob("chunk-*.npz"))[0].stat().st_mtime_ns == mtime
    with pytest.raises(InputError, match="per_row"):
        make_pairs(pendants / "train", tmp_path / "pairs", per_row=3, workers=1)

    run = tmp_path / "run"

    def stop_after_first_epoch(line):
        if line.startswith('{"epoch": 1'):
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train_refiner(pairs_dir, pendants / "train", run, image_size=64, epochs=2, batch_size=4,
                      val_every=3, threads=1, progress=stop_after_first_epoch)
    hist = json.loads((run / "metrics.json").read_text())
    assert [h["epoch"] for h in hist] == [1]
    assert hist[0]["error_before"] > 0
    with pytest.raises(InputError, match="epochs"):
        train_refiner(pairs_dir, pendants / "train", run, image_size=64, epochs=3, threads=1)
    train_refiner(pairs_dir, pendants / "train", run, image_size=64, epochs=2, batch_size=4,
                  val_every=3, threads=1, progress=None)
    assert [h["epoch"] for h in json.loads((run / "metrics.json").read_text())] == [1, 2]
    # the interrupted run ends where an uninterrupted one does (shuffles and augmentation alike)
    whole = tmp_path / "whole"
    train_refiner(pairs_dir, pendants / "train", whole, image_size=64, epochs=2, batch_size=4,
                  val_every=3, threads=1, progress=None)
    resumed, straight = (load_refiner(r / "last.pt").state_dict() for r in (run, whole))
    assert all(torch.allclose(resumed[k], straight[k], atol=1e-6) for k in straight)

    net = load_refiner(run / "best.pt")
    assert net.spec.ruleset == "jewelry" and net.spec.draw_size == 64
    rs = get_ruleset("jewelry")
    refiner = Refiner(rs, net)
    rows = np.arange(2)
    b = ds.batch(rows)
    disc = [{p.name: ds.provenance(int(r))["params"][p.name] for p in rs.space.discrete} for r in rows]
    start = np.full((2, rs.space.num_continuous), 0.5)
    out, history = refiner.refine(b["images"], start, disc, steps=2)
    assert len(history) == 3 and out.shape == start.shape
    assert out.min() >= 0.0 and out.max() <= 1.0
    movable = np.array([not p.integer for p in rs.space.continuous])
    masks = np.stack([rs.space.mask(d) & movable for d in disc])
    assert np.allclose(out[~masks], 0.5)  # integers (star_points, deco_count) keep theirs


def test_loading_something_else_is_a_clear_error(tmp_path):
    from shapefam.nn.checkpoint import save_checkpoint

    save_checkpoint(tmp_path / "x.pt", {"kind": "other"})
    with pytest.raises(InputError, match="refiner"):
        load_refiner(tmp_path / "x.pt")


@pytest.fixture(scope="module")
def tiny_refiner(pendants, tmp_path_factory):
    run = tmp_path_factory.mktemp("refiner")
    pairs = make_pairs(pendants / "train", run / "pairs", per_row=1, workers=1)
    return train_refiner(pairs, pendants / "train", run, image_size=64, epochs=1, batch_size=4,
                         val_every=3, threads=1, progress=None)


def test_suggester_refine_keeps_ranks_and_moves_only_what_applies(pendants, tiny_refiner):
    from shapefam.sketch2pm.suggest import Suggester

    sug = Suggester.load("jewelry")
    sketch = SketchDataset(pendants / "train")[0]["image"]
    first = sug.suggest(sketch, k=2)
    refined = sug.refine(sketch, first, 1, refiner=tiny_refiner)
    assert [(s.rank, s.probability, s.discrete) for s in refined] == \
        [(s.rank, s.probability, s.discrete) for s in first]
    space = sug.ruleset.space
    for a, b in zip(first, refined):
        fixed = ~space.mask(a.discrete) | np.array([p.integer for p in space.continuous])
        assert np.allclose(a.continuous_normalized[fixed], b.continuous_normalized[fixed])
        assert b.params == space.validate(space.denormalize(b.continuous_normalized, b.discrete))
    assert sug.refine(sketch, first, 0, refiner=tiny_refiner) == first
    with pytest.raises(InputError, match="steps"):
        sug.refine(sketch, first, -1, refiner=tiny_refiner)
    with pytest.raises(InputError, match="rule set 'jewelry', not 'containers'"):
        Suggester.load("containers").refine(sketch, first, 1, refiner=tiny_refiner)


def test_suggest_command_refines_and_says_so(pendants, tiny_refiner, tmp_path):
    from PIL import Image

    from shapefam.cli.main import main

    sketch = tmp_path / "pendant.png"
    Image.fromarray(SketchDataset(pendants / "train")[0]["image"]).save(sketch)
    out = tmp_path / "out"
    assert main(["suggest", str(sketch), "--ruleset", "jewelry", "-k", "1", "--out", str(out),
                 "--formats", "obj", "--refine", "1", "--refiner", str(tiny_refiner)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["refine"] == {"steps": 1}
    assert (out / "suggestion_1.obj").is_file()


def test_train_refiner_command_draws_pairs_then_trains(pendants, tmp_path, capsys):
    from shapefam.cli.main import main

    out = tmp_path / "run"
    assert main(["train", "refiner", "--data", str(pendants / "train"), "--out", str(out),
                 "--per-row", "1", "--workers", "1", "--threads", "1", "--epochs", "1",
                 "--batch-size", "4", "--image-size", "64"]) == 0
    printed = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert printed["checkpoint"] == str(out / "best.pt") and printed["epoch"] == 1
    assert len(read_pairs(out / "pairs")["row"]) == len(SketchDataset(pendants / "train"))
    assert load_refiner(out / "best.pt").spec.image_size == 64


def test_refine_benchmark_reports_each_step_and_the_picked_view(pendants, tiny_refiner):
    import argparse

    from benchmark_scripts import load_benchmark

    bench = load_benchmark("sketch2pm_refine")
    args = argparse.Namespace(ruleset="jewelry", refiner=str(tiny_refiner), data=str(pendants / "train"),
                              model=None, limit=4, steps=2, threads=1, name="t", picture=False)
    r = bench.run(args)
    assert r["sketches"] == 4 and [s["step"] for s in r["steps"]] == [0, 1, 2]
    assert all(0.0 <= s["regression_error"] <= 1.0 for s in r["steps"])
    assert r["view_as_drawn"] == 1.0  # jewelry is drawn and compared from the front only
    assert "| 2 |" in bench.markdown({"t": r}) and "drawn in for 100.0%" in bench.markdown({"t": r})


def test_closest_view_finds_the_view_a_handled_container_was_drawn_in():
    from shapefam.sketch2pm.fit import SketchDrawer

    rs = get_ruleset("containers")
    params = rs.space.validate({**rs.sample(3, {"type": "jar-solid-pedestal"}), "handle_count": 1,
                                "handle_size": 0.2})
    assert len(rs.canonical_views(params)) == 3
    net = RefinerNet(RefinerSpec(ruleset="containers", num_continuous=rs.space.num_continuous,
                                 image_size=64, draw_size=96))
    refiner = Refiner(rs, net)
    drawings = SketchDrawer(rs, 96).draw(params)
    x = rs.space.normalize(params)
    disc = {"type": "jar-solid-pedestal"}
    for view in (0, 2):
        assert refiner.closest_view(drawings[view], x, disc) == view
    assert refiner.closest_view(drawings[2], x, disc, views=[1]) == 1  # one allowed: no choice


def test_a_rows_parameters_drawn_in_its_view_give_back_its_sketch(tmp_path):
    # what the refiner's pairs rest on: the estimate is drawn in the view the sketch was drawn in
    from shapefam.sketch2pm.agreement import chamfer_distance
    from shapefam.sketch2pm.fit import SketchDrawer

    generate_datasets("containers", tmp_path, DatasetPlan(shapes=12, human_shapes=0, image_size=64),
                      parts=("train",))
    ds = SketchDataset(tmp_path / "train")
    drawer = SketchDrawer(get_ruleset("containers"), ds.image_size)
    views = []
    for i in range(len(ds)):
        prov = ds.provenance(i)
        views.append(row_view(prov["variant"]))
        redrawn = drawer.draw(prov["params"], views=[views[-1]])[0]
        assert chamfer_distance(ds[i]["image"], redrawn) == 0.0, prov["variant"]
    assert max(views) > 0  # some rows were drawn from the side
