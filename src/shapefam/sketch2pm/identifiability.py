"""How well can any reader recover a continuous parameter from a line drawing?

A drawing is cropped and scaled to a square before anyone reads it, and a front view hides
depth, so some parameters change a shape without changing its drawing. No network can read
those: for them the regression error has a floor that more data or training cannot lower.
This module measures that floor by *slicing*: for a sampled shape, one continuous parameter at
a time is moved away from its value, the others kept, and each variant is drawn exactly as the
training sketches are (:class:`~shapefam.sketch2pm.fit.SketchDrawer`). The values around the
shape's own whose drawings match its drawing make up an interval ``S = [lo, hi]`` a reader
cannot tell apart; its ends are found by walking a grid outward from the value and bisecting
``refine`` times between the last match and the first mismatch.

Why this bounds every reader. A reader that also knew all the other parameters could do no
worse than one that knows only the drawing. Given the drawing and the others, the value is
uniform on ``S`` (the rule sets sample parameters uniformly and independently), and the
estimate with the least mean absolute error is the median of ``S``, its midpoint. So

    floor(c) = E | x_c - (lo_c + hi_c) / 2 |     (normalized to the parameter's range)

bounds the mean absolute error of parameter ``c`` for *any* reader of the drawing, and the
pooled floor (weighted by how often each parameter applies) bounds the regression error of
:func:`~shapefam.sketch2pm.losses.regression_error`. The approximations, stated with the
figures: the ends of ``S`` are known to a grid step over ``2 ** refine``; matches apart from the
interval around the value are not looked for (an integer parameter walks its integers, and
``S`` holds those); and shapes come from :meth:`RuleSet.sample`
(uniform) rather than the Poisson-disk sets of the datasets.

"Matches" is strict at tolerance 0 (the very same pixels), which makes the bound
hold for readers of drawings at that size. With ``tolerance=t``, drawings whose differing ink
(:func:`differing_ink`) is at most ``t`` pixels count as alike too: no longer a bound, but how
much of a parameter lies within a stroke's wobble.
"""
from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from shapefam.errors import InputError

INK_TOLERANCE = 1.5   # pixels: ink this near the other drawing's ink counts as shared


def differing_ink(a: np.ndarray, b: np.ndarray | None, tolerance: float = INK_TOLERANCE) -> int:
    """Ink pixels of either drawing farther than ``tolerance`` pixels from the other's ink.

    A mean chamfer distance would let a shared outline drown a small change; this counts the
    change itself. ``b=None`` (an empty drawing) counts all of ``a``'s ink.
    """
    from shapefam.sketch2pm.agreement import _edt_to_ink

    if b is None:
        return int((a < 128).sum())
    return int(((a < 128) & (_edt_to_ink(b) > tolerance)).sum()
               + ((b < 128) & (_edt_to_ink(a) > tolerance)).sum())


@dataclass
class FloorResult:
    """The measured floor of one rule set (see the module docstring).

    ``floor[t][name]``: mean ``|x - midpoint(S)|`` of parameter ``name`` over the shapes it applies
    to, with drawings alike within ``t`` differing ink pixels; ``applies[name]``: on how many of
    the sampled shapes; ``pooled[t]``: the floor of the regression error (every applicable entry
    weighted alike, as the regression error is); ``per_shape``: each shape's errors by parameter
    and tolerance (to find which shapes hide a parameter; not in :meth:`to_dict`).
    """

    ruleset: str
    size: int
    grid: int
    shapes: int
    tolerances: tuple[int, ...]
    applies: dict[str, int]
    floor: dict[int, dict[str, float]]
    pooled: dict[int, float]
    seed: int = 0
    refine: int = 3
    slices: str = "parameters"
    per_shape: list[dict] = field(default_factory=list, repr=False)

    def to_dict(self) -> dict:
        return {"ruleset": self.ruleset, "size": self.size, "grid": self.grid, "shapes": self.shapes,
                "seed": self.seed, "refine": self.refine, "slices": self.slices,
                "tolerances": list(self.tolerances),
                "applies": self.applies,
                "floor": {str(t): v for t, v in self.floor.items()},
                "pooled": {str(t): v for t, v in self.pooled.items()}}


def _matches(own: np.ndarray, img: np.ndarray | None, tolerance: int) -> bool:
    if img is None:
        return False
    if np.array_equal(img, own):
        return True
    return tolerance > 0 and differing_ink(own, img) <= tolerance


