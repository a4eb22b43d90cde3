"""Part templates learned by mean-field inference in the CRF deformation model (thesis Algorithm 1).

:class:`DeformationModel` takes the shapes of one structural group as :class:`ShapeSamples`
and the index of an exemplar whose samples carry part labels. ``fit`` learns the part templates
(``templates_``), the factor covariances (``covariances_``) and, for every input shape, the
approximating distributions over deformations, fuzzy correspondences and segmentations
(``states_``). ``fit_shape`` answers a new shape with the learned templates held fixed (the
thesis's test-time use: "given a new shape, estimate correspondences and segmentation based on
the learned templates").

Line numbers below are those of Algorithm 1.

Where this departs from the thesis (figures: docs/correspond.md, benchmarks/correspond.py):

* ``affine_frame``: each shape is carried into the template frame by the inverse of its affine
  alignment, and inferred there. In the shape's own frame the smoothness factor compares D
  differences with template differences and so charges a shape for the anisotropic scale that
  the affine start already explains (a bench twice as wide as the exemplar).
* ``smoothness_floor``: in that frame D starts exactly on Y, so the maximum-likelihood Sigma_2
  starts at zero and the deformation would stay rigid for good; Sigma_2 is kept at or above
  (``smoothness_floor`` x scale)^2.
* ``per_shape_sigma1``: Sigma_1 is pooled over the group in the first outer iteration (as C.2)
  and then taken per shape from its own pairs, so one badly fitting shape does not blur the
  correspondences of the rest. Re-estimating it after every inner round as well
  (``inner_sigma1``) sharpens Q(U) faster and measured worse (12 chairs: 60.4 % of feature
  points within 0.05 against 69.2 %), so it is off.
* Convergence: the outer loop stops when the templates move less than ``tolerance`` x scale *and*
  Sigma_1 changes by less than ``SIGMA_SETTLED``; the template move alone stops it after one
  iteration, while Sigma_1 is still shrinking from its uniform start.
"""
from __future__ import annotations

import logging
from dataclasses import asdict, dataclass, field, replace
from typing import Callable, Sequence

import numpy as np

from scipy.spatial import cKDTree

from shapefam.correspond import meanfield as mf
from shapefam.correspond.align import affine_icp, apply_affine
from shapefam.errors import InputError

log = logging.getLogger(__name__)

SIGMA_SETTLED = 0.02   # a relative change of sqrt(Sigma_1) below this counts as converged


