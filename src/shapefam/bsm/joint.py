"""Joint shape analysis and synthesis: the CRF deformation model with the BSM as a surface prior
(thesis 3.3.2, Eq. 3.5: maximise P_crf(Y, U, S, D | X) P_bsm(D, H, G, E)).

As the thesis does: fit the CRF (Algorithm 1) on the collection, train the BSM on its
correspondences, then run mean-field inference on the joint model, and alternate BSM training
and inference ``rounds`` times (thesis: 3).

The joint mean-field update of a deformation D_t,k multiplies the CRF's Gaussian update by the
BSM's factor on D given the first hidden layer, ``u^(alpha - 1) (1 - u)^(beta - 1)`` in the unit
box coordinates u, with alpha, beta from Q(H1) of the shape (3-layer mean field given its current
points). That product is not Gaussian; we take the Beta factor's Laplace approximation at its mode,
a Gaussian with precision ``(alpha - 1) / m^2 + (beta - 1) / (1 - m)^2`` (where alpha, beta > 1;
elsewhere the factor is left out), so Q(D) stays Gaussian and the CRF's update takes it as one
more precision-weighted term (:func:`shapefam.correspond.meanfield.update_deformations`).

The BSM lives on the high-level template points; each group template point takes the factor of the
high-level point nearest to it in the group frame, as a displacement: the BSM's mode minus where
that high-level point is on the shape now, added to the group point's current position.
``prior_weight`` scales the factor's precision (1: the product as written). The group templates
stay as the CRF learned them.
"""
from __future__ import annotations

import logging
from dataclasses import replace
from typing import Callable, Sequence

import numpy as np
from scipy.spatial import cKDTree

from shapefam.bsm.data import CorrespondedShapes, from_collection
from shapefam.bsm.model import EDGE, BetaShapeMachine, BSMConfig
from shapefam.correspond import meanfield as mf
from shapefam.correspond.collection import CollectionModel
from shapefam.correspond.model import DeformationConfig, affine_normalised, infer_shape
from shapefam.errors import InputError

log = logging.getLogger(__name__)

MIN_PRECISION_UNIT = 1.0   # a Beta flatter than this (in unit-box coordinates) says nothing


def beta_prior(bsm: BetaShapeMachine, points: np.ndarray, exists: np.ndarray):
    """(T, K, 3) mode and precision of the Laplace approximation of the BSM's factor on each
    point, in the points' coordinates, given the shapes' current ``points`` and ``exists``."""
    alpha, beta = bsm.point_factors(points, exists)
    e = np.asarray(exists).astype(bool)
    peaked = (alpha > 1) & (beta > 1)
    mode = np.where(peaked, (alpha - 1) / np.maximum(alpha + beta - 2, 1e-12), alpha / (alpha + beta))
    mode = np.clip(mode, EDGE, 1 - EDGE)
    prec = np.where(peaked, (alpha - 1) / mode ** 2 + (beta - 1) / (1 - mode) ** 2, 0.0)
    prec = np.where(prec >= MIN_PRECISION_UNIT, prec, 0.0)
    span = bsm.high_ - bsm.low_
    mean = bsm.low_ + mode * span
    prec = prec / span ** 2
    absent = ~e[:, bsm.point_labels_]
    prec[absent] = 0.0
    return mean, prec


def group_to_top_points(model: CollectionModel) -> list[np.ndarray]:
    """Per group, (k_g,) int: the high-level point (index into the BSM's K points, in the order
    of :func:`~shapefam.bsm.data.from_collection`) nearest to each group template point."""
    offsets, total = {}, 0
    for lab in sorted(model.top_templates_):
        offsets[lab] = total
        total += len(model.top_templates_[lab].points)
    out = []
    for g, gm in enumerate(model.group_models_):
        idx = np.full(len(gm.templates_.points), -1, dtype=np.int64)
        for lab in np.unique(gm.templates_.labels):
            top_model, holders = model.top_models_[int(lab)]
            z = top_model.deformed_templates(holders.index(g))     # high-level points in g's frame
            mine = np.flatnonzero(gm.templates_.labels == lab)
            _, nn = cKDTree(z).query(gm.templates_.points[mine])
            idx[mine] = offsets[int(lab)] + nn
        out.append(idx)
    return out


