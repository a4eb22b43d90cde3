"""Trees rule set: 2D trees (thesis 2.4.1, Table 2.1: 20 continuous, 1 discrete with 34 classes).

The discrete parameter ``family`` picks one of 34 tree families (:mod:`trees_families`, in the
spirit of Photoshop's tree filter); each is a preset of structural rules (branching pattern, crown
envelope, leaf shape). The 20 continuous parameters modulate them like Photoshop's sliders and
Weber & Penn's per-level parameters.

Outputs
-------
* :func:`tree_polygons` — the filled 2D geometry (wood polygons, then leaf polygons).
* :func:`render_tree_image` — a fast rasterization (``cv2.fillPoly``), dark on white, for Canny
  line drawings (thesis 2.3.2 draws 2D shapes with a Canny edge detector).
* :meth:`TreesRuleSet.build` — a :class:`~shapefam.shape.Shape` whose mesh is every polygon
  extruded to a thin slab along z (``SLAB_DEPTH``), in the XY plane, seen from +Z. Each polygon
  becomes its own closed prism, so the mesh is watertight and winding consistent; prisms overlap
  where branches join and leaves cover twigs (no boolean union).
* :func:`shapefam.procedural.svg.write_svg` — SVG export of the polygons.

Frame: ground at y = 0, trunk base at x = 0, +y up; scene units. Images are framed on each
tree's bounding box by default; ``fit=False`` uses the fixed frame :data:`IMAGE_BOUNDS`, where
sizes compare across images (the largest trees are cropped).
"""
from __future__ import annotations

import numpy as np

from shapefam.errors import InputError
from shapefam.procedural.base import Component, RuleSet, ViewSpec, register_ruleset
from shapefam.procedural.space import ContinuousParameter as C
from shapefam.procedural.space import DiscreteParameter as D
from shapefam.procedural.space import ParameterSpace
from shapefam.procedural.trees_families import FAMILIES, FAMILY_NAMES
from shapefam.procedural.trees_geometry import TreePolygons, extrude_polygons, grow_tree

__all__ = ["TreesRuleSet", "tree_polygons", "tree_geometry", "render_tree_image", "write_tree_svg",
           "IMAGE_BOUNDS", "SLAB_DEPTH", "WOOD_TONE", "LEAF_TONE"]

SLAB_DEPTH = 0.02
IMAGE_BOUNDS = np.array([[-1.3, -0.05], [1.3, 2.55]])  # (xmin, ymin), (xmax, ymax): a square frame
WOOD_TONE = 0.0
LEAF_TONE = 0.3

_CONTINUOUS = (
    C("height", 0.8, 1.25, "ratio", 1.0, "trunk length, times the family's"),
    C("trunk_width", 0.7, 1.4, "ratio", 1.0, "trunk thickness, times the family's"),
    C("trunk_flare", 0.0, 1.0, "", 0.4, "widening of the trunk at the ground"),
    C("trunk_lean", -0.5, 0.5, "", 0.0, "bend of the trunk to the right (<0) or left (>0)"),
    C("branch_start", 0.75, 1.25, "ratio", 1.0, "height where branching starts, times the family's"),
    C("branch_density", 0.75, 1.3, "ratio", 1.0, "branches per level, times the family's"),
    C("branch_angle", 0.8, 1.2, "ratio", 1.0, "angle between child and parent, times the family's"),
    C("branch_length", 0.8, 1.2, "ratio", 1.0, "child / parent length, times the family's"),
    C("branch_curvature", -0.5, 0.5, "", 0.0, "extra bend along each branch (down <0, up >0)"),
    C("tropism", -0.35, 0.35, "", 0.0, "extra turning of branches towards the sky (>0) or ground (<0)"),
    C("child_taper", 0.5, 0.8, "ratio", 0.65, "child branch width / parent width at the joint"),
    C("split_rate", 0.0, 1.0, "", 0.5, "how often branch tips fork, scaling the family's tendency"),
    C("crown_width", 0.8, 1.25, "ratio", 1.0, "horizontal stretch of the branch directions"),
    C("gnarl", 0.0, 0.3, "", 0.15, "irregularity of angles and bends, added to the family's"),
    C("prune", 0.3, 1.0, "", 0.6, "how strictly the crown envelope sets first-level lengths"),
    C("leaves_amount", 0.35, 1.0, "", 0.7, "density of leaves (sparse to full; leafless trees are their own families)"),
    C("leaves_size", 0.7, 1.5, "ratio", 1.0, "leaf size, times the family's"),
    C("leaf_cluster", 0.0, 1.0, "", 0.3, "leaves along whole twigs (0) or only near their tips (1)"),
    C("leaf_angle", 0.0, 1.0, "", 0.5, "spread and randomness of leaf directions"),
    C("light", -0.5, 0.5, "", 0.0, "light direction: limbs on the lit side (left <0, right >0) grow longer"),
)
_BRANCHING = ("branch_start", "branch_density", "branch_angle", "branch_length", "branch_curvature",
              "tropism", "child_taper", "split_rate", "crown_width", "prune", "light")
