"""Synthetic training sketches of procedural shapes (thesis 2.3.2, Fig. 2.4).

For a shape built by a rule set, :class:`SketchGenerator` draws a few *variants*:

* **original** - occluding contours, creases, boundaries and suggestive contours
  (:class:`shapefam.render.lines.LineDrawer`) from a canonical view (one view for shapes that are
  rotationally symmetric about +Y, :meth:`RuleSet.canonical_views`);
* **half** - the same after removing, uniformly at random, half of the components of every
  symmetry group (:func:`shapefam.procedural.remove_half_of_symmetric_groups`);
* **contracted** (``-c1``, ``-c2``, ``-c3``) - the original or the half shape after 1, 2 or 3
  steps of constrained Laplacian contraction (:mod:`shapefam.geometry.contraction`), which thins
  the components ("varying thickness").

The thesis draws every combination (2 bases x 4 contraction levels x every view), yet reports
4 sketches per shape on average (Table 2.1: 30k shapes, 120k sketches). We keep that budget by
default: ``variants_per_shape = 4`` variants per shape, chosen per shape from its own seed as
``original-c0``, ``half-c0``, ``original-cK`` and ``half-cL`` with K != L drawn from {1, 2, 3};
a shape without a symmetry group of two or more components has no half variant and gets
``original-c0``, ``-c1``, ``-c2``, ``-c3`` instead. Each variant uses one canonical view, cycling
through the views from a random start, so non-symmetric shapes are seen from all sides over the
dataset. ``variants_per_shape = None`` draws the thesis's full set.

2D rule sets (trees): the shape's own filled rasterization goes through a Canny edge detector
(thesis: "In the case of 2D shapes, we generate line drawings through a Canny edge detector").
The half variant removes half of the first-level limbs, each with its leaves (a limb and its
leaves are one visual part; the 3D slab components split them into two symmetry groups, whose
independent halving would leave leaves floating). The thickness variant of a 2D shape erodes its
filled silhouette by 1, 2 or 3 pixels (at ``render_size``) before edge detection - the raster
analogue of contraction: it thins branches and shrinks leaf clusters. With
``crown_outline_p > 0`` a drawing may also merge the leaves into one mass (a morphological
closing) before edge detection: the crown becomes a cloud-like outline, the way people draw
trees, instead of hundreds of leaf edges. With ``frond_outline_p > 0`` a palm's drawing (a
family whose limbs are fronds at the crown) may instead close each frond on its own and fill
neighbouring fronds in two tones: every frond becomes one long outline radiating from the top of
the trunk, the way people draw palms, instead of a busy ball of leaflet edges.

Cost: the line drawer's set-up (curvature) dominates. The uncontracted half variant reuses the
original's (:meth:`shapefam.render.lines.LineDrawer.restricted`: the removed halves are whole
components, so the rest keeps its curvature); it is drawn at the whole shape's scale (curvature
smoothing radius, suggestive-contour threshold), so a part looks the same in both drawings.

Every drawing is cropped to its ink's bounding box, padded to a square with ``margin`` and
resized to ``image_size`` (area interpolation): ``(S, S)`` uint8, 255 paper, 0 ink - the format
of :mod:`shapefam.sketch.shards` and of a user sketch after preprocessing. Optionally a
stroke-style pass (:func:`shapefam.sketch.style.hand_drawn`) makes the lines look hand-drawn.
"""
from __future__ import annotations

import logging
import math
import re
from dataclasses import asdict, dataclass, field
from typing import Mapping

import cv2
import numpy as np

from shapefam.errors import InputError, check_array

log = logging.getLogger(__name__)

__all__ = ["SketchConfig", "VariantSpec", "Sketch", "SketchGenerator", "fit_to_square",
           "plan_variants", "symmetric_group_sizes"]

LINE_KINDS = ("contours", "creases", "boundaries", "suggestive")


