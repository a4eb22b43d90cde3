"""JointBoost: multiclass GentleBoost with regression stumps shared between classes.

Torralba, Murphy & Freeman, "Sharing visual features for multiclass and multiview object
detection" (PAMI 2007). The thesis (section 3.1.6, following Kalogerakis et al. 2010) uses it to
turn per-point descriptors into per-point part-label probabilities for mesh segmentation.

The model keeps one additive score ``H_c(x)`` per class ``c``. With targets ``z_ic = +1`` if
sample ``i`` has class ``c`` and ``-1`` otherwise, and weights ``w_ic = s_i exp(-z_ic H_c(x_i))``
(``s_i`` the sample weight), each round fits, by weighted least squares, one stump shared by a
subset ``S`` of the classes::

    h_c(x) = a if x[f] > theta else b      for c in S   (one a, b for the whole subset)
    h_c(x) = k_c                            for c not in S

and adds it to ``H``. ``a``, ``b`` and ``k_c`` are weighted means of ``z``, so the squared error
of a stump for ``S`` is ``sum_c W_c - sum_{c not in S} A_c^2/W_c - (A_hi^2/W_hi + A_lo^2/W_lo)``
with ``A = sum w z`` and ``W = sum w`` over the named samples (``hi``: ``x[f] > theta``, pooled
over the classes of ``S``). A subset's best stump therefore maximises ``A_hi^2/W_hi +
A_lo^2/W_lo``, and subsets compare by that maximum minus ``sum_{c in S} A_c^2/W_c`` (what the
same classes would reach with constants alone). The subset is found by the paper's greedy
forward selection: start with the best single class, repeatedly add the class that lowers the
error most, and keep the best subset met on the way (``O(C^2)`` subset evaluations instead of
``2^C``).

Why it is fast: every feature is cut once, at fit time, into ``num_thresholds + 1`` bins by
``num_thresholds`` quantiles of the training data (the only thresholds a stump may use). Each
round then needs, per class, the sums of ``w z`` and ``w`` in every (feature, bin) cell: one
sparse (bins x samples) indicator matrix times the dense ``(samples, 2C)`` matrix of
``[w z, w]``, computed once per round for all classes and features. Cumulative sums over the
bins give the statistics of every threshold; a subset's statistics are sums of its classes'.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from shapefam.errors import InputError, check_array

__all__ = ["JointBoost", "Stump"]

# Above this many training rows the threshold quantiles are taken on a random subsample of this
# size (drawn with ``seed``): quantiles of 100k rows place 32 thresholds as well as those of all
# rows, at a fraction of the sorting cost.
_QUANTILE_ROWS = 100_000
# Rows per block in decision_function, so that the (rows, rounds) stump table stays small.
_PREDICT_BLOCK = 8192


@dataclass(frozen=True)
class Stump:
    """One boosting round, with the contributions as actually added (shrinkage applied).

    Attributes
    ----------
    feature : int
        Column of ``X`` the stump splits.
    threshold : float
        The split: ``x[feature] > threshold`` selects ``a``.
    a, b : float
        Added to ``H_c`` of every class in ``subset`` above / not above the threshold.
    subset : ndarray of bool, shape (C,)
        Classes sharing the stump.
    k : ndarray of float, shape (C,)
        Constant added to ``H_c`` of classes outside ``subset`` (0 for classes in it).
    """

    feature: int
    threshold: float
    a: float
    b: float
    subset: np.ndarray
    k: np.ndarray


def _ratio_sq(a: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``a^2 / w`` with 0 where ``w`` is 0 (an empty side: no samples, no error reduction)."""
    out = np.zeros(np.broadcast(a, w).shape)
    np.divide(a * a, w, out=out, where=w > 0)
    return out


