"""Jewelry rule set: 3D pendants (thesis 2.4.1, Table 2.1: 15 continuous, 2 discrete, 13 classes).

Built in two passes, as the thesis's Deco rule set: the **main shape** (a thick closed outline,
extruded to a slab with rounded bevels, a center stone in a bezel, a jump ring and bail on top),
then a **decoration along its outline** (beads, spikes, filigree loops or a twisted rope).

Discrete parameters: ``outline`` in (round, heart, drop, star) x ``decoration`` in (beads,
spikes, loops, rope), of which 13 combinations are valid: spikes need a convex outline (round,
drop) and loops a smooth one (not star) — on a heart's notch or between a star's points they would
collide. :data:`EXCLUDED_COMBINATIONS` lists the three excluded pairs.

Frame: the pendant hangs upright along +Y, height 1 (body from y = -0.5 to 0.5, bail above), its
face looks towards +Z; the canonical (front) view is from +Z looking along -Z. Units are free.

Every component is a closed, outward-oriented 2-manifold shell; the mesh is their concatenation
(shells touch and interpenetrate where they are soldered, as in the Deco output), so the whole
mesh is watertight and winding consistent, and each component can be removed on its own (thesis
2.3.2 removes half of each symmetry group).

The rules are deterministic: the shape depends on the parameters only; the seed is recorded in
the metadata (as for every rule set) but changes nothing.
"""
from __future__ import annotations


import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.ops import polylabel

from shapefam.errors import InputError
from shapefam.procedural.base import Component, RuleSet, register_ruleset
from shapefam.procedural.space import ContinuousParameter as C
from shapefam.procedural.space import DiscreteParameter as D
from shapefam.procedural.space import ParameterSpace
from shapefam.procedural import jewelry_geometry as geo

__all__ = ["JewelryRuleSet", "OUTLINES", "DECORATIONS", "EXCLUDED_COMBINATIONS", "valid_combinations"]

_CORNER_LOW = 0.012   # corner_radius at its least: the rounding every outline gets

OUTLINES = ("round", "heart", "drop", "star")
DECORATIONS = ("beads", "spikes", "loops", "rope")
EXCLUDED_COMBINATIONS = (("heart", "spikes"), ("star", "spikes"), ("star", "loops"))

_CONTINUOUS = (
    # main shape pass
    C("width", 0.65, 1.15, "ratio", 0.9, "body width / body height"),
    # depth only: the front view a pendant is drawn in cannot show these two
    C("thickness", 0.06, 0.16, "", 0.1, "body thickness (body height is 1)", visible=False),
    C("bevel", 0.25, 1.0, "fraction", 0.7, "edge rounding radius as a fraction of half the thickness",
      visible=False),
    C("corner_radius", _CORNER_LOW, 0.05, "", 0.025,
      "rounding of the outline's corners (the part beyond the least radius the bevel needs)"),
    C("squareness", 0.0, 0.7, "", 0.0, "round outline: circle/ellipse (0) to cushion (0.7)"),
    C("heart_cleft", 0.0, 1.0, "", 0.5, "heart outline: depth of the notch between the lobes"),
    C("drop_tip", 0.0, 1.0, "", 0.5, "drop outline: sharpness and length of the point"),
    C("star_points", 5.0, 8.0, "count", 5.0, "star outline: number of points (rounded)"),
    C("star_depth", 0.4, 0.7, "ratio", 0.5, "star outline: inner / outer radius"),
    C("stone_size", 0.0, 0.8, "fraction", 0.5,
      "center stone radius as a fraction of the body's inscribed radius; below 0.15 no stone"),
    C("bail_size", 0.05, 0.12, "", 0.08, "radius of the jump ring on top"),
    # decoration pass
    C("deco_count", 8.0, 36.0, "count", 20.0,
      "beads/spikes/loops along the outline, or twists of the rope (rounded)"),
    C("deco_size", 0.018, 0.05, "", 0.03, "bead/spike/loop radius, or rope radius"),
    C("deco_position", 0.0, 1.0, "", 0.3,
      "where across the rim the decoration runs: 0 outside the edge, 1 inset on the front face"),
    C("spike_length", 0.04, 0.2, "", 0.1, "spikes: length beyond the outline"),
)
_DISCRETE = (
    D("outline", OUTLINES, "main shape outline"),
    D("decoration", DECORATIONS, "decoration pass along the outline"),
)
_APPLIES = {
    "round": {"squareness"},
    "heart": {"heart_cleft"},
    "drop": {"drop_tip"},
    "star": {"star_points", "star_depth"},
    "spikes": {"spike_length"},
}


