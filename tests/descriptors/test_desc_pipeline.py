"""The learned-descriptor pipeline: network, view sets, training pairs, scoring, training, describing."""
from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from shapefam.descriptors.network import (DescriptorNetConfig, ViewPoolDescriptor, expand_rotations,
                                          random_rotations)
from shapefam.descriptors.train import DescriptorTrainConfig, contrastive_loss
from shapefam.errors import InputError

TINY = dict(points=12, image_size=16, num_directions=24)


@pytest.fixture(scope="module")
def view_sets(tmp_path_factory):
    from shapefam.descriptors.views import ViewSetConfig, build_view_set

    root = tmp_path_factory.mktemp("views")
    config = ViewSetConfig("chairs", **TINY)
    build_view_set(root / "train", config, range(3))
    build_view_set(root / "val", config, range(100, 102))
    return root, config


def test_max_pooling_ignores_view_order_and_gives_out_dim():
    torch.manual_seed(0)
    net = ViewPoolDescriptor(DescriptorNetConfig(image_size=16, width=4, feature_dim=32, out_dim=8)).eval()
    views = torch.rand(3, 9, 16, 16)
    out = net(views)
    assert out.shape == (3, 8)
    shuffled = views[:, torch.randperm(9)]
    assert torch.allclose(net(shuffled), out, atol=1e-6)
    assert not torch.allclose(net(views[[1, 0, 2]]), out)  # but it does depend on the point


def test_rotations_are_exact_quarter_turns_and_pooling_over_them_is_turn_invariant():
    views = torch.rand(2, 9, 16, 16)
    x = expand_rotations(views, 4)
    assert x.shape == (2, 36, 16, 16)
    assert torch.equal(x[:, 0], views[:, 0])
    assert torch.equal(x[:, 1], torch.rot90(views[:, 0], 1, dims=(1, 2)))
    assert torch.equal(x[:, 4], views[:, 1])
    net = ViewPoolDescriptor(DescriptorNetConfig(image_size=16, width=4, feature_dim=32, out_dim=8,
                                                 rotations=4)).eval()
    turned = torch.rot90(views, 1, dims=(2, 3))
    assert torch.allclose(net(turned), net(views), atol=1e-5)
    r = random_rotations(views, torch.Generator().manual_seed(0))
    for b in range(2):
        for v in range(9):
            assert any(torch.equal(r[b, v], torch.rot90(views[b, v], k, dims=(0, 1))) for k in range(4))


def test_mean_pooling_and_bad_settings():
    net = ViewPoolDescriptor(DescriptorNetConfig(image_size=16, width=4, feature_dim=32, out_dim=8,
                                                 pooling="mean")).eval()
    assert net(torch.rand(2, 9, 16, 16)).shape == (2, 8)
    with pytest.raises(InputError, match="views"):
        net(torch.rand(2, 9, 20, 20))
    for bad in (dict(image_size=20), dict(pooling="sum"), dict(rotations=3), dict(out_dim=0)):
        with pytest.raises(InputError):
            DescriptorNetConfig(**bad)