def alike_interval(x: float, alike, grid: int, refine: int = 3,
                   values=None) -> tuple[float, float]:
    """The interval of normalized values around ``x`` for which ``alike(u)`` holds.

    Walks the ``grid`` values of [0, 1] outward from ``x`` until one does not match, then
    bisects ``refine`` times between the last match and that one and takes the middle of the
    two; an end that never fails is the end of the range. With ``values`` (the normalized
    values an integer parameter can take) those are walked instead and nothing is bisected:
    the ends are the farthest matching values.
    """
    us = np.linspace(0.0, 1.0, grid) if values is None else np.asarray(values, np.float64)
    ends = []
    for side in (us[us < x][::-1], us[us > x]):
        last, miss = x, None
        for u in side:
            if alike(float(u)):
                last = float(u)
            else:
                miss = float(u)
                break
        if miss is None or values is not None:   # the range's end, or no values in between
            ends.append(last)
            continue
        for _ in range(refine):
            mid = 0.5 * (last + miss)
            if alike(mid):
                last = mid
            else:
                miss = mid
        ends.append(0.5 * (last + miss))
    lo, hi = ends
    return (min(lo, x), max(hi, x))


def shape_slices(drawer, params: dict, grid: int, tolerances=(0,), seed: int = 0,
                 refine: int = 3) -> dict | None:
    """One shape's slices: for every applicable continuous parameter and each tolerance,
    ``|x - midpoint(S)|`` in normalized units (module docstring). None when the shape's own
    drawing is empty."""
    space = drawer.ruleset.space
    own = drawer.draw(params, views=[0], seed=seed)[0]
    if own is None:
        return None
    mask = space.mask(params)
    out: dict[str, dict[int, float]] = {}
    for j, c in enumerate(space.continuous):
        if not mask[j]:
            continue
        x = (params[c.name] - c.low) / (c.high - c.low)
        drawn: dict[float, np.ndarray | None] = {}

        def draw_at(u: float):
            if u not in drawn:
                try:
                    drawn[u] = drawer.draw(dict(params, **{c.name: c.low + u * (c.high - c.low)}),
                                           views=[0], seed=seed)[0]
                except InputError:      # outside what the rule set builds: not in the prior
                    drawn[u] = None
            return drawn[u]

        # an integer parameter is sampled as one of its integers: S holds integers only
        values = (None if not c.integer else
                  (np.arange(c.low, c.high + 1) - c.low) / (c.high - c.low))
        out[c.name] = {}
        for t in tolerances:
            lo, hi = alike_interval(x, lambda u: _matches(own, draw_at(u), t), grid, refine, values)
            out[c.name][t] = float(abs(x - 0.5 * (lo + hi)))
    return out


def _worker(job):
    ruleset, size, grid, tolerances, params, seed, refine = job
    from shapefam.procedural import get_ruleset
    from shapefam.sketch2pm.fit import SketchDrawer

    return shape_slices(SketchDrawer(get_ruleset(ruleset), size), params, grid, tolerances, seed,
                        refine)


def regression_floor(ruleset: str, *, shapes: int = 60, size: int = 128, grid: int = 11,
                     tolerances=(0, 20), refine: int = 3, seed: int = 0, workers: int = 1,
                     slices: str = "parameters", progress=None) -> FloorResult:
    """Measure the regression-error floor of a rule set's drawings (module docstring).

    Parameters
    ----------
    ruleset : str
        A rule set name (:func:`shapefam.procedural.get_ruleset`).
    shapes : int
        Shapes sampled (``RuleSet.sample`` with ``seed``); each is built at its own index as seed.
    size : int
        Side of the drawings compared (use the size the data is drawn at).
    grid : int
        Values per parameter slice, evenly over its range, walked outward from the true value.
    refine : int
        Bisections at each end of the interval of matching values.
    tolerances : sequence of int
        Differing-ink thresholds; 0 (identical drawings) is the bound.
    workers : int
        Processes drawing in parallel.
    slices : {"parameters", "scale"}
        ``"parameters"``: one continuous parameter at a time (module docstring); ``"scale"``:
        all of the rule set's ``lengths`` together (:func:`shape_scale_slice`); shapes without an
        applicable length are left out.
    progress : callable, optional
        ``progress(done, total)`` after each shape.
    """
    from shapefam.procedural import get_ruleset

    if shapes < 1 or grid < 2 or size < 16:
        raise InputError(f"need shapes >= 1, grid >= 2 and size >= 16; got {shapes}, {grid}, {size}",
                         field="shapes" if shapes < 1 else "grid" if grid < 2 else "size")
    if slices not in ("parameters", "scale"):
        raise InputError(f"slices must be 'parameters' or 'scale', not {slices!r}", field="slices")
    tolerances = tuple(sorted({int(t) for t in tolerances}))
    rs = get_ruleset(ruleset)
    if slices == "scale" and not rs.lengths:
        raise InputError(f"rule set {ruleset!r} declares no length parameters (RuleSet.lengths), "
                         "so its drawings hide no scale", field="slices")
    worker = _worker if slices == "parameters" else _scale_worker
    rng = np.random.default_rng(seed)
    jobs = [(ruleset, size, grid, tolerances, rs.sample(rng), i, refine) for i in range(shapes)]
    rows = []
    if workers > 1:
        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as ex:
            for r in ex.map(worker, jobs):
                rows.append(r)
                if progress:
                    progress(len(rows), shapes)
    else:
        for job in jobs:
            rows.append(worker(job))
            if progress:
                progress(len(rows), shapes)
    rows = [r for r in rows if r is not None]
    names = [c.name for c in rs.space.continuous]
    applies = {n: sum(n in r for r in rows) for n in names}
    floor = {t: {n: float(np.mean([r[n][t] for r in rows if n in r])) for n in names if applies[n]}
             for t in tolerances}
    pooled = {t: float(sum(applies[n] * v for n, v in floor[t].items()) / max(1, sum(applies.values())))
              for t in tolerances}
    return FloorResult(ruleset, size, grid, len(rows), tolerances, applies, floor, pooled, seed,
                       refine, slices, rows)


