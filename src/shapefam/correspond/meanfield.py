"""Mean-field updates of the CRF deformation model (thesis 3.2.3, Eq. 3.3; appendix C.1-C.2).

The model couples, for every input shape ``t``:

* part templates ``Y_k`` (``Templates.points``), shared by the group;
* deformations ``D_{t,k}`` of the template points towards the shape (Gaussian ``Q``: a mean
  and a diagonal variance per point, ``ShapeState.deform`` / ``deform_var``);
* fuzzy correspondences ``U_{t,p}`` of each surface sample with the template points
  (categorical ``Q``, kept sparse over candidate pairs, ``ShapeState.corr``);
* segmentations ``S_{t,p}`` of each surface sample into the part labels (``ShapeState.seg``).

Every function here is one update of Appendix C, written on arrays, so a test can check it
against the formula. Candidate pairs follow C.1.1: the ``per_template`` nearest samples of each
deformed template point plus the ``per_point`` nearest template points of each sample; every
other ``Q(U_{t,p} = k)`` is taken as zero.

Where this reads the thesis in a particular way, and why:

* ``Phi`` of the segmentation smoothness factor divides the Mahalanobis feature distance by the
  feature dimension. Literally, with a 128-D descriptor and ``Sigma_5`` the mean squared
  difference per dimension, the exponent averages -64, so ``Phi`` is ~e^-64 for every pair and
  the factor pushes *all* neighbours to differ in label. Per dimension, a typical pair has
  ``Phi`` ~ e^-0.5 (a mild pull to agree) and only clearly different features push apart.
* The descriptor term of ``Q(U)`` can be scaled (``descriptor_weight``) for the same reason:
  at weight 1 its spread under ``Q`` is ~sqrt(2d) nats, far above the 3-D position term.
* Neighbourhoods on the input surface are the 20 nearest samples; the thesis restricts them to
  convex patches of an approximate convex segmentation, which this module does not compute.
* Covariances have floors (``MIN_VARIANCE`` of the squared scale) so a perfect fit of one factor
  cannot make its precision infinite.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

EPSILON = 1e-3              # the segmentation factor's constant (thesis: 10^-3)
LOG_EPSILON = math.log(EPSILON)
DEACTIVATE_BELOW = 1e-3     # a label whose Q(S) stays below this on every sample is switched off
MIN_VARIANCE = 1e-6         # floor of each diagonal covariance entry, times the squared scale
PHI_CLIP = 1e-4             # Phi kept inside [clip, 1 - clip] so both of its logarithms are finite


@dataclass
class Templates:
    """Part templates of one group: ``points`` (k, 3) E_Q[Y], ``labels`` (k,) int part labels,
    ``features`` (k, d) descriptors or None, ``neighbours`` (k, n) int indices of the n nearest
    points of the same part (N(k)), ``label_names`` one name per label index."""

    points: np.ndarray
    labels: np.ndarray
    features: np.ndarray | None
    neighbours: np.ndarray
    label_names: tuple[str, ...]

    @property
    def num_labels(self) -> int:
        return len(self.label_names)


@dataclass
class ShapeSamples:
    """One input shape as the model sees it: ``points`` (p, 3) X_t, ``features`` (p, d) or None,
    ``neighbours`` (p, n) int N(p) for the segmentation smoothness, ``scale`` its bounding-box
    diagonal; ``faces``/``bary`` (optional) place the samples on the shape's mesh, ``labels``
    (optional, p) are known part labels (needed only for an exemplar)."""

    points: np.ndarray
    features: np.ndarray | None
    neighbours: np.ndarray
    scale: float
    faces: np.ndarray | None = None
    bary: np.ndarray | None = None
    labels: np.ndarray | None = None
    name: str = ""


@dataclass
class ShapeState:
    """The approximating distributions Q for one shape.

    ``deform`` (k, 3) E_Q[D_t,k]; ``deform_var`` (k, 3) its diagonal covariance; ``pair_p`` /
    ``pair_k`` (m,) the candidate (sample, template point) pairs sorted by sample; ``corr`` (m,)
    Q(U_t,p = k) on them (sums to one per sample); ``seg`` (p, l) Q(S_t,p = l); ``active`` (l,)
    bool, the labels not deactivated for this shape; ``frame`` the affine ``(a, b)`` carrying the
    frame the inference ran in to the shape's own coordinates (None: they are the same)."""

    deform: np.ndarray
    deform_var: np.ndarray
    pair_p: np.ndarray
    pair_k: np.ndarray
    corr: np.ndarray
    seg: np.ndarray
    active: np.ndarray
    frame: tuple[np.ndarray, np.ndarray] | None = None

    def deform_in_shape(self) -> np.ndarray:
        """(k, 3) E_Q[D] in the shape's own coordinates."""
        if self.frame is None:
            return self.deform
        a, b = self.frame
        return self.deform @ a.T + b

    def point_labels(self) -> np.ndarray:
        """(p,) int: the most probable label of each sample."""
        return np.argmax(self.seg, axis=1)

    def best_template_point(self) -> np.ndarray:
        """(p,) int: the template point each sample most probably corresponds to."""
        order = np.lexsort((-self.corr, self.pair_p))
        first = np.r_[True, self.pair_p[order][1:] != self.pair_p[order][:-1]]
        return self.pair_k[order][first]


