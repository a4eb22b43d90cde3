"""Fit a suggestion to its sketch: analysis by synthesis.

The network reads a sketch in one pass (milliseconds) but its continuous parameters are off by
a tenth of their range on average. Fitting closes part of that gap by drawing the shape the
way training sketches are drawn and moving the parameters until the drawing matches the sketch:

    minimize over x   d(sketch, drawing(denormalize(x, discrete)))

with ``d`` the symmetric chamfer distance of :mod:`shapefam.sketch2pm.agreement` (both drawings
normalized by :func:`~shapefam.sketch2pm.preprocess.preprocess_sketch`, so position, size and
stroke width do not count). Only the parameters that apply to the discrete choice and that a
drawing can show (:attr:`ContinuousParameter.visible`) move; the rest keep the network's values.
A drawing is not differentiable in the parameters, so the search is a compass (pattern) search
from the network's estimate: each parameter in turn tries a step up and down, the better one is
kept if it lowers ``d``, and the step halves when a sweep finds nothing. Every evaluation builds
and draws a shape (~0.1 s for a 3D rule set), so a fit costs seconds, not milliseconds; it is an
explicit step (``suggest --fit``, :meth:`Suggester.fit`), never part of the 20 ms suggestion.

Which canonical view the sketch shows is chosen first (the view whose drawing of the network's
estimate is closest), then kept. :func:`rerank` fits every suggestion and orders them by their
fitted distance: the discrete choice whose best drawing matches the sketch comes first.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from shapefam.errors import InputError
from shapefam.sketch2pm.agreement import _edt_to_ink

# the training sketches' drawing settings (shapefam.sketch2pm.evaluate: clean style)
RENDER_SIZE = 256
LINE_WIDTH = 2.5
MARGIN = 0.08


# Rule sets whose shipped networks read front views only (their training sketches were drawn
# with --front-view-only: a pendant's other views see it edge-on).
FRONT_VIEW_RULESETS = ("jewelry",)


# Rule sets where fitting is not offered by default (benchmarks/results/sketch2pm_fit.md): a
# tree's drawing depends on its random branching (the build seed), so its fit chases branches
# the sketch does not share (rule set version 4, shipped network: top-1 96.0 -> 96.7 % on 150
# clean sketches, 93.3 -> 96.0 % on 150 hand-drawn ones, regression error a little worse on
# both; the first version-4 network 96.7 -> 96.7 % and 91.3 -> 94.7 %; version 3: 95.3 ->
# 96.0 % and 96.0 -> 95.3 %). On 450 clean sketches (`--sets a --limit 450`) the shipped
# network went 95.1 -> 94.9 %, so it stays off. (Containers with the shipped 128 + 96 px ensemble measured 98.3 ->
# 97.1 % top-1 on 240 clean sketches and 96.7 -> 96.7 % on 150 hand-drawn ones: 3 sketches,
# within noise at that size, and the fit still brings real sketches' shapes closer, so it stays.)
FIT_NOT_RECOMMENDED = ("trees",)


def fit_recommended(ruleset) -> bool:
    """Whether fitting suggestions to the sketch is offered for this rule set (the web app's
    button; ``Suggester.fit`` warns otherwise): not where it fails for a structural reason."""
    return ruleset.name not in FIT_NOT_RECOMMENDED


def sketch_views(ruleset):
    """The canonical views a user's sketch of this rule set is compared in (None: all)."""
    return [0] if ruleset.name in FRONT_VIEW_RULESETS else None


@dataclass(frozen=True)
class FitConfig:
    """Settings of :class:`SketchFitter`.

    steps : tuple of float
        Compass step sizes in normalized units (fractions of each parameter's range), largest
        first; the search moves to the next when a sweep over all free parameters finds nothing.
    max_evaluations : int
        Drawings per fit, the initial ones included (a budget: the search stops there).
    size : int or None
        Side of the normalized drawings compared (None: the model's input size).
    switch_margin : float
        :meth:`SketchFitter.rerank` puts another suggestion before the network's first only
        when its fitted distance is below ``(1 - switch_margin)`` times the first one's: on
        hand-drawn sketches the fitted distances of different classes come close, and a near
        tie is better settled by the network.
    """

    steps: tuple = (0.16, 0.08, 0.04, 0.02)
    max_evaluations: int = 80
    size: int | None = None
    switch_margin: float = 0.2

    def __post_init__(self):
        if not self.steps or any(not (0 < s <= 1) for s in self.steps):
            raise InputError(f"steps must be in (0, 1], got {self.steps!r}", field="steps")
        if not 0.0 <= self.switch_margin < 1.0:
            raise InputError(f"switch_margin must be in [0, 1), got {self.switch_margin!r}",
                             field="switch_margin")
        if int(self.max_evaluations) < 1:
            raise InputError(f"max_evaluations must be >= 1, got {self.max_evaluations}",
                             field="max_evaluations")


