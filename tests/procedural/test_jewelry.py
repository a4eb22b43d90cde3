"""Jewelry rule set: Table 2.1 statistics, determinism, masks, watertight pendants."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from shapefam.errors import InputError
from shapefam.procedural.base import get_ruleset, remove_half_of_symmetric_groups
from shapefam.procedural.jewelry import (DECORATIONS, EXCLUDED_COMBINATIONS, OUTLINES, JewelryRuleSet,
                                         body_polygon, valid_combinations)
from shapefam.procedural import jewelry_geometry as geo


@pytest.fixture(scope="module")
def rs():
    return JewelryRuleSet()


def test_table_2_1_counts(rs):
    assert rs.space.num_continuous == 15
    assert len(rs.space.discrete) == 2
    combos = valid_combinations()
    assert len(combos) == 13
    assert len({(c["outline"], c["decoration"]) for c in combos}) == 13
    assert len(OUTLINES) * len(DECORATIONS) - len(EXCLUDED_COMBINATIONS) == 13


def test_space_knows_the_valid_combinations(rs):
    space = rs.space
    combos = space.combinations()
    assert combos == valid_combinations()
    assert space.num_discrete_combinations == 13
    assert [space.combination_index(c) for c in combos] == list(range(13))
    with pytest.raises(InputError):
        space.validate({**space.default(), "outline": "star", "decoration": "loops"})
    with pytest.raises(InputError):
        space.combination_index({"outline": "heart", "decoration": "spikes"})
    assert space.sample(3, {"outline": "star"})["decoration"] in ("beads", "rope")
    assert sorted(map(tuple, space.to_dict()["exclude"])) == sorted(EXCLUDED_COMBINATIONS)


def test_registry():
    assert isinstance(get_ruleset("jewelry"), JewelryRuleSet)


def test_same_params_and_seed_give_identical_mesh(rs):
    p = rs.sample(3, {"outline": "heart", "decoration": "rope"})
    a, b = rs.build(p, seed=5), rs.build(dict(p), seed=5)
    assert np.array_equal(a.mesh.vertices, b.mesh.vertices)
    assert np.array_equal(a.mesh.faces, b.mesh.faces)
    assert a.metadata["components"] == b.metadata["components"]


def test_normalization_round_trip(rs):
    p = rs.sample(11)
    vec = rs.space.normalize(p)
    assert vec.shape == (15,) and np.all((vec >= 0) & (vec <= 1))
    back = rs.space.denormalize(vec, p)
    for name in rs.space.continuous_names:
        assert back[name] == pytest.approx(p[name], abs=1e-12)
    assert back["outline"] == p["outline"] and back["decoration"] == p["decoration"]


def test_masks_follow_outline_and_decoration(rs):
    names = rs.space.continuous_names
    m = dict(zip(names, rs.space.mask({"outline": "star", "decoration": "beads"})))
    assert m["star_points"] and m["star_depth"] and not m["heart_cleft"] and not m["spike_length"]
    assert m["width"] and m["deco_size"]
    m = dict(zip(names, rs.space.mask({"outline": "round", "decoration": "spikes"})))
    assert m["spike_length"] and m["squareness"] and not m["star_points"] and not m["drop_tip"]
    # 6 gated parameters (squareness, heart_cleft, drop_tip, star_points, star_depth,
    # spike_length), 9 shared: a heart with a rope uses the 9 and heart_cleft.
    assert sum(rs.space.mask({"outline": "heart", "decoration": "rope"})) == 9 + 1
    assert sum(rs.space.mask({"outline": "star", "decoration": "rope"})) == 9 + 2
    assert sum(rs.space.mask({"outline": "drop", "decoration": "spikes"})) == 9 + 2


@pytest.mark.parametrize("combo", valid_combinations(), ids=lambda c: f"{c['outline']}-{c['decoration']}")
def test_every_combination_is_watertight_and_finite(rs, combo):
    for k in range(3):
        p = rs.sample(1000 + k, combo)
        s = rs.build(p, seed=k)
        m = s.mesh
        assert np.isfinite(m.vertices).all()
        assert 3000 <= len(m.faces) <= 32000
        tri = m.triangles
        area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1) / 2
        assert area.min() > 0
        assert m.is_watertight and m.is_winding_consistent
        for rec in s.metadata["components"]:
            a, b = rec["faces"]
            piece = trimesh.Trimesh(m.vertices, m.faces[a:b], process=False)
            assert piece.is_watertight and piece.is_winding_consistent, rec
            assert piece.volume > 0, rec
        # Upright: the bail is the highest part, the body spans about one unit of height.
        labels = np.asarray(s.labels)
        ymax_bail = m.vertices[m.faces[labels == s.label_names.index("bail")]].reshape(-1, 3)[:, 1].max()
        assert ymax_bail == pytest.approx(m.vertices[:, 1].max())


def test_components_and_symmetry_groups(rs):
    s = rs.build(rs.sample(2, {"outline": "round", "decoration": "beads"}), seed=0)
    recs = s.metadata["components"]
    beads = [r for r in recs if r["symmetry_group"] == "beads"]
    assert len(beads) == int(round(s.metadata["params"]["deco_count"]))
    assert {r["part"] for r in recs} >= {"body", "bail", "decoration"}
    half = remove_half_of_symmetric_groups(s, rng=0)
    assert len(half.metadata["components"]) == len(recs) - len(beads) // 2
    assert half.mesh.is_watertight


def test_beads_are_mirror_symmetric(rs):
    p = rs.sample(4, {"outline": "heart", "decoration": "beads"})
    s = rs.build(p, seed=0)
    centers = np.array([s.mesh.vertices[s.mesh.faces[r["faces"][0]:r["faces"][1]]].reshape(-1, 3).mean(0)
                        for r in s.metadata["components"] if r["symmetry_group"] == "beads"])
    mirrored = centers * [-1, 1, 1]
    d = np.linalg.norm(mirrored[:, None] - centers[None], axis=2).min(1)
    assert d.max() < 0.02


def test_bad_params_raise(rs):
    p = rs.sample(0, {"outline": "round", "decoration": "beads"})
    with pytest.raises(InputError):
        rs.build({**p, "width": 5.0})
    with pytest.raises(InputError):
        rs.build({**p, "outline": "hexagon"})
    with pytest.raises(InputError, match="excluded"):
        rs.build({**p, "outline": "star", "decoration": "spikes"})
    with pytest.raises(InputError):
        rs.sample(0, {"outline": "star", "decoration": "loops"})
    with pytest.raises(InputError):
        rs.build(p, seed=-1)


def test_sample_draws_only_valid_combinations(rs):
    rng = np.random.default_rng(0)
    seen = {(q["outline"], q["decoration"]) for q in (rs.sample(rng) for _ in range(200))}
    assert not seen & set(EXCLUDED_COMBINATIONS)
    assert len(seen) == 13


def test_bevelled_slab_is_closed_and_has_expected_volume():
    # A square of side 1, thickness 0.2, no rounding of corners beyond the ring itself: volume
    # equals area * thickness minus the rounded-edge loss (between 0 and perimeter * loss).
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    ring = np.stack([0.5 * np.cos(t), 0.5 * np.sin(t)], 1)
    v, f = geo.bevelled_slab(ring, 0.1, 0.05, steps=6)
    m = trimesh.Trimesh(v, f, process=False)
    assert m.is_watertight and m.is_winding_consistent
    # Disc of radius 0.5 with a rounded edge of radius b = 0.05 (quarter circles top and bottom):
    # V = pi R^2 (2h) - loss, loss = 2 * (b^2 - pi b^2 / 4) * 2 pi (R - c), c ~ centroid offset.
    R, h, b = 0.5, 0.1, 0.05
    full = np.pi * R ** 2 * 2 * h
    assert full * 0.97 < m.volume < full


def test_outline_height_is_about_one(rs):
    for combo in valid_combinations():
        poly = body_polygon(rs.sample(7, combo))
        minx, miny, maxx, maxy = poly.bounds
        assert 0.8 < maxy - miny <= 1.0 + 1e-9
        assert abs(minx + maxx) < 0.02  # centred: mirror symmetric about x = 0


def test_depth_parameters_are_marked_invisible_in_the_front_view():
    from shapefam.procedural import get_ruleset
    from shapefam.procedural.space import ParameterSpace

    space = get_ruleset("jewelry").space
    hidden = {p.name for p in space.continuous if not p.visible}
    assert hidden == {"thickness", "bevel"}
    assert [not v for v in space.visible()] == [p.name in hidden for p in space.continuous]
    assert {p.name for p in ParameterSpace.from_dict(space.to_dict()).continuous if not p.visible} == hidden


def test_corner_radius_rounds_the_outline_even_where_the_bevel_needs_more():
    """Version 3: corner_radius adds to the least radius the bevel needs. In version 2 the
    larger of the two won, and on a thick, fully bevelled star corner_radius changed nothing."""
    from shapefam.procedural import get_ruleset

    rs = get_ruleset("jewelry")
    p = dict(rs.sample(3, {"outline": "star", "decoration": "beads"}), thickness=0.16, bevel=1.0)
    low, high = (body_polygon(dict(p, corner_radius=c)) for c in (0.012, 0.05))
    # rounder points: less area at the tips, and the outline moved by about the added radius
    assert high.area < low.area
    assert 0.01 < low.hausdorff_distance(high) < 0.05


@pytest.mark.parametrize("width", [None, 0.65])
@pytest.mark.parametrize("outline", ["round", "heart", "drop", "star"])
def test_the_roundest_corners_still_build_a_watertight_pendant(rs, outline, width):
    combo = {"outline": outline, "decoration": "beads"}
    p = dict(rs.sample(5, combo), thickness=0.16, bevel=1.0, corner_radius=0.05,
             star_depth=0.4, star_points=8.0, heart_cleft=1.0, drop_tip=1.0)
    if width is not None:
        # the slimmest star holds no disk of the widest rounding radius: it is rounded by
        # the most it holds (this corner of the space failed to build before)
        p["width"] = width
    m = rs.build(p, seed=0).mesh
    assert m.is_watertight and m.is_winding_consistent
    # one outline, still about as wide as high (a deep 8-point star keeps its inner disc)
    poly = body_polygon(p)
    # (the slimmest star: rounded to about its inscribed disc, radius 0.14)
    assert poly.is_valid and poly.geom_type == "Polygon" and poly.area > (0.1 if width is None else 0.06)