@dataclass(frozen=True)
class DeformationConfig:
    """Settings of :class:`DeformationModel` (defaults: the thesis's where it gives them)."""

    template_points: int = 2000        # points on all part templates (thesis: from the exemplar parts)
    template_neighbours: int = 20      # |N(k)| (thesis: 20)
    per_template: int = 100            # nearest samples kept per template point (thesis: 100)
    per_point: int = 20                # nearest template points kept per sample (thesis: 20)
    outer_iterations: int = 8          # template / covariance updates (thesis: 5-10)
    inner_iterations: int = 10         # U, S, D rounds per shape and outer iteration
    deformation_iterations: int = 10   # D sweeps per round (thesis: 10)
    tolerance: float = 1e-4            # stop when the mean template move is below this x scale
    smoothness_floor: float = 0.01     # Sigma_2 at least (this x scale)^2 (module docstring)
    inner_sigma1: bool = False         # also re-estimate a shape's Sigma_1 after every inner round
    per_shape_sigma1: bool = True      # Sigma_1 of each shape from its own fit (module docstring)
    missing_part_distance: float = 0.05  # switch a part off when it starts this far (x scale) from the shape
    affine_frame: bool = True          # infer in each shape's affinely normalised frame (module docstring)
    factors: mf.Factors = field(default_factory=mf.Factors)

    def __post_init__(self):
        for name in ("template_points", "template_neighbours", "per_template", "per_point",
                     "outer_iterations", "inner_iterations", "deformation_iterations"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or v < 1:
                raise InputError(f"must be a positive integer, got {v!r}", field=name)
        if not self.tolerance >= 0:
            raise InputError(f"must be non-negative, got {self.tolerance!r}", field="tolerance")

    def to_dict(self) -> dict:
        return asdict(self)


def farthest_point_subset(points: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """(count,) int: indices of a farthest-point subset (an even spread over the part)."""
    n = len(points)
    if count >= n:
        return np.arange(n)
    chosen = np.empty(count, dtype=np.int64)
    chosen[0] = rng.integers(n)
    dist = np.linalg.norm(points - points[chosen[0]], axis=1)
    for i in range(1, count):
        chosen[i] = int(np.argmax(dist))
        dist = np.minimum(dist, np.linalg.norm(points - points[chosen[i]], axis=1))
    return chosen


def templates_from_exemplar(exemplar: mf.ShapeSamples, label_names: Sequence[str], count: int,
                            neighbours: int, seed: int = 0) -> mf.Templates:
    """Line 1: initial part templates, ``count`` points spread over the exemplar's labelled parts
    (in proportion to their sample counts, at least ``neighbours + 1`` per part), carrying the
    exemplar's descriptors at those points."""
    if exemplar.labels is None:
        raise InputError("the exemplar has no part labels", field="exemplar")
    labels = np.asarray(exemplar.labels)
    if labels.min() < 0 or labels.max() >= len(label_names):
        raise InputError(f"exemplar labels must lie in 0..{len(label_names) - 1}", field="exemplar.labels")
    rng = np.random.default_rng(seed)
    present = np.unique(labels)
    picks = []
    for lab in present:
        idx = np.flatnonzero(labels == lab)
        want = max(neighbours + 1, int(round(count * idx.size / labels.size)))
        picks.append(idx[farthest_point_subset(exemplar.points[idx], want, rng)])
    pick = np.concatenate(picks)
    pts = exemplar.points[pick].astype(np.float64)
    labs = labels[pick].astype(np.int64)
    feats = None if exemplar.features is None else exemplar.features[pick].astype(np.float64)
    return mf.Templates(points=pts, labels=labs, features=feats,
                        neighbours=mf.knn_within(pts, labs, neighbours), label_names=tuple(label_names))


def affine_normalised(samples: mf.ShapeSamples, a: np.ndarray, b: np.ndarray) -> mf.ShapeSamples:
    """The shape's samples carried into the template frame by the inverse of ``x -> a x + b``."""
    inv = np.linalg.inv(a)
    pts = (samples.points - b) @ inv.T
    return replace(samples, points=pts, scale=float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0))))


def initial_state(templates: mf.Templates, samples: mf.ShapeSamples, config: DeformationConfig,
                  active: np.ndarray | None = None, affine=None) -> mf.ShapeState:
    """Lines 2-9: deformations from the templates affinely aligned with the shape, uniform Q(U)
    on the candidate pairs and uniform Q(S) over the active labels. ``samples`` must already be
    in the frame the inference runs in and ``affine`` be :func:`prepare`'s alignment (computed
    here when needed and not given). In the affine frame the templates start where they are and
    the state keeps ``affine`` as its ``frame``, the map back to the shape's coordinates."""
    if affine is None:
        affine = affine_icp(templates.points, samples.points) if not config.affine_frame else None
    deform = templates.points.copy() if config.affine_frame else apply_affine(templates.points, *affine)
    num_l = templates.num_labels
    act = np.zeros(num_l, dtype=bool)
    act[np.unique(templates.labels)] = True
    if active is not None:
        act &= active
    if config.missing_part_distance > 0:
        gap, _ = cKDTree(samples.points).query(deform)
        for lab in np.flatnonzero(act):
            if np.median(gap[templates.labels == lab]) > config.missing_part_distance * samples.scale:
                act[lab] = False
        if not act.any():
            act[np.unique(templates.labels)] = True   # nothing fits: keep every part rather than none
    ok = act[templates.labels]
    pp, kk = mf.candidate_pairs(deform, samples.points, ok, per_template=config.per_template,
                                per_point=config.per_point)
    corr = mf.grouped_softmax(np.zeros(len(pp)), pp)
    seg = np.where(act, 1.0, 0.0)[None, :].repeat(len(samples.points), axis=0)
    seg /= seg.sum(axis=1, keepdims=True)
    return mf.ShapeState(deform=deform, deform_var=np.zeros_like(deform), pair_p=pp, pair_k=kk,
                         corr=corr, seg=seg, active=act, frame=affine if config.affine_frame else None)


