"""The containers rule set (thesis 2.4.1, Table 2.1: 24 continuous parameters, 1 discrete with 27 values).

"The PM rule set for containers generates 3D shapes using vertical rods, generalized cylinders and
trapezoids on the side walls, and a fractal geometry at the base." The thesis built it in Deco;
this is a pure-Python rule set with the same statistics and ingredients:

* a **body profile** r(t) along the height (a generalized cylinder) from one of three families:
  ``vase`` (bulging belly, narrow neck), ``bowl`` (low, opening upward), ``jar`` (near-straight,
  tapered walls);
* a **wall** built on that profile: ``solid`` (a thick revolved shell), ``rods`` (vertical, optionally
  twisted rods with binding bands), ``panels`` (trapezoid panels separated by struts, with bands);
* a **base**: ``pedestal`` (a revolved trumpet foot), ``fractal`` (recursively branching legs) or
  ``koch`` (two tiers of Koch-snowflake plinths);
* a rim (a torus on the flared lip) and 0, 1 or 2 handles.

The discrete parameter ``type`` is ``"<body>-<wall>-<base>"`` (3 x 3 x 3 = 27 values). Which continuous
parameters apply depends on it (``neck_length`` only for vases, rod parameters only for rod walls,
...); see :data:`SPACE` and ``SPACE.mask``.

Every component is a closed, outward-oriented 2-manifold; components overlap where they join (a
slicer prints their union), so a container is ready to 3D-print as STL. The shape is fully
determined by its parameters; the seed is recorded but changes nothing. Containers stand on y = 0
and are upright along +Y.

Counts (``rod_count``, ``leg_count``, ...) are integer parameters: sampled as integers (each equally
likely) and rounded when building, so a network's continuous prediction of 1.8 handles builds 2.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
import trimesh

from shapefam.procedural.base import Component, RuleSet, register_ruleset
from shapefam.procedural.meshing import (extrude_polygon, extrude_convex, merge, revolve, revolve_tube,
                                         split_blocks, sweep_tubes, thick_patches)
from shapefam.procedural.space import ContinuousParameter as C
from shapefam.procedural.space import DiscreteParameter, ParameterSpace

BODIES = ("vase", "bowl", "jar")
WALLS = ("solid", "rods", "panels")
BASES = ("pedestal", "fractal", "koch")
TYPES = tuple(f"{b}-{w}-{f}" for b in BODIES for w in WALLS for f in BASES)

CONTINUOUS = (
    C("height", 0.8, 1.6, "", description="body height before the family's scale (bowls are low)"),
    C("base_radius", 0.15, 0.45, "", description="radius at the bottom of the body"),
    C("belly_radius", 0.3, 0.7, "", description="widest radius of the body"),
    C("belly_position", 0.2, 0.7, "fraction", description="height of the belly; for bowls, the curvature"),
    C("mouth_radius", 0.15, 0.6, "", description="radius at the top (vases: 0.25-0.75 of the belly)"),
    C("neck_length", 0.05, 0.35, "fraction", description="straight neck of a vase, as a fraction of its height"),
    C("rim_thickness", 0.012, 0.04, "", description="tube radius of the rim"),
    C("rim_flare", 0.0, 0.12, "", description="how far the lip flares outward"),
    C("handle_count", 0.0, 2.0, "count", description="0, 1 or 2 handles"),
    C("handle_height", 0.35, 0.8, "fraction", description="height of the handle centre on the body"),
    C("handle_size", 0.06, 0.22, "", description="how far a handle reaches out"),
    C("wall_thickness", 0.015, 0.05, "", description="shell thickness of a solid wall"),
    C("rod_count", 8.0, 28.0, "count", description="number of vertical rods"),
    C("rod_radius", 0.008, 0.022, "", description="radius of a rod"),
    C("rod_twist", 0.0, 120.0, "deg", description="helical twist of the rods from bottom to top"),
    C("panel_count", 5.0, 14.0, "count", description="number of trapezoid panels"),
    C("panel_gap", 0.25, 0.65, "fraction", description="gap between panels, as a fraction of their pitch"),
    C("panel_taper", 0.5, 1.5, "ratio", description="top width / bottom width of a panel (trapezoid)"),
    C("strut_radius", 0.008, 0.022, "", description="radius of the struts between panels"),
    C("band_count", 0.0, 3.0, "count", description="horizontal bands binding rods or panels (0-3)"),
    C("foot_height", 0.04, 0.16, "", description="height of the base"),
    C("fractal_depth", 1.0, 3.0, "count", description="recursion depth of the fractal base (1-3)"),
    C("fractal_spread", 0.3, 1.0, "fraction", description="branch spread of legs / spike size of Koch tiers"),
    C("leg_count", 3.0, 6.0, "count", description="legs of a fractal base / sides of the Koch polygon"),
)

_WALL_PARAMS = {"solid": {"wall_thickness"},
                "rods": {"rod_count", "rod_radius", "rod_twist", "band_count"},
                "panels": {"panel_count", "panel_gap", "panel_taper", "strut_radius", "band_count"}}
_BASE_PARAMS = {"pedestal": set(),
                "fractal": {"fractal_depth", "fractal_spread", "leg_count"},
                "koch": {"fractal_depth", "fractal_spread", "leg_count"}}


def _applies() -> dict[str, set[str]]:
    out = {}
    for t in TYPES:
        body, wall, base = t.split("-")
        out[t] = ({"neck_length"} if body == "vase" else set()) | _WALL_PARAMS[wall] | _BASE_PARAMS[base]
    return out


SPACE = ParameterSpace(CONTINUOUS, (DiscreteParameter("type", TYPES, "body-wall-base"),), _applies())

PARTS = ("wall", "rod", "panel", "strut", "floor", "rim", "band", "handle", "base")

ROWS = 28       # samples of the profile along the height
SEGMENTS = 64   # around a revolved surface


def _count(params: dict, name: str) -> int:
    """A count parameter as built: rounded to the nearest integer of its range."""
    return int(SPACE.parameter(name).built_value(params[name]))


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


class Profile:
    """The body's generalized cylinder: radius r(t) and height y(t) for t in [0, 1]."""

    def __init__(self, params: dict, body: str, y0: float):
        from scipy.interpolate import PchipInterpolator

        h, rb, rw = params["height"], params["base_radius"], params["belly_radius"]
        bp, rm = params["belly_position"], params["mouth_radius"]
        if body == "vase":
            H = h
            neck = params["neck_length"]
            belly = rw + 0.5 * rb  # always wider than the base
            mouth = belly * (0.25 + 0.5 * (rm - 0.15) / 0.45)  # a vase's mouth is narrower than its belly
            shoulder = 1.0 - neck
            tb = bp * shoulder
            knots_t = [0.0, tb, shoulder, 1.0]
            knots_r = [rb, belly, mouth, mouth * 1.04]
            if shoulder - tb > 0.25:  # a softer shoulder between belly and neck
                knots_t.insert(2, tb + 0.6 * (shoulder - tb))
                knots_r.insert(2, 0.5 * (belly + mouth) + 0.12 * (belly - mouth))
            self._f = PchipInterpolator(knots_t, knots_r)
        elif body == "bowl":
            H = 0.42 * h
            R = 0.65 * rw + 0.45 * rm + 0.08
            r0 = min(rb * 0.8, 0.6 * R)
            e = 0.35 + 1.2 * (bp - 0.2)  # belly_position shapes the curve: low = round, high = conical
            self._f = lambda t: r0 + (R - r0) * np.sin(np.clip(t, 0, 1) * np.pi / 2) ** e
        else:  # jar: near-straight tapered walls with a gentle bulge
            H = 0.8 * h
            r1 = max(rm, 0.12)
            bulge = 0.3 * (rw - 0.35)  # slightly waisted to clearly bellied
            self._f = lambda t: rb + (r1 - rb) * t + bulge * np.sin(np.pi * np.clip(t, 0, 1)) \
                * np.exp(-((t - bp) ** 2) / 0.18)
        self.H, self.y0 = H, y0
        self.flare = params["rim_flare"]

    def radius(self, t):
        t = np.asarray(t, dtype=np.float64)
        r = np.asarray(self._f(t), dtype=np.float64) + self.flare * _smoothstep((t - 0.82) / 0.18) ** 2
        return np.maximum(r, 0.08)

    def height(self, t):
        return self.y0 + self.H * np.asarray(t, dtype=np.float64)

    def sample(self, n: int = ROWS):
        """t, r, y, and the outward unit normal (nr, ny) of the profile curve at n points."""
        t = np.linspace(0.0, 1.0, n)
        r, y = self.radius(t), self.height(t)
        dr, dy = np.gradient(r), np.gradient(y)
        L = np.hypot(dr, dy)
        return t, r, y, dy / L, -dr / L

    @property
    def top(self) -> float:
        return self.y0 + self.H