# --- the scale slice: many parameters moving together ---------------------------------------------
#
# One-parameter slices miss drawings that stay alike while several parameters change together.
# The plainest such change: a rule set whose parameters include lengths in the shape's own unit
# (``RuleSet.lengths``) draws a shape scaled by s when all of them are multiplied by s, and a
# sketch is fitted to the square, so it hides s (up to whatever the rule set builds at fixed
# sizes). The scale slice walks s along that ray, as the slices walk one parameter: the ratios
# of the lengths and every other parameter are kept, and the values of s whose drawings match
# the shape's make up an interval [s_lo, s_hi] inside the range every length allows. Given the
# drawing and all the ratios, the uniform prior on the k lengths puts a density proportional
# to s^(k-1) on that interval (the Jacobian of p = s q), whose median s_m is the least-error
# guess of every length at once, so
#
#     floor(c) = E | x_c - s_m x_c | / range_c      for each length c
#
# bounds any reader of the drawing that knows every ratio, at tolerance 0; other parameters do
# not move (0). Pooled over all applicable entries, it bounds the regression error.


def _posterior_median_scale(s_lo: float, s_hi: float, k: int) -> float:
    """The median of the density proportional to s^(k-1) on [s_lo, s_hi]."""
    return float(((s_lo ** k + s_hi ** k) / 2.0) ** (1.0 / k))


def shape_scale_slice(drawer, params: dict, grid: int, tolerances=(0,), seed: int = 0,
                      refine: int = 3) -> dict | None:
    """One shape's scale slice (comment above): for every applicable length parameter and
    each tolerance, ``|x - s_m x| / range`` (0 for the other applicable parameters), plus
    ``"_interval"``: ``{t: (s_lo, s_hi)}``. None when the drawing is empty or the rule set
    declares no lengths."""
    rs = drawer.ruleset
    space = rs.space
    mask = space.mask(params)
    applicable = [c for j, c in enumerate(space.continuous) if mask[j]]
    lengths = [c for c in applicable if c.name in rs.lengths]
    if not lengths:
        return None
    own = drawer.draw(params, views=[0], seed=seed)[0]
    if own is None:
        return None
    v = np.array([params[c.name] for c in lengths], np.float64)
    lo = np.array([c.low for c in lengths])
    hi = np.array([c.high for c in lengths])
    # the scales every length allows, walked in log s over [0, 1] (a length at 0 stays 0)
    pos = v > 0
    with np.errstate(divide="ignore"):
        a, b = float(np.max(np.log(lo[pos] / v[pos]))), float(np.min(np.log(hi[pos] / v[pos])))
    drawn: dict[float, np.ndarray | None] = {}

    def scale_at(u: float) -> float:
        return float(np.exp(a + u * (b - a)))

    def draw_at(u: float):
        if u not in drawn:
            s = scale_at(u)
            q = dict(params, **{c.name: float(np.clip(s * x, c.low, c.high)) for c, x in zip(lengths, v)})
            try:
                drawn[u] = drawer.draw(q, views=[0], seed=seed)[0]
            except InputError:
                drawn[u] = None
        return drawn[u]

    x0 = 0.0 if b - a < 1e-12 else -a / (b - a)
    out: dict = {c.name: {} for c in applicable}
    out["_interval"] = {}
    for t in tolerances:
        if b - a < 1e-12:            # a length at each end of its range: the scale is fixed
            s_lo = s_hi = 1.0
        else:
            u_lo, u_hi = alike_interval(x0, lambda u: _matches(own, draw_at(u), t), grid, refine)
            s_lo, s_hi = scale_at(u_lo), scale_at(u_hi)
        s_m = _posterior_median_scale(s_lo, s_hi, len(lengths))
        for c in applicable:
            out[c.name][t] = 0.0
        for c, x, l, h in zip(lengths, v, lo, hi):
            out[c.name][t] = float(abs(x - s_m * x) / (h - l))
        out["_interval"][t] = (s_lo, s_hi)
    return out


def _scale_worker(job):
    ruleset, size, grid, tolerances, params, seed, refine = job
    from shapefam.procedural import get_ruleset
    from shapefam.sketch2pm.fit import SketchDrawer

    return shape_scale_slice(SketchDrawer(get_ruleset(ruleset), size), params, grid, tolerances,
                             seed, refine)