_LEAFY = ("leaves_amount", "leaves_size", "leaf_cluster", "leaf_angle")


def _applies() -> dict:
    """Which gated parameters each family uses (Eq. 2.4's indicator): leafless families ignore
    the leaf sliders; palms (fronds only at the crown) ignore branch start, pruning and leaf
    clustering; families that never fork ignore the split rate. Parameters every family uses
    are left out, so the space treats them as shared."""
    uses = {}
    for name, f in FAMILIES.items():
        on = set(_BRANCHING)
        if f.leaf != "none":
            on |= set(_LEAFY)
        if f.crown_at_top:
            on -= {"branch_start", "prune", "leaf_cluster"}
        if f.split == 0.0:
            on.discard("split_rate")
        uses[name] = on
    universal = set.intersection(*uses.values())
    return {name: on - universal for name, on in uses.items() if on - universal}


@register_ruleset
class TreesRuleSet(RuleSet):
    """2D trees: 34 families x 20 sliders; see the module docstring."""

    name = "trees"
    version = "7"
    # the branches grow in proportion to the trunk, so these three scale the whole tree
    lengths = ("height", "trunk_width", "leaves_size")
    dimension = 2
    space = ParameterSpace(_CONTINUOUS, (D("family", FAMILY_NAMES, "tree family (base tree type)"),), _applies())
    parts = ("trunk", "branch", "leaf")
    watertight = True

    def generate(self, params, rng):
        geom = grow_tree(FAMILIES[params["family"]], params, rng)
        return _components(geom)

    def preview(self, shape, size: int = 256) -> np.ndarray:
        """(size, size) float32 image of a built tree: its own 2D rasterization, framed on the
        tree's bounding box (as 3D previews frame theirs)."""
        meta = shape.metadata
        if meta.get("ruleset") != self.name:
            raise InputError(f"not a {self.name} shape (ruleset {meta.get('ruleset')!r})", field="shape")
        return render_tree_image(meta["params"], meta["seed"], size=size)

    def canonical_views(self, params=None):
        return [ViewSpec(0.0, 0.0, "orthographic")]


def _components(geom: TreePolygons) -> list[Component]:
    """Trunk (and roots/stems not in a limb) as one piece; per first-level limb one branch piece
    (symmetry group "limbs") and one leaf piece (group "leaf_clusters")."""
    comps: list[Component] = []
    wood_of, leaves_of = _indices_by_group(geom.wood_group), _indices_by_group(geom.leaf_group)
    for g in sorted(wood_of):
        wi = wood_of[g]
        v, f = extrude_polygons([geom.wood[i] for i in wi], [geom.wood_triangles[i] for i in wi], SLAB_DEPTH)
        comps.append(Component("trunk" if g == 0 else "branch", v, f,
                               symmetry_group=None if g == 0 else "limbs"))
    for g in sorted(leaves_of):
        li = leaves_of[g]
        # Leaves sit a hair in front of the wood so the front view shows them on top.
        v, f = extrude_polygons([geom.leaves[i] for i in li], [geom.leaf_triangles[i] for i in li],
                                SLAB_DEPTH, centered=True)
        v[:, 2] += 0.25 * SLAB_DEPTH
        comps.append(Component("leaf", v, f, symmetry_group=None if g == 0 else "leaf_clusters"))
    return comps