def _cyl(r, y, phi):
    """Cylindrical (r, y, phi) -> Cartesian (x, y, z), broadcasting."""
    r, y, phi = np.broadcast_arrays(r, y, phi)
    return np.stack([r * np.cos(phi), y, r * np.sin(phi)], axis=-1)


@lru_cache(maxsize=1)
def _unit_sphere():
    s = trimesh.creation.icosphere(subdivisions=1)
    return np.asarray(s.vertices), np.asarray(s.faces, dtype=np.int64)


def _spheres(centers: np.ndarray, radii: np.ndarray):
    v, f = _unit_sphere()
    k = len(centers)
    verts = (centers[:, None, :] + radii[:, None, None] * v[None]).reshape(-1, 3)
    faces = (f[None] + (np.arange(k) * len(v))[:, None, None]).reshape(-1, 3)
    return verts, faces


def _floor(prof: Profile, thickness: float, extra: float) -> Component:
    r0 = float(prof.radius(0.0)) + extra
    y0 = prof.y0
    return Component("floor", *revolve(np.array([[0, y0], [r0, y0], [r0, y0 + thickness], [0, y0 + thickness]]),
                                       SEGMENTS))


def _rim(prof: Profile, radius_offset: float, tube: float) -> Component:
    r1 = float(prof.radius(1.0)) + radius_offset
    return Component("rim", *revolve_tube(r1, prof.top, tube, SEGMENTS, 10))


