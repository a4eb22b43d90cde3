"""2D tree geometry: a trunk, recursively branching tapered limbs and leaves, as filled polygons.

Growth follows Weber & Penn (1995) in the plane: a crown envelope scales first-level branch
lengths by height, each level has its own count, angle, length ratio and curvature, branch tips
may split, tropism turns branches up or down, the trunk flares at the base. All randomness comes
from one ``numpy.random.Generator``; the same inputs give the same polygons.

Frame: the ground is y = 0, the trunk base at x = 0, +y up; scene units (a tree is 1-2.5 tall).
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from shapefam.procedural.trees_families import Family

__all__ = ["TreePolygons", "grow_tree", "mirror_polygons", "SIDED_PARAMETERS", "envelope_ratio", "leaf_template",
           "extrude_polygons"]

_SEGMENTS = (14, 9, 6, 5)  # polyline segments of a branch per level (trunk = level 0)
MAX_BRANCHES = 320  # growth stops adding branches beyond this (keeps a build bounded)
MAX_LEAVES = 2200
_LENGTH_BOOST = (1.0, 1.5, 1.2, 1.0)  # per level: crowns as wide as real ones at family ratios


@dataclass
class TreePolygons:
    """The 2D filled geometry of one tree.

    Attributes
    ----------
    wood : list of (k, 2) float64
        Trunk, limb and root ribbons, counter-clockwise, drawn first.
    leaves : list of (k, 2) float64
        Leaf (and blossom, fruit) shapes, counter-clockwise, drawn over the wood.
    wood_triangles, leaf_triangles : list of (t, 3) int64
        A triangulation of each polygon (ribbons: strips; leaves: their template's), used by the
        extrusion.
    wood_group, leaf_group : list of int
        Which first-level limb each polygon belongs to (0 = trunk and everything not in a limb);
        the rule set turns limbs into symmetric components.
    wood_level : list of int
        Branch level of each wood polygon (0 = trunk).
    """

    wood: list = field(default_factory=list)
    leaves: list = field(default_factory=list)
    wood_triangles: list = field(default_factory=list)
    leaf_triangles: list = field(default_factory=list)
    wood_group: list = field(default_factory=list)
    leaf_group: list = field(default_factory=list)
    wood_level: list = field(default_factory=list)

    def bounds(self) -> np.ndarray:
        """(2, 2) float: min and max corner over all polygons."""
        allp = np.concatenate(self.wood + self.leaves)
        return np.stack([allp.min(0), allp.max(0)])


def envelope_ratio(kind: str, u: np.ndarray | float) -> np.ndarray:
    """Weber & Penn shape ratio at height ``u`` in [0, 1] of the crown (0 = lowest branch)."""
    u = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
    if kind == "conical":
        return 1.0 - 0.9 * u
    if kind == "spherical":
        return 0.2 + 0.8 * np.sin(np.pi * (0.1 + 0.85 * u))
    if kind == "hemispherical":
        return 0.2 + 0.8 * np.cos(0.5 * np.pi * u)
    if kind == "cylindrical":
        return np.ones_like(u)
    if kind == "tapered_cylindrical":
        return 0.5 + 0.5 * (1 - u)
    if kind == "flame":
        return np.where(u < 0.7, 0.3 + 0.7 * u / 0.7, 1.0 - 0.9 * (u - 0.7) / 0.3)
    if kind == "inverse_conical":
        return 0.35 + 0.65 * u
    if kind == "tend_flame":
        return np.where(u < 0.7, 0.5 + 0.5 * u / 0.7, 0.5 + 0.5 * (1 - u) / 0.3)
    raise ValueError(f"unknown envelope {kind!r}")


# --------------------------------------------------------------------------- leaf shapes
def _star_shaped(r_of_theta, k: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """A polygon given in polar form around a center at (0.5, 0) (leaf from base (0,0) to tip (1,0));
    triangulated as a fan from the center, which is valid for star-shaped outlines."""
    t = np.linspace(-np.pi, np.pi, k, endpoint=False)
    r = r_of_theta(t)
    pts = np.stack([0.5 + r * np.cos(t), r * np.sin(t)], 1)
    pts = np.vstack([[0.5, 0.0], pts])
    j = np.arange(k)
    tri = np.stack([np.zeros(k, int), 1 + j, 1 + (j + 1) % k], 1)
    return pts, tri


def _ellipse_r(a, b):
    return lambda t: a * b / np.sqrt((b * np.cos(t)) ** 2 + (a * np.sin(t)) ** 2)


def leaf_template(kind: str) -> tuple[np.ndarray, np.ndarray]:
    """``(points (k, 2), triangles (t, 3))`` of a unit leaf from its base (0, 0) to its tip near
    (1, 0); the first point is an interior center that the fan triangulation uses."""
    if kind in ("ellipse", "round"):
        b = 0.32 if kind == "ellipse" else 0.48
        return _star_shaped(_ellipse_r(0.5, b), 14)
    if kind == "ovate":  # egg shaped, broad at the base, pointed tip
        return _star_shaped(lambda t: _ellipse_r(0.5, 0.3)(t) * (1 - 0.25 * np.cos(t) ** 3), 14)
    if kind == "lanceolate":
        return _star_shaped(lambda t: _ellipse_r(0.5, 0.1)(t), 12)
    if kind == "leaflet":
        return _star_shaped(lambda t: _ellipse_r(0.5, 0.07)(t), 8)
    if kind == "lobed":  # oak: rounded lobes along the sides
        return _star_shaped(lambda t: _ellipse_r(0.5, 0.3)(t) * (1 + 0.22 * np.cos(7 * t)), 28)
    if kind == "palmate":  # maple: five pointed lobes
        # |sin|^0.7 has a cusp at its zeros: pointed lobe tips (blossoms below have round ones).
        return _star_shaped(lambda t: 0.5 * (1 - 0.62 * np.abs(np.sin(2.5 * t)) ** 0.7), 40)
    if kind == "fan":  # ginkgo: a wedge opening towards the tip, notched in the middle
        def fan(t):
            w = np.clip(1 - (np.abs(t) / 1.25) ** 4, 0.08, None) * 0.5
            return w * (1 - 0.25 * np.exp(-(t / 0.12) ** 2))
        return _star_shaped(fan, 20)
    if kind == "needle":  # a tuft of needles: thin spikes fanning from the base
        return _star_shaped(lambda t: 0.06 + 0.44 * np.abs(np.cos(3.5 * t)) ** 6 * (np.abs(t) < 1.8), 28)
    if kind == "scale":  # a rounded, bumpy clump of scale foliage
        return _star_shaped(lambda t: 0.45 * (1 + 0.12 * np.cos(9 * t)), 27)
    if kind == "blossom":  # five-petal flower
        return _star_shaped(lambda t: 0.45 * (0.45 + 0.55 * np.abs(np.cos(2.5 * t))), 30)
    raise ValueError(f"unknown leaf shape {kind!r}")


# --------------------------------------------------------------------------- growth
@dataclass
class _Branch:
    start: np.ndarray
    angle: float
    length: float
    width: float
    level: int
    group: int
    splits_left: int = 1
    is_root: bool = False


def _interp(x: float, xp: list, fp: list) -> float:
    """``np.interp`` for one point on Python lists, bit for bit (same bracketing and formula),
    without numpy's per-call overhead: a tree makes thousands of these calls."""
    if x <= xp[0]:
        return fp[0]
    if x >= xp[-1]:
        return fp[-1]
    j = bisect.bisect_right(xp, x) - 1
    if xp[j] == x:
        return fp[j]
    return (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]) * (x - xp[j]) + fp[j]


