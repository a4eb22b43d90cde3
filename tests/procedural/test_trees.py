"""2D trees rule set: Table 2.1 statistics, determinism, masks, SVG, image, extruded mesh."""
from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest
import trimesh

from shapefam.errors import InputError
from shapefam.procedural.base import get_ruleset, remove_half_of_symmetric_groups
from shapefam.procedural.svg import polygons_to_svg, write_svg
from shapefam.procedural.trees import (SLAB_DEPTH, TreesRuleSet, render_tree_image, tree_polygons,
                                       write_tree_svg)
from shapefam.procedural.trees_families import FAMILIES, FAMILY_NAMES
from shapefam.procedural.trees_geometry import (MAX_LEAVES, _Grower, _interp, _mirror_bit, envelope_ratio,
                                                 extrude_polygons, grow_tree, leaf_template, mirror_polygons)


@pytest.fixture(scope="module")
def rs():
    return TreesRuleSet()


def test_table_2_1_counts(rs):
    assert rs.space.num_continuous == 20
    assert len(rs.space.discrete) == 1
    assert rs.space.num_discrete_combinations == 34 == len(FAMILY_NAMES) == len(set(FAMILY_NAMES))
    for name in ("oak", "maple", "ginkgo", "cherry_blossom", "redwood", "palm", "birch", "willow", "pine",
                 "spruce", "cypress", "baobab", "acacia"):
        assert name in FAMILY_NAMES


def test_registry(rs):
    assert isinstance(get_ruleset("trees"), TreesRuleSet)
    assert rs.dimension == 2


def test_same_params_and_seed_give_identical_output(rs):
    p = rs.sample(5, {"family": "oak"})
    a, b = rs.build(p, seed=3), rs.build(dict(p), seed=3)
    assert np.array_equal(a.mesh.vertices, b.mesh.vertices) and np.array_equal(a.mesh.faces, b.mesh.faces)
    pa, pb = tree_polygons(p, 3), tree_polygons(p, 3)
    assert all(np.array_equal(x, y) for x, y in zip(pa["wood"] + pa["leaves"], pb["wood"] + pb["leaves"]))
    assert np.array_equal(render_tree_image(p, 3, 96), render_tree_image(p, 3, 96))
    c = tree_polygons(p, 4)
    assert len(c["wood"]) != len(pa["wood"]) or not np.array_equal(c["wood"][-1], pa["wood"][-1])


def test_normalization_round_trip(rs):
    p = rs.sample(2)
    vec = rs.space.normalize(p)
    back = rs.space.denormalize(vec, p)
    assert back["family"] == p["family"]
    for name in rs.space.continuous_names:
        assert back[name] == pytest.approx(p[name], abs=1e-12)


def test_masks(rs):
    names = rs.space.continuous_names
    shared = {"height", "trunk_width", "trunk_flare", "trunk_lean", "gnarl"}
    for fam in FAMILY_NAMES:
        m = dict(zip(names, rs.space.mask({"family": fam})))
        assert all(m[n] for n in shared)
        leafy = FAMILIES[fam].leaf != "none"
        assert m["leaves_amount"] == leafy and m["leaves_size"] == leafy
    m = dict(zip(names, rs.space.mask({"family": "palm"})))
    assert not m["branch_start"] and not m["split_rate"] and m["branch_density"]
    m = dict(zip(names, rs.space.mask({"family": "bare_tree"})))
    assert not m["leaf_angle"] and m["split_rate"]


def _check_mesh(shape):
    m = shape.mesh
    assert np.isfinite(m.vertices).all()
    tri = m.triangles
    area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1) / 2
    assert (area > 0).all()
    assert m.is_watertight and m.is_winding_consistent
    z = m.vertices[:, 2]
    assert z.max() - z.min() < 2 * SLAB_DEPTH
    for rec in shape.metadata["components"]:
        a, b = rec["faces"]
        piece = trimesh.Trimesh(m.vertices, m.faces[a:b], process=False)
        assert piece.volume > 0, rec


@pytest.mark.parametrize("family", FAMILY_NAMES)
def test_every_family_builds_a_closed_slab(rs, family):
    p = rs.sample(FAMILY_NAMES.index(family), {"family": family})
    s = rs.build(p, seed=1)
    _check_mesh(s)
    parts = set(np.asarray(s.label_names)[np.unique(s.labels)])
    assert "trunk" in parts
    if FAMILIES[family].leaf == "none":
        assert "leaf" not in parts
    elif p["leaves_amount"] >= 0.3:
        assert "leaf" in parts
    polys = tree_polygons(p, 1)
    allp = np.concatenate(polys["wood"] + polys["leaves"])
    assert allp[:, 1].min() > -0.1  # grows up from the ground
    assert allp[:, 1].max() > 0.3


