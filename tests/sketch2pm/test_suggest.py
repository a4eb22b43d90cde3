"""Suggestions from a sketch: valid-only ranking, the Python API, folder output and the CLI.

A tiny randomly initialised network stands in for a trained one: these tests check the
plumbing and invariants, not accuracy.
"""
from __future__ import annotations

import itertools
import json

import cv2
import numpy as np
import pytest
import torch

from shapefam.errors import InputError
from shapefam.nn.checkpoint import save_checkpoint
from shapefam.procedural import get_ruleset
from shapefam.sketch2pm.networks import ModelSpec, build_model
from shapefam.sketch2pm.suggest import (Suggester, Suggestion, rank_combinations, rasterize_strokes,
                                        shipped_models, suggest_to_folder, valid_combination_table)


def random_checkpoint(ruleset: str, path, image_size: int = 32, seed: int = 0):
    rs = get_ruleset(ruleset)
    sizes = tuple(len(p.values) for p in rs.space.discrete)
    spec = ModelSpec("two_branch", "compact", rs.space.num_continuous, sizes, image_size, (32,), 0.0)
    torch.manual_seed(seed)
    model = build_model(spec)
    with torch.no_grad():  # spread the logits so the ranking is not a tie
        model.heads.classification.weight.normal_(0, 0.5)
    save_checkpoint(path, {"kind": "sketch2pm", "spec": spec.to_dict(), "config": {},
                           "model_state": model.state_dict(), "ruleset": rs.name,
                           "ruleset_version": rs.version, "space": rs.space.to_dict(),
                           "dataset_image_size": image_size})
    return path