_BY_NAME = {p.name: p for p in _CONTINUOUS}


def _count(params, name: str) -> int:
    """A count parameter as built (ContinuousParameter.built_value: rounded, clipped)."""
    return int(_BY_NAME[name].built_value(params[name]))


def _make_space() -> ParameterSpace:
    return ParameterSpace(_CONTINUOUS, _DISCRETE, _APPLIES, exclude=EXCLUDED_COMBINATIONS)


def valid_combinations() -> list[dict]:
    """The 13 valid ``{"outline": ..., "decoration": ...}`` combinations, in row-major order."""
    return [{"outline": o, "decoration": d} for o in OUTLINES for d in DECORATIONS
            if (o, d) not in EXCLUDED_COMBINATIONS]


def _check_combination(params) -> None:
    pair = (params["outline"], params["decoration"])
    if pair in EXCLUDED_COMBINATIONS:
        raise InputError(f"outline {pair[0]!r} cannot take decoration {pair[1]!r}; valid combinations: "
                         + ", ".join(f"{c['outline']}+{c['decoration']}" for c in valid_combinations()),
                         field="decoration")


# --------------------------------------------------------------------------- passes
_N_BODY = 320  # the body outline has edges no longer than 3 / _N_BODY (plus denser corners)


def body_polygon(params) -> Polygon:
    """The body outline as a shapely Polygon (height 1, centred), corners rounded."""
    kind = params["outline"]
    shape_param = {"round": params["squareness"], "heart": params["heart_cleft"],
                   "drop": params["drop_tip"], "star": params["star_depth"]}[kind]
    raw = geo.outline_points(kind, params["width"], shape_param, _count(params, "star_points"))
    ring = geo.smooth_resample(raw, _corner(params), 1.0 / _N_BODY * 3.0)
    return Polygon(ring)


def _bevel(params) -> float:
    return params["bevel"] * params["thickness"] / 2


def _corner(params) -> float:
    # Corners are rounded by at least the bevel radius (over 0.7) so the bevel's inward offset
    # never folds over at a convex corner; corner_radius adds its rounding beyond that least
    # radius. (Version 2 took the larger of the two, so on three pendants in four the bevel
    # decided and corner_radius changed nothing.)
    low = _CORNER_LOW
    return max(low, _bevel(params) / 0.7) + params["corner_radius"] - low