def test_contrastive_loss_is_eq_3_2():
    a = torch.tensor([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    b = torch.tensor([[0.3, 0.4], [0.3, 0.4], [3.0, 4.0]])
    same = torch.tensor([True, False, False])
    # positive: D^2 = 0.25; near negative: (1 - 0.5)^2 = 0.25; far negative: 0
    assert float(contrastive_loss(a, b, same, margin=1.0)) == pytest.approx((0.25 + 0.25 + 0.0) / 3)
    assert float(contrastive_loss(a[:1], a[:1], torch.tensor([False]), margin=2.0)) == pytest.approx(4.0)


def test_view_set_files_resume_and_refuse_other_settings(view_sets):
    from shapefam.datasets.families import make_shape
    from shapefam.descriptors.views import ViewSetConfig, build_view_set, load_view_set

    root, config = view_sets
    cfg, shapes = load_view_set(root / "train")
    assert cfg == config and [s.seed for s in shapes] == [0, 1, 2]
    s = shapes[0]
    assert s.views.shape == (12, 9, 16, 16) and s.views.dtype == np.uint8
    assert s.views.min() < 200  # something was drawn
    assert s.feature_views.shape[0] == len(s.feature_valid)
    assert (s.feature_views[~s.feature_valid] == 0).all()
    unposed = make_shape("chairs", 0)
    assert s.diagonal == pytest.approx(float(np.linalg.norm(np.ptp(unposed.mesh.vertices, axis=0))), rel=1e-9)
    mtime = (root / "train" / "chairs_0000.npz").stat().st_mtime_ns
    build_view_set(root / "train", config, range(3))  # resumes: nothing to redo
    assert (root / "train" / "chairs_0000.npz").stat().st_mtime_ns == mtime
    with pytest.raises(InputError, match="other settings"):
        build_view_set(root / "train", ViewSetConfig("chairs", points=13, image_size=16), range(3))
    with pytest.raises(InputError, match="not rendered"):
        load_view_set(root / "train", seeds=[7])
    with pytest.raises(InputError, match="family"):
        ViewSetConfig("teapots")


def test_truth_pairs_join_samples_near_the_exact_match(view_sets):
    from shapefam.datasets.families import make_shape
    from shapefam.datasets.families.correspondence import true_correspondence
    from shapefam.descriptors.pairs import correspondence_pairs
    from shapefam.descriptors.views import load_view_set
    from shapefam.geometry.sampling import points_at

    root, _ = view_sets
    _, shapes = load_view_set(root / "train")
    pairs = correspondence_pairs("chairs", shapes, shape_pairs=6, method="truth", tolerance=0.2, seed=0)
    assert len(pairs) > 0
    for r in range(len(pairs)):
        a, i, b, j = pairs.shape_a[r], pairs.index_a[r], pairs.shape_b[r], pairs.index_b[r]
        assert a != b
        ua, ub = make_shape("chairs", shapes[a].seed), make_shape("chairs", shapes[b].seed)
        pa = points_at(ua.mesh, shapes[a].faces[i:i + 1], shapes[a].bary[i:i + 1])
        true, _ = true_correspondence(ua, pa, ub)
        pb = points_at(ub.mesh, shapes[b].faces[j:j + 1], shapes[b].bary[j:j + 1])
        assert np.linalg.norm(true - pb) <= 0.2 * shapes[b].diagonal * 1.05
    with pytest.raises(InputError, match="method"):
        correspondence_pairs("chairs", shapes, shape_pairs=1, method="guess")


def test_scores_of_perfect_and_constant_descriptors(view_sets):
    from shapefam.descriptors.evaluate import candidate_points, score_descriptors, summary
    from shapefam.descriptors.views import ShapeViews, load_view_set

    root, _ = view_sets
    _, shapes = load_view_set(root / "train")
    one = shapes[0]
    # the same shape twice: its own candidate positions are a perfect descriptor
    twin = ShapeViews(**{**one.__dict__, "name": "twin"})
    pos = candidate_points(one)
    perfect = summary(score_descriptors([one, twin], [pos, pos], candidates="samples+features"))
    assert perfect["cmc@1"] == 1.0 and perfect["accuracy@0.05"] == 1.0
    # samples only: the nearest sample in descriptor space is the one nearest the truth
    scores = score_descriptors([one, twin], [pos, pos], hit_radius=0.0)
    assert scores["cmc"][0] == 1.0
    nearest = np.linalg.norm(one.points[:, None] - one.feature_points[one.feature_valid][None], axis=2).min(0)
    assert scores["accuracy"][-1] == np.mean(nearest / one.diagonal <= 0.25)
    const = summary(score_descriptors([one, twin], [np.zeros_like(pos), np.zeros_like(pos)]))
    assert const["cmc@1"] == 0.0  # ties rank pessimistically
    with pytest.raises(InputError, match="candidates"):
        score_descriptors([one, twin], [pos, pos], candidates="all")
    with pytest.raises(InputError, match="descriptors"):
        score_descriptors([one, twin], [pos, pos[:-1]])


def test_training_writes_a_loadable_model_and_resumes(view_sets, tmp_path):
    from shapefam.descriptors.describe import load_describer
    from shapefam.descriptors.pairs import correspondence_pairs
    from shapefam.descriptors.train import train_descriptors
    from shapefam.descriptors.views import load_view_set

    root, config = view_sets
    _, train = load_view_set(root / "train")
    _, val = load_view_set(root / "val")
    pairs = correspondence_pairs("chairs", train, shape_pairs=6, method="truth", tolerance=0.2)
    net = DescriptorNetConfig(image_size=16, width=4, feature_dim=32, out_dim=8)
    run = tmp_path / "run"
    cfg = DescriptorTrainConfig(steps=4, eval_every=2, batch_pairs=4, net=net, patience=10)
    best = train_descriptors(run, train, pairs, val, family="chairs", view_config=config.to_dict(), config=cfg)
    history = json.loads((run / "metrics.json").read_text())
    assert [h["step"] for h in history] == [2, 4]
    assert 0.0 <= best["cmc@10"] <= 1.0 and np.isfinite(best["loss"])
    more = DescriptorTrainConfig(steps=6, eval_every=2, batch_pairs=4, net=net, patience=10)
    train_descriptors(run, train, pairs, val, family="chairs", view_config=config.to_dict(), config=more)
    assert [h["step"] for h in json.loads((run / "metrics.json").read_text())] == [2, 4, 6]
    other = DescriptorTrainConfig(steps=6, net=DescriptorNetConfig(image_size=16, width=8))
    with pytest.raises(InputError, match="another network"):
        train_descriptors(run, train, pairs, val, family="chairs", view_config=config.to_dict(), config=other)

    describer = load_describer(run / "model.pt")
    from shapefam.datasets.families import make_shape

    shape = make_shape("chairs", 5)
    pts = np.asarray(shape.mesh.triangles_center[:5])
    d1 = describer.describe(shape.mesh, pts, np.arange(5))
    assert d1.shape == (5, 8) and d1.dtype == np.float32
    assert np.allclose(describer.describe(shape.mesh, pts, np.arange(5)), d1, atol=1e-5)
    with pytest.raises(InputError, match="views"):
        describer.describe_views(np.zeros((2, 9, 20, 20), np.uint8))


def test_a_file_that_is_not_a_descriptor_network_is_refused(tmp_path):
    from shapefam.descriptors.describe import load_describer
    from shapefam.nn.checkpoint import save_checkpoint

    save_checkpoint(tmp_path / "x.pt", {"kind": "sketch2pm"})
    with pytest.raises(InputError, match="point-descriptor"):
        load_describer(tmp_path / "x.pt")


def test_command_line_views_train_compute_and_match(tmp_path, capsys):
    from shapefam.cli.main import main
    from shapefam.datasets.families import make_shape
    from shapefam.io import write_mesh

    for name, first in (("train", 0), ("val", 50)):
        assert main(["descriptors", "views", "--family", "tables", "--shapes", "2", "--first", str(first),
                     "--points", "10", "--image-size", "16", "--out", str(tmp_path / name)]) == 0
    run = tmp_path / "run"
    assert main(["train", "descriptors", "--train", str(tmp_path / "train"), "--val", str(tmp_path / "val"),
                 "--out", str(run), "--pairs", "truth", "--shape-pairs", "2", "--steps", "2",
                 "--eval-every", "2", "--batch-pairs", "2", "--width", "4", "--dim", "8"]) == 0
    assert (run / "model.pt").is_file()
    mesh_a, mesh_b = tmp_path / "a.off", tmp_path / "b.off"
    write_mesh(mesh_a, make_shape("tables", 7).mesh)
    write_mesh(mesh_b, make_shape("tables", 8).mesh)
    out = tmp_path / "d.npz"
    assert main(["descriptors", "compute", str(mesh_a), "--model", str(run / "model.pt"), "--points", "6",
                 "--out", str(out)]) == 0
    with np.load(out) as z:
        assert z["descriptors"].shape == (6, 8) and z["points"].shape == (6, 3)
    png = tmp_path / "m.png"
    assert main(["descriptors", "match", str(mesh_a), str(mesh_b), "--model", str(run / "model.pt"),
                 "--points", "8", "--out", str(png)]) == 0
    assert png.stat().st_size > 1000
    # bad input: a view set of another family as validation set is refused by name
    assert main(["descriptors", "views", "--family", "chairs", "--shapes", "2", "--points", "10",
                 "--image-size", "16", "--out", str(tmp_path / "other")]) == 0
    assert main(["train", "descriptors", "--train", str(tmp_path / "train"), "--val", str(tmp_path / "other"),
                 "--out", str(tmp_path / "run2"), "--steps", "2"]) == 2
    assert "--val" in capsys.readouterr().err


def test_hardest_negative_loss_picks_the_nearest_unblocked_partner():
    from shapefam.descriptors.train import hardest_negative_loss

    a = torch.tensor([[0.0, 0.0], [5.0, 0.0]])
    b = torch.tensor([[0.0, 0.1], [0.0, 0.6]])  # b[1] lies near a[0]: a[0]'s hardest negative
    blocked = torch.eye(2, dtype=torch.bool)
    pos = (0.01 + (25.0 + 0.36)) / 2
    # a[0] vs b[1]: D = 0.6 -> (1 - 0.6)^2; a[1] vs b[0]: D ~ 5 -> 0
    want = (0.01 + 25.36 + 0.16 + 0.0) / 4
    assert float(hardest_negative_loss(a, b, blocked)) == pytest.approx(want, rel=1e-5)
    # with every partner blocked only the positives count
    assert float(hardest_negative_loss(a, b, torch.ones(2, 2, dtype=torch.bool))) == pytest.approx(pos, rel=1e-5)