def infer_shape(state: mf.ShapeState, templates: mf.Templates, samples: mf.ShapeSamples,
                cov: mf.Covariances, config: DeformationConfig, prior=None) -> mf.ShapeState:
    """Lines 12-24 for one shape: rounds of (U, S) for every sample, then the D sweeps, until the
    deformation moves less than the tolerance (and, with ``inner_sigma1``, the shape's own
    Sigma_1, re-estimated after every round, changes by under ``SIGMA_SETTLED``) or
    ``inner_iterations`` rounds are done. ``prior``: an extra Gaussian factor on D
    (:func:`~shapefam.correspond.meanfield.update_deformations`)."""
    f = config.factors
    phi = mf.boundary_phi(samples, cov, f) if f.segmentation else None
    tol = config.tolerance * samples.scale
    for _ in range(config.inner_iterations):
        ok = mf.template_active(state, templates)
        state.pair_p, state.pair_k = mf.candidate_pairs(state.deform, samples.points, ok,
                                                        per_template=config.per_template,
                                                        per_point=config.per_point)
        mf.update_correspondences(state, templates, samples, cov, f)
        if f.segmentation:
            mf.update_segmentations(state, templates, samples, phi)
            mf.deactivate_missing_parts(state)
        before = state.deform
        mf.update_deformations(state, templates, samples, cov, f, config.deformation_iterations, prior)
        settled = np.linalg.norm(state.deform - before, axis=1).mean() < tol
        if config.inner_sigma1:
            own = mf.shape_deformation_variance(state, samples, samples.scale)
            change = np.abs(np.sqrt(own / cov.deformation) - 1.0).max()
            cov = replace(cov, deformation=own)
            settled = settled and change < SIGMA_SETTLED
        if settled:
            break
    if not f.segmentation:
        state.seg = mf.label_mass(state, templates, len(samples.points))
    return state


def prepare(templates: mf.Templates, samples: mf.ShapeSamples, config: DeformationConfig):
    """The shape's affine alignment with the templates (``a``, ``b``: templates -> shape) and its
    samples in the frame the inference runs in: the template frame when ``config.affine_frame``
    (the deformation smoothness then does not charge a shape for its anisotropic scale, which
    the affine already explains), else the shape's own."""
    a, b = affine_icp(templates.points, samples.points)
    if config.affine_frame:
        return (a, b), affine_normalised(samples, a, b)
    return (a, b), samples


def _check_samples(samples: Sequence[mf.ShapeSamples]) -> list[mf.ShapeSamples]:
    out = list(samples)
    if not out:
        raise InputError("no shapes given", field="samples")
    with_f = {s.features is not None for s in out}
    if len(with_f) != 1:
        raise InputError("either every shape has descriptors or none has", field="samples")
    for i, s in enumerate(out):
        if s.points.ndim != 2 or s.points.shape[1] != 3 or not np.isfinite(s.points).all():
            raise InputError(f"points must be a finite (p, 3) array, got {s.points.shape}",
                             field=f"samples[{i}].points")
        if s.features is not None and s.features.shape[0] != s.points.shape[0]:
            raise InputError(f"{s.features.shape[0]} descriptors for {s.points.shape[0]} points",
                             field=f"samples[{i}].features")
    return out