def refine_with_prior(model: CollectionModel, samples: Sequence[mf.ShapeSamples], bsm: BetaShapeMachine,
                      data: CorrespondedShapes, *, prior_weight: float = 1.0, mapping=None) -> None:
    """One pass of joint mean-field inference: every shape's Q(D), Q(U), Q(S) re-inferred under its
    group's templates with the BSM factor on D (in place on ``model``'s states)."""
    cfg = model.config if model.config is not None else DeformationConfig()
    mapping = group_to_top_points(model) if mapping is None else mapping
    mean, prec = beta_prior(bsm, data.points, data.exists)
    mean = mean + data.centers[:, None, :]                       # back to each shape's coordinates
    for t, smp in enumerate(samples):
        g = int(model.clustering_.labels[t])
        gm = model.group_models_[g]
        state = model.state(t)
        k = mapping[g]
        cur_top = data.points[t] + data.centers[t]
        cur = state.deform_in_shape()
        shift = np.nan_to_num(mean[t][k] - cur_top[k])
        p_shape = prior_weight * prec[t][k]
        target = cur + shift
        if state.frame is not None:
            a, b = state.frame
            inv = np.linalg.inv(a)
            target_f = (target - b) @ inv.T
            p_frame = p_shape @ (a ** 2)                          # diag(a^T diag(p) a)
            frame_samples = affine_normalised(smp, a, b)
        else:
            target_f, p_frame, frame_samples = target, p_shape, smp
        cov = replace(gm.covariances_, deformation=mf.shape_deformation_variance(state, frame_samples,
                                                                                 frame_samples.scale))
        infer_shape(state, gm.templates_, frame_samples, cov, cfg, prior=(target_f, p_frame))


class JointModel:
    """CRF x BSM (thesis Eq. 3.5): correspondences refined with the learned surface prior.

    Parameters
    ----------
    collection : CollectionModel, optional
        The CRF model (its settings; fitted by ``fit``). Default: ``CollectionModel()``.
    bsm_config : BSMConfig, optional
    rounds : int
        Alternations of BSM training and joint inference (thesis: 3).
    prior_weight : float
        Scale of the BSM factor's precision.
    seed : int

    Attributes (after ``fit``)
    --------------------------
    collection_ : the fitted CollectionModel, its states refined
    bsm_ : the last BetaShapeMachine
    data_ : CorrespondedShapes of the refined correspondences
    """

    def __init__(self, collection: CollectionModel | None = None, *, bsm_config: BSMConfig | None = None,
                 rounds: int = 3, prior_weight: float = 1.0, seed: int = 0):
        self.collection = collection
        self.bsm_config = bsm_config
        self.rounds = rounds
        self.prior_weight = prior_weight
        self.seed = seed

    def fit(self, samples: Sequence[mf.ShapeSamples], label_names: Sequence[str], *,
            fitted: bool = False, progress: Callable | None = None) -> "JointModel":
        """Fit the CRF (or, with ``fitted``, take ``collection`` as already fitted on ``samples``),
        then alternate BSM training and joint inference."""
        if self.rounds < 1:
            raise InputError(f"must be >= 1, got {self.rounds}", field="rounds")
        samples = list(samples)
        model = self.collection if self.collection is not None else CollectionModel(seed=self.seed)
        if not fitted:
            model.fit(samples, label_names)
        elif not hasattr(model, "group_models_"):
            raise InputError("fitted=True needs a fitted CollectionModel", field="collection")
        mapping = group_to_top_points(model)
        rounds = range(self.rounds)
        for r in (rounds if progress is None else progress(rounds, total=self.rounds, desc="joint")):
            data = from_collection(model, samples)
            bsm = BetaShapeMachine(self.bsm_config, seed=self.seed + r).fit(data.points, data.exists, data.point_labels)
            refine_with_prior(model, samples, bsm, data, prior_weight=self.prior_weight, mapping=mapping)
            log.info("joint round %d done", r + 1)
        self.collection_ = model
        self.bsm_ = bsm
        self.data_ = from_collection(model, samples)
        return self