def _ratio(a: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``a / w`` (a weighted mean of targets in [-1, 1]) with 0 for an empty side."""
    out = np.zeros(np.broadcast(a, w).shape)
    np.divide(a, w, out=out, where=w > 0)
    return np.clip(out, -1.0, 1.0)  # exact in exact arithmetic; guards rounding


class JointBoost:
    """Multiclass boosted classifier with regression stumps shared between classes.

    Parameters
    ----------
    rounds : int
        Boosting rounds, i.e. stumps (the thesis and Kalogerakis et al. use a few hundred).
    num_thresholds : int
        Candidate thresholds per feature: that many quantiles of the training data (at levels
        ``1/(T+1) .. T/(T+1)``). More cost linearly more memory in the histograms, not time per
        sample.
    shrinkage : float in (0, 1]
        Learning rate: each stump's outputs ``a``, ``b``, ``k`` are multiplied by it before being
        added to ``H``. Values below 1 slow fitting down per round but usually generalise better
        (Friedman 2001). Above 1 is refused: for any step in (0, 1] the GentleBoost stump is
        guaranteed not to increase the exponential loss (``e^u <= 1 + u + u^2`` for ``u <= 1``
        and ``|h| <= 1``, then convexity), which larger steps lose.
    seed : int
        Seeds the row subsample that places the thresholds when there are more than 100 000
        training rows; with fewer the fit is deterministic and the seed has no effect.
    progress : callable(round, rounds) or None
        Called after each round with the 1-based round number.

    Attributes
    ----------
    classes_ : ndarray, shape (C,)
        The sorted distinct training labels; column ``j`` of every output is class
        ``classes_[j]``.
    n_features_ : int
    stumps_ : list of Stump
        The rounds in order.
    train_loss_ : list of float
        The exponential loss ``sum_ic s_i exp(-z_ic H_c(x_i))`` on the training data, before the
        first round and after each (``rounds + 1`` values, non-increasing; starts at ``C * sum
        s_i``).
    """

    def __init__(self, rounds: int = 300, num_thresholds: int = 32, shrinkage: float = 1.0, seed: int = 0,
                 progress: Callable[[int, int], None] | None = None):
        if isinstance(rounds, bool) or not isinstance(rounds, (int, np.integer)) or rounds < 1:
            raise InputError(f"must be an integer >= 1, got {rounds!r}", field="rounds")
        if (isinstance(num_thresholds, bool) or not isinstance(num_thresholds, (int, np.integer))
                or num_thresholds < 1):
            raise InputError(f"must be an integer >= 1, got {num_thresholds!r}", field="num_thresholds")
        if not isinstance(shrinkage, (int, float, np.floating, np.integer)) or not 0 < float(shrinkage) <= 1:
            raise InputError(f"must be a number in (0, 1], got {shrinkage!r}", field="shrinkage")
        if progress is not None and not callable(progress):
            raise InputError("must be a callable(round, rounds) or None", field="progress")
        self.rounds = int(rounds)
        self.num_thresholds = int(num_thresholds)
        self.shrinkage = float(shrinkage)
        self.seed = int(seed)
        self.progress = progress
        self.classes_: np.ndarray | None = None
        self.n_features_: int | None = None
        self.train_loss_: list[float] = []
        # The stumps as stacked arrays (one row per round), the form prediction uses.
        self._feature = self._threshold = self._a = self._b = self._subset = self._k = None

    # ------------------------------------------------------------------ fitting
    def fit(self, X, y, sample_weight=None) -> "JointBoost":
        """Fit ``rounds`` shared stumps.

        Parameters
        ----------
        X : array_like, shape (n, d)
            Finite features (any real dtype; used as float64).
        y : array_like of int, shape (n,)
            Labels; the classes are the distinct values, sorted (they need not be 0..C-1).
        sample_weight : array_like, shape (n,), optional
            Non-negative finite weights ``s_i`` (default 1), the initial boosting weights.

        Returns
        -------
        self
        """
        x = self._check_X(X, fitting=True)
        n, d = x.shape
        y = check_array("y", y, ndim=1, dtype_kind="iu")
        if len(y) != n:
            raise InputError(f"has {len(y)} labels for {n} rows of X", field="y")
        classes, yi = np.unique(y, return_inverse=True)
        if len(classes) < 2:
            raise InputError(f"needs at least 2 distinct classes, got {len(classes)}", field="y")
        if sample_weight is None:
            s = np.ones(n)
        else:
            s = check_array("sample_weight", sample_weight, shape=(n,), dtype_kind="fiu", finite=True)
            s = s.astype(np.float64)
            if (s < 0).any():
                raise InputError("must be non-negative", field="sample_weight")
            if not s.sum() > 0:
                raise InputError("must not be all zero", field="sample_weight")
        C, T, nu = len(classes), self.num_thresholds, self.shrinkage

        thresholds = self._place_thresholds(x)  # (d, T), sorted per feature
        # Bin of x[i, f]: the number of thresholds below it, so x > thresholds[f, m] <=> bin > m.
        nb = T + 1
        flat = np.empty((n, d), dtype=np.int64)
        for f in range(d):
            flat[:, f] = np.searchsorted(thresholds[f], x[:, f], side="left") + f * nb
        import scipy.sparse as sp

        # (d*nb, n) indicator: row f*nb + k marks the samples whose feature f falls in bin k; one
        # product with [w z, w] gives every class's histograms over every feature at once.
        cells = sp.csr_matrix((np.ones(n * d), (flat.ravel(), np.repeat(np.arange(n), d))), shape=(d * nb, n))
        del flat

        z = np.where(yi[:, None] == np.arange(C), 1.0, -1.0)  # (n, C)
        H = np.zeros((n, C))
        w = s[:, None] * np.ones((1, C))
        feats, ths, aa, bb, subs, ks = [], [], [], [], [], []
        self.train_loss_ = [float(w.sum())]
        for r in range(self.rounds):
            hist = (cells @ np.hstack([w * z, w])).reshape(d, nb, 2 * C)
            # lo side of threshold m = bins 0..m (prefix sums), hi side = bins m+1..T (suffix sums,
            # not total - lo, so that an empty side is exactly 0 and never a rounding residue).
            lo = np.cumsum(hist[:, :T, :], axis=1)  # (d, T, 2C)
            hi = np.cumsum(hist[:, :0:-1, :], axis=1)[:, ::-1, :]
            tot = lo[0, -1] + hi[0, -1]  # (2C,): every feature's bins cover all samples
            A_lo, W_lo = np.moveaxis(lo[..., :C], -1, 0), np.moveaxis(lo[..., C:], -1, 0)  # (C, d, T)
            A_hi, W_hi = np.moveaxis(hi[..., :C], -1, 0), np.moveaxis(hi[..., C:], -1, 0)
            A_tot, W_tot = tot[:C], tot[C:]
            f, m, subset = self._best_shared_stump(A_lo, W_lo, A_hi, W_hi, A_tot, W_tot)

            Ah, Wh = A_hi[subset, f, m].sum(), W_hi[subset, f, m].sum()
            Al, Wl = A_lo[subset, f, m].sum(), W_lo[subset, f, m].sum()
            a, b = nu * float(_ratio(Ah, Wh)), nu * float(_ratio(Al, Wl))
            k = np.where(subset, 0.0, nu * _ratio(A_tot, W_tot))
            theta = float(thresholds[f, m])

            above = x[:, f] > theta
            H += k
            H[:, subset] += np.where(above, a, b)[:, None]
            w = s[:, None] * np.exp(-z * H)
            self.train_loss_.append(float(w.sum()))
            feats.append(f)
            ths.append(theta)
            aa.append(a)
            bb.append(b)
            subs.append(subset)
            ks.append(k)
            if self.progress is not None:
                self.progress(r + 1, self.rounds)

        self.classes_ = classes
        self.n_features_ = d
        self._feature = np.asarray(feats, dtype=np.int64)
        self._threshold = np.asarray(ths, dtype=np.float64)
        self._a = np.asarray(aa, dtype=np.float64)
        self._b = np.asarray(bb, dtype=np.float64)
        self._subset = np.asarray(subs, dtype=bool).reshape(-1, C)
        self._k = np.asarray(ks, dtype=np.float64).reshape(-1, C)
        return self

    def _place_thresholds(self, x: np.ndarray) -> np.ndarray:
        """(d, T) candidate thresholds: quantiles of each training column."""
        n = len(x)
        if n > _QUANTILE_ROWS:
            rows = np.random.default_rng(self.seed).choice(n, _QUANTILE_ROWS, replace=False)
            x = x[np.sort(rows)]
        T = self.num_thresholds
        levels = np.arange(1, T + 1) / (T + 1)
        # method="lower" keeps thresholds at data values, so a threshold never sits strictly between
        # two training values where only interpolation put it; any value would be valid.
        return np.ascontiguousarray(np.quantile(x, levels, axis=0, method="lower").T)

    @staticmethod
    def _best_shared_stump(A_lo, W_lo, A_hi, W_hi, A_tot, W_tot):
        """Greedy forward subset selection; returns (feature, threshold index, subset mask).

        Inputs are per-class statistics, shapes (C, d, T) and (C,). The gain of a subset ``S`` with
        stump (f, m) is the error reduction against fitting constants to the classes of ``S``:
        ``A_hi^2/W_hi + A_lo^2/W_lo - sum_{c in S} A_c^2/W_c`` (pooled over ``S``); the classes
        outside ``S`` get their constants either way, so the total error is minimal where this
        gain is maximal.
        """
        C = len(A_tot)
        base = _ratio_sq(A_tot, W_tot)  # (C,) what each class reaches with a constant alone
        in_s = np.zeros(C, dtype=bool)
        sA_lo, sW_lo = np.zeros(A_lo.shape[1:]), np.zeros(A_lo.shape[1:])
        sA_hi, sW_hi = np.zeros(A_lo.shape[1:]), np.zeros(A_lo.shape[1:])
        s_base = 0.0
        best = (-np.inf, 0, 0, in_s.copy())
        for _ in range(C):
            cand = np.flatnonzero(~in_s)
            # Score every remaining class added to the current subset, all (f, m) at once.
            score = (_ratio_sq(sA_hi + A_hi[cand], sW_hi + W_hi[cand])
                     + _ratio_sq(sA_lo + A_lo[cand], sW_lo + W_lo[cand]))  # (R, d, T)
            flat_best = score.reshape(len(cand), -1).argmax(axis=1)
            gains = score.reshape(len(cand), -1)[np.arange(len(cand)), flat_best] - (s_base + base[cand])
            j = int(np.argmax(gains))
            c = int(cand[j])
            in_s[c] = True
            sA_lo += A_lo[c]
            sW_lo += W_lo[c]
            sA_hi += A_hi[c]
            sW_hi += W_hi[c]
            s_base += base[c]
            if gains[j] > best[0]:
                f, m = np.unravel_index(int(flat_best[j]), A_lo.shape[1:])
                best = (float(gains[j]), int(f), int(m), in_s.copy())
        return best[1], best[2], best[3]

    # ------------------------------------------------------------------ prediction
    def decision_function(self, X) -> np.ndarray:
        """The additive scores ``H``.

        Parameters
        ----------
        X : array_like, shape (n, d)

        Returns
        -------
        ndarray, shape (n, C)
            Column ``j`` is ``H`` of class ``classes_[j]``.
        """
        self._check_fitted()
        x = self._check_X(X)
        sub = self._subset.astype(np.float64)  # (R, C)
        bias = self._k.sum(axis=0)  # the per-class constants do not depend on x
        out = np.empty((len(x), len(self.classes_)))
        for start in range(0, len(x), _PREDICT_BLOCK):
            xb = x[start:start + _PREDICT_BLOCK]
            shared = np.where(xb[:, self._feature] > self._threshold, self._a, self._b)  # (rows, R)
            out[start:start + len(xb)] = shared @ sub + bias
        return out

    def predict_proba(self, X) -> np.ndarray:
        """Class probabilities ``softmax(2 H)``, shape (n, C), rows summing to 1.

        Why 2: GentleBoost minimises ``E[exp(-z H)]``, whose minimiser for one class against
        the rest is ``H = 1/2 log(P(c|x) / (1 - P(c|x)))`` (Friedman, Hastie & Tibshirani 2000),
        so ``P = 1 / (1 + exp(-2 H))``; the softmax of ``2 H`` is its multiclass normalisation.
        """
        h = 2.0 * self.decision_function(X)
        h -= h.max(axis=1, keepdims=True)  # stability: exp never overflows
        e = np.exp(h)
        return e / e.sum(axis=1, keepdims=True)

    def predict(self, X) -> np.ndarray:
        """Most probable label per row, in the original label values (``classes_``), shape (n,)."""
        return self.classes_[np.argmax(self.decision_function(X), axis=1)]

    @property
    def stumps_(self) -> list[Stump]:
        """The fitted rounds, in order (see :class:`Stump`)."""
        self._check_fitted()
        return [Stump(int(f), float(t), float(a), float(b), s.copy(), k.copy())
                for f, t, a, b, s, k in zip(self._feature, self._threshold, self._a, self._b,
                                            self._subset, self._k)]

    # ------------------------------------------------------------------ persistence
    def state_dict(self) -> dict:
        """Settings and fitted arrays, all numpy arrays or Python scalars (``np.savez``-able).

        ``progress`` is not kept (a callable is not data); :meth:`from_state_dict` rebuilds a
        model whose predictions are identical.
        """
        self._check_fitted()
        return {"format": 1, "rounds": self.rounds, "num_thresholds": self.num_thresholds,
                "shrinkage": self.shrinkage, "seed": self.seed, "n_features": int(self.n_features_),
                "classes": self.classes_.copy(), "feature": self._feature.copy(),
                "threshold": self._threshold.copy(), "a": self._a.copy(), "b": self._b.copy(),
                "subset": self._subset.copy(), "k": self._k.copy(),
                "train_loss": np.asarray(self.train_loss_, dtype=np.float64)}

    @classmethod
    def from_state_dict(cls, state) -> "JointBoost":
        """Rebuild a fitted model from :meth:`state_dict` output (also as read back from an npz,
        where scalars come as 0-d arrays)."""
        keys = ("rounds", "num_thresholds", "shrinkage", "seed", "n_features", "classes", "feature",
                "threshold", "a", "b", "subset", "k")
        for key in keys:
            if key not in state:
                raise InputError("missing from the JointBoost state", field=key)
        if "format" in state and int(np.asarray(state["format"])) != 1:
            raise InputError(f"unknown JointBoost state format {state['format']!r}", field="format")
        model = cls(rounds=int(np.asarray(state["rounds"])), num_thresholds=int(np.asarray(state["num_thresholds"])),
                    shrinkage=float(np.asarray(state["shrinkage"])), seed=int(np.asarray(state["seed"])))
        model.n_features_ = int(np.asarray(state["n_features"]))
        model.classes_ = np.asarray(state["classes"]).copy()
        model._feature = np.asarray(state["feature"], dtype=np.int64).copy()
        R, C = len(model._feature), len(model.classes_)
        model._threshold = np.asarray(state["threshold"], dtype=np.float64).copy()
        model._a = np.asarray(state["a"], dtype=np.float64).copy()
        model._b = np.asarray(state["b"], dtype=np.float64).copy()
        model._subset = np.asarray(state["subset"]).astype(bool).reshape(-1, C) if R else np.zeros((0, C), bool)
        model._k = np.asarray(state["k"], dtype=np.float64).reshape(-1, C) if R else np.zeros((0, C))
        for key, arr in (("threshold", model._threshold), ("a", model._a), ("b", model._b),
                         ("subset", model._subset), ("k", model._k)):
            if len(arr) != R:
                raise InputError(f"has {len(arr)} rounds, 'feature' has {R}", field=key)
        if R and (model._feature.min() < 0 or model._feature.max() >= model.n_features_):
            raise InputError(f"feature index outside 0..{model.n_features_ - 1}", field="feature")
        model.train_loss_ = [float(v) for v in np.asarray(state.get("train_loss", []), dtype=np.float64)]
        return model

    # ------------------------------------------------------------------ checks
    def _check_fitted(self):
        if self.classes_ is None:
            raise RuntimeError("this JointBoost is not fitted yet: call fit(...) first")

    def _check_X(self, X, *, fitting: bool = False) -> np.ndarray:
        x = check_array("X", X, ndim=2, dtype_kind="fiu", finite=True)
        if x.shape[0] < 1 and fitting:
            raise InputError("has no rows", field="X")
        if x.shape[1] < 1:
            raise InputError("has no columns", field="X")
        if not fitting and x.shape[1] != self.n_features_:
            raise InputError(f"has {x.shape[1]} features, the model was fitted on {self.n_features_}", field="X")
        return np.asarray(x, dtype=np.float64)