@dataclass
class Covariances:
    """Diagonals of Sigma_1 (3,), Sigma_2 (3,), Sigma_3 (d,) or None, Sigma_5 (d,) or None."""

    deformation: np.ndarray
    smoothness: np.ndarray
    correspondence: np.ndarray | None
    boundary: np.ndarray | None


@dataclass(frozen=True)
class Factors:
    """Which factors of Eq. 3.3 take part (all by default; switching one off is an ablation as in
    the thesis's Fig. 3.19c) and the scalings described in the module docstring."""

    deformation: bool = True          # phi_1 (without it, samples keep their initial fuzzy match)
    smoothness: bool = True           # phi_2
    correspondence: bool = True       # phi_3 (needs descriptors)
    segmentation: bool = True         # phi_4 and phi_5
    descriptor_weight: float = 1.0    # scales the phi_3 term of Q(U)
    per_dimension_phi: bool = True    # Phi of phi_5 uses the per-dimension feature distance


# ---------------------------------------------------------------------------- neighbourhoods

def knn_within(points: np.ndarray, groups: np.ndarray | None, n: int) -> np.ndarray:
    """(p, n) int: each point's n nearest other points among those of its own group (all points
    when ``groups`` is None). A group with n or fewer other points repeats its nearest ones."""
    points = np.asarray(points, dtype=np.float64)
    out = np.empty((len(points), n), dtype=np.int64)
    gs = np.zeros(len(points), dtype=np.int64) if groups is None else np.asarray(groups)
    for g in np.unique(gs):
        idx = np.flatnonzero(gs == g)
        if idx.size == 1:
            out[idx] = idx[0]
            continue
        k = min(n + 1, idx.size)
        _, nb = cKDTree(points[idx]).query(points[idx], k=k)
        nb = nb[:, 1:]  # drop the point itself
        if nb.shape[1] < n:
            nb = np.concatenate([nb, np.resize(nb, (len(idx), n - nb.shape[1]))], axis=1)
        out[idx] = idx[nb]
    return out


def candidate_pairs(deform: np.ndarray, points: np.ndarray, template_ok: np.ndarray, *,
                    per_template: int, per_point: int) -> tuple[np.ndarray, np.ndarray]:
    """The sparse support of Q(U) (C.1.1): the ``per_template`` nearest samples of every usable
    deformed template point and the ``per_point`` nearest usable template points of every
    sample, merged; returned as (pair_p, pair_k), sorted by sample then template point."""
    usable = np.flatnonzero(template_ok)
    if usable.size == 0:
        raise ValueError("no template point is active")
    num_k = len(deform)
    a = min(per_template, len(points))
    _, near_p = cKDTree(points).query(deform[usable], k=a)
    near_p = near_p.reshape(len(usable), a)
    b = min(per_point, usable.size)
    _, near_k = cKDTree(deform[usable]).query(points, k=b)
    near_k = usable[near_k.reshape(len(points), b)]
    codes = np.concatenate([(near_p * num_k + usable[:, None]).ravel(),
                            (np.arange(len(points))[:, None] * num_k + near_k).ravel()])
    codes = np.unique(codes)
    return codes // num_k, codes % num_k