def test_leafless_family_has_no_leaves(rs):
    p = rs.sample(0, {"family": "bare_tree"})
    assert tree_polygons(p, 0)["leaves"] == []
    p = rs.sample(0, {"family": "oak"})
    sparse = len(tree_polygons({**p, "leaves_amount": 0.35}, 0)["leaves"])
    full = len(tree_polygons({**p, "leaves_amount": 1.0}, 0)["leaves"])
    assert 0 < sparse < full and full > 50


def test_sliders_keep_a_family_recognizable(rs):
    # version 2: the sliders modulate a family instead of swamping it - the added tropism can no
    # longer turn a weeping palm upright, and the leaves never vanish from a leafy family
    space = rs.space
    assert space.parameter("tropism").high - space.parameter("tropism").low <= 0.7
    assert space.parameter("leaves_amount").low > 0
    for name in ("height", "branch_angle", "branch_length", "crown_width"):
        q = space.parameter(name)
        assert q.low >= 0.75 and q.high <= 1.3, name


def test_image_is_dark_on_white(rs):
    p = rs.space.with_defaults({"family": "maple"})
    img = render_tree_image(p, 0, size=128, fit=False)
    assert img.shape == (128, 128) and img.dtype == np.float32
    assert img.min() == pytest.approx(0.0, abs=0.02) and img.max() == 1.0
    assert img[0].min() == 1.0 or img[:, 0].min() == 1.0  # a white border somewhere
    # Trunk at the bottom centre is dark.
    assert img[-4:, 60:68].min() < 0.2
    fitted = render_tree_image(p, 0, size=(64, 96))
    assert fitted.shape == (64, 96)
    dark = np.argwhere(fitted < 0.5)
    # Fitted: the tree's height fills the picture up to the margin (it is taller than wide / 1.5).
    assert dark[:, 0].min() <= 3 and dark[:, 0].max() >= 60
    with pytest.raises(InputError):
        render_tree_image(p, 0, size=4)


def test_svg_parses(tmp_path, rs):
    p = rs.sample(9, {"family": "cherry_blossom"})
    path = tmp_path / "tree.svg"
    write_tree_svg(path, p, 2)
    root = ET.parse(path).getroot()
    paths = [e for e in root.iter() if e.tag.endswith("path")]
    polys = tree_polygons(p, 2)
    assert len(paths) == len(polys["wood"]) + len(polys["leaves"])
    assert all(e.get("d").startswith("M") and e.get("d").endswith("Z") for e in paths)


def test_svg_coordinates_hand_computed(tmp_path):
    text = polygons_to_svg([np.array([[0, 0], [1, 0], [0, 1.0]])], margin=0.0, pixels=100)
    root = ET.fromstring(text)
    assert root.get("width") == "100" and root.get("height") == "100"
    d = [e for e in root.iter() if e.tag.endswith("path")][0].get("d")
    assert d == "M0.00,100.00 L100.00,100.00 L0.00,0.00 Z"  # y flipped to SVG's y-down
    with pytest.raises(InputError):
        write_svg(tmp_path / "x.svg", [np.array([[0, 0], [1, 1.0]])])
    with pytest.raises(InputError):
        polygons_to_svg([])


def test_extrusion_of_a_square_is_a_box():
    sq = np.array([[0, 0], [2, 0], [2, 1], [0, 1.0]])
    tri = np.array([[0, 1, 2], [0, 2, 3]])
    v, f = extrude_polygons([sq, sq + 5], [tri, tri], 0.5)
    m = trimesh.Trimesh(v, f, process=False)
    assert m.is_watertight and m.is_winding_consistent
    assert m.volume == pytest.approx(2 * 2 * 1 * 0.5)


def test_leaf_templates_are_counter_clockwise_fans():
    for kind in ("ellipse", "lanceolate", "lobed", "palmate", "fan", "needle", "scale", "blossom", "round",
                 "ovate", "leaflet"):
        pts, tri = leaf_template(kind)
        a, b, c = pts[tri[:, 0]], pts[tri[:, 1]], pts[tri[:, 2]]
        cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
        assert (cross > 0).all(), kind


def test_envelopes():
    u = np.linspace(0, 1, 11)
    assert np.all(np.diff(envelope_ratio("conical", u)) < 0)
    assert np.all(np.diff(envelope_ratio("inverse_conical", u)) > 0)
    assert np.allclose(envelope_ratio("cylindrical", u), 1)
    assert envelope_ratio("spherical", 0.5) > envelope_ratio("spherical", 0.0)


def test_half_of_limbs_removed(rs):
    s = rs.build(rs.space.with_defaults({"family": "maple"}), seed=0)
    limbs = [r for r in s.metadata["components"] if r["symmetry_group"] == "limbs"]
    assert len(limbs) >= 4
    half = remove_half_of_symmetric_groups(s, rng=0)
    assert sum(r["symmetry_group"] == "limbs" for r in half.metadata["components"]) == len(limbs) - len(limbs) // 2


