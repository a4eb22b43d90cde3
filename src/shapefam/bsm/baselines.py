"""Simpler generative models of corresponded points, to measure the BSM against.

Both take the data of :meth:`BetaShapeMachine.fit` and answer ``sample(n, seed=)`` the same way.

* :class:`IndependentBeta`: every coordinate of every point its own Beta (method of moments), and
  every part's existence its own Bernoulli: the BSM without hidden layers or structure units.
* :class:`PCAGaussian`: a linear statistical shape model (principal components of the point
  vectors, Gaussian coefficients; absent parts filled with the mean for the fit), with the
  existence patterns drawn from those of the training shapes.
"""
from __future__ import annotations

import numpy as np

from shapefam.bsm.model import EDGE, _check_data
from shapefam.errors import InputError


class IndependentBeta:
    def __init__(self, *, margin: float = 0.05, seed: int = 0):
        self.margin = margin
        self.seed = seed

    def fit(self, points, exists, point_labels) -> "IndependentBeta":
        d, e, lab = _check_data(points, exists, point_labels)
        pe = e[:, lab]
        lo, hi = np.nanmin(np.where(pe[:, :, None], d, np.nan), axis=(0, 1)), \
            np.nanmax(np.where(pe[:, :, None], d, np.nan), axis=(0, 1))
        span = np.maximum(hi - lo, 1e-9)
        self.low_, self.high_ = lo - self.margin * span, hi + self.margin * span
        x = np.clip((d - self.low_) / (self.high_ - self.low_), EDGE, 1 - EDGE)
        w = pe[:, :, None].astype(np.float64)
        cnt = np.maximum(w.sum(axis=0), 1.0)
        mean = np.where(pe[:, :, None], x, 0).sum(axis=0) / cnt
        var = np.maximum((np.where(pe[:, :, None], x - mean, 0) ** 2).sum(axis=0) / cnt, 1e-6)
        conc = np.maximum(mean * (1 - mean) / var - 1.0, 1e-3)
        self.alpha_, self.beta_ = mean * conc, (1 - mean) * conc
        self.exist_prob_ = e.mean(axis=0)
        self.point_labels_ = lab
        return self

    def sample(self, n: int, *, seed=0):
        if n < 1:
            raise InputError(f"must be >= 1, got {n}", field="n")
        rng = np.random.default_rng(seed)
        x = rng.beta(self.alpha_, self.beta_, size=(n,) + self.alpha_.shape)
        pts = self.low_ + x * (self.high_ - self.low_)
        e = rng.random((n, len(self.exist_prob_))) < self.exist_prob_
        pts[~e[:, self.point_labels_]] = np.nan
        return pts, e


class PCAGaussian:
    def __init__(self, *, variance: float = 0.95, seed: int = 0):
        self.variance = variance
        self.seed = seed

    def fit(self, points, exists, point_labels) -> "PCAGaussian":
        d, e, lab = _check_data(points, exists, point_labels)
        pe = e[:, lab][:, :, None]
        mean = np.nanmean(np.where(pe, d, np.nan), axis=0)
        x = np.where(pe, d, mean).reshape(len(d), -1)
        self.mean_ = x.mean(axis=0)
        u, s, vt = np.linalg.svd(x - self.mean_, full_matrices=False)
        var = s ** 2 / max(len(d) - 1, 1)
        keep = int(np.searchsorted(np.cumsum(var) / max(var.sum(), 1e-12), self.variance) + 1)
        self.components_, self.std_ = vt[:keep], np.sqrt(var[:keep])
        self.patterns_ = e.copy()
        self.point_labels_ = lab
        return self

    def sample(self, n: int, *, seed=0):
        if n < 1:
            raise InputError(f"must be >= 1, got {n}", field="n")
        rng = np.random.default_rng(seed)
        coef = rng.normal(size=(n, len(self.std_))) * self.std_
        pts = (self.mean_ + coef @ self.components_).reshape(n, -1, 3)
        e = self.patterns_[rng.integers(0, len(self.patterns_), size=n)]
        pts[~e[:, self.point_labels_]] = np.nan
        return pts, e