def _group_starts(sorted_keys: np.ndarray) -> np.ndarray:
    return np.flatnonzero(np.r_[True, sorted_keys[1:] != sorted_keys[:-1]])


def grouped_softmax(logits: np.ndarray, sorted_keys: np.ndarray) -> np.ndarray:
    """Softmax of ``logits`` within each run of equal ``sorted_keys`` (the pairs of one sample)."""
    starts = _group_starts(sorted_keys)
    counts = np.diff(np.r_[starts, len(logits)])
    peak = np.repeat(np.maximum.reduceat(logits, starts), counts)
    e = np.exp(logits - peak)
    return e / np.repeat(np.add.reduceat(e, starts), counts)


def softmax_rows(logits: np.ndarray) -> np.ndarray:
    z = logits - logits.max(axis=1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=1, keepdims=True)


# ---------------------------------------------------------------------------- the updates

def correspondence_logits(state: ShapeState, templates: Templates, samples: ShapeSamples, cov: Covariances,
                          factors: Factors) -> np.ndarray:
    """(m,) unnormalised log Q(U_t,p = k) on the candidate pairs (C.1.3)."""
    p, k = state.pair_p, state.pair_k
    out = np.zeros(len(p))
    if factors.deformation:
        diff = state.deform[k] - samples.points[p]
        out -= 0.5 * (diff ** 2 / cov.deformation).sum(axis=1)
        out -= 0.5 * (state.deform_var[k] / cov.deformation).sum(axis=1)
    if factors.correspondence and cov.correspondence is not None:
        fd = templates.features[k] - samples.features[p]
        out -= 0.5 * factors.descriptor_weight * (fd ** 2 / cov.correspondence).sum(axis=1)
    if factors.segmentation:
        out -= LOG_EPSILON * state.seg[p, templates.labels[k]]
    return out


def update_correspondences(state: ShapeState, templates: Templates, samples: ShapeSamples, cov: Covariances,
                           factors: Factors) -> None:
    """Q(U_t,p) for every sample, normalised over its candidate template points (C.1.3)."""
    state.corr = grouped_softmax(correspondence_logits(state, templates, samples, cov, factors), state.pair_p)


def label_mass(state: ShapeState, templates: Templates, num_points: int) -> np.ndarray:
    """(p, l): sum over k with label(k) = l of Q(U_t,p = k)."""
    num_l = templates.num_labels
    flat = np.bincount(state.pair_p * num_l + templates.labels[state.pair_k], weights=state.corr,
                       minlength=num_points * num_l)
    return flat.reshape(num_points, num_l)


def boundary_phi(samples: ShapeSamples, cov: Covariances, factors: Factors) -> np.ndarray | None:
    """(p, n) Phi_t,p,p' of the segmentation smoothness factor, or None without features."""
    if samples.features is None or cov.boundary is None:
        return None
    fd = samples.features[:, None, :] - samples.features[samples.neighbours]
    m = (fd ** 2 / cov.boundary).sum(axis=2)
    if factors.per_dimension_phi:
        m = m / samples.features.shape[1]
    return np.clip(np.exp(-0.5 * m), PHI_CLIP, 1.0 - PHI_CLIP)


