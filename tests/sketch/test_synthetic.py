"""Synthetic sketches of procedural shapes (thesis 2.3.2, Fig. 2.4)."""
import numpy as np
import pytest

from shapefam.errors import InputError
from shapefam.procedural import get_ruleset
from shapefam.sketch.synthetic import (SketchConfig, SketchGenerator, VariantSpec, erode_ink,
                                       fit_to_square, plan_variants, rasterize_polygons,
                                       rasterize_with_crown_outline, rasterize_with_frond_outlines,
                                       symmetric_group_sizes)

ALL = SketchConfig(variants_per_shape=None)


def _params_with_groups(rs, start=0):
    """Parameters (and seed) of a shape that has a symmetry group of two or more components."""
    for s in range(start, start + 50):
        p = rs.sample(s)
        shape = rs.build(p, seed=s)
        if any(n >= 2 for n in symmetric_group_sizes(shape.metadata["components"]).values()):
            return p, s, shape
    raise AssertionError("no shape with symmetric groups")


@pytest.fixture(scope="module")
def container_sketches():
    rs = get_ruleset("containers")
    p, s, shape = _params_with_groups(rs)
    return rs, p, s, shape, SketchGenerator(rs, ALL).sketches(p, s)


@pytest.fixture(scope="module")
def tree_sketches():
    rs = get_ruleset("trees")
    p, s, shape = _params_with_groups(rs, 3)
    return rs, p, s, shape, SketchGenerator(rs, ALL).sketches(p, s)


def test_fit_to_square_hand_case():
    d = np.ones((100, 200), np.float32)
    d[10:30, 50:150] = 0.0                       # a 20 x 100 block of ink
    out = fit_to_square(d, 64, margin=0.1)
    assert out.shape == (64, 64) and out.dtype == np.uint8
    rows = np.flatnonzero((out < 128).any(1))
    cols = np.flatnonzero((out < 128).any(0))
    # the 100-wide side fills 64 / 1.2 pixels; the block is centred vertically
    assert abs((cols[-1] - cols[0] + 1) - 64 / 1.2) <= 2
    assert abs((rows[0] + rows[-1]) / 2 - 31.5) <= 1
    with pytest.raises(InputError):
        fit_to_square(np.ones((10, 10), np.float32), 16)


def test_plan_variants():
    rng = np.random.default_rng(0)
    plan = plan_variants(1, True, rng)
    assert len(plan) == 4
    assert [(v.base, v.contraction) for v in plan[:2]] == [("original", 0), ("half", 0)]
    assert {v.base for v in plan[2:]} == {"original", "half"} and all(v.contraction > 0 for v in plan[2:])
    for seed in range(10):   # the two contracted variants use different levels
        p = plan_variants(1, True, np.random.default_rng(seed))
        assert p[2].contraction != p[3].contraction
    plan = plan_variants(3, False, rng)
    assert sorted(v.contraction for v in plan) == [0, 1, 2, 3] and {v.base for v in plan} == {"original"}
    assert len({v.view for v in plan}) == 3                 # views cycle
    full = plan_variants(2, True, rng, ALL)
    assert len(full) == 2 * 2 * 4 and len({v.name for v in full}) == 16
    assert VariantSpec("half", 2, 1).name == "half-c2-v1"


@pytest.mark.parametrize("fixture", ["container_sketches", "tree_sketches"])
def test_sketches_are_non_empty_inside_the_frame_and_deterministic(fixture, request):
    rs, p, s, shape, sketches = request.getfixturevalue(fixture)
    views = len(rs.canonical_views(p))
    assert len(sketches) == views * 2 * 4
    for sk in sketches:
        img = sk.image
        assert img.shape == (128, 128) and img.dtype == np.uint8
        ink = img < 128
        assert ink.sum() > 100, sk.variant.name
        # inside the frame: the margin keeps a paper border on every side
        border = np.concatenate([img[:3].ravel(), img[-3:].ravel(), img[:, :3].ravel(), img[:, -3:].ravel()])
        assert (border > 200).all(), sk.variant.name
        assert sk.provenance["params"] == rs.space.validate(p) and sk.provenance["seed"] == s
    again = SketchGenerator(rs, SketchConfig()).sketches(p, s)
    first = {sk.variant.name: sk.image for sk in sketches}
    for sk in again:
        np.testing.assert_array_equal(sk.image, first[sk.variant.name])