@dataclass(frozen=True)
class SketchConfig:
    """Settings of synthetic sketch generation.

    Parameters
    ----------
    image_size : int
        Side of the stored square sketch.
    render_size : int
        Width of the line drawing before cropping (drawn larger, then area-downsampled).
    line_width : float
        Line width in pixels at ``render_size``.
    margin : float
        Paper around the ink's bounding box, as a fraction of its longer side.
    variants_per_shape : int or None
        How many variants per shape (see the module docstring); None = all of them.
    contraction_levels : tuple of int
        Contraction step counts used by the thickness variants.
    contraction_weight : float
        Initial ``W_L`` of the contraction (:func:`shapefam.geometry.contraction.contract_mesh`).
    erosion_px : tuple of int
        2D thickness variants: erosion radius per contraction level (same length as
        ``contraction_levels``).
    line_kinds : tuple of str
        Which lines the 3D drawings contain.
    canny_low, canny_high : float
        Canny thresholds (0-255 intensity) for 2D shapes.
    style_strength : float
        Strength of the hand-drawn stroke-style pass, 0 = off (the thesis's clean lines).
    crown_outline_p : float
        2D trees: the chance that a drawing closes its leaves into one outline (see the module
        docstring); 0 = never (every leaf edge drawn).
    crown_closing : (float, float)
        Range of the closing radius, as a fraction of ``render_size``, drawn uniformly.
    frond_outline_p : float
        2D palms: the chance that a drawing closes each frond into its own outline (see the
        module docstring; it replaces a crown outline); 0 = never.
    frond_closing : (float, float)
        Range of the fronds' closing radius, as a fraction of ``render_size``.
    """

    image_size: int = 128
    render_size: int = 256
    line_width: float = 2.5
    margin: float = 0.08
    variants_per_shape: int | None = 4
    contraction_levels: tuple = (1, 2, 3)
    contraction_weight: float = 1.0
    erosion_px: tuple = (1, 2, 3)
    line_kinds: tuple = LINE_KINDS
    canny_low: float = 50.0
    canny_high: float = 150.0
    style_strength: float = 0.0
    crown_outline_p: float = 0.0
    crown_closing: tuple = (0.02, 0.05)
    frond_outline_p: float = 0.0
    frond_closing: tuple = (0.012, 0.025)

    def __post_init__(self):
        object.__setattr__(self, "contraction_levels", tuple(int(k) for k in self.contraction_levels))
        object.__setattr__(self, "erosion_px", tuple(int(k) for k in self.erosion_px))
        object.__setattr__(self, "line_kinds", tuple(self.line_kinds))
        object.__setattr__(self, "crown_closing", tuple(float(r) for r in self.crown_closing))
        object.__setattr__(self, "frond_closing", tuple(float(r) for r in self.frond_closing))
        checks = [
            (isinstance(self.image_size, int) and 16 <= self.image_size <= 1024, "image_size", "in [16, 1024]"),
            (isinstance(self.render_size, int) and self.render_size >= self.image_size, "render_size",
             ">= image_size"),
            (0 < self.line_width <= 16, "line_width", "in (0, 16]"),
            (0 <= self.margin < 0.5, "margin", "in [0, 0.5)"),
            (self.variants_per_shape is None or (isinstance(self.variants_per_shape, int)
                                                 and self.variants_per_shape >= 1),
             "variants_per_shape", ">= 1 or None"),
            (len(self.contraction_levels) >= 1 and all(k >= 1 for k in self.contraction_levels),
             "contraction_levels", "non-empty, each >= 1"),
            (len(self.erosion_px) == len(self.contraction_levels) and all(k >= 1 for k in self.erosion_px),
             "erosion_px", "one radius >= 1 per contraction level"),
            (self.contraction_weight > 0, "contraction_weight", "> 0"),
            (len(self.line_kinds) >= 1 and set(self.line_kinds) <= set(LINE_KINDS), "line_kinds",
             f"a non-empty subset of {LINE_KINDS}"),
            (0 <= self.canny_low <= self.canny_high, "canny_low", "0 <= canny_low <= canny_high"),
            (0 <= self.style_strength <= 2, "style_strength", "in [0, 2]"),
            (0 <= self.crown_outline_p <= 1, "crown_outline_p", "in [0, 1]"),
            (len(self.crown_closing) == 2 and 0 < self.crown_closing[0] <= self.crown_closing[1] <= 0.25,
             "crown_closing", "(low, high) with 0 < low <= high <= 0.25"),
            (0 <= self.frond_outline_p <= 1, "frond_outline_p", "in [0, 1]"),
            (len(self.frond_closing) == 2 and 0 < self.frond_closing[0] <= self.frond_closing[1] <= 0.25,
             "frond_closing", "(low, high) with 0 < low <= high <= 0.25"),
        ]
        for ok, name, what in checks:
            if not ok:
                raise InputError(f"must be {what}, got {getattr(self, name)!r}", field=name)

    def to_dict(self) -> dict:
        d = asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}