def test_preview_hook(rs):
    s = rs.build(rs.space.with_defaults({"family": "palm"}), seed=0)
    img = rs.preview(s, 64)
    assert img.shape == (64, 64) and img.min() < 0.5


def test_bad_params_raise(rs):
    p = rs.space.default()
    with pytest.raises(InputError):
        rs.build({**p, "family": "triffid"})
    with pytest.raises(InputError):
        rs.build({**p, "height": 9.0})
    with pytest.raises(InputError):
        tree_polygons({**p, "gnarl": float("nan")})
    with pytest.raises(InputError):
        tree_polygons(p, seed=-2)
    with pytest.raises(InputError):
        tree_polygons({k: v for k, v in p.items() if k != "light"})


def test_scalar_interp_matches_numpy_bit_for_bit():
    rng = np.random.default_rng(0)
    for _ in range(300):
        xp = np.concatenate([[0.0], np.cumsum(rng.random(int(rng.integers(1, 15))))])
        fp = rng.standard_normal(len(xp))
        for x in [*(rng.random(5) * xp[-1] * 1.2 - 0.1), 0.0, float(xp[-1]), float(xp[len(xp) // 2])]:
            assert _interp(float(x), xp.tolist(), fp.tolist()) == np.interp(x, xp, fp)


def _place_one_request_at_a_time(grower):
    """The reference: each request places its leaves at once, as growth used to."""
    leaves, groups = [], []
    lx, ly = grower.leaf_pts[:, 0], grower.leaf_pts[:, 1]
    for base, angle, size, group in grower.leaf_requests:
        room = MAX_LEAVES - len(leaves)
        if room <= 0:
            break
        base, angle, size = base[:room], angle[:room], size[:room]
        c, s = np.cos(angle) * size, np.sin(angle) * size
        polys = np.stack([c[:, None] * lx - s[:, None] * ly + base[:, 0:1],
                          s[:, None] * lx + c[:, None] * ly + base[:, 1:2]], 2)
        keep = polys[:, :, 1].min(1) >= -0.02
        leaves.extend(polys[keep])
        groups.extend([group] * int(keep.sum()))
    return leaves, groups


@pytest.mark.parametrize("n_requests", [5, 60, 400])
def test_deferred_leaves_match_placing_them_one_request_at_a_time(rs, n_requests):
    # requests with leaves below the ground, crossing MAX_LEAVES (400 x ~12 > 2200) or not
    p = rs.space.validate(rs.space.with_defaults({"family": "maple"}))
    rng = np.random.default_rng(1)
    g = _Grower(FAMILIES["maple"], p, rng)
    for i in range(n_requests):
        n = int(rng.integers(1, 25))
        g._leaf_batch(np.stack([rng.normal(0, 1, n), rng.uniform(-0.1, 2, n)], 1), rng.uniform(-3, 3, n),
                      rng.uniform(0.02, 0.2, n), i % 7)
    want_leaves, want_groups = _place_one_request_at_a_time(g)
    g._place_leaves()
    assert len(g.out.leaves) == len(want_leaves) <= MAX_LEAVES
    assert g.out.leaf_group == want_groups
    assert all(np.array_equal(a, b) for a, b in zip(g.out.leaves, want_leaves))
    assert len(g.out.leaf_triangles) == len(want_leaves)
    requested = sum(len(r[1]) for r in g.leaf_requests)
    assert (requested > MAX_LEAVES) == (n_requests == 400)  # the cap is exercised by one case


def _signed_area(q):
    return 0.5 * float(np.sum(q[:, 0] * np.roll(q[:, 1], -1) - np.roll(q[:, 0], -1) * q[:, 1]))


def _grown(family, p, seed):
    g = _Grower(family, p, np.random.default_rng(seed))
    g.grow()
    return g.out


def test_half_the_seeds_grow_mirrored():
    bits = [_mirror_bit(np.random.default_rng(s)) for s in range(400)]
    assert 170 < sum(bits) < 230
    # the bit is a function of the seed alone, not of what the generator drew or spawned before
    rng = np.random.default_rng(17)
    rng.random(5), rng.spawn(2)
    assert _mirror_bit(rng) == _mirror_bit(np.random.default_rng(17))


def test_a_mirrored_tree_is_the_mirror_image_of_its_growth_with_sides_swapped(rs):
    seed = next(s for s in range(50) if _mirror_bit(np.random.default_rng(s)))
    p = rs.space.validate({**rs.space.with_defaults({"family": "olive"}), "trunk_lean": 0.4, "light": -0.3})
    g = grow_tree(FAMILIES["olive"], p, np.random.default_rng(seed), mirror_half=True)
    assert all(np.array_equal(a, b) for a, b in zip(  # off (the rule set today): the plain growth
        grow_tree(FAMILIES["olive"], p, np.random.default_rng(seed)).wood, _grown(FAMILIES["olive"], p, seed).wood))
    swapped = {**p, "trunk_lean": -0.4, "light": 0.3}
    plain = _Grower(FAMILIES["olive"], swapped, np.random.default_rng(seed))
    plain.grow()
    want = mirror_polygons(plain.out)
    assert len(g.wood) == len(want.wood) and len(g.leaves) == len(want.leaves)
    assert all(np.array_equal(a, b) for a, b in zip(g.wood + g.leaves, want.wood + want.leaves))
    # same point set as the plain growth mirrored in x
    np.testing.assert_allclose(np.sort(g.wood[0][:, 0]), np.sort(-plain.out.wood[0][:, 0]))


def test_trunk_lean_keeps_its_side_in_both_mirror_states(rs):
    tips = {}
    for seed in range(12):
        for lean in (-0.5, 0.5):
            p = rs.space.validate({**rs.space.with_defaults({"family": "birch"}), "trunk_lean": lean})
            trunk = grow_tree(FAMILIES["birch"], p, np.random.default_rng(seed), mirror_half=True).wood[0]
            n = len(trunk) // 2
            top = 0.5 * (trunk[n - 1] + trunk[n])
            tips[seed, lean] = top[0]
    mirrored = {s: _mirror_bit(np.random.default_rng(s)) for s in range(12)}
    assert len(set(mirrored.values())) == 2  # both states are exercised
    assert all(tips[s, 0.5] < 0 < tips[s, -0.5] for s in range(12))  # > 0 bends left, < 0 right


def test_mirrored_polygons_stay_counter_clockwise(rs):
    p = rs.space.validate(rs.space.with_defaults({"family": "maple"}))
    plain = _Grower(FAMILIES["maple"], p, np.random.default_rng(0))
    plain.grow()
    m = mirror_polygons(plain.out)
    for poly, tri in zip(m.wood + m.leaves, m.wood_triangles + m.leaf_triangles):
        a, b, c = poly[tri[:, 0]], poly[tri[:, 1]], poly[tri[:, 2]]
        cross = (b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]
        assert (cross >= -1e-12).all()
    assert all(_signed_area(w) > 0 for w in m.wood)
    # leaves of one template still share one triangulation (the extrusion batches on it)
    assert len({id(t) for t in m.leaf_triangles}) == len({id(t) for t in plain.out.leaf_triangles})


def _limb_centerlines(g):
    """Centerline (m, 2) of each first-level limb ribbon (a ribbon is its right side out and its
    left side back, so point i pairs with point -1-i)."""
    out = []
    for poly, level in zip(g.wood, g.wood_level):
        if level == 1:
            m = len(poly) // 2
            out.append((poly[:m] + poly[::-1][:m]) / 2)
    return out


def test_version_7_chestnut_limbs_sweep_out_then_up(rs):
    # the horse chestnut's signature in a drawing: its lower limbs leave the trunk about level
    # and turn up towards their tips (a bowl under the crown); no other broad-leaved family's do
    def elevations(family):
        """Mean elevation (degrees) of the three lowest limbs' first and last segments."""
        start, tip = [], []
        for seed in range(6):
            lines = _limb_centerlines(_grown(FAMILIES[family], rs.space.with_defaults({"family": family}), seed))
            for c in sorted(lines, key=lambda c: c[0, 1])[:3]:
                (dx0, dy0), (dx1, dy1) = c[1] - c[0], c[-1] - c[-2]
                start.append(np.degrees(np.arctan2(dy0, abs(dx0))))
                tip.append(np.degrees(np.arctan2(dy1, abs(dx1))))
        return np.mean(start), np.mean(tip)

    start, tip = elevations("chestnut")
    assert start < 10 and tip - start > 25
    for other in ("apple", "maple", "oak", "elm", "olive", "magnolia", "beech", "dogwood", "banyan"):
        start, tip = elevations(other)
        assert start > 15 or tip - start < 10, other


def test_version_7_maple_limbs_come_in_opposite_pairs_on_a_central_trunk(rs):
    # maples branch oppositely: first-level limbs leave the trunk in left/right pairs at one height
    p = rs.space.with_defaults({"family": "maple"})
    g = _grown(FAMILIES["maple"], p, 3)
    starts = sorted((c[0, 1], c[1, 0] - c[0, 0]) for c in _limb_centerlines(g))
    pairs = [(a, b) for a, b in zip(starts[::2], starts[1::2])]
    assert len(pairs) >= 3
    for (ya, dxa), (yb, dxb) in pairs:
        assert abs(ya - yb) < 0.03 and dxa * dxb < 0  # same height, opposite sides
    assert FAMILIES["maple"].excurrent and not FAMILIES["apple"].excurrent