def vase_sketch(size=240, offset=(0, 0), width=3, ink=(0, 0, 0), paper=(255, 255, 255)):
    img = np.zeros((size, size, 3), np.uint8)
    img[:] = paper
    ox, oy = offset
    pts = np.array([[80, 40], [70, 90], [60, 150], [90, 200], [150, 200], [180, 150], [170, 90],
                    [160, 40]], np.int32) * size // 240 + np.array([ox, oy])
    cv2.polylines(img, [pts.reshape(-1, 1, 2)], False, ink, width, cv2.LINE_AA)
    cv2.ellipse(img, (120 * size // 240 + ox, 40 * size // 240 + oy), (40 * size // 240, 8 * size // 240),
                0, 0, 360, ink, width, cv2.LINE_AA)
    return img


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    d = tmp_path_factory.mktemp("models")
    return {r: random_checkpoint(r, d / f"{r}.pt") for r in ("containers", "jewelry", "trees")}


# -- ranking ---------------------------------------------------------------------------------


def test_rank_combinations_matches_brute_force():
    rng = np.random.default_rng(0)
    probs = [rng.dirichlet(np.ones(4), 5), rng.dirichlet(np.ones(3), 5)]
    table = np.array([c for c in itertools.product(range(4), range(3)) if c != (1, 2)])
    combos, joint = rank_combinations(probs, table, 4)
    for b in range(5):
        scores = {tuple(c): probs[0][b, c[0]] * probs[1][b, c[1]] for c in table}
        total = sum(scores.values())
        best = sorted(scores, key=lambda c: -scores[c])[:4]
        assert [tuple(c) for c in combos[b]] == best
        np.testing.assert_allclose(joint[b], [scores[c] / total for c in best])


def test_rank_combinations_hand_computed():
    probs = [np.array([[0.5, 0.3, 0.2]])]
    table = np.array([[0], [1], [2]])
    combos, joint = rank_combinations(probs, table, 2)
    assert combos[0].tolist() == [[0], [1]]
    np.testing.assert_allclose(joint[0], [0.5, 0.3])
    with pytest.raises(InputError):
        rank_combinations(probs, table, 0)


def test_jewelry_table_holds_only_valid_combinations():
    rs = get_ruleset("jewelry")
    table = valid_combination_table(rs)
    assert table.shape == (13, 2)
    valid = {(c["outline"], c["decoration"]) for c in rs.valid_combinations()}
    names = {(rs.space.discrete[0].values[a], rs.space.discrete[1].values[b]) for a, b in table}
    assert names == valid
    assert valid_combination_table(get_ruleset("containers")).shape == (27, 1)


# -- the Python API --------------------------------------------------------------------------


def test_suggest_returns_ranked_valid_buildable_suggestions(models):
    s = Suggester.load("jewelry", models["jewelry"])
    out = s.suggest(vase_sketch(), k=20)
    assert len(out) == 13  # k is capped by the valid combinations
    assert [x.rank for x in out] == list(range(1, 14))
    probs = [x.probability for x in out]
    assert probs == sorted(probs, reverse=True) and abs(sum(probs) - 1) < 1e-9
    valid = [dict(c) for c in s.ruleset.valid_combinations()]
    for x in out:
        assert isinstance(x, Suggestion) and x.discrete in valid
        assert s.ruleset.space.validate(x.params) == x.params
        assert {k: x.params[k] for k in x.discrete} == x.discrete
        assert x.continuous_normalized.shape == (15,)
        assert (x.continuous_normalized >= 0).all() and (x.continuous_normalized <= 1).all()
    np.testing.assert_allclose(s.ruleset.space.normalize(out[0].params), out[0].continuous_normalized,
                               atol=1e-9)


def test_suggest_accepts_path_pil_array_and_ignores_position_and_colour(models, tmp_path):
    from PIL import Image

    s = Suggester.load("containers", models["containers"])
    a = vase_sketch()
    # the same drawing shifted on a larger canvas, drawn in blue on yellow paper
    b = np.zeros((300, 300, 3), np.uint8)
    b[:] = (250, 240, 120)
    shifted = vase_sketch(ink=(20, 30, 200), paper=(250, 240, 120))
    b[40:280, 25:265] = shifted
    Image.fromarray(a).save(tmp_path / "a.png")
    ref = s.suggest(a, k=3)
    for img in (tmp_path / "a.png", Image.fromarray(a), a[..., 0], b):
        got = s.suggest(img, k=3)
        assert [x.discrete for x in got] == [x.discrete for x in ref]
        np.testing.assert_allclose([x.probability for x in got], [x.probability for x in ref], atol=1e-5)


def test_suggest_strokes_equals_suggest_on_the_rasterized_canvas(models):
    s = Suggester.load("trees", models["trees"])
    strokes = [np.array([[100, 300], [100, 150]]),
               np.array([[100, 150], [60, 100], [100, 40], [140, 100], [100, 150]], float),
               np.array([[130, 80]])]
    got = s.suggest_strokes(strokes, (200, 320), stroke_width=4, k=3)
    ref = s.suggest(rasterize_strokes(strokes, (200, 320), 4), k=3)
    assert [g.to_dict() for g in got] == [r.to_dict() for r in ref]


def test_rasterize_strokes_draws_where_the_points_are():
    img = rasterize_strokes([np.array([[10, 5], [30, 5]])], (40, 20), 1)
    assert img.shape == (20, 40)
    assert img[5, 20] < 128 and img[15, 20] == 255 and img[5, 35] == 255


@pytest.mark.parametrize("strokes, size, field", [
    ([], (10, 10), "strokes"),
    ([np.zeros((3, 3))], (10, 10), "strokes"),
    ([np.array([[1.0, np.nan]])], (10, 10), "strokes"),
    ([np.zeros((2, 2))], (0, 10), "canvas_size"),
])
def test_rasterize_strokes_rejects_bad_input(strokes, size, field):
    with pytest.raises(InputError) as e:
        rasterize_strokes(strokes, size)
    assert e.value.field == field


def test_blank_non_image_and_missing_files_give_clear_errors(models, tmp_path):
    s = Suggester.load("containers", models["containers"])
    with pytest.raises(InputError, match="no strokes"):
        s.suggest(np.full((100, 100), 255, np.uint8))
    (tmp_path / "notes.png").write_text("this is not an image")
    with pytest.raises(InputError, match="not a readable image"):
        s.suggest(tmp_path / "notes.png")
    with pytest.raises(InputError, match="not found"):
        s.suggest(tmp_path / "missing.png")
    with pytest.raises(InputError):
        s.suggest(vase_sketch(), k=0)


def test_load_checks_rule_set_and_model(models):
    with pytest.raises(InputError, match="rule set"):
        Suggester.load("trees", models["containers"])
    with pytest.raises(InputError):
        Suggester.load("no-such-ruleset", models["containers"])
    assert all(p.name == "model.pt" and p.is_file() for p in shipped_models().values())


def test_build_is_the_rule_sets_build(models):
    s = Suggester.load("trees", models["trees"])
    sug = s.suggest(vase_sketch(), k=1)[0]
    a, b = s.build(sug, seed=3), s.ruleset.build(sug.params, seed=3)
    np.testing.assert_array_equal(a.mesh.vertices, b.mesh.vertices)
    np.testing.assert_array_equal(s.build(sug.params).mesh.faces, s.build(sug).mesh.faces)


# -- folder output and CLI -------------------------------------------------------------------


@pytest.mark.parametrize("ruleset", ["trees", "containers"])
def test_suggest_to_folder_writes_meshes_previews_and_summary(models, tmp_path, ruleset):
    import trimesh

    s = Suggester.load(ruleset, models[ruleset])
    entries = suggest_to_folder(s, vase_sketch(), tmp_path, k=2, formats=("obj", "stl"))
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["ruleset"] == ruleset and summary["suggestions"] == json.loads(json.dumps(entries))
    assert [e["rank"] for e in entries] == [1, 2]
    for e in entries:
        mesh = trimesh.load(tmp_path / e["files"]["obj"], force="mesh")
        ref = s.build(e["params"], seed=0).mesh
        assert len(mesh.faces) == len(ref.faces)
        assert (tmp_path / e["files"]["stl"]).stat().st_size > 0
        from PIL import Image
        prev = np.asarray(Image.open(tmp_path / e["files"]["preview"]))
        assert prev.shape[:2] == (256, 256) and prev.min() < 200 and prev.max() > 200  # shape on paper
    sketch = np.asarray(__import__("PIL.Image").Image.open(tmp_path / "sketch.png"))
    assert sketch.shape == (32, 32)
    with pytest.raises(InputError, match="format"):
        suggest_to_folder(s, vase_sketch(), tmp_path, formats=("fbx",))


def test_cli_suggest(models, tmp_path, capsys):
    from PIL import Image

    from shapefam.cli.main import main

    Image.fromarray(vase_sketch()).save(tmp_path / "vase.png")
    rc = main(["suggest", str(tmp_path / "vase.png"), "--ruleset", "containers", "-k", "3",
               "--out", str(tmp_path / "out"), "--model", str(models["containers"]),
               "--formats", "glb"])
    assert rc == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert len(summary["suggestions"]) == 3
    assert summary["backend"] == "torch"  # a test model has no int8 graphs beside it
    with pytest.raises(InputError, match="backend 'int8'"):
        Suggester.load("containers", models["containers"], backend="int8")
    assert (tmp_path / "out" / "suggestion_3.glb").is_file()
    (tmp_path / "blank.png").write_bytes(b"\x89PNG not really")
    assert main(["suggest", str(tmp_path / "blank.png"), "--ruleset", "containers",
                 "--out", str(tmp_path / "o2"), "--model", str(models["containers"])]) == 2
    assert "not a readable image" in capsys.readouterr().err


def test_compressed_checkpoint_loads_and_predicts_alike(models, tmp_path):
    from shapefam.nn.checkpoint import load_checkpoint
    from shapefam.sketch2pm.suggest import compress_checkpoint, load_network
    from shapefam.sketch2pm.train import images_to_input

    small = compress_checkpoint(models["containers"], tmp_path / "small.pt")
    assert small.stat().st_size < 0.4 * models["containers"].stat().st_size
    a, b = load_network(models["containers"]), load_network(small)
    assert b.meta["ruleset"] == "containers" and not b.training
    x = images_to_input(np.stack([vase_sketch(32)[..., 0]] * 2), 32)
    with torch.no_grad():
        oa, ob = a(x), b(x)
    np.testing.assert_allclose(oa.continuous.numpy(), ob.continuous.numpy(), atol=0.02)
    np.testing.assert_allclose(torch.softmax(oa.discrete[0], 1).numpy(),
                               torch.softmax(ob.discrete[0], 1).numpy(), atol=0.02)
    # int8 weights: every packed kernel reconstructs within half a quantization step
    ck, ref = load_checkpoint(small), load_checkpoint(models["containers"])["model_state"]
    for name, e in ck["packed_state"].items():
        if "q" in e:
            rec = (e["q"].float().reshape(len(e["scale"]), -1) * e["scale"][:, None]).reshape(e["q"].shape)
            step = e["scale"].max().item()
            assert (rec - ref[name]).abs().max().item() <= 0.5 * step + 1e-7
    with pytest.raises(InputError):
        compress_checkpoint(small, tmp_path / "again.pt")