@dataclass(frozen=True)
class VariantSpec:
    """One drawing of a shape: which base shape, how many contraction steps, which view."""

    base: str          # "original" or "half"
    contraction: int   # 0 = none
    view: int          # index into the shape's canonical views

    @property
    def name(self) -> str:
        return f"{self.base}-c{self.contraction}-v{self.view}"

    @classmethod
    def from_name(cls, name: str) -> "VariantSpec":
        """Inverse of :attr:`name`; InputError for a name of another form."""
        m = re.fullmatch(r"(.+)-c(\d+)-v(\d+)", name)
        if m is None:
            raise InputError(f"not a variant name (BASE-cK-vK): {name!r}", field="variant")
        return cls(m.group(1), int(m.group(2)), int(m.group(3)))


@dataclass
class Sketch:
    """A synthetic sketch: ``image`` (S, S) uint8 (255 paper), its variant and provenance."""

    image: np.ndarray
    variant: VariantSpec
    provenance: dict = field(default_factory=dict)


def plan_variants(n_views: int, has_half: bool, rng: np.random.Generator,
                  config: SketchConfig = SketchConfig()) -> list[VariantSpec]:
    """The variants drawn for one shape (see the module docstring).

    Parameters
    ----------
    n_views : int
        Number of canonical views of the shape (>= 1).
    has_half : bool
        Whether the shape has a symmetry group with two or more components.
    rng : numpy.random.Generator
    config : SketchConfig
    """
    if n_views < 1:
        raise InputError(f"need at least one view, got {n_views}", field="n_views")
    levels = list(config.contraction_levels)
    bases = ["original", "half"] if has_half else ["original"]
    if config.variants_per_shape is None:
        return [VariantSpec(b, k, v) for v in range(n_views) for b in bases for k in [0] + levels]
    n = config.variants_per_shape
    pairs: list[tuple[str, int]] = [(b, 0) for b in bases]
    # then contracted variants, each base in turn, distinct levels per base while they last
    # one random order of the levels, rotated per base: the bases' first levels differ
    perm = [int(k) for k in rng.permutation(levels)]
    per_base = {b: perm[i:] + perm[:i] for i, b in enumerate(bases)}
    while len(pairs) < n and any(per_base.values()):
        for b in bases:
            if per_base[b] and len(pairs) < n:
                pairs.append((b, int(per_base[b].pop(0))))
    pairs = pairs[:n]
    start = int(rng.integers(n_views))
    return [VariantSpec(b, k, (start + i) % n_views) for i, (b, k) in enumerate(pairs)]