def _arc_length(pts: np.ndarray) -> np.ndarray:
    """Cumulative length along a polyline (m, 2), starting at 0."""
    s = np.zeros(len(pts))
    np.cumsum(np.hypot(pts[1:, 0] - pts[:-1, 0], pts[1:, 1] - pts[:-1, 1]), out=s[1:])
    return s


@lru_cache(maxsize=64)
def _ribbon_triangles(n: int) -> np.ndarray:
    """Cap triangulation of a ribbon over ``n`` skeleton points (read-only, shared): vertex
    ``i`` is right[i], ``2n-1-i`` is left[i]."""
    i = np.arange(n - 1)
    r0, r1, l0, l1 = i, i + 1, 2 * n - 1 - i, 2 * n - 2 - i
    tri = np.concatenate([np.stack([r0, r1, l1], 1), np.stack([r0, l1, l0], 1)]).astype(np.int64)
    tri.setflags(write=False)
    return tri


class _Grower:
    def __init__(self, fam: Family, p: dict, rng: np.random.Generator):
        self.f, self.p, self.rng = fam, p, rng
        self.out = TreePolygons()
        self.leaf_pts, self.leaf_tri = leaf_template(fam.leaf) if fam.leaf != "none" else (None, None)
        self.n_groups = 0
        self.leaf_requests: list[tuple[np.ndarray, np.ndarray, np.ndarray, int]] = []  # base, angle, size, group

    # ------------------------------------------------------------- skeleton of one branch
    def _polyline(self, b: _Branch) -> tuple[np.ndarray, np.ndarray]:
        f, p, rng = self.f, self.p, self.rng
        nseg = _SEGMENTS[min(b.level, 3)]
        seg = b.length / nseg
        gnarl = min(1.0, f.gnarl + p["gnarl"]) * (0.6 if b.level == 0 else 1.0)
        if b.level == 0:
            curve = math.radians(35.0 * p["trunk_lean"]) + math.radians(f.curve) * 0.3
            trop = 0.0
        else:
            curve = math.radians(f.curve + 40.0 * p["branch_curvature"])
            curve *= 1 if math.cos(b.angle) >= 0 else -1  # bend mirror-symmetrically on both sides
            trop = min(max(f.tropism + 0.4 * p["tropism"], -1.0), 1.0)
            if b.is_root or (f.weeping and b.level >= 2):
                trop = -1.0
        noise = (rng.standard_normal(nseg) * (gnarl * 0.35 / math.sqrt(nseg))).tolist()
        target = math.pi / 2 if trop > 0 else -math.pi / 2
        x, y = float(b.start[0]), float(b.start[1])
        pts = [(x, y)]
        a = b.angle
        for k in range(nseg):
            a += curve / nseg + noise[k]
            if trop:
                diff = math.atan2(math.sin(target - a), math.cos(target - a))
                a += abs(trop) * diff * 1.8 / nseg
            nx, ny = x + seg * math.cos(a), y + seg * math.sin(a)
            if ny < 0.015 and not b.is_root and b.level > 0:
                break  # a drooping branch stops where it would reach the ground
            x, y = nx, ny
            pts.append((x, y))
        if len(pts) < 2:
            pts.append((x + 0.25 * seg * math.cos(b.angle), y + 0.25 * seg * max(0.2, math.sin(b.angle))))
        pts = np.array(pts)
        t = np.arange(len(pts)) / nseg
        tip = 0.25 if b.level == 0 else 0.35
        widths = b.width * (1 - (1 - tip) * t)
        if b.level == 0:
            widths *= 1 + 1.6 * p["trunk_flare"] * np.exp(-t * 9)
        return pts, widths

    def _ribbon(self, pts: np.ndarray, widths: np.ndarray, level: int, group: int):
        d = np.empty_like(pts)
        d[1:-1] = pts[2:] - pts[:-2]
        d[0], d[-1] = pts[1] - pts[0], pts[-1] - pts[-2]
        d /= np.sqrt((d * d).sum(1))[:, None] + 1e-12
        half = (0.5 * widths)[:, None] * d[:, ::-1]   # (d_y, d_x): the normal is (-d_y, d_x)
        half[:, 0] = -half[:, 0]
        poly = np.empty((2 * len(pts), 2))
        poly[:len(pts)] = pts - half                  # counter-clockwise: right side out,
        poly[len(pts):] = (pts + half)[::-1]          # left side back
        self.out.wood.append(poly)
        self.out.wood_triangles.append(_ribbon_triangles(len(pts)))
        self.out.wood_group.append(group)
        self.out.wood_level.append(level)

    # ------------------------------------------------------------- recursion
    def grow(self):
        f, p, rng = self.f, self.p, self.rng
        height = f.trunk_length * p["height"]
        width = f.trunk_width * p["trunk_width"]
        stack = []
        for s in range(f.stems):
            if f.stems == 1:
                ang = math.pi / 2
                x0 = 0.0
            else:
                spread = math.radians(12.0 + 10.0 * p["crown_width"]) * (1 if f.leaf != "lanceolate" else 0.5)
                u = (s + 0.5) / f.stems * 2 - 1
                ang = math.pi / 2 - u * spread + 0.05 * rng.standard_normal()
                x0 = 0.04 * u
            stack.append(_Branch(np.array([x0, -0.02]), ang, height * (1 - 0.15 * abs((s + 0.5) / f.stems * 2 - 1)),
                                 width, 0, 0, splits_left=1))
        while stack:
            b = stack.pop()
            if len(self.out.wood) >= MAX_BRANCHES:
                break
            pts, widths = self._polyline(b)
            self._ribbon(pts, widths, b.level, b.group)
            if b.is_root:
                continue
            s = _arc_length(pts)
            children = self._children(b, pts, widths, s)
            stack.extend(children[::-1])
            deepest = b.level == f.levels or not any(c.level > b.level for c in children)
            # leaf_levels > levels puts leaves on the trunk's crown too (topiary balls).
            if f.leaf != "none" and b.level >= max(0, f.levels - f.leaf_levels + 1):
                self._leaves(b, pts, s, terminal=deepest)
        self._place_leaves()
        if f.fruit == "coconut":
            self._coconuts()

    def _children(self, b: _Branch, pts: np.ndarray, widths: np.ndarray, s: np.ndarray) -> list[_Branch]:
        f, p, rng = self.f, self.p, self.rng
        out: list[_Branch] = []
        level = b.level + 1
        nseg = len(pts) - 1
        sl, xl, yl, wl = s.tolist(), pts[:, 0].tolist(), pts[:, 1].tolist(), widths.tolist()

        def at(t):
            q = t * sl[-1]
            k = min(int(t * nseg), nseg - 1)
            return (np.array([_interp(q, sl, xl), _interp(q, sl, yl)]), _interp(q, sl, wl),
                    math.atan2(yl[k + 1] - yl[k], xl[k + 1] - xl[k]))

        if level <= f.levels:
            base = f.counts[level - 1]
            n = int(round(base * p["branch_density"] * (0.85 + 0.3 * rng.random())))
            if b.level == 0:
                start = min(0.95, f.start * p["branch_start"]) if not f.crown_at_top else 1.0
                if not f.excurrent:  # decurrent: limbs up the trunk, then leaders at the top
                    n = max(1, n - f.leaders)
            else:
                start = 0.2
            angle0 = math.radians(f.angles[level - 1]) * p["branch_angle"]
            for i in range(n):
                if f.crown_at_top:
                    t = 1.0
                    u = (i + 0.5) / n * 2 - 1  # fronds fan out over the crown
                    side = 1 if u >= 0 else -1
                    ang_off = u * math.radians(100.0) * p["branch_angle"] + 0.08 * rng.standard_normal()
                    child_angle = math.pi / 2 - ang_off
                else:
                    if f.whorled and b.level == 0:
                        t = start + (1 - start) * (i // 2 + 0.5) / max(1, (n + 1) // 2)
                        side = 1 if i % 2 == 0 else -1
                    else:
                        t = start + (1 - start) * (i + 0.4 + 0.3 * rng.random()) / n
                        side = 1 if (i + b.group) % 2 == 0 else -1
                    t = min(t, 0.97)
                    jitter = 0.25 * min(1.0, f.gnarl + p["gnarl"]) * rng.standard_normal()
                    child_angle = None
                pos, w, ang = at(t)
                if child_angle is None:
                    child_angle = ang - side * (angle0 + jitter)
                ratio = f.ratios[level - 1] * p["branch_length"] * _LENGTH_BOOST[level]
                if b.level == 0:
                    u = (t - start) / max(1e-6, 1 - start)
                    env = float(envelope_ratio(f.envelope, u))
                    # Pruning to the envelope; excurrent trees (conifers) follow it more strictly.
                    prune = 0.75 + 0.25 * p["prune"] if f.excurrent else p["prune"]
                    ratio *= (1 - prune) * 0.75 + prune * env * 1.1 if not f.crown_at_top else 1.0
                    length = ratio * b.length
                    if f.crown_at_top:
                        length = ratio * b.length * (0.8 + 0.2 * rng.random())
                else:
                    length = ratio * b.length * (1 - 0.5 * t)
                length *= 1 + 0.35 * p["light"] * (1 if math.cos(child_angle) > 0 else -1)
                # crown width: stretch the horizontal part of the direction
                vx, vy = p["crown_width"] * math.cos(child_angle), math.sin(child_angle)
                length *= math.hypot(vx, vy)
                child_angle = math.atan2(vy, vx)
                cw = max(w * p["child_taper"] * (0.8 if level > 1 else 1.0), 0.004)
                cw = min(cw, 0.9 * w)
                group = b.group
                if b.level == 0:
                    self.n_groups += 1
                    group = self.n_groups
                out.append(_Branch(pos - 0.3 * w * np.array([math.cos(child_angle), math.sin(child_angle)]),
                                   child_angle, length, cw, level, group))
                if f.aerial_roots and level == 1 and length > 0.2:
                    for r in range(2):
                        tr = 0.35 + 0.35 * r + 0.1 * rng.random()
                        rp = pos + tr * length * np.array([math.cos(child_angle), math.sin(child_angle)])
                        if rp[1] > 0.15:
                            out.append(_Branch(rp, -math.pi / 2, rp[1] + 0.02, 0.008, 3, group,
                                               is_root=True))
        # Forks at the tip: decurrent trunks split into leaders, branches split with some chance.
        split_p = min(1.0, f.split * (0.5 + p["split_rate"]))
        tip_pos, tip_w, tip_ang = at(1.0)
        if b.level == 0 and not f.excurrent and not f.crown_at_top:
            k = f.leaders
            for i in range(k):
                u = (i + 0.5) / k * 2 - 1
                a = tip_ang - u * math.radians(30 + 25 * p["branch_angle"]) + 0.1 * rng.standard_normal()
                vx, vy = p["crown_width"] * math.cos(a), math.sin(a)
                length = b.length * f.ratios[0] * p["branch_length"] * 1.1 * math.hypot(vx, vy)
                self.n_groups += 1
                out.append(_Branch(tip_pos.copy(), math.atan2(vy, vx), length,
                                   tip_w * 1.1 * p["child_taper"] / 0.7, 1, self.n_groups))
        elif 0 < b.level <= f.levels and b.splits_left > 0 and rng.random() < split_p:
            for sgn in (-1, 1):
                a = tip_ang + sgn * math.radians(22) * p["branch_angle"]
                out.append(_Branch(tip_pos.copy(), a, b.length * 0.55, tip_w * 0.9, b.level, b.group,
                                   splits_left=b.splits_left - 1))
        return out

    # ------------------------------------------------------------- leaves
    def _leaves(self, b: _Branch, pts: np.ndarray, s: np.ndarray, terminal: bool):
        f, p, rng = self.f, self.p, self.rng
        size = f.leaf_size * p["leaves_size"]
        if size <= 0:
            return
        L = float(s[-1])
        t0 = 0.15 + 0.65 * p["leaf_cluster"] if not f.crown_at_top else 0.12
        if b.level == 0:
            t0 = max(t0, min(0.95, f.start * p["branch_start"]))
        dens = f.leaf_density * p["leaves_amount"] * (1.0 if terminal else 0.5)
        expected = dens * (1 - t0) * L / (0.8 * size)
        if f.crown_at_top:  # palm fronds: leaflet pairs all along the rachis
            expected = f.leaf_density * (0.3 + p["leaves_amount"]) * L / (0.6 * size)
        n = int(expected + rng.random())  # stochastic rounding: density changes smoothly
        if n <= 0:
            return
        ts = t0 + (1 - t0) * (np.arange(n) + rng.random(n) * 0.8 + 0.1) / n
        spread = math.radians(35 + 50 * p["leaf_angle"])
        q = ts * L
        base = np.stack([np.interp(q, s, pts[:, 0]), np.interp(q, s, pts[:, 1])], 1)
        k = np.clip(np.searchsorted(s, q), 1, len(pts) - 1)
        d = pts[k] - pts[k - 1]
        ang = np.arctan2(d[:, 1], d[:, 0])
        if f.crown_at_top:  # leaflet pairs, longest mid-frond
            sz = size * (0.35 + 0.9 * np.sin(np.pi * np.minimum(ts, 0.999)))
            off = math.radians(55 + 20 * p["leaf_angle"])
            self._leaf_batch(np.repeat(base, 2, 0), (ang[:, None] + np.array([-off, off])).reshape(-1),
                             np.repeat(sz, 2), b.group)
        else:
            side = np.where(rng.random(n) < 0.5, 1.0, -1.0)
            r1, r2, r3 = rng.random(n), rng.standard_normal(n), rng.random(n)
            if f.leaf in ("needle", "scale") or f.tropism < -0.5:
                a = ang + side * spread * r1 * 0.9
            else:
                a = ang + side * spread * (0.6 + 0.4 * r1) + 0.3 * p["leaf_angle"] * r2
            self._leaf_batch(base, a, size * (0.75 + 0.5 * r3), b.group)
        if terminal and f.leaf not in ("leaflet",):
            tip_d = pts[-1] - pts[-2]
            self._leaf_batch(pts[-1:], np.array([math.atan2(tip_d[1], tip_d[0])]), np.array([size]), b.group)

    def _leaf_batch(self, base: np.ndarray, angle: np.ndarray, size: np.ndarray, group: int):
        """Ask for leaves (the template rotated by ``angle`` and scaled by ``size`` at ``base``);
        :meth:`_place_leaves` makes them all at once when the tree has grown."""
        self.leaf_requests.append((base, angle, size, group))

    def _place_leaves(self):
        """Turn the leaf requests into polygons in one vectorized pass. A request keeps its
        leaves that stay above the ground, truncated as if placed one request at a time up to
        :data:`MAX_LEAVES` (a leaf put into the ground still takes its request's room)."""
        if not self.leaf_requests:
            return
        base = np.concatenate([r[0] for r in self.leaf_requests])
        angle = np.concatenate([r[1] for r in self.leaf_requests])
        size = np.concatenate([r[2] for r in self.leaf_requests])
        counts = [len(r[1]) for r in self.leaf_requests]
        c, s = np.cos(angle) * size, np.sin(angle) * size
        lx, ly = self.leaf_pts[:, 0], self.leaf_pts[:, 1]
        polys = np.stack([c[:, None] * lx - s[:, None] * ly + base[:, 0:1],
                          s[:, None] * lx + c[:, None] * ly + base[:, 1:2]], 2)  # (n, k, 2)
        valid = polys[:, :, 1].min(1) >= -0.02  # no leaves into the ground
        keep = valid.copy()
        offsets = np.cumsum([0] + counts[:-1]).tolist()
        valid_counts = np.add.reduceat(valid.astype(np.int64), offsets).tolist()
        kept = 0
        for off, n, vc in zip(offsets, counts, valid_counts):
            room = MAX_LEAVES - kept
            if room >= n:
                kept += vc
            elif room <= 0:
                keep[off:] = False
                break
            else:
                keep[off + room:off + n] = False
                kept += int(valid[off:off + room].sum())
        groups = np.repeat([r[3] for r in self.leaf_requests], counts)
        self.out.leaves.extend(polys[keep])
        self.out.leaf_triangles.extend([self.leaf_tri] * kept)
        self.out.leaf_group.extend(groups[keep].tolist())

    def _coconuts(self):
        top = self.out.wood[0]
        n = len(top) // 2
        tip = 0.5 * (top[n - 1] + top[n])
        t = np.linspace(0, 2 * np.pi, 14, endpoint=False)
        circle = np.stack([np.cos(t), np.sin(t)], 1)
        fan = np.stack([np.zeros(14, int), 1 + np.arange(14), 1 + (np.arange(14) + 1) % 14], 1)
        for k in range(3):
            c = tip + np.array([(k - 1) * 0.045, -0.03 - 0.015 * (k % 2)])
            poly = np.vstack([c, c + 0.028 * circle])
            self.out.leaves.append(poly)
            self.out.leaf_triangles.append(fan)
            self.out.leaf_group.append(0)


# Parameters whose sign picks a side (left or right): negated when a tree grows mirrored.
SIDED_PARAMETERS = ("trunk_lean", "light")


def grow_tree(family: Family, params: dict, rng: np.random.Generator, *,
              mirror_half: bool = False) -> TreePolygons:
    """Grow one tree of ``family`` modulated by validated ``params``.

    The growth rules are chiral (a trunk's lowest limb starts on the right, a family's trunk
    curve bends one way); real trees are not. With ``mirror_half`` half the generators grow the
    tree mirrored left to right. The mirror bit comes from its own child of ``rng``'s seed
    sequence, so the growth's draws are those of an unmirrored tree; sided parameters are negated
    before growing so that after the mirror they keep their meaning. (The rule set does not use
    it yet: the network retrained on such drawings read real sketches' strokes less closely,
    docs/sketch2pm.md.)
    """
    mirrored = mirror_half and _mirror_bit(rng)
    p = {**params, **{k: -params[k] for k in SIDED_PARAMETERS if k in params}} if mirrored else params
    g = _Grower(family, p, rng)
    g.grow()
    return mirror_polygons(g.out) if mirrored else g.out


def _mirror_bit(rng: np.random.Generator) -> bool:
    seq = rng.bit_generator.seed_seq
    if not isinstance(seq, np.random.SeedSequence):
        raise ValueError("trees need a generator made from a seed (numpy.random.default_rng(seed))")
    # A fresh SeedSequence with the same entropy, not seq.spawn(): spawning counts children on
    # the caller's sequence, and the bit must not depend on what was spawned before.
    return bool(np.random.default_rng(np.random.SeedSequence(seq.entropy, spawn_key=(*seq.spawn_key, 7001)))
                .integers(2))


def mirror_polygons(g: TreePolygons) -> TreePolygons:
    """``g`` mirrored in x = 0, every polygon still counter-clockwise and its triangles too.

    A polygon's point j moves to (k - j) mod k: point 0 (a leaf's fan centre) stays first and
    the boundary runs the other way round. Polygons sharing a size and a triangulation are
    mirrored in one batch, and keep sharing one (mirrored) triangulation: the extrusion batches
    on it.
    """
    wood, wood_tris = _mirror_many(g.wood, g.wood_triangles)
    leaves, leaf_tris = _mirror_many(g.leaves, g.leaf_triangles)
    return TreePolygons(wood=wood, leaves=leaves, wood_triangles=wood_tris, leaf_triangles=leaf_tris,
                        wood_group=list(g.wood_group), leaf_group=list(g.leaf_group),
                        wood_level=list(g.wood_level))


def _mirror_many(polygons, triangles):
    groups: dict = {}
    for i, (poly, tri) in enumerate(zip(polygons, triangles)):
        groups.setdefault((len(poly), id(tri)), []).append(i)
    out_p, out_t = [None] * len(polygons), [None] * len(polygons)
    for (k, _), idx in groups.items():
        order = (-np.arange(k)) % k  # its own inverse, so it also renumbers the triangles
        batch = np.stack([polygons[i] for i in idx])[:, order] * np.array([-1.0, 1.0])
        tri = (order[np.asarray(triangles[idx[0]])])[:, [0, 2, 1]]
        tri.setflags(write=False)
        for j, i in enumerate(idx):
            out_p[i], out_t[i] = batch[j], tri
    return out_p, out_t


# --------------------------------------------------------------------------- extrusion
def extrude_polygons(polygons, triangles, depth: float, centered: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Extrude each 2D polygon with its cap triangulation to a closed prism of ``depth`` along z.

    Parameters
    ----------
    polygons : list of (k, 2) float
        Counter-clockwise boundaries.
    triangles : list of (t, 3) int
        Cap triangulation of each polygon (counter-clockwise).
    depth : float
    centered : bool
        The first point of every polygon is an interior fan center (leaf templates), not part of
        the boundary.

    Returns
    -------
    vertices (n, 3) float64, faces (m, 3) int64 : one closed shell per polygon, concatenated.
    Polygons with the same vertex count and triangulation are extruded in one batch.
    """
    if not polygons:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    verts, faces = [], []
    nv = 0
    z0, z1 = -depth / 2, depth / 2
    batches: dict = {}
    for i, (poly, tri) in enumerate(zip(polygons, triangles)):
        batches.setdefault((len(poly), id(tri) if centered else len(tri)), []).append(i)
    for (k, _), idx in batches.items():
        tri = np.asarray(triangles[idx[0]])
        P = np.stack([polygons[i] for i in idx])  # (b, k, 2)
        b = len(idx)
        ring = np.arange(1, k) if centered else np.arange(k)
        nxt = np.roll(ring, -1)
        side = np.concatenate([np.stack([ring, nxt, nxt + k], 1), np.stack([ring, nxt + k, ring + k], 1)])
        f = np.concatenate([tri + k, tri[:, ::-1], side])  # (m, 3), local to one prism
        v = np.concatenate([np.concatenate([P, np.full((b, k, 1), z0)], 2),
                            np.concatenate([P, np.full((b, k, 1), z1)], 2)], 1)  # (b, 2k, 3)
        verts.append(v.reshape(-1, 3))
        faces.append((f[None] + (nv + 2 * k * np.arange(b))[:, None, None]).reshape(-1, 3))
        nv += b * 2 * k
    return np.concatenate(verts), np.concatenate(faces).astype(np.int64)