def _path_from_top(poly: Polygon, n: int, phase: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(n, 2) points equally spaced along ``poly``'s boundary, counter-clockwise, the first at
    arc ``phase`` * spacing from the top crossing of x = 0 (so layouts are mirror symmetric), and
    (n, 2) outward normals."""
    ring = np.asarray(shapely.get_coordinates(poly.exterior))
    if not poly.exterior.is_ccw:
        ring = ring[::-1]
    seg = np.linalg.norm(np.diff(ring, axis=0), axis=1)
    s = np.concatenate([[0], np.cumsum(seg)])
    total = s[-1]
    # Highest crossing of x = 0.
    x0, x1 = ring[:-1, 0], ring[1:, 0]
    cross = np.where((x0 == 0) | (np.sign(x0) != np.sign(x1)))[0]
    if len(cross):
        f = np.where(x1[cross] != x0[cross], -x0[cross] / np.where(x1[cross] != x0[cross], x1[cross] - x0[cross], 1), 0)
        ys = ring[cross, 1] + f * (ring[cross + 1, 1] - ring[cross, 1])
        k = int(np.argmax(ys))
        s0 = s[cross[k]] + f[k] * seg[cross[k]]
    else:
        s0 = s[int(np.argmax(ring[:, 1]))]

    def at(q):
        q = q % total
        return np.stack([np.interp(q, s, ring[:, 0]), np.interp(q, s, ring[:, 1])], axis=1)

    q = s0 + (np.arange(n) + phase) * total / n
    eps = 2e-3 * total
    t = at(q + eps) - at(q - eps)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    return at(q), np.stack([t[:, 1], -t[:, 0]], axis=1)


def main_shape(params, poly: Polygon) -> list[Component]:
    """Pass 1: body slab (outline ``poly``), center stone with bezel, jump ring and bail."""
    ring = np.asarray(shapely.get_coordinates(poly.exterior))[:-1]
    if not poly.exterior.is_ccw:
        ring = ring[::-1]
    h = params["thickness"] / 2
    # The bevel must stay below the corner radius so inward offsets stay simple.
    bevel = _bevel(params)
    out = [Component("body", *geo.bevelled_slab(ring, h, bevel), symmetry_group=None)]

    # Center stone at the pole of inaccessibility of the flat front face.
    face = poly.buffer(-bevel)
    if params["stone_size"] >= 0.15 and not face.is_empty:
        label = polylabel(face, tolerance=1e-3)
        r_in = face.exterior.distance(label)
        r = params["stone_size"] * r_in * 0.8
        if r > 0.02:
            bezel_w = 0.18 * r + 0.008
            z0 = h + 0.22 * r
            center = np.array([label.x, label.y, z0])
            out.append(Component("stone", *geo.brilliant_gem(center, r, facets=16)))
            path = np.column_stack([geo.circle_profile(r + bezel_w * 0.5, 48) + [label.x, label.y],
                                    np.full(48, h)])
            prof = np.array([[-0.5, -0.05], [0.5, -0.05], [0.5, 0.3], [0.3, 0.42], [-0.5, 0.42]])
            prof = prof * [bezel_w, r * 0.9]  # (radial, height) profile of the bezel wall
            nrm, bin_ = _radial_frame(path, center)
            out.append(Component("stone", *geo.sweep_tube(path, prof, nrm, bin_)))

    # Jump ring in the face plane over the top crossing, and the bail turned 90 degrees through it.
    pts, _ = _path_from_top(poly, 1)
    top = pts[0]
    R = params["bail_size"]
    tube = max(0.22 * R, 0.6 * h * 0.5)
    c1 = np.array([0.0, top[1] + R - 1.2 * tube, 0.0])
    t = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    path1 = c1 + np.stack([R * np.cos(t), R * np.sin(t), np.zeros_like(t)], 1)
    out.append(Component("bail", *geo.sweep_tube(path1, geo.circle_profile(tube, 12))))
    R2 = 1.25 * R
    c2 = c1 + [0.0, R + R2 - 2.2 * tube, 0.0]
    path2 = c2 + np.stack([np.zeros_like(t), R2 * 1.15 * np.sin(t), R2 * 0.75 * np.cos(t)], 1)
    out.append(Component("bail", *geo.sweep_tube(path2, geo.circle_profile(tube * 1.1, 12))))
    return out


def _radial_frame(path: np.ndarray, center: np.ndarray):
    """Frame for sweeping a wall profile around a circle: N radial outward in XY, B = +z."""
    n = path - center
    n[:, 2] = 0
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    b = np.tile([0.0, 0.0, 1.0], (len(path), 1))
    return n, b


def _rim_placement(p: float, h: float, bevel: float, r: float) -> tuple[float, float]:
    """Where a decoration of radius ``r`` runs across the rim at ``deco_position`` ``p``: its
    outward offset from the outline and its height z. The path climbs the body's surface (side
    wall for p < 0.2, the rounded bevel up to 0.7, then inward on the front face) and stays
    ``0.3 r`` outside it, so pieces sit on the metal rather than inside it."""
    lift = 0.3 * r
    if p < 0.2:  # side wall: from mid-height up to where the bevel starts
        return lift, (p / 0.2) * (h - bevel)
    if p < 0.7:  # along the quarter-round bevel
        phi = (p - 0.2) / 0.5 * np.pi / 2
        inset = bevel * (1 - np.cos(phi))
        return -inset + lift * np.cos(phi), (h - bevel) + bevel * np.sin(phi) + lift * np.sin(phi)
    return -(bevel + (p - 0.7) / 0.3 * 1.5 * r), h + lift  # on the flat front face


def decoration(params, poly: Polygon) -> list[Component]:
    """Pass 2: decorate the body's outline ``poly`` with the chosen style (deterministic)."""
    h = params["thickness"] / 2
    bevel = _bevel(params)
    style = params["decoration"]
    r = params["deco_size"]
    p = params["deco_position"]
    count = _count(params, "deco_count")
    offset, z = _rim_placement(p, h, bevel, r)
    path_poly = poly.buffer(offset, quad_segs=16) if abs(offset) > 1e-6 else poly
    if path_poly.geom_type != "Polygon":
        path_poly = max(path_poly.geoms, key=lambda g: g.area)
    out: list[Component] = []
    if style == "rope":
        n = max(16 * count, 320)  # 16 samples per twist
        pts, nrm2 = _path_from_top(path_poly, n)
        core = np.column_stack([pts, np.full(n, z)])
        nrm = np.column_stack([nrm2, np.zeros(n)])
        ez = np.tile([0.0, 0.0, 1.0], (n, 1))
        u = np.arange(n) / n * 2 * np.pi * count
        for s in range(2):
            a = u + np.pi * s
            strand = core + 0.5 * r * (np.cos(a)[:, None] * nrm + np.sin(a)[:, None] * ez)
            out.append(Component("decoration", *geo.sweep_tube(strand, geo.circle_profile(0.58 * r, 7)),
                                 symmetry_group="rope_strands"))
        return out
    pts, nrm2 = _path_from_top(path_poly, count, phase=0.5)
    for k in range(count):
        c = np.array([pts[k, 0], pts[k, 1], z])
        nr = np.array([nrm2[k, 0], nrm2[k, 1], 0.0])
        if style == "beads":
            piece = geo.uv_sphere(c, r, 8, 14)
        elif style == "spikes":
            piece = geo.cone_spike(c - 0.5 * r * nr, nr, params["spike_length"] + 0.5 * r, r, 12)
        else:  # loops: filigree rings standing out of the edge, in the face plane
            lc = c + nr * 0.75 * r * 1.6
            t = np.linspace(0, 2 * np.pi, 28, endpoint=False)
            tan = np.array([-nr[1], nr[0], 0.0])
            ring = lc + (1.6 * r) * (np.cos(t)[:, None] * nr + 0.8 * np.sin(t)[:, None] * tan)
            piece = geo.sweep_tube(ring, geo.circle_profile(0.28 * r, 8))
        out.append(Component("decoration", *piece, symmetry_group=f"{style}"))
    return out


@register_ruleset
class JewelryRuleSet(RuleSet):
    """3D pendants: main shape pass, then a decoration pass along the outline.

    See the module docstring for parameters, frame and watertightness.
    """

    name = "jewelry"
    version = "3"
    dimension = 3
    space = _make_space()
    parts = ("body", "stone", "bail", "decoration")
    watertight = True

    def generate(self, params, rng):
        _check_combination(params)
        poly = body_polygon(params)
        return main_shape(params, poly) + decoration(params, poly)

    @staticmethod
    def valid_combinations() -> list[dict]:
        return valid_combinations()

    def canonical_views(self, params=None):
        from shapefam.procedural.base import ViewSpec
        # Front (face) view first: the outline and its decoration read best from +Z.
        return [ViewSpec(0.0, 0.0), ViewSpec(30.0, 15.0), ViewSpec(90.0, 0.0)]