class DeformationModel:
    """Learned part templates of one structural group (thesis 3.2.3, Algorithm 1).

    Parameters
    ----------
    config : DeformationConfig, optional
    seed : int
        Seeds the choice of template points.

    Attributes (after ``fit``)
    --------------------------
    templates_ : Templates
    covariances_ : Covariances
    states_ : list of ShapeState, one per input shape
    history_ : list of float, mean template move per outer iteration / scale
    n_iter_ : int, outer iterations run
    """

    def __init__(self, config: DeformationConfig | None = None, *, seed: int = 0):
        self.config = config
        self.seed = seed

    def _config(self) -> DeformationConfig:
        return self.config if self.config is not None else DeformationConfig()

    def fit(self, samples: Sequence[mf.ShapeSamples], exemplar: int, label_names: Sequence[str],
            progress: Callable | None = None) -> "DeformationModel":
        """Learn templates from ``samples[exemplar]``'s labelled parts and fit every shape."""
        cfg = self._config()
        samples = _check_samples(samples)
        if not 0 <= exemplar < len(samples):
            raise InputError(f"must index one of the {len(samples)} shapes, got {exemplar}", field="exemplar")
        templates = templates_from_exemplar(samples[exemplar], label_names, cfg.template_points,
                                            cfg.template_neighbours, self.seed)
        prepared = [prepare(templates, s, cfg) for s in samples]
        samples = [p[1] for p in prepared]
        states = [initial_state(templates, s, cfg, affine=affine) for (affine, _), s in zip(prepared, samples)]
        scale = float(np.median([s.scale for s in samples]))
        self.history_ = []
        last_sigma = None
        outer = range(cfg.outer_iterations)
        for it in (outer if progress is None else progress(outer, total=cfg.outer_iterations)):
            cov = mf.update_covariances(states, samples, templates, scale, cfg.smoothness_floor)  # line 11
            for st, sm in zip(states, samples):                                     # lines 12-24
                own = cov
                if cfg.per_shape_sigma1 and it > 0:
                    own = replace(cov, deformation=mf.shape_deformation_variance(st, sm, scale))
                infer_shape(st, templates, sm, own, cfg)
            new_y = mf.update_templates(templates, states)                          # line 25
            move = float(np.linalg.norm(new_y - templates.points, axis=1).mean() / scale)
            templates = replace(templates, points=new_y)
            self.history_.append(move)
            sigma = np.sqrt(cov.deformation)
            change = np.inf if last_sigma is None else float(np.abs(sigma / last_sigma - 1.0).max())
            last_sigma = sigma
            log.info("outer iteration %d: mean template move %.5f of the scale, Sigma_1 %s", it + 1, move,
                     np.array2string(sigma / scale, precision=4))
            if move < cfg.tolerance and change < SIGMA_SETTLED:
                break
        self.templates_ = templates
        self.covariances_ = mf.update_covariances(states, samples, templates, scale, cfg.smoothness_floor)
        self.states_ = states
        self.n_iter_ = len(self.history_)
        return self

    def fit_shape(self, samples: mf.ShapeSamples) -> mf.ShapeState:
        """Q(D), Q(U), Q(S) of a new shape under the learned templates and covariances."""
        self._check_fitted()
        _check_samples([samples])
        if (samples.features is None) != (self.templates_.features is None):
            raise InputError("the shape must have descriptors exactly when the templates do",
                             field="samples.features")
        cfg = self._config()
        affine, frame = prepare(self.templates_, samples, cfg)
        st = initial_state(self.templates_, frame, cfg, affine=affine)
        return infer_shape(st, self.templates_, frame, self.covariances_, cfg)

    def deformed_templates(self, i: int) -> np.ndarray:
        """(k, 3) E_Q[D] of input shape ``i`` in that shape's own coordinates."""
        self._check_fitted()
        return self.states_[i].deform_in_shape()

    def _check_fitted(self):
        if not hasattr(self, "templates_"):
            raise RuntimeError("this DeformationModel is not fitted yet: call fit(...) first")