def _indices_by_group(groups: list[int]) -> dict[int, list[int]]:
    """Polygon indices per group, in polygon order (one pass: a tree has thousands of leaves)."""
    out: dict[int, list[int]] = {}
    for i, g in enumerate(groups):
        out.setdefault(g, []).append(i)
    return out


def tree_geometry(params, seed: int = 0) -> TreePolygons:
    """The full 2D geometry (with triangulations and limb groups) of a validated tree."""
    p = TreesRuleSet.space.validate(params)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}", field="seed")
    return grow_tree(FAMILIES[p["family"]], p, np.random.default_rng(int(seed)))


def tree_polygons(params, seed: int = 0) -> dict[str, list[np.ndarray]]:
    """The filled 2D geometry of a tree: ``{"wood": [(k, 2) ...], "leaves": [(k, 2) ...]}``.

    Closed counter-clockwise outlines in scene units (+y up); draw wood first, leaves over it.
    The same ``params`` and ``seed`` give the same polygons as :meth:`TreesRuleSet.build`.
    """
    g = tree_geometry(params, seed)
    return {"wood": list(g.wood), "leaves": [p[1:] for p in g.leaves]}


def render_tree_image(params, seed: int = 0, size: int | tuple[int, int] = 256, *,
                      fit: bool = True, antialias: bool = True) -> np.ndarray:
    """Rasterize a tree: (H, W) float32 in [0, 1], dark shapes on white (wood 0, leaves 0.3).

    Parameters
    ----------
    params : dict
        A complete, valid parameter set.
    seed : int
    size : int or (H, W)
    fit : bool
        True (default): frame the tree's own bounding box (3 % margin, aspect kept, centred), as
        sketches are normalized. False: the fixed :data:`IMAGE_BOUNDS`, where sizes compare
        across images (large trees may be cropped).
    antialias : bool
    """
    import cv2

    polys = tree_polygons(params, seed)
    H, W = (size, size) if isinstance(size, (int, np.integer)) else (int(size[0]), int(size[1]))
    if H < 8 or W < 8:
        raise InputError(f"image size must be at least 8 x 8, got {H} x {W}", field="size")
    if fit:
        allp = np.concatenate(polys["wood"] + polys["leaves"])
        lo, hi = allp.min(0), allp.max(0)
        c, half = (lo + hi) / 2, (hi - lo).max() / 2 * 1.06
        lo, hi = c - half, c + half
    else:
        lo, hi = IMAGE_BOUNDS
    scale = min(W / (hi[0] - lo[0]), H / (hi[1] - lo[1]))
    ox = (W - scale * (hi[0] - lo[0])) / 2
    oy = (H - scale * (hi[1] - lo[1])) / 2
    shift = 4  # sub-pixel precision of fillPoly

    def to_px(polys):
        # One affine transform for all polygons, then split back.
        if not polys:
            return []
        allp = np.concatenate(polys)
        x = ox + (allp[:, 0] - lo[0]) * scale
        y = H - (oy + (allp[:, 1] - lo[1]) * scale)
        px = np.round(np.stack([x, y], 1) * (1 << shift)).astype(np.int32)
        return np.split(px, np.cumsum([len(p) for p in polys])[:-1])

    img = np.full((H, W), 255, np.uint8)
    line = cv2.LINE_AA if antialias else cv2.LINE_8
    # One fillPoly call per polygon: given several contours at once OpenCV fills by parity, which
    # would punch holes where branches and leaves overlap.
    for key, tone in (("wood", WOOD_TONE), ("leaves", LEAF_TONE)):
        value = int(round(255 * tone))
        for p in to_px(polys[key]):
            cv2.fillPoly(img, [p], value, line, shift)
    return img.astype(np.float32) / 255.0


def write_tree_svg(path, params, seed: int = 0) -> None:
    """Write a tree's polygons as SVG (wood black, leaves grey) in the fixed frame."""
    from shapefam.procedural.svg import write_svg

    polys = tree_polygons(params, seed)
    grey = "#%02x%02x%02x" % ((int(255 * LEAF_TONE),) * 3)
    write_svg(path, polys["wood"] + polys["leaves"],
              fills=["#000000"] * len(polys["wood"]) + [grey] * len(polys["leaves"]),
              bounds=IMAGE_BOUNDS, margin=0.0)
