import cv2
import numpy as np
import torch

from shapefam.sketch2pm.augment import AugmentConfig, augment_batch, stroke_jitter
from shapefam.sketch2pm.train import images_to_input

from toy_family import draw_toy


def batch(n=6, size=64):
    imgs = np.stack([draw_toy(i % 3, i % 2, np.full(3, 0.5), size, width=2) for i in range(n)])
    return images_to_input(imgs, size)


def test_augment_is_seeded_bounded_and_keeps_the_drawing(artifacts):
    x = batch()
    a = augment_batch(x, AugmentConfig(), torch.Generator().manual_seed(1))
    b = augment_batch(x, AugmentConfig(), torch.Generator().manual_seed(1))
    assert torch.equal(a, b) and a.shape == x.shape
    assert a.min() >= 0 and a.max() <= 1 and not torch.equal(a, x)
    # small changes: most ink stays near the original strokes
    near = torch.nn.functional.max_pool2d(x, 9, 1, 4)
    assert float((a * near).sum() / a.sum()) > 0.9
    row = lambda t: np.hstack([(255 * (1 - t[i, 0].numpy())).astype(np.uint8) for i in range(len(t))])  # noqa: E731
    cv2.imwrite(str(artifacts / "sketch2pm_augment.png"), np.vstack([row(x), row(a)]))


def test_stroke_jitter_thickens_or_thins():
    x = batch(1)
    thick = stroke_jitter(x, AugmentConfig(p_thicken=1.0, p_thin=0.0), torch.Generator())
    assert thick.sum() > x.sum() and torch.all(thick >= x)
    thin = stroke_jitter(x, AugmentConfig(p_thicken=0.0, p_thin=1.0), torch.Generator())
    assert thin.sum() <= x.sum() and torch.all(thin <= x)


def test_mirror_batch_flips_images_and_the_sided_targets_only():
    from shapefam.sketch2pm.augment import mirror_batch

    x = torch.rand(8, 1, 16, 16, generator=torch.Generator().manual_seed(3))  # no image is symmetric
    cont = torch.rand(8, 4)
    gen = torch.Generator().manual_seed(0)
    y, c = mirror_batch(x, cont, [1, 3], 0.5, gen)
    flipped = [i for i in range(8) if not torch.equal(y[i], x[i])]
    assert 0 < len(flipped) < 8  # some of each at p = 0.5 with this seed
    for i in range(8):
        if i in flipped:
            assert torch.equal(y[i], torch.flip(x[i], dims=[-1]))
            assert torch.allclose(c[i, [1, 3]], 1 - cont[i, [1, 3]])
        else:
            assert torch.equal(c[i, [1, 3]], cont[i, [1, 3]])
    assert torch.equal(c[:, [0, 2]], cont[:, [0, 2]])
    assert mirror_batch(x, cont, [1], 0.0, gen)[0] is x  # p = 0: untouched


def test_mirror_augmentation_is_checked_against_the_rule_set(tmp_path, monkeypatch):
    from types import SimpleNamespace

    import pytest

    from shapefam.errors import InputError
    from shapefam.procedural import get_ruleset
    from shapefam.sketch2pm.config import TrainConfig
    from shapefam.sketch2pm.train import mirror_columns

    from shapefam.procedural.trees import TreesRuleSet

    cfg = TrainConfig.fast(augment_config=AugmentConfig(p_mirror=0.5))
    with pytest.raises(InputError, match="mirror-symmetric"):  # trees grow one handedness today
        mirror_columns(cfg, SimpleNamespace(ruleset="trees", manifest={}), tmp_path)
    # as they would with grow_tree(..., mirror_half=True)
    monkeypatch.setattr(TreesRuleSet, "mirror_sided", ("trunk_lean", "light"))
    trees = get_ruleset("trees")
    space = trees.space.to_dict()
    ds = SimpleNamespace(ruleset="trees", manifest={"ruleset_version": trees.version, "space": space})
    names = [c["name"] for c in space["continuous"]]
    assert mirror_columns(cfg, ds, tmp_path) == [names.index("trunk_lean"), names.index("light")]
    assert mirror_columns(TrainConfig.fast(), ds, tmp_path) == []  # off: nothing to check
    with pytest.raises(InputError, match="version"):
        mirror_columns(cfg, SimpleNamespace(ruleset="trees", manifest={"ruleset_version": "3", "space": space}),
                       tmp_path)
    cont = get_ruleset("containers")
    with pytest.raises(InputError, match="mirror-symmetric"):
        mirror_columns(cfg, SimpleNamespace(ruleset="containers", manifest={
            "ruleset_version": cont.version, "space": cont.space.to_dict()}), tmp_path)