def segmentation_logits(state: ShapeState, templates: Templates, samples: ShapeSamples, phi: np.ndarray | None,
                        ) -> np.ndarray:
    """(p, l) unnormalised log Q(S_t,p = l) (C.1.4); -inf for deactivated labels."""
    mass = label_mass(state, templates, len(samples.points))
    out = LOG_EPSILON * (1.0 - mass)
    if phi is not None:
        nb = state.seg[samples.neighbours]                   # (p, n, l) Q(S_t,p' = l)
        log_same, log_diff = np.log(phi), np.log1p(-phi)     # (p, n)
        out += np.einsum("pn,pnl->pl", log_same, nb) + np.einsum("pn,pnl->pl", log_diff, 1.0 - nb)
    out[:, ~state.active] = -np.inf
    return out


def update_segmentations(state: ShapeState, templates: Templates, samples: ShapeSamples, phi: np.ndarray | None,
                         ) -> None:
    """Q(S_t,p) for every sample (C.1.4), all samples at once from the previous Q(S) of their
    neighbours."""
    state.seg = softmax_rows(segmentation_logits(state, templates, samples, phi))


def update_deformations(state: ShapeState, templates: Templates, samples: ShapeSamples, cov: Covariances,
                        factors: Factors, iterations: int = 10, prior=None) -> None:
    """``iterations`` sweeps of the Gaussian update of every D_t,k (C.1, Eq. C.1), each from the
    previous sweep's neighbour means; the variance is the inverse of the summed precisions.
    ``prior`` = (mean (k, 3), precision (k, 3)) adds a Gaussian factor on each D_t,k (the BSM's
    surface prior in the joint model, thesis Eq. 3.5; zero precision where it has nothing to say)."""
    num_k = len(templates.points)
    w = np.bincount(state.pair_k, weights=state.corr, minlength=num_k)                  # (k,)
    wx = np.stack([np.bincount(state.pair_k, weights=state.corr * samples.points[state.pair_p, j],
                               minlength=num_k) for j in range(3)], axis=1)             # (k, 3)
    if not factors.deformation:
        w = np.zeros_like(w)
        wx = np.zeros_like(wx)
    nb = templates.neighbours
    n = nb.shape[1] if factors.smoothness else 0
    y = templates.points
    offset = n * y - y[nb].sum(axis=1) if factors.smoothness else 0.0                  # sum_k' (Y_k - Y_k')
    prec = w[:, None] / cov.deformation + n / cov.smoothness                            # (k, 3)
    prior_rhs = 0.0
    if prior is not None:
        prior_mean, prior_prec = prior
        prec = prec + prior_prec
        prior_rhs = prior_prec * prior_mean
    if not factors.smoothness:
        # without phi_2 a point without support would have no precision: keep it where it is
        still = (w == 0) if prior is None else (w == 0) & (prior[1].max(axis=1) == 0)
        prec = np.where(still[:, None], 1.0, prec)
    d = state.deform
    for _ in range(iterations if factors.smoothness else 1):
        rhs = wx / cov.deformation + prior_rhs
        if factors.smoothness:
            rhs = rhs + (d[nb].sum(axis=1) + offset) / cov.smoothness
        new = rhs / prec
        if not factors.smoothness:
            new = np.where(still[:, None], d, new)
        d = new
    state.deform = d
    # without phi_2 a point with almost no support is almost unconstrained: a huge (not infinite,
    # so Q(U)'s logits stay finite) variance, which Q(U) then avoids
    state.deform_var = 1.0 / np.maximum(prec, 1e-200)


def deactivate_missing_parts(state: ShapeState) -> np.ndarray:
    """Switch off the labels whose Q(S) is below ``DEACTIVATE_BELOW`` on every sample (3.2.3:
    a shape with a subset of its group's parts); returns the labels switched off now."""
    gone = state.active & (state.seg.max(axis=0) < DEACTIVATE_BELOW)
    if gone.any() and (state.active & ~gone).any():
        state.active = state.active & ~gone
        state.seg[:, gone] = 0.0
        state.seg /= state.seg.sum(axis=1, keepdims=True)
        return np.flatnonzero(gone)
    return np.zeros(0, dtype=np.int64)