def fit_to_square(drawing: np.ndarray, size: int, margin: float = 0.08) -> np.ndarray:
    """Crop a drawing to its ink, pad to a centred square with ``margin``, resize to ``size``.

    Parameters
    ----------
    drawing : (H, W) float in [0, 1]
        1 = paper, 0 = ink.
    size : int
    margin : float
        Paper on each side, as a fraction of the ink's longer bounding-box side.

    Returns
    -------
    (size, size) uint8
        255 = paper, 0 = ink.

    Raises
    ------
    InputError
        When the drawing has no ink.
    """
    img = check_array("drawing", drawing, ndim=2, dtype_kind="f", finite=True)
    ink = 1.0 - np.clip(img, 0.0, 1.0)
    ys, xs = np.nonzero(ink > 1.0 / 255.0)
    if len(ys) == 0:
        raise InputError("the drawing has no ink", field="drawing")
    y0, y1, x0, x1 = ys.min(), ys.max() + 1, xs.min(), xs.max() + 1
    side = max(y1 - y0, x1 - x0)
    pad = int(math.ceil(margin * side))
    full = side + 2 * pad
    canvas = np.zeros((full, full), np.float32)
    oy = pad + (side - (y1 - y0)) // 2
    ox = pad + (side - (x1 - x0)) // 2
    canvas[oy:oy + (y1 - y0), ox:ox + (x1 - x0)] = ink[y0:y1, x0:x1]
    interp = cv2.INTER_AREA if full >= size else cv2.INTER_LINEAR
    small = cv2.resize(canvas, (size, size), interpolation=interp)
    return np.round(255.0 * (1.0 - np.clip(small, 0.0, 1.0))).astype(np.uint8)


def symmetric_group_sizes(records) -> dict[str, int]:
    """``{symmetry group: number of components}`` of a rule-set shape's component records."""
    out: dict[str, int] = {}
    for r in records:
        g = r.get("symmetry_group")
        if g is not None:
            out[g] = out.get(g, 0) + 1
    return out


def _faces_without(records, removed) -> np.ndarray:
    """Face indices of the components not in ``removed``."""
    keep = [np.arange(*r["faces"]) for i, r in enumerate(records) if i not in removed]
    return np.concatenate(keep) if keep else np.zeros(0, np.int64)