@dataclass
class FitResult:
    """One fitted parameter set.

    params : dict
        The fitted parameters (physical units, discrete values included).
    normalized : (C,) float
        The continuous parameters in [0, 1].
    distance : float
        Chamfer distance of its drawing to the sketch (fraction of the image side).
    start_distance : float
        The same for the starting parameters (the network's estimate).
    view : int
        Index of the canonical view the drawing is compared in.
    evaluations : int
        Drawings made.
    history : list of float
        The distance after the start and after each accepted step (never increasing).
    """

    params: dict
    normalized: np.ndarray
    distance: float
    start_distance: float
    view: int
    evaluations: int
    history: list = field(default_factory=list)


class SketchDrawer:
    """Normalized line drawings of parameter sets, drawn as the training sketches are.

    Parameters
    ----------
    ruleset : RuleSet
    size : int
        Side of the returned drawings (the :func:`preprocess_sketch` size).
    backend : str, optional
        Render backend of the visibility tests (:mod:`shapefam.render.backends`; default:
        automatic, as the training sketches). ``"embree"`` works from any thread; the EGL
        context belongs to the thread that made it.
    """

    def __init__(self, ruleset, size: int, *, backend: str | None = None):
        self.ruleset = ruleset
        self.size = int(size)
        self.backend = backend
        self._image_size = min(2 * self.size, RENDER_SIZE)

    def draw(self, params, views=None, seed: int = 0) -> list:
        """Drawings of ``params`` in the given canonical views (all when None): a list of
        (size, size) uint8 (255 paper, 0 ink), None where a view's drawing is empty."""
        from shapefam.sketch.synthetic import fit_to_square
        from shapefam.sketch2pm.preprocess import preprocess_sketch

        rs = self.ruleset
        p = rs.space.validate(params)
        if rs.dimension == 2:
            raw = [self._draw_2d(p, seed)]
        else:
            raw = self._draw_3d(p, views, seed)
        out = []
        for d in raw:
            try:
                out.append(preprocess_sketch(fit_to_square(d, self._image_size, MARGIN), self.size))
            except InputError:
                out.append(None)
        return out

    def _draw_3d(self, p, views, seed):
        from shapefam.render.lines import LineDrawer
        from shapefam.sketch.synthetic import LINE_KINDS

        shape = self.ruleset.build(p, seed=seed)
        verts = np.asarray(shape.mesh.vertices, dtype=np.float64)
        faces = np.asarray(shape.mesh.faces, dtype=np.int64)
        all_views = self.ruleset.canonical_views(p)
        # a rotationally symmetric shape has one canonical view: it looks the same from all
        idx = range(len(all_views)) if views is None else [v if v < len(all_views) else 0 for v in views]
        drawer = LineDrawer((verts, faces), backend=self.backend)
        try:
            return [drawer.draw(all_views[i].camera(verts, width=RENDER_SIZE), width=RENDER_SIZE,
                                line_width=LINE_WIDTH, kinds=LINE_KINDS).image for i in idx]
        finally:
            drawer.close()

    def _draw_2d(self, p, seed):
        from shapefam.sketch.synthetic import SketchConfig, SketchGenerator
        from shapefam.sketch2pm.suggest import SUGGESTION_DRAWING

        gen = SketchGenerator(self.ruleset, SketchConfig(image_size=self._image_size,
                                                         render_size=RENDER_SIZE,
                                                         variants_per_shape=1,
                                                         **SUGGESTION_DRAWING))
        # the generator's drawing before it is fitted to the square
        sk = gen.sketches(p, seed=seed, return_drawings=True)
        if not sk:
            raise InputError("the shape's line drawing is empty", field="params")
        return sk[0].provenance["_drawing"]


class _Target:
    """A normalized sketch with its distance transform, for repeated chamfer distances
    (:func:`shapefam.sketch2pm.agreement.chamfer_distance` with the sketch's half done once)."""

    def __init__(self, image: np.ndarray):
        self.ink = image < 128
        if not self.ink.any():
            raise InputError("the sketch has no strokes", field="sketch")
        self.edt = _edt_to_ink(image)
        self.side = float(max(image.shape))

    def distance(self, drawing) -> float:
        if drawing is None:
            return float("inf")
        ink = drawing < 128
        if not ink.any():
            return float("inf")
        return float(0.5 * (self.edt[ink].mean() + _edt_to_ink(drawing)[self.ink].mean()) / self.side)