def template_active(state: ShapeState, templates: Templates) -> np.ndarray:
    """(k,) bool: template points whose part is active for this shape."""
    return state.active[templates.labels]


# ---------------------------------------------------------------------------- parameters

def update_covariances(states, samples_list, templates: Templates, scale: float,
                       smoothness_floor: float = 0.0) -> Covariances:
    """Piecewise maximum-likelihood diagonals of Sigma_1, Sigma_2, Sigma_3, Sigma_5 (C.2), pooled
    over all shapes; each entry floored at ``MIN_VARIANCE * scale**2`` (features: times 1), and
    Sigma_2 at ``(smoothness_floor * scale)**2``."""
    floor = MIN_VARIANCE * scale ** 2
    s1 = np.zeros(3)
    z1 = 0.0
    s2 = np.zeros(3)
    z2 = 0
    has_f = templates.features is not None and all(s.features is not None for s in samples_list)
    d = templates.features.shape[1] if has_f else 0
    s3 = np.zeros(d)
    s5 = np.zeros(d)
    z5 = 0
    nb = templates.neighbours
    y_diff = templates.points[:, None, :] - templates.points[nb]
    for st, sm in zip(states, samples_list):
        diff = st.deform[st.pair_k] - sm.points[st.pair_p]
        s1 += (st.corr[:, None] * diff ** 2).sum(axis=0)
        z1 += st.corr.sum()
        ok = template_active(st, templates)
        r = (st.deform[:, None, :] - st.deform[nb]) - y_diff
        s2 += (r[ok] ** 2).sum(axis=(0, 1))
        z2 += int(ok.sum()) * nb.shape[1]
        if has_f:
            fd = templates.features[st.pair_k] - sm.features[st.pair_p]
            s3 += (st.corr[:, None] * fd ** 2).sum(axis=0)
            fb = sm.features[:, None, :] - sm.features[sm.neighbours]
            s5 += (fb ** 2).sum(axis=(0, 1))
            z5 += fb.shape[0] * fb.shape[1]
    f_floor = MIN_VARIANCE
    return Covariances(
        deformation=np.maximum(s1 / max(z1, 1e-12), floor),
        smoothness=np.maximum(s2 / max(z2, 1), max(floor, (smoothness_floor * scale) ** 2)),
        correspondence=np.maximum(s3 / max(z1, 1e-12), f_floor) if has_f else None,
        boundary=np.maximum(s5 / max(z5, 1), f_floor) if has_f else None)


def shape_deformation_variance(state: ShapeState, samples: ShapeSamples, scale: float) -> np.ndarray:
    """(3,) the Sigma_1 diagonal of C.2 from one shape's pairs only (floored as in
    :func:`update_covariances`)."""
    diff = state.deform[state.pair_k] - samples.points[state.pair_p]
    s1 = (state.corr[:, None] * diff ** 2).sum(axis=0) / max(state.corr.sum(), 1e-12)
    return np.maximum(s1, MIN_VARIANCE * scale ** 2)


def update_templates(templates: Templates, states, iterations: int = 10) -> np.ndarray:
    """New E_Q[Y] (C.1.2): each point the mean over its neighbours k' of E[Y_k'] plus the mean over
    shapes of E[D_t,k] - E[D_t,k']; shapes where the part is deactivated do not vote. Points of a
    part no shape has keep their position. ``iterations`` Jacobi sweeps."""
    nb = templates.neighbours
    num_k = len(templates.points)
    diff_sum = np.zeros((num_k, nb.shape[1], 3))
    votes = np.zeros(num_k)
    for st in states:
        ok = template_active(st, templates)
        diff_sum[ok] += (st.deform[:, None, :] - st.deform[nb])[ok]
        votes += ok
    has = votes > 0
    mean_diff = np.zeros_like(diff_sum)
    mean_diff[has] = diff_sum[has] / votes[has, None, None]
    y = templates.points.copy()
    for _ in range(iterations):
        new = (y[nb] + mean_diff).mean(axis=1)
        y = np.where(has[:, None], new, y)
    return y