def _bands(prof: Profile, n: int, tube: float, inset: float = 0.0) -> list[Component]:
    out = []
    for k in range(n):
        t = (k + 1) / (n + 1) * 0.92
        out.append(Component("band", *revolve_tube(float(prof.radius(t)) - inset, float(prof.height(t)),
                                                   tube, SEGMENTS, 8, squash=1.6)))
    return out


# ----------------------------------------------------------------------------- walls
def _solid_wall(prof: Profile, params: dict) -> list[Component]:
    w = params["wall_thickness"]
    t, r, y, nr, ny = prof.sample(ROWS + 8)
    ri, yi = r - w * nr, y - w * ny
    floor_y = prof.y0 + w
    keep = yi > floor_y + 0.5 * w
    ri, yi = ri[keep][::-1], yi[keep][::-1]  # inner wall from the top down
    outer = np.column_stack([r, y])
    inner = np.column_stack([ri, yi])
    r_floor = max(float(ri[-1]) - 0.3 * w, 0.02)
    profile = np.concatenate([[[0.0, prof.y0]], outer, inner, [[r_floor, floor_y], [0.0, floor_y]]])
    comps = [Component("wall", *revolve(profile, SEGMENTS))]
    comps.append(_rim(prof, -0.5 * w, params["rim_thickness"] + 0.5 * w))
    return comps


def _rod_wall(prof: Profile, params: dict) -> list[Component]:
    n = _count(params, "rod_count")
    rr = params["rod_radius"]
    twist = np.radians(params["rod_twist"])
    t, r, y, _, _ = prof.sample(ROWS)
    phi = 2 * np.pi * np.arange(n)[:, None] / n + twist * t[None, :]
    paths = _cyl(r[None, :] - 0.2 * rr, y[None, :], phi)
    paths[:, 0, 1] += 0.01  # start inside the floor, end inside the rim
    v, f = sweep_tubes(paths, rr, sides=8)
    comps = [Component("rod", pv, pf, symmetry_group="rods") for pv, pf in split_blocks(v, f, n)]
    comps.append(_floor(prof, 0.035, rr))
    comps.append(_rim(prof, 0.0, params["rim_thickness"] + 0.8 * rr))
    comps += _bands(prof, _count(params, "band_count"), 1.3 * rr)
    return comps