class SketchFitter:
    """Fits continuous parameters of a rule set to a sketch (see the module docstring).

    Parameters
    ----------
    ruleset : RuleSet
    size : int
        Side of the normalized sketch and drawings.
    config : FitConfig
    views : sequence of int, optional
        The canonical views a sketch may show (default: all of the rule set's).
    backend : str, optional
        Render backend of the drawings (see :class:`SketchDrawer`).
    """

    def __init__(self, ruleset, size: int = 96, config: FitConfig = FitConfig(), *, views=None,
                 backend: str | None = None):
        self.ruleset = ruleset
        self.config = config
        self.views = None if views is None else [int(v) for v in views]
        self.size = int(config.size or size)
        self.drawer = SketchDrawer(ruleset, self.size, backend=backend)
        space = ruleset.space
        self._visible = space.visible()
        # an integer parameter moves by whole counts: its smallest normalized step is one count
        self._unit = np.array([1.0 / (p.high - p.low) if p.integer and p.high > p.low else 0.0
                               for p in space.continuous])

    def prepare(self, sketch) -> np.ndarray:
        """The sketch in the fitter's format (any image :func:`preprocess_sketch` accepts;
        an already normalized (size, size) uint8 array passes through)."""
        from shapefam.sketch2pm.preprocess import preprocess_sketch

        arr = np.asarray(sketch) if isinstance(sketch, np.ndarray) else None
        if arr is not None and arr.dtype == np.uint8 and arr.shape == (self.size, self.size):
            return arr
        return preprocess_sketch(sketch, self.size)

    def fit(self, sketch, discrete: dict, start, *, seed: int = 0, view: int | None = None) -> FitResult:
        """Fit the continuous parameters for one discrete choice.

        Parameters
        ----------
        sketch : image
        discrete : dict
            ``{name: value}`` of every discrete parameter.
        start : (C,) float
            Starting normalized continuous parameters (e.g. the regression branch's output;
            clipped to [0, 1]).
        seed : int
            Build seed of the drawings (the random details of a tree).
        view : int, optional
            Canonical view to compare in; chosen as the closest one when not given.
        """
        space = self.ruleset.space
        target = _Target(self.prepare(sketch))
        x = np.clip(np.asarray(start, np.float64).reshape(-1), 0.0, 1.0)
        if x.shape != (space.num_continuous,):
            raise InputError(f"start must have {space.num_continuous} values, got {x.shape}",
                             field="start")
        free = np.flatnonzero(space.mask(discrete) & self._visible)
        budget = int(self.config.max_evaluations)

        def params_of(vec):
            return space.validate(space.denormalize(vec, discrete))

        evals = 0
        if view is None:
            drawings = self.drawer.draw(params_of(x), views=self.views, seed=seed)
            dists = [target.distance(d) for d in drawings]
            evals += 1
            pick = int(np.argmin(dists))
            view = pick if self.views is None else self.views[pick]
            best = dists[pick]
        else:
            best = target.distance(self.drawer.draw(params_of(x), views=[view], seed=seed)[0])
            evals += 1
        start_distance = best
        history = [best]

        def score(vec):
            return target.distance(self.drawer.draw(params_of(vec), views=[view], seed=seed)[0])

        for step in self.config.steps:
            improved = True
            while improved and evals < budget:
                improved = False
                for i in free:
                    s = max(step, self._unit[i])
                    for sign in (1.0, -1.0):
                        if evals >= budget:
                            break
                        cand = x.copy()
                        cand[i] = np.clip(cand[i] + sign * s, 0.0, 1.0)
                        if self._unit[i]:
                            cand[i] = np.round(cand[i] / self._unit[i]) * self._unit[i]
                        if cand[i] == x[i]:
                            continue
                        d = score(cand)
                        evals += 1
                        if d < best:
                            x, best, improved = cand, d, True
                            history.append(d)
                            break
            if evals >= budget:
                break
        return FitResult(params_of(x), x, best, start_distance, view, evals, history)

    def rerank(self, sketch, suggestions, *, seed: int = 0) -> list:
        """Fit every suggestion and order them by fitted distance (nearest first), except that
        the first suggestion keeps its place unless another is clearly nearer
        (:attr:`FitConfig.switch_margin`).

        Parameters
        ----------
        suggestions : list of :class:`~shapefam.sketch2pm.suggest.Suggestion`

        Returns
        -------
        list of (Suggestion, FitResult)
            The suggestions with fitted ``params`` / ``normalized`` and new ranks.
        """
        from shapefam.sketch2pm.suggest import Suggestion

        image = self.prepare(sketch)
        fitted = []
        for s in suggestions:
            r = self.fit(image, s.discrete, s.continuous_normalized, seed=seed)
            fitted.append((s, r))
        first, rest = fitted[0], sorted(fitted[1:], key=lambda sr: sr[1].distance)
        if rest and rest[0][1].distance < (1.0 - self.config.switch_margin) * first[1].distance:
            fitted = sorted(fitted, key=lambda sr: sr[1].distance)
        else:  # no clear winner: the network's first stays first
            fitted = [first, *rest]
        return [(Suggestion(rank, s.probability, s.discrete, r.params, r.normalized, r.distance), r)
                for rank, (s, r) in enumerate(fitted, start=1)]