def test_half_variant_really_removes_components(container_sketches):
    rs, p, s, shape, sketches = container_sketches
    sizes = symmetric_group_sizes(shape.metadata["components"])
    expected = sum(n // 2 for n in sizes.values() if n >= 2)
    halves = [sk for sk in sketches if sk.variant.base == "half"]
    assert halves
    for sk in halves:
        removed = sk.provenance["removed_components"]
        assert len(removed) == expected > 0
        groups = [shape.metadata["components"][i]["symmetry_group"] for i in removed]
        assert all(g is not None for g in groups)
    by = {sk.variant.name: sk.image for sk in sketches}
    v = halves[0].variant.view
    orig, half = by[f"original-c0-v{v}"], by[f"half-c0-v{v}"]
    assert (orig != half).mean() > 0.02


def test_tree_half_removes_limbs_and_thickness_thins(tree_sketches):
    rs, p, s, shape, sketches = tree_sketches
    by = {sk.variant.name: sk for sk in sketches}
    assert by["half-c0-v0"].provenance["removed_limbs"]
    # compare the drawings before cropping (same frame): the half one has less ink
    raw = {sk.variant.name: sk.provenance["_drawing"]
           for sk in SketchGenerator(rs, ALL).sketches(p, s, return_drawings=True)}
    assert (raw["half-c0-v0"] < 0.5).sum() < 0.9 * (raw["original-c0-v0"] < 0.5).sum()
    assert (raw["original-c3-v0"] < 0.5).sum() != (raw["original-c0-v0"] < 0.5).sum()
    # erode_ink: a thick bar loses radius pixels per side, a thin line is kept
    img = np.ones((40, 40), np.float32)
    img[10:30, 5:15] = 0.0      # 10 px wide
    img[10:30, 25] = 0.0        # 1 px wide
    out = erode_ink(img, 2)
    assert (out[20, 5:15] < 0.5).sum() == 6 and out[20, 25] < 0.5


def test_crown_outline_closes_the_gaps_between_leaves():
    # two square "leaves" ~15 px apart beside a trunk: a closing of radius 9 px bridges them
    leaves = [np.array([[0, 20], [9, 20], [9, 30], [0, 30]], float),
              np.array([[17, 20], [26, 20], [26, 30], [17, 30]], float)]
    wood = [np.array([[12, 0], [14, 0], [14, 28], [12, 28]], float)]
    lo, hi = np.array([0.0, 0.0]), np.array([26.0, 30.0])
    plain = rasterize_polygons(wood, leaves, lo, hi, 64)
    crown = rasterize_with_crown_outline(wood, leaves, lo, hi, 64, 9)
    scale, c, half = 64 / 33.0, np.array([13.0, 15.0]), 16.5  # the frame: 5 % margin
    px = lambda x, y: (int(64 - (y - c[1] + half) * scale), int((x - c[0] + half) * scale))  # noqa: E731
    r, c0 = px(13, 25)                           # the trunk, between the two leaves
    _, g0 = px(10.5, 25)                         # paper between the left leaf and the trunk
    assert plain[r, c0] < 0.1 and plain[r, g0] > 0.9
    assert abs(crown[r, c0] - 0.3) < 0.02 and abs(crown[r, g0] - 0.3) < 0.02  # one leaf mass
    # below the crown the trunk is untouched
    assert np.array_equal(plain[-10], crown[-10])
    assert np.array_equal(rasterize_with_crown_outline(wood, [], lo, hi, 64, 5),
                          rasterize_polygons(wood, [], lo, hi, 64))


def test_crown_outlines_only_change_the_chosen_drawings(tree_sketches):
    rs, p, s, shape, sketches = tree_sketches
    crowned = SketchGenerator(rs, SketchConfig(variants_per_shape=None, crown_outline_p=1.0)).sketches(p, s)
    assert [sk.variant.name for sk in crowned] == [sk.variant.name for sk in sketches]
    assert all(sk.provenance["crown_closing_px"] > 0 for sk in crowned)
    assert all(sk.provenance["crown_closing_px"] == 0 for sk in sketches)
    ink = lambda im: int((im < 128).sum())  # noqa: E731
    # one outline instead of every leaf edge: less ink in the plain variants
    assert ink(crowned[0].image) < ink(sketches[0].image)
    with pytest.raises(InputError, match="crown_outline_p"):
        SketchConfig(crown_outline_p=1.5)
    with pytest.raises(InputError, match="crown_closing"):
        SketchConfig(crown_closing=(0.05, 0.01))


def test_frond_outlines_close_each_frond_on_its_own_in_alternating_tones():
    # a trunk (group 0) and two fronds (groups 1, 2) of two leaflets each, 3 units apart
    trunk = np.array([[12, 0], [14, 0], [14, 20], [12, 20]], float)
    leaflet = lambda x, y: np.array([[x, y], [x + 3, y], [x + 3, y + 3], [x, y + 3]], float)  # noqa: E731
    leaves = [leaflet(0, 22), leaflet(6, 22), leaflet(17, 22), leaflet(23, 22)]
    lo, hi = np.array([0.0, 0.0]), np.array([26.0, 26.0])
    img = rasterize_with_frond_outlines([trunk], [0], leaves, [1, 1, 2, 2], lo, hi, 64, 5)
    scale, c, half = 64 / 28.6, np.array([13.0, 13.0]), 14.3  # the frame: 5 % margin
    px = lambda x, y: (int(64 - (y - c[1] + half) * scale), int((x - c[0] + half) * scale))  # noqa: E731
    gap1, gap2 = img[px(4.5, 23.5)], img[px(21.5, 23.5)]   # between each frond's two leaflets
    assert abs(gap1 - 0.3) < 0.02 and abs(gap2 - 0.5) < 0.02   # closed, one tone per frond
    assert img[px(13, 5)] < 0.1                               # the trunk as it was
    assert img[px(13, 23.5)] > 0.9                            # the fronds did not merge
    # a trunk's own leaves (coconuts) are drawn over the fronds as they are
    # (placed in frond 2's closed gap, tone 0.5; a nut keeps the leaf tone 0.3)
    nut = np.array([[20.5, 22.5], [22.5, 22.5], [22.5, 24.5], [20.5, 24.5]], float)
    with_nut = rasterize_with_frond_outlines([trunk], [0], leaves + [nut], [1, 1, 2, 2, 0], lo, hi, 64, 5)
    assert abs(with_nut[px(21.5, 23.5)] - 0.3) < 0.02
    assert with_nut[px(4.5, 23.5)] == img[px(4.5, 23.5)]      # elsewhere the same


def test_frond_outlines_change_only_palm_drawings(artifacts):
    from shapefam.viz.images import contact_sheet, save_png

    rs = get_ruleset("trees")
    cfg = dict(image_size=128, render_size=256, variants_per_shape=1)
    plain, fronded = SketchGenerator(rs, SketchConfig(**cfg)), SketchGenerator(rs, SketchConfig(**cfg, frond_outline_p=1.0))
    images, captions = [], []
    for family, palm in (("palm", True), ("coconut_palm", True), ("oak", False)):
        p = rs.sample(np.random.default_rng(3))
        p["family"] = family
        a, b = plain.sketches(p, seed=3)[0], fronded.sketches(p, seed=3)[0]
        assert (b.provenance["frond_closing_px"] > 0) == palm and a.provenance["frond_closing_px"] == 0
        assert np.array_equal(a.image, b.image) != palm
        images += [a.image, b.image]
        captions += [family, "fronds outlined" if palm else "unchanged"]
    save_png(artifacts / "sketch_palm_fronds.png", contact_sheet(images, columns=6, captions=captions))
    with pytest.raises(InputError, match="frond_outline_p"):
        SketchConfig(frond_outline_p=-0.1)
    with pytest.raises(InputError, match="frond_closing"):
        SketchConfig(frond_closing=(0.0, 0.01))


def test_contact_sheet(container_sketches, tree_sketches, artifacts):
    from shapefam.viz.images import contact_sheet, save_png
    from shapefam.sketch.style import hand_drawn

    images, captions = [], []
    for rs, p, s, shape, sketches in (container_sketches, tree_sketches):
        v0 = [sk for sk in sketches if sk.variant.view == sketches[0].variant.view]
        for sk in v0:
            images.append(sk.image)
            captions.append(f"{rs.name} {sk.variant.name}")
        for sk in v0[:4]:
            images.append(hand_drawn(sk.image, 0.7, seed=1))
            captions.append(f"{rs.name} {sk.variant.name} styled")
    save_png(artifacts / "sketch_variants.png", contact_sheet(images, columns=6, captions=captions))
    assert (artifacts / "sketch_variants.png").stat().st_size > 1000


def test_bad_config():
    with pytest.raises(InputError):
        SketchConfig(image_size=8)
    with pytest.raises(InputError):
        SketchConfig(line_kinds=("nope",))
    with pytest.raises(InputError):
        SketchConfig(erosion_px=(1, 2))


@pytest.mark.parametrize("name", ["containers", "jewelry"])
def test_removed_halves_are_whole_components(name):
    """The half variant reuses the original's drawer set-up (LineDrawer.restricted), which needs
    the removed components to share no vertex with the rest."""
    from shapefam.procedural.base import remove_half_of_symmetric_groups
    from shapefam.render.lines import LineDrawer
    from shapefam.sketch.synthetic import _faces_without

    rs = get_ruleset(name)
    checked = 0
    for s in range(12):
        p = rs.sample(s)
        shape = rs.build(p, seed=s)
        records = shape.metadata["components"]
        if not any(n >= 2 for n in symmetric_group_sizes(records).values()):
            continue
        half = remove_half_of_symmetric_groups(shape, np.random.default_rng(s))
        keep = _faces_without(records, set(half.metadata["removed_components"]))
        sub = LineDrawer(shape.mesh).restricted(keep)       # raises if a component is cut
        assert len(sub.faces) == len(keep) < len(shape.mesh.faces)
        checked += 1
    assert checked >= 3


def test_a_variant_name_reads_back_to_its_spec():
    from shapefam.errors import InputError
    from shapefam.sketch.synthetic import VariantSpec

    for spec in (VariantSpec("original", 0, 2), VariantSpec("half", 3, 0)):
        assert VariantSpec.from_name(spec.name) == spec
    with pytest.raises(InputError, match="variant name"):
        VariantSpec.from_name("width2")