def _panel_wall(prof: Profile, params: dict) -> list[Component]:
    n = _count(params, "panel_count")
    pitch = 2 * np.pi / n
    gap, taper, sr = params["panel_gap"], params["panel_taper"], params["strut_radius"]
    t, r, y, nr, ny = prof.sample(ROWS)
    half0 = 0.5 * pitch * (1 - gap)
    half = np.minimum(half0 * (1 + (taper - 1) * t), 0.5 * pitch * 0.92)  # trapezoid: width varies with height
    cols = 7
    s = np.linspace(-1.0, 1.0, cols)
    th = 0.6 * sr + 0.004
    centre = pitch * np.arange(n)[:, None, None]
    phi = centre + half[None, :, None] * s[None, None, :]                 # (n, rows, cols)
    ro, yo = (r + th * nr)[None, :, None], (y + th * ny)[None, :, None]
    rin, yin = (r - th * nr)[None, :, None], (y - th * ny)[None, :, None]
    outer, inner = _cyl(ro, yo, phi), _cyl(rin, yin, phi)
    v, f = thick_patches(outer, inner)
    comps = [Component("panel", pv, pf, symmetry_group="panels") for pv, pf in split_blocks(v, f, n)]
    sphi = pitch * (np.arange(n)[:, None] + 0.5) + 0.0 * t[None, :]
    spaths = _cyl(r[None, :], y[None, :], sphi)
    spaths[:, 0, 1] += 0.01
    sv, sf = sweep_tubes(spaths, sr, sides=8)
    comps += [Component("strut", pv, pf, symmetry_group="struts") for pv, pf in split_blocks(sv, sf, n)]
    comps.append(_floor(prof, 0.035, sr))
    comps.append(_rim(prof, 0.0, params["rim_thickness"] + 0.8 * sr))
    comps += _bands(prof, _count(params, "band_count"), 1.2 * sr + th)
    return comps


# ----------------------------------------------------------------------------- handles
def _handles(prof: Profile, params: dict, inset: float, anchors=None) -> list[Component]:
    """0-2 C-shaped handles on the +X / -X sides (in profile from the canonical +Z view).

    ``anchors(t) -> (m,) angles`` lists where the wall has material at height fraction t (the rods
    of a rod wall); each handle end then snaps to the nearest one, so that it is attached.
    """
    k = _count(params, "handle_count")
    if k == 0:
        return []
    tc = params["handle_height"]
    span = 0.42 if prof.H > 0.6 else 0.62  # of the body height: low bowls get relatively taller handles
    t0, t1 = max(tc - span / 2, 0.06), min(tc + span / 2, 0.95)
    tube = 0.008 + 1.2 * params["rim_thickness"]
    s = np.linspace(0.0, np.pi, 24)
    tt = t0 + (t1 - t0) * (1 - np.cos(s)) / 2
    # A smooth C between the two attachment points: a chord plus a sine bulge, the bulge large
    # enough to clear the body wherever the body swells between them.
    ends = prof.radius(np.array([t0, t1])) - inset
    chord = ends[0] + (ends[1] - ends[0]) * (tt - t0) / (t1 - t0)
    bump = np.sin(s) ** 0.8
    inner = slice(2, -2)
    swell = max(float(np.max((prof.radius(tt[inner]) - chord[inner]) / bump[inner])), 0.0)
    span_y = prof.H * (t1 - t0)
    reach = swell + 2.0 * tube + params["handle_size"] * min(1.0, span_y / 0.4)  # C-shaped, not a flat loop
    rad = chord + reach * bump
    ys = prof.height(tt)
    comps = []
    for i in range(k):
        phi_a = phi_b = i * np.pi
        if anchors is not None:
            a0, a1 = anchors(t0), anchors(t1)
            phi_a = a0[np.argmin(np.abs(np.angle(np.exp(1j * (a0 - phi_a)))))]
            phi_b = a1[np.argmin(np.abs(np.angle(np.exp(1j * (a1 - phi_a)))))]
            phi_b = phi_a + np.angle(np.exp(1j * (phi_b - phi_a)))
        phi = phi_a + (phi_b - phi_a) * (tt - t0) / (t1 - t0)
        path = _cyl(rad, ys, phi)
        v, f = sweep_tubes(path[None], tube, sides=10)
        comps.append(Component("handle", v, f, symmetry_group="handles" if k > 1 else None))
    return comps


# ----------------------------------------------------------------------------- bases
def _pedestal(rb: float, h: float) -> list[Component]:
    R = rb * 1.15 + 0.04
    rs = max(rb * 0.45, 0.07)
    u = np.linspace(0, 1, 14)
    # Trumpet foot: a thin flange at the ground sweeping up into a stem.
    r_curve = rs + (R - rs) * (1 - u) ** 2.2
    y_curve = 0.12 * h + 0.88 * h * u
    prof = np.concatenate([[[0.0, 0.0], [R, 0.0]], np.column_stack([r_curve, y_curve])[:-1],
                           [[rs, h + 0.02], [0.0, h + 0.02]]])
    return [Component("base", *revolve(prof, SEGMENTS))]