class SketchGenerator:
    """Draw the synthetic sketches of a rule set's shapes.

    Parameters
    ----------
    ruleset : RuleSet
    config : SketchConfig
    backend : str, optional
        Render backend for the line drawings' depth buffers.

    Examples
    --------
    >>> from shapefam.procedural import get_ruleset
    >>> rs = get_ruleset("containers")
    >>> gen = SketchGenerator(rs)
    >>> sketches = gen.sketches(rs.sample(0), seed=0)      # doctest: +SKIP
    >>> [s.variant.name for s in sketches]                  # doctest: +SKIP
    ['original-c0-v0', 'half-c0-v0', 'original-c2-v0', 'half-c1-v0']
    """

    def __init__(self, ruleset, config: SketchConfig = SketchConfig(), *, backend: str | None = None):
        if not isinstance(config, SketchConfig):
            raise InputError(f"expected a SketchConfig, got {type(config).__name__}", field="config")
        self.ruleset = ruleset
        self.config = config
        self.backend = backend

    # -- public ------------------------------------------------------------------------------
    def sketches(self, params: Mapping, seed: int = 0, *, return_drawings: bool = False) -> list[Sketch]:
        """All planned variants of the shape ``ruleset.build(params, seed)``.

        The plan (which variants), the removed halves and the style noise come from separate
        streams seeded by ``seed``, so the same ``params`` and ``seed`` give
        the same sketches. With ``return_drawings`` each provenance also holds the drawing at
        render size under ``"_drawing"`` (for inspection; not JSON-able).
        """
        rs = self.ruleset
        p = rs.space.validate(params)
        # separate streams: which variants are drawn must not change which halves are removed
        rng = np.random.default_rng([int(seed), 0x5CE7C4, 0])
        half_rng = np.random.default_rng([int(seed), 0x5CE7C4, 1])
        if rs.dimension == 2:
            drawings = self._sketches_2d(p, int(seed), rng, half_rng)
        else:
            drawings = self._sketches_3d(p, int(seed), rng, half_rng)
        out = []
        for spec, drawing, extra in drawings:
            try:
                if self.config.style_strength > 0:
                    from shapefam.sketch.style import hand_drawn

                    style_seed = np.random.default_rng([int(seed), 0x57E1, spec.base == "half", spec.contraction, spec.view])
                    drawing = hand_drawn(drawing, self.config.style_strength, style_seed)
                image = fit_to_square(drawing, self.config.image_size, self.config.margin)
            except InputError:
                log.warning("%s shape seed %d variant %s: empty drawing, skipped", rs.name, seed, spec.name)
                continue
            prov = {"ruleset": rs.name, "ruleset_version": rs.version, "params": p, "seed": int(seed),
                    "variant": spec.name, "base": spec.base, "contraction": spec.contraction,
                    "view": spec.view, "style_strength": self.config.style_strength, **extra}
            if return_drawings:
                prov["_drawing"] = drawing
            out.append(Sketch(image=image, variant=spec, provenance=prov))
        return out

    # -- 3D ----------------------------------------------------------------------------------
    def _sketches_3d(self, p, seed, rng, half_rng):
        from shapefam.geometry.contraction import contract_mesh_steps
        from shapefam.procedural.base import remove_half_of_symmetric_groups
        from shapefam.render.lines import LineDrawer

        cfg = self.config
        shape = self.ruleset.build(p, seed=seed)
        records = shape.metadata["components"]
        has_half = any(n >= 2 for n in symmetric_group_sizes(records).values())
        views = self.ruleset.canonical_views(p)
        plan = plan_variants(len(views), has_half, rng, cfg)
        removed: set[int] = set()
        if has_half:
            half = remove_half_of_symmetric_groups(shape, half_rng)
            removed = set(half.metadata["removed_components"])
        verts = np.asarray(shape.mesh.vertices, dtype=np.float64)
        faces = np.asarray(shape.mesh.faces, dtype=np.int64)
        levels = sorted({s.contraction for s in plan if s.contraction > 0})
        steps = {}
        if levels:
            seq = contract_mesh_steps(verts, faces, max(levels), contraction_weight=cfg.contraction_weight)
            steps = {k: seq[k - 1] for k in levels}
        half_idx = half_vertices = half_faces = None
        if has_half:
            half_idx = _faces_without(records, removed)
            # compact the half mesh: the drawer's set-up (curvature) costs per vertex
            half_vertices, inv = np.unique(faces[half_idx], return_inverse=True)
            half_faces = inv.reshape(-1, 3)
        cameras = [v.camera(verts, width=cfg.render_size) for v in views]
        # One drawer per contraction level of the whole shape. The uncontracted half variant
        # reuses the original's set-up: the removed halves are whole components, so the rest
        # keeps its curvature (LineDrawer.restricted; drawn at the whole shape's scale). Only
        # at level 0, which every plan draws: a variant's drawing must not depend on the plan.
        full_levels = {s.contraction for s in plan if s.base == "original"}
        full: dict[int, LineDrawer] = {}
        out = []
        try:
            for spec in plan:
                v = verts if spec.contraction == 0 else steps[spec.contraction]
                drawer = None
                if spec.contraction in full_levels and spec.contraction not in full:
                    full[spec.contraction] = LineDrawer((v, faces), backend=self.backend)
                if spec.base == "original":
                    drawer = full[spec.contraction]
                elif spec.contraction == 0 and 0 in full:
                    try:
                        drawer = full[spec.contraction].restricted(half_idx)
                    except InputError:  # components share vertices: draw the half on its own
                        log.debug("%s seed %d: half is not whole components", self.ruleset.name, seed)
                if drawer is None:
                    drawer = LineDrawer((v[half_vertices], half_faces), backend=self.backend)
                try:
                    d = drawer.draw(cameras[spec.view], width=cfg.render_size, line_width=cfg.line_width,
                                    kinds=cfg.line_kinds)
                finally:
                    drawer.close()  # frees the depth renderer only; the set-up stays usable
                view = views[spec.view]
                extra = {"azimuth_deg": view.azimuth_deg, "elevation_deg": view.elevation_deg,
                         "removed_components": sorted(removed) if spec.base == "half" else []}
                out.append((spec, d.image, extra))
        finally:
            for drawer in full.values():
                drawer.close()
        return out

    # -- 2D ----------------------------------------------------------------------------------
    def _sketches_2d(self, p, seed, rng, half_rng):
        from shapefam.procedural.trees import tree_geometry
        from shapefam.procedural.trees_families import FAMILIES
        from shapefam.render.lines import canny_edges

        cfg = self.config
        geom = tree_geometry(p, seed)
        palm = FAMILIES[p["family"]].crown_at_top
        limbs = sorted({g for g in list(geom.wood_group) + list(geom.leaf_group) if g != 0})
        has_half = len(limbs) >= 2
        plan = plan_variants(1, has_half, rng, cfg)
        removed: set[int] = set()
        if has_half:
            removed = {int(g) for g in half_rng.choice(limbs, size=len(limbs) // 2, replace=False)}
        lo, hi = geom.bounds()
        # its own stream: turning the crown outlines on leaves every other choice unchanged
        crown_rng = np.random.default_rng([int(seed), 0xC20A, 0])
        frond_rng = np.random.default_rng([int(seed), 0xF20D, 0])  # the same for the fronds
        out = []
        for spec in plan:
            kept = [i for i, g in enumerate(geom.wood_group) if spec.base == "original" or g not in removed]
            wood = [geom.wood[i] for i in kept]
            kept_leaves = [i for i, g in enumerate(geom.leaf_group) if spec.base == "original" or g not in removed]
            leaves = [geom.leaves[i] for i in kept_leaves]
            closing = fronds = 0
            if cfg.crown_outline_p > 0 and crown_rng.random() < cfg.crown_outline_p:
                closing = int(round(crown_rng.uniform(*cfg.crown_closing) * cfg.render_size))
            if palm and cfg.frond_outline_p > 0 and frond_rng.random() < cfg.frond_outline_p:
                fronds = max(1, int(round(frond_rng.uniform(*cfg.frond_closing) * cfg.render_size)))
                closing = 0
            if fronds:
                filled = rasterize_with_frond_outlines(
                    wood, [geom.wood_group[i] for i in kept], leaves,
                    [geom.leaf_group[i] for i in kept_leaves], lo, hi, cfg.render_size, fronds)
            elif closing:
                filled = rasterize_with_crown_outline(wood, leaves, lo, hi, cfg.render_size, closing)
            else:
                filled = rasterize_polygons(wood, leaves, lo, hi, cfg.render_size)
            if spec.contraction:
                r = cfg.erosion_px[cfg.contraction_levels.index(spec.contraction)]
                filled = erode_ink(filled, r)
            edges = canny_edges(filled, cfg.canny_low, cfg.canny_high)
            if cfg.line_width > 1.5:
                edges = _widen(edges, cfg.line_width)
            extra = {"removed_limbs": sorted(removed) if spec.base == "half" else [],
                     "crown_closing_px": closing, "frond_closing_px": fronds}
            out.append((spec, edges, extra))
        return out


def rasterize_polygons(wood, leaves, lo, hi, size: int, *, wood_tone: float = 0.0,
                       leaf_tone: float = 0.3, margin: float = 0.05) -> np.ndarray:
    """Fill 2D polygons (+y up) into a (size, size) float32 image, 1 = paper.

    The square frame holds the box ``lo``-``hi`` ((2,) float each) with ``margin`` around it;
    wood is filled first, leaves over it (one fillPoly per polygon: several at once would fill
    by parity and punch holes where they overlap).
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    c = (lo + hi) / 2
    half = max(float((hi - lo).max()) / 2 * (1 + 2 * margin), 1e-12)
    scale = size / (2 * half)
    shift = 4
    img = np.full((size, size), 255, np.uint8)

    def to_px(q):
        x = (q[:, 0] - c[0] + half) * scale
        y = size - (q[:, 1] - c[1] + half) * scale
        return np.round(np.stack([x, y], 1) * (1 << shift)).astype(np.int32)

    for polys, tone in ((wood, wood_tone), (leaves, leaf_tone)):
        value = int(round(255 * tone))
        for q in polys:
            cv2.fillPoly(img, [to_px(np.asarray(q, float))], value, cv2.LINE_AA, shift)
    return img.astype(np.float32) / 255.0


def rasterize_with_crown_outline(wood, leaves, lo, hi, size: int, radius: int, *,
                                 leaf_tone: float = 0.3) -> np.ndarray:
    """:func:`rasterize_polygons`, with the leaves merged into one mass by a morphological
    closing of ``radius`` pixels: gaps between leaves narrower than about ``2 radius`` fill in,
    so edge detection traces the crown's outline rather than every leaf. Wood under the mass is
    hidden, as in a drawn crown; wood showing through its holes stays."""
    image = rasterize_polygons(wood, [], lo, hi, size)
    if not leaves:
        return image
    mask = (rasterize_polygons([], leaves, lo, hi, size) < 0.5).astype(np.uint8)
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    closed = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, k, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    image[closed > 0] = leaf_tone
    return image


def rasterize_with_frond_outlines(wood, wood_groups, leaves, leaf_groups, lo, hi, size: int,
                                  radius: int, *, tones=(0.3, 0.5)) -> np.ndarray:
    """:func:`rasterize_polygons` for a palm, each frond (a limb group other than the trunk's
    group 0: its rachis and its leaflets) closed into one mass of ``radius`` pixels, in turn
    over the trunk, with neighbouring fronds in alternating ``tones`` so that edge detection draws
    where one frond crosses another. The trunk's own leaves (a coconut palm's nuts) are drawn
    over the fronds as they are."""
    image = rasterize_polygons([w for w, g in zip(wood, wood_groups) if g == 0], [], lo, hi, size)
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    groups = sorted({int(g) for g in list(wood_groups) + list(leaf_groups) if g != 0})
    for n, g in enumerate(groups):
        parts = [q for q, gg in zip(leaves, leaf_groups) if gg == g]
        parts += [w for w, gg in zip(wood, wood_groups) if gg == g]
        mask = (rasterize_polygons([], parts, lo, hi, size) < 0.5).astype(np.uint8)
        closed = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, k, borderType=cv2.BORDER_CONSTANT, borderValue=0)
        image[closed > 0] = tones[n % len(tones)]
    nuts = [q for q, g in zip(leaves, leaf_groups) if g == 0]
    if nuts:
        over = rasterize_polygons([], nuts, lo, hi, size)
        image = np.where(over < 0.99, over, image).astype(np.float32)
    return image


def erode_ink(image: np.ndarray, radius: int) -> np.ndarray:
    """Thin the thick dark regions of a (H, W) float image (1 = paper) by ``radius`` pixels.

    A plain erosion would wipe out every stroke thinner than ``2 radius`` (twigs); here an ink
    pixel survives when it lies deeper than ``radius`` inside the ink, or when no ink pixel
    within ``2 radius + 1`` lies deeper than ``radius + 1`` (it belongs to a thin part). Thick
    parts lose ``radius`` pixels on each side, thin parts stay as they are; kept pixels keep
    their tone.
    """
    ink = (image < 0.5).astype(np.uint8)
    depth = cv2.distanceTransform(ink, cv2.DIST_L2, 3)
    reach = 2 * radius + 1
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * reach + 1, 2 * reach + 1))
    local_max = cv2.dilate(depth, k)
    keep = (depth > radius) | (local_max <= radius + 1)
    return np.where(keep | (ink == 0), image, 1.0).astype(np.float32)


def _widen(drawing: np.ndarray, width: float) -> np.ndarray:
    k = max(1, int(round(width)))
    ink = cv2.dilate(1.0 - drawing, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
    ink = cv2.GaussianBlur(ink, (0, 0), 0.5)
    return np.clip(1.0 - ink, 0.0, 1.0).astype(np.float32)