def _fractal_legs(params: dict, rb: float, y_top: float) -> list[Component]:
    n = _count(params, "leg_count")
    depth = _count(params, "fractal_depth")
    spread = params["fractal_spread"]
    levels = depth + 1
    rho0, rho_end = 0.45 * rb, max(1.5 * rb, 0.32)
    tube0 = 0.03 + 0.06 * rb
    comps = []
    for i in range(n):
        segs, joints = [], []
        # (rho, phi, y) of a branch start; children split tangentially, halving their spread.
        frontier = [(rho0, 2 * np.pi * i / n)]
        for lev in range(levels):
            a, b = lev / levels, (lev + 1) / levels
            rho_a, rho_b = rho0 + (rho_end - rho0) * a ** 0.7, rho0 + (rho_end - rho0) * b ** 0.7
            tube = tube0 * 0.75 ** lev
            ya = y_top + 0.01 - (y_top + 0.01 - 1.6 * tube) * a
            yb = y_top + 0.01 - (y_top + 0.01 - 1.6 * tube) * b
            # Tip groups stay within 40 % of the pitch, so neighbouring legs never merge.
            dphi = spread * (0.8 * np.pi / n) * 0.6 ** (lev - 1)
            new = []
            for rho, phi in frontier:
                kids = [phi] if lev == 0 else [phi - dphi / 2, phi + dphi / 2]
                for q in kids:
                    segs.append((_cyl(rho_a, ya, phi), _cyl(rho_b, yb, q), tube))
                    joints.append((_cyl(rho_b, yb, q), tube * 1.15))
                    new.append((rho_b, q))
            frontier = new
        # All straight branches of this leg in one sweep, each overshooting its ends by half its
        # radius so consecutive branches overlap; spheres fill the joints and make the feet.
        p0 = np.array([a for a, _, _ in segs])
        p1 = np.array([b for _, b, _ in segs])
        tubes = np.array([r for _, _, r in segs])
        d = (p1 - p0) / np.linalg.norm(p1 - p0, axis=1, keepdims=True)
        paths = np.stack([p0 - 0.5 * tubes[:, None] * d, p1 + 0.5 * tubes[:, None] * d], axis=1)
        tv, tf = sweep_tubes(paths, np.repeat(tubes[:, None], 2, axis=1), sides=8)
        sv, sf = _spheres(np.array([c for c, _ in joints]), np.array([r for _, r in joints]))
        pieces_v, pieces_f = [tv, sv], [tf, sf + len(tv)]
        comps.append(Component("base", np.concatenate(pieces_v), np.concatenate(pieces_f), symmetry_group="legs"))
    return comps


def koch_polygon(sides: int, radius: float, depth: int, spike: float, phase: float = 0.0) -> np.ndarray:
    """(m, 2) corners of a Koch snowflake grown outward from a regular polygon (counter-clockwise).

    ``spike`` scales the height of each new triangle (1 = the classic equilateral bump); with
    ``sides >= 3`` and ``spike <= 1`` the polygon stays simple.
    """
    a = phase + 2 * np.pi * np.arange(sides) / sides
    pts = radius * np.column_stack([np.cos(a), np.sin(a)])
    for _ in range(depth):
        p0, p1 = pts, np.roll(pts, -1, axis=0)
        d = p1 - p0
        normal = np.column_stack([d[:, 1], -d[:, 0]])  # outward for a counter-clockwise polygon
        q1, q3 = p0 + d / 3, p0 + 2 * d / 3
        peak = p0 + d / 2 + normal * (np.sqrt(3) / 6) * spike
        pts = np.stack([p0, q1, peak, q3], axis=1).reshape(-1, 2)
    return pts


def koch_bumps(sides: int, radius: float, depth: int, spike: float, phase: float = 0.0,
               overlap: float = 0.3) -> list[np.ndarray]:
    """The pieces a Koch snowflake adds to a regular polygon, level by level.

    Returns a list of ``depth`` arrays of shape (m_level, 5, 2): each bump triangle (q1, peak, q3)
    on the middle third of an edge, extended ``overlap`` of its height inward into its parent as a
    convex "house" pentagon, so that the polygon and all pieces together cover exactly the
    snowflake of :func:`koch_polygon`. Building the plinth from these convex, overlapping pieces
    (instead of triangulating the snowflake outline) keeps every face well shaped: a
    triangulation of the outline has zero-area slivers along its collinear runs.
    """
    a = phase + 2 * np.pi * np.arange(sides) / sides
    pts = radius * np.column_stack([np.cos(a), np.sin(a)])
    edges = np.stack([pts, np.roll(pts, -1, axis=0)], axis=1)  # (m, 2, 2), counter-clockwise
    levels = []
    h = (np.sqrt(3) / 6) * spike
    for _ in range(depth):
        p0, p1 = edges[:, 0], edges[:, 1]
        d = p1 - p0
        normal = np.column_stack([d[:, 1], -d[:, 0]])  # outward, length |d|
        q1, q3 = p0 + d / 3, p0 + 2 * d / 3
        peak = p0 + d / 2 + normal * h
        inward = normal * h * overlap
        levels.append(np.stack([q1 - inward, q3 - inward, q3, peak, q1], axis=1))
        # Exposed edges of the next level: the four segments of each subdivided edge.
        edges = np.stack([np.stack([p0, q1], 1), np.stack([q1, peak], 1), np.stack([peak, q3], 1),
                          np.stack([q3, p1], 1)], axis=1).reshape(-1, 2, 2)
    return levels


def _koch_plinth(params: dict, rb: float, h: float) -> list[Component]:
    """Two tiers of Koch snowflakes; each finer level of bumps a step lower (a terraced fractal)."""
    n = _count(params, "leg_count")
    depth = _count(params, "fractal_depth")
    spike = params["fractal_spread"]
    R = rb * 1.25 + 0.12
    out = []
    for radius, phase, y0, top in [(R, 0.0, 0.0, 0.5 * h), (0.72 * R, np.pi / n, 0.5 * h - 0.01, h + 0.015)]:
        thick = top - y0
        a = phase + 2 * np.pi * np.arange(n) / n
        poly = radius * np.column_stack([np.cos(a), np.sin(a)])
        pieces = [extrude_polygon(poly, y0, top)]
        for lev, tris in enumerate(koch_bumps(n, radius, depth, spike, phase)):
            pieces.append(extrude_convex(tris, y0, top - 0.12 * thick * (lev + 1)))
        out.append(Component("base", *merge(pieces)))
    return out


@register_ruleset
class ContainersRuleSet(RuleSet):
    """Vases, bowls and jars with solid, rod or panel walls on pedestal, fractal or Koch bases."""

    name = "containers"
    version = "2"
    lengths = ("height", "base_radius", "belly_radius", "mouth_radius", "rim_thickness", "rim_flare",
               "handle_size", "wall_thickness", "rod_radius", "strut_radius", "foot_height")
    dimension = 3
    space = SPACE
    parts = PARTS
    watertight = True

    def generate(self, params, rng):
        body, wall, base = params["type"].split("-")
        fh = params["foot_height"]
        y0 = {"pedestal": fh, "fractal": 0.08 + 1.6 * fh, "koch": fh}[base]
        prof = Profile(params, body, y0)
        anchors = None
        if wall == "solid":
            comps = _solid_wall(prof, params)
            inset = 0.5 * params["wall_thickness"]
        elif wall == "rods":
            comps = _rod_wall(prof, params)
            inset = params["rod_radius"]
            n_rods, twist = _count(params, "rod_count"), np.radians(params["rod_twist"])
            anchors = lambda t: 2 * np.pi * np.arange(n_rods) / n_rods + twist * t  # noqa: E731
        else:
            comps = _panel_wall(prof, params)
            inset = 0.0
        comps += _handles(prof, params, inset, anchors)
        rb = float(prof.radius(0.0))
        if base == "pedestal":
            comps += _pedestal(rb, y0)
        elif base == "fractal":
            comps += _fractal_legs(params, rb, y0)
        else:
            comps += _koch_plinth(params, rb, y0)
        ground = min(float(c.vertices[:, 1].min()) for c in comps)
        for c in comps:  # stand exactly on y = 0
            c.vertices = c.vertices - np.array([0.0, ground, 0.0])
        return comps

    def is_rotationally_symmetric(self, params) -> bool:
        """Without handles every container has n-fold symmetry about +Y: one side view suffices."""
        return _count(params, "handle_count") == 0
