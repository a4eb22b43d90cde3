"""The Beta Shape Machine (thesis 3.3.2, Eq. 3.4; learning: Appendix C.3).

A deep Boltzmann machine over K consistently indexed surface points of a shape family:

* observed point coordinates ``D_k,tau`` in (0, 1) (the collection's coordinates mapped into the
  unit box, with a margin), with Beta units: the factor between D and the first hidden layer is
  ``D^(a0 - 1 + sum_m a H_m + c (1 - H_m)) (1 - D)^(b0 - 1 + sum_m b H_m + d (1 - H_m))``;
* binary hidden layers H1 (grouped by part: a point k talks only to the H1 units of its own
  part), H2, H3, coupled by ``exp(sum w_mn H_m H_n)`` with sigmoid conditionals;
* part existences E and binary structure units G (an RBM, trained separately, C.3.1).

Learning is the thesis's contrastive divergence with mean-field positive statistics and a
negative phase that samples the top layer from its inferred distribution and then runs 3
rounds of top-down / bottom-up mean field, using the *expectations* of D (sampling every
variable did not converge for the thesis). Updates are projected gradient steps with momentum,
L1 sparsity (lambda2) and the spatial sign prior (lambda1) on the point weights; the learning
rate grows by 1.1 while the reconstruction error falls and shrinks by 0.9 when it rises.
Layer-wise pre-training (D-H1, then H1-H2, then H2-H3) precedes the joint training.

Where this departs from the thesis (figures: docs/bsm.md, benchmarks/bsm.py):

* Existence is per *part*, not per point: our correspondence model switches whole parts on and
  off, so every point of a part has the same E; one unit per part is the exact tying of the
  thesis's per-point units (whose spatial prior pulls them together).
* ``a0``/``b0`` start at a method-of-moments Beta fit of each coordinate (the thesis does not say
  how they start) and are kept at or above ``MIN_BIAS`` so every Beta stays proper.
* The momentum rises from 0.5 towards ``momentum_max`` (0.9), not 1.0: at 1.0 the steps never
  decay.
* The negative phase's point statistic is ``E_Q[ln D] = psi(alpha) - psi(alpha + beta)``
  (``negative_statistic="log_mean"``), not the thesis's ``ln E_Q[D]`` (``"mean"``): ln of the mean
  exceeds the mean of ln (Jensen), so the thesis's gradient pushes every a, b, c, d towards zero
  and the hidden units never learn (toy data and 40 chairs: the reconstruction stays the mean
  shape).
* Steps are Adam's (``optimizer="adam"``), each unit's input moved by at most ``learning_rate``
  per step, spread over its fan-in; the thesis's momentum steps with its bold-driver rate
  (``"momentum"``, 0.001) barely move weights that must grow to the size of a0 + b0 (hundreds).
* One hidden geometry layer by default (``layers=1``). The thesis found three best on thousands of
  shapes; on our 40-shape families one layer synthesizes better (benchmarks/bsm.py: MMD, COV and
  1-NNA), as the upper layers' few units (H3: 14 for 1782 chair points) squeeze every sample
  through a handful of modes. ``layers=3`` is the thesis's model.
"""
from __future__ import annotations

import logging
from dataclasses import asdict, dataclass
from typing import Callable, Sequence

import numpy as np
from scipy.special import digamma, expit

from shapefam.errors import InputError

log = logging.getLogger(__name__)

MIN_BIAS = 1e-3          # floor of a0, b0: keeps alpha, beta > 0 when the hidden weights vanish
EDGE = 1e-6              # D is kept in [EDGE, 1 - EDGE] before taking logs
MAX_LEARNING_RATE = 0.5  # the bold-driver schedule may not grow the step past this
ADAM_LEARNING_RATE = 3.0   # with adam: how far one step may move a unit's input (spread over its weights)
ADAM_MAX_STEP = 0.05       # ... and the largest step of any one parameter


@dataclass(frozen=True)
class BSMConfig:
    """Settings of :class:`BetaShapeMachine` (defaults: the thesis's where it gives them)."""

    h1_ratio: float = 0.1            # H1 units per part = ratio x its points (thesis: 1/10)
    h2_ratio: float = 0.2            # |H2| = ratio x |H1| (thesis: 1/5)
    h3_ratio: float = 0.4            # |H3| = ratio x |H2| (thesis: 1/2.5)
    layers: int = 1                  # hidden geometry layers, 1 to 3 (thesis: 3; see the module docstring)
    structure_units: int | None = None   # |G| (thesis: |H1|)
    pretrain_epochs: int = 600       # per layer
    epochs: int = 300                # joint training (layers > 1)
    structure_epochs: int = 300
    batch_size: int = 0              # 0: full batch
    optimizer: str = "adam"          # "adam", or "momentum" (thesis: momentum + bold-driver rate)
    learning_rate: float | None = None   # None: ADAM_LEARNING_RATE for adam, the thesis's 0.001 for momentum
    momentum_start: float = 0.5
    momentum_max: float = 0.9
    momentum_epochs: float = 50.0    # mu = max - (max - start) / (1 + epoch / this)
    lambda_smooth: float = 1e-3      # lambda1 (thesis: 1e-3)
    lambda_sparse: float = 1e-4      # lambda2 (thesis: 1e-4)
    neighbour_radius: float = 0.1    # N(k): mean distance below this x the largest (thesis: 10 %)
    max_neighbours: int = 8          # the nearest of N(k) kept, bounding the prior's cost
    mean_field_iterations: int = 3   # thesis: 3
    margin: float = 0.05             # of each axis's range, around the data, before mapping to (0, 1)
    init_scale: float = 1e-3         # a, b, c, d ~ U[1e-7, this] (thesis: 1e-3)
    weight_std: float = 0.1 ** 0.5   # other weights ~ N(0, 0.1) (thesis: variance 0.1)
    negative_statistic: str = "log_mean"  # "log_mean" (E[ln D]) or "mean" (thesis: ln E[D])

    def check(self):
        if self.optimizer not in ("adam", "momentum"):
            raise InputError(f"must be 'adam' or 'momentum', got {self.optimizer!r}", field="config.optimizer")
        if self.learning_rate is not None and not self.learning_rate > 0:
            raise InputError(f"must be > 0, got {self.learning_rate}", field="config.learning_rate")
        for name in ("h1_ratio", "h2_ratio", "h3_ratio", "init_scale", "neighbour_radius"):
            if not getattr(self, name) > 0:
                raise InputError(f"must be > 0, got {getattr(self, name)}", field=f"config.{name}")
        if self.layers not in (1, 2, 3):
            raise InputError(f"must be 1, 2 or 3, got {self.layers}", field="config.layers")
        if self.negative_statistic not in ("mean", "log_mean"):
            raise InputError(f"must be 'mean' or 'log_mean', got {self.negative_statistic!r}",
                             field="config.negative_statistic")
        for name in ("pretrain_epochs", "epochs", "structure_epochs", "batch_size", "max_neighbours"):
            if getattr(self, name) < 0:
                raise InputError(f"must be >= 0, got {getattr(self, name)}", field=f"config.{name}")


@dataclass
class MeanField:
    """Approximate posteriors of one batch: ``hidden[i]`` (T, units of layer i+1) Q(H=1);
    ``points`` (T, K, 3) the D used (observed or reconstructed, in (0, 1))."""

    hidden: list
    points: np.ndarray


class _Momentum:
    """Velocity buffers of the momentum updates, one per parameter name; ``adam`` scales each
    parameter's step by its running gradient magnitude instead."""

    def __init__(self, adam: bool = False):
        self.v = {}
        self.adam = adam
        self.s = {}
        self.n = {}

    def step(self, name, grad, mu, lr, fan_in=1):
        if self.adam:   # lr is the step of a unit's input: spread over its fan-in, capped
            lr = min(ADAM_MAX_STEP, lr / fan_in)
            m = self.v.get(name, 0.0) * 0.9 + 0.1 * grad
            s = self.s.get(name, 0.0) * 0.999 + 0.001 * grad ** 2
            n = self.n.get(name, 0) + 1
            self.v[name], self.s[name], self.n[name] = m, s, n
            return lr * (m / (1 - 0.9 ** n)) / (np.sqrt(s / (1 - 0.999 ** n)) + 1e-8)
        v = self.v.get(name)
        v = lr * grad if v is None else mu * v + lr * grad
        self.v[name] = v
        return v

    def reset(self):
        self.v.clear()


def _check_data(points, exists, point_labels):
    d = np.asarray(points, dtype=np.float64)
    if d.ndim != 3 or d.shape[2] != 3:
        raise InputError(f"must be (T, K, 3), got shape {d.shape}", field="points")
    e = np.asarray(exists)
    if e.ndim != 2 or e.shape[0] != d.shape[0]:
        raise InputError(f"must be (T, L) with T = {d.shape[0]}, got shape {e.shape}", field="exists")
    if e.dtype != bool and not np.isin(e, (0, 1)).all():
        raise InputError("must be 0/1 or bool", field="exists")
    lab = np.asarray(point_labels)
    if lab.shape != (d.shape[1],) or not np.issubdtype(lab.dtype, np.integer):
        raise InputError(f"must be ({d.shape[1]},) int, got {lab.shape} {lab.dtype}", field="point_labels")
    if lab.min() < 0 or lab.max() >= e.shape[1]:
        raise InputError(f"labels must lie in [0, {e.shape[1]})", field="point_labels")
    point_exists = e.astype(bool)[:, lab]
    if not np.isfinite(d[point_exists]).all():
        raise InputError("points of existing parts must be finite", field="points")
    return d, e.astype(bool), lab.astype(np.int64)


class BetaShapeMachine:
    """The BSM: fit on corresponding point positions and part existences, then sample new shapes,
    describe shapes by their top-layer activations, or score and reconstruct them.

    Parameters
    ----------
    config : BSMConfig, optional
    seed : int

    Attributes (after ``fit``)
    --------------------------
    parts_ : list of (K_l,) int, the points of each part label (empty for a label with none)
    a0_, b0_ : (K, 3) Beta biases
    a_, b_, c_, d_ : list over parts of (K_l * 3, M_l) point-to-H1 weights (>= 0)
    h1_slices_ : list of slices of each part's units in H1
    biases_ : list over hidden layers of (units,) biases
    weights_ : list of (units_i, units_i+1) couplings between consecutive hidden layers
    structure_ : dict with 'visible' (L,), 'hidden' (R,), 'weights' (L, R) of the E-G RBM
    low_, high_ : (3,) the box mapped onto (0, 1)
    history_ : list of dicts, per epoch: stage, reconstruction error, learning rate
    """

    def __init__(self, config: BSMConfig | None = None, *, seed: int = 0):
        self.config = config
        self.seed = seed

    # ------------------------------------------------------------------ set-up
    @property
    def _cfg(self) -> BSMConfig:
        return self.config if self.config is not None else BSMConfig()

    def _normalise(self, points):
        return np.clip((points - self.low_) / (self.high_ - self.low_), EDGE, 1 - EDGE)

    def _denormalise(self, unit):
        return self.low_ + unit * (self.high_ - self.low_)

    def _init(self, d01, exists, labels, raw_points, rng):
        cfg = self._cfg
        num_labels = exists.shape[1]
        self.num_labels_ = num_labels
        self.point_labels_ = labels
        self.parts_ = [np.flatnonzero(labels == lab) for lab in range(num_labels)]
        sizes = [max(1, int(round(cfg.h1_ratio * len(p)))) if len(p) else 0 for p in self.parts_]
        starts = np.concatenate([[0], np.cumsum(sizes)])
        self.h1_slices_ = [slice(int(starts[i]), int(starts[i + 1])) for i in range(num_labels)]
        m = int(starts[-1])
        units = [m]
        if cfg.layers >= 2:
            units.append(max(1, int(round(cfg.h2_ratio * m))))
        if cfg.layers >= 3:
            units.append(max(1, int(round(cfg.h3_ratio * units[1]))))
        self.units_ = units
        # a0, b0: each coordinate's Beta by the method of moments over the shapes that have it
        pe = exists[:, labels]                                   # (T, K)
        w = pe[:, :, None].astype(np.float64)
        cnt = np.maximum(w.sum(axis=0), 1.0)
        mean = (d01 * w).sum(axis=0) / cnt
        var = (((d01 - mean) ** 2) * w).sum(axis=0) / cnt
        var = np.maximum(var, 1e-4)
        conc = np.clip(mean * (1 - mean) / var - 1.0, 2.0, 1e3)
        self.a0_ = np.maximum(mean * conc, MIN_BIAS)
        self.b0_ = np.maximum((1 - mean) * conc, MIN_BIAS)
        lo = 1e-7
        self.a_, self.b_, self.c_, self.d_ = [], [], [], []
        for p, size in zip(self.parts_, sizes):
            shape = (len(p) * 3, size)
            for lst in (self.a_, self.b_, self.c_, self.d_):
                lst.append(rng.uniform(lo, cfg.init_scale, size=shape))
        self.biases_ = [rng.normal(0, cfg.weight_std, size=u) for u in units]
        self.weights_ = [rng.normal(0, cfg.weight_std, size=(units[i], units[i + 1])) for i in range(len(units) - 1)]
        r = cfg.structure_units or m
        self.structure_ = {"visible": rng.normal(0, cfg.weight_std, size=num_labels),
                           "hidden": rng.normal(0, cfg.weight_std, size=r),
                           "weights": rng.normal(0, cfg.weight_std, size=(num_labels, r))}
        self._neighbours = self._spatial_neighbours(raw_points, exists)

    def _spatial_neighbours(self, raw_points, exists):
        """Per part, (K_l, n) indices into the part of N(k) (-1 padded): points whose mean distance
        to k over the shapes having the part is below ``neighbour_radius`` x the largest distance
        between two points of any shape."""
        cfg = self._cfg
        ok = exists[:, self.point_labels_]
        span = 0.0
        for t in range(len(raw_points)):
            pts = raw_points[t][ok[t]]
            if len(pts):
                span = max(span, float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0))))
        out = []
        for lab, p in enumerate(self.parts_):
            if len(p) < 2 or cfg.max_neighbours == 0:
                out.append(np.full((len(p), 0), -1, dtype=np.int64))
                continue
            shapes = np.flatnonzero(exists[:, lab])
            x = raw_points[shapes][:, p]                          # (S, K_l, 3)
            dist = np.zeros((len(p), len(p)))
            for s in range(len(shapes)):
                diff = x[s][:, None, :] - x[s][None, :, :]
                dist += np.sqrt((diff ** 2).sum(axis=2))
            dist /= max(len(shapes), 1)
            np.fill_diagonal(dist, np.inf)
            n = min(cfg.max_neighbours, len(p) - 1)
            idx = np.argsort(dist, axis=1)[:, :n]
            near = np.take_along_axis(dist, idx, axis=1) < cfg.neighbour_radius * span
            out.append(np.where(near, idx, -1))
        return out

    # ------------------------------------------------------------------ inference
    def _log_terms(self, d01, exists):
        """Per part (T, K_l*3) ln D and ln(1 - D), zeroed where the part does not exist."""
        logs = []
        for lab, p in enumerate(self.parts_):
            e = exists[:, lab:lab + 1].astype(np.float64)
            x = d01[:, p].reshape(len(d01), -1)
            logs.append((np.log(x) * e, np.log1p(-x) * e))
        return logs

    def _h1_input(self, logs, above):
        """(T, M) input to H1 from the points (``logs``, or None to skip them) and from H2 (``above``)."""
        t = len(above) if above is not None else len(logs[0][0])
        x = np.tile(self.biases_[0], (t, 1))
        if logs is not None:
            for lab, sl in enumerate(self.h1_slices_):
                if sl.stop > sl.start:
                    ln_d, ln_1d = logs[lab]
                    x[:, sl] += ln_d @ (self.a_[lab] - self.c_[lab]) + ln_1d @ (self.b_[lab] - self.d_[lab])
        if above is not None and len(self.weights_):
            x += above @ self.weights_[0].T
        return x

    def _layer_input(self, i, hidden):
        """Input to hidden layer i >= 1 from its neighbours in ``hidden`` (entries may be None)."""
        t = next(len(h) for h in hidden if h is not None)
        x = np.tile(self.biases_[i], (t, 1))
        if hidden[i - 1] is not None:
            x += hidden[i - 1] @ self.weights_[i - 1]
        if i + 1 < len(hidden) and hidden[i + 1] is not None:
            x += hidden[i + 1] @ self.weights_[i].T
        return x

    def _beta_params(self, q1):
        """(T, K, 3) alpha, beta of Q(D | H1 = q1)."""
        t = len(q1)
        alpha = np.tile(self.a0_, (t, 1, 1))
        beta = np.tile(self.b0_, (t, 1, 1))
        for lab, (p, sl) in enumerate(zip(self.parts_, self.h1_slices_)):
            if len(p) == 0:
                continue
            q = q1[:, sl]
            alpha[:, p] += (q @ self.a_[lab].T + (1 - q) @ self.c_[lab].T).reshape(t, len(p), 3)
            beta[:, p] += (q @ self.b_[lab].T + (1 - q) @ self.d_[lab].T).reshape(t, len(p), 3)
        return alpha, beta

    def _expected_points(self, q1):
        alpha, beta = self._beta_params(q1)
        return np.clip(alpha / (alpha + beta), EDGE, 1 - EDGE)

    def _bottom_up(self, d01, exists, layers=None, iterations=None):
        """Mean field over the hidden layers given D and E (C.3 'variational inference step')."""
        layers = len(self.units_) if layers is None else layers
        iterations = self._cfg.mean_field_iterations if iterations is None else iterations
        logs = self._log_terms(d01, exists)
        hidden = [None] * layers
        for _ in range(max(1, iterations)):
            hidden[0] = expit(self._h1_input(logs, hidden[1] if layers > 1 else None))
            for i in range(1, layers):
                hidden[i] = expit(self._layer_input(i, hidden))
        return MeanField(hidden=hidden, points=d01)

    def _top_down(self, top, exists, layers=None, iterations=None):
        """From top-layer values ``top``: rounds of mean field down to D (C.3 'stochastic
        approximation'). The first round skips D; later ones infer the top layer too. A last
        bottom-up pass gives the hidden layers' Q(H | D') at the final D'."""
        layers = len(self.units_) if layers is None else layers
        iterations = self._cfg.mean_field_iterations if iterations is None else iterations
        hidden = [None] * layers
        hidden[-1] = top
        d01 = None
        for it in range(max(1, iterations)):
            logs = None if it == 0 else self._log_terms(d01, exists)
            if it > 0 and layers > 1:
                hidden[-1] = expit(self._layer_input(layers - 1, hidden))
            for i in range(layers - 2, 0, -1):
                hidden[i] = expit(self._layer_input(i, hidden))
            if layers > 1:
                hidden[0] = expit(self._h1_input(logs, hidden[1]))
            elif it > 0:
                hidden[0] = expit(self._h1_input(logs, None))
            d01 = self._expected_points(hidden[0])
        logs = self._log_terms(d01, exists)
        hidden[0] = expit(self._h1_input(logs, hidden[1] if layers > 1 else None))
        for i in range(1, layers):
            hidden[i] = expit(self._layer_input(i, hidden))
        return MeanField(hidden=hidden, points=d01)

    # ------------------------------------------------------------------ learning
    def _momentum(self, epoch):
        cfg = self._cfg
        return cfg.momentum_max - (cfg.momentum_max - cfg.momentum_start) / (1.0 + epoch / cfg.momentum_epochs)

    def _smooth_sign(self, lab, weights):
        """sum_{k' in N(k)} sgn(w_k - w_k') for a (K_l*3, M) point-weight array (or (K_l, 3))."""
        nbr = self._neighbours[lab]
        if nbr.shape[1] == 0:
            return 0.0
        k = len(self.parts_[lab])
        w = weights.reshape(k, -1)
        safe = np.where(nbr >= 0, nbr, 0)
        s = np.sign(w[:, None, :] - w[safe]) * (nbr >= 0)[:, :, None]
        return s.sum(axis=1).reshape(weights.shape)

    def _point_statistics(self, ln_d_all, ln_1d_all, exists, q1):
        """Per part the sufficient statistics <ln D H>, <ln(1-D) H>, <ln D (1-H)>, <ln(1-D) (1-H)>,
        <ln D>, <ln(1-D)> averaged over the batch, from (T, K, 3) values of ln D and ln(1 - D)."""
        t = len(q1)
        stats = []
        for lab, p in enumerate(self.parts_):
            e = exists[:, lab:lab + 1].astype(np.float64)
            ln_d = ln_d_all[:, p].reshape(t, -1) * e
            ln_1d = ln_1d_all[:, p].reshape(t, -1) * e
            q = q1[:, self.h1_slices_[lab]]
            stats.append((ln_d.T @ q / t, ln_1d.T @ q / t, ln_d.T @ (1 - q) / t, ln_1d.T @ (1 - q) / t,
                          ln_d.mean(axis=0), ln_1d.mean(axis=0)))
        return stats

    def _negative_logs(self, neg):
        """The negative phase's ln D and ln(1 - D): of the expectations (thesis, ``"mean"``) or their
        expectations under the Beta, psi(alpha) - psi(alpha + beta) (``"log_mean"``)."""
        if self._cfg.negative_statistic == "mean":
            return np.log(neg.points), np.log1p(-neg.points)
        alpha, beta = self._beta_params(neg.hidden[0])
        return digamma(alpha) - digamma(alpha + beta), digamma(beta) - digamma(alpha + beta)

    def _geometry_step(self, batch_d, batch_e, rng, mom, lr, epoch, layers, train_layers=None):
        """One CD step of the geometry part with ``layers`` hidden layers; returns the batch's
        reconstruction error sum |D E - D' E|."""
        cfg = self._cfg
        mu = self._momentum(epoch)
        pos = self._bottom_up(batch_d, batch_e, layers=layers)
        top = (rng.random(pos.hidden[-1].shape) < pos.hidden[-1]).astype(np.float64)
        neg = self._top_down(top, batch_e, layers=layers)
        pe = batch_e[:, self.point_labels_][:, :, None]
        err = float(np.abs((batch_d - neg.points) * pe).sum())
        train_layers = range(layers) if train_layers is None else train_layers
        ps = self._point_statistics(np.log(batch_d), np.log1p(-batch_d), batch_e, pos.hidden[0])
        ns = self._point_statistics(*self._negative_logs(neg), batch_e, neg.hidden[0])
        for lab, p in enumerate(self.parts_):
            if len(p) == 0:
                continue
            for j, (name, lst) in enumerate((("a", self.a_), ("b", self.b_), ("c", self.c_), ("d", self.d_))):
                grad = ps[lab][j] - ns[lab][j]
                grad = grad - cfg.lambda_smooth * self._smooth_sign(lab, lst[lab]) - cfg.lambda_sparse * np.sign(lst[lab])
                lst[lab] = np.maximum(lst[lab] + mom.step(f"{name}{lab}", grad, mu, lr, 3 * len(p)), 0.0)
            for j, (name, arr) in enumerate((("a0", self.a0_), ("b0", self.b0_))):
                grad = (ps[lab][4 + j] - ns[lab][4 + j]).reshape(len(p), 3)
                grad = grad - cfg.lambda_smooth * self._smooth_sign(lab, arr[p]) - cfg.lambda_sparse * np.sign(arr[p])
                arr[p] = np.maximum(arr[p] + mom.step(f"{name}{lab}", grad, mu, lr), MIN_BIAS)
        t = len(batch_d)
        for i in train_layers:
            g = (pos.hidden[i].mean(axis=0) - neg.hidden[i].mean(axis=0)) - cfg.lambda_sparse * np.sign(self.biases_[i])
            self.biases_[i] = self.biases_[i] + mom.step(f"w{i}0", g, mu, lr)
            if i + 1 < layers:
                g = (pos.hidden[i].T @ pos.hidden[i + 1] - neg.hidden[i].T @ neg.hidden[i + 1]) / t
                g = g - cfg.lambda_sparse * np.sign(self.weights_[i])
                self.weights_[i] = self.weights_[i] + mom.step(f"w{i}{i + 1}", g, mu, lr, max(self.units_[i], self.units_[i + 1]))
        return err

    def _hidden_rbm_step(self, lower, i, rng, mom, lr, epoch):
        """Pre-training of the coupling between hidden layers i and i+1 as an RBM on ``lower``
        (the mean-field activations of layer i); returns the reconstruction error of layer i."""
        cfg = self._cfg
        mu = self._momentum(epoch)
        w = self.weights_[i]
        up = expit(self.biases_[i + 1] + lower @ w)
        h = (rng.random(up.shape) < up).astype(np.float64)
        down = expit(self.biases_[i] + h @ w.T)
        up2 = expit(self.biases_[i + 1] + down @ w)
        t = len(lower)
        g = (lower.T @ up - down.T @ up2) / t - cfg.lambda_sparse * np.sign(w)
        self.weights_[i] = w + mom.step(f"pre{i}", g, mu, lr, max(w.shape))
        g = (up.mean(axis=0) - up2.mean(axis=0)) - cfg.lambda_sparse * np.sign(self.biases_[i + 1])
        self.biases_[i + 1] = self.biases_[i + 1] + mom.step(f"pre{i}h", g, mu, lr)
        return float(np.abs(lower - down).sum())

    def _structure_step(self, e, rng, mom, lr, epoch):
        """One CD step of the E-G RBM (C.3.1); returns the reconstruction error of E."""
        cfg = self._cfg
        s = self.structure_
        mu = self._momentum(epoch)
        q = expit(s["hidden"] + e @ s["weights"])
        g_s = (rng.random(q.shape) < q).astype(np.float64)
        e2 = expit(s["visible"] + g_s @ s["weights"].T)
        q2 = expit(s["hidden"] + e2 @ s["weights"])
        t = len(e)
        s["visible"] = s["visible"] + mom.step("sv", (e - e2).mean(axis=0) - cfg.lambda_sparse * np.sign(s["visible"]), mu, lr)
        s["hidden"] = s["hidden"] + mom.step("sh", (q - q2).mean(axis=0) - cfg.lambda_sparse * np.sign(s["hidden"]), mu, lr)
        g = (e.T @ q - e2.T @ q2) / t - cfg.lambda_sparse * np.sign(s["weights"])
        s["weights"] = s["weights"] + mom.step("sw", g, mu, lr, max(s["weights"].shape))
        return float(np.abs(e - e2).sum())

    def _run_stage(self, name, epochs, step, num, rng, progress):
        """Epochs of ``step(indices, mom, lr, epoch) -> error`` with the bold-driver learning rate."""
        cfg = self._cfg
        adam = cfg.optimizer == "adam"
        mom = _Momentum(adam=adam)
        lr = cfg.learning_rate if cfg.learning_rate is not None else (ADAM_LEARNING_RATE if adam else 1e-3)
        prev = np.inf
        bs = cfg.batch_size or num
        it = range(epochs) if progress is None else progress(range(epochs), desc=name, total=epochs)
        for epoch in it:
            order = rng.permutation(num)
            err = 0.0
            for s in range(0, num, bs):
                err += step(order[s:s + bs], mom, lr, epoch)
            err /= num
            self.history_.append({"stage": name, "epoch": epoch, "error": err, "learning_rate": lr})
            if not np.isfinite(err):
                raise RuntimeError(f"BSM training diverged in stage {name!r} at epoch {epoch}")
            if not adam:   # the thesis's bold driver
                lr = min(lr * 1.1, MAX_LEARNING_RATE) if err < prev else lr * 0.9
            prev = err
        return prev

    def fit(self, points, exists, point_labels, progress: Callable | None = None) -> "BetaShapeMachine":
        """Learn the BSM from ``points`` (T, K, 3) corresponding point positions (any units; NaN
        allowed where the part is absent), ``exists`` (T, L) part existence and ``point_labels``
        (K,) the part of each point. ``progress(iterable, desc=, total=)`` wraps each stage."""
        cfg = self._cfg
        cfg.check()
        d, e, labels = _check_data(points, exists, point_labels)
        if len(d) < 2:
            raise InputError(f"needs at least 2 shapes, got {len(d)}", field="points")
        rng = np.random.default_rng(self.seed)
        pe = e[:, labels]
        present = d[pe]
        lo, hi = present.min(axis=0), present.max(axis=0)
        span = np.maximum(hi - lo, 1e-9)
        self.low_, self.high_ = lo - cfg.margin * span, hi + cfg.margin * span
        raw = np.where(pe[:, :, None], d, np.nanmean(np.where(pe[:, :, None], d, np.nan), axis=0))
        raw = np.nan_to_num(raw)
        d01 = self._normalise(raw)
        self._init(d01, e, labels, raw, rng)
        ef = e.astype(np.float64)
        self.history_ = []
        layers = len(self.units_)

        def geo(num_layers, train_layers):
            return lambda idx, mom, lr, ep: self._geometry_step(d01[idx], e[idx], rng, mom, lr, ep, num_layers,
                                                                train_layers)
        # layer-wise pre-training, then all layers jointly
        self._run_stage("pretrain D-H1", cfg.pretrain_epochs, geo(1, [0]), len(d), rng, progress)
        for i in range(layers - 1):
            below = self._bottom_up(d01, e, layers=i + 1).hidden[i]
            self._run_stage(f"pretrain H{i + 1}-H{i + 2}", cfg.pretrain_epochs,
                            lambda idx, mom, lr, ep, i=i, below=below: self._hidden_rbm_step(below[idx], i, rng, mom, lr, ep),
                            len(d), rng, progress)
        if layers > 1:
            self._run_stage("joint", cfg.epochs, geo(layers, None), len(d), rng, progress)
        self._run_stage("structure E-G", cfg.structure_epochs,
                        lambda idx, mom, lr, ep: self._structure_step(ef[idx], rng, mom, lr, ep), len(d), rng, progress)
        self._train_top_mean = self._bottom_up(d01, e).hidden[-1].mean(axis=0)
        self._train_d01 = d01
        self._train_exists = e
        return self

    # ------------------------------------------------------------------ use
    def _check_fitted(self):
        if not hasattr(self, "a0_"):
            raise RuntimeError("this BetaShapeMachine is not fitted yet: call fit(...) first")

    def _prepare(self, points, exists):
        self._check_fitted()
        d = np.asarray(points, dtype=np.float64)
        if d.ndim == 2:
            d = d[None]
        e = np.asarray(exists).astype(bool)
        if e.ndim == 1:
            e = e[None]
        if d.shape[1:] != (len(self.point_labels_), 3) or e.shape != (len(d), self.num_labels_):
            raise InputError(f"must be (T, {len(self.point_labels_)}, 3) points and (T, {self.num_labels_}) "
                             f"exists, got {d.shape} and {e.shape}", field="points")
        pe = e[:, self.point_labels_]
        if not np.isfinite(d[pe]).all():
            raise InputError("points of existing parts must be finite", field="points")
        return self._normalise(np.where(pe[:, :, None], np.nan_to_num(d), 0.5 * (self.low_ + self.high_))), e

    def transform(self, points, exists) -> np.ndarray:
        """(T, units) top-layer activation probabilities: the BSM's shape descriptor (thesis
        'fine-grained classification')."""
        d01, e = self._prepare(points, exists)
        return self._bottom_up(d01, e).hidden[-1]

    def hidden_activations(self, points, exists) -> list:
        """Q(H=1) of every hidden layer, bottom first."""
        d01, e = self._prepare(points, exists)
        return self._bottom_up(d01, e).hidden

    def point_factors(self, points, exists):
        """(T, K, 3) alpha, beta of the Beta factor on each coordinate (in the unit box) given the
        shapes' mean-field Q(H1): the BSM's say on where each point should be."""
        d01, e = self._prepare(points, exists)
        return self._beta_params(self._bottom_up(d01, e).hidden[0])

    def reconstruct(self, points, exists, *, seed: int | None = None) -> np.ndarray:
        """(T, K, 3): the negative-phase reconstruction: top layer sampled from its posterior (or
        taken as its probabilities when ``seed`` is None), then top-down mean field."""
        d01, e = self._prepare(points, exists)
        top = self._bottom_up(d01, e).hidden[-1]
        if seed is not None:
            top = (np.random.default_rng(seed).random(top.shape) < top).astype(np.float64)
        return self._denormalise(self._top_down(top, e).points)

    def sample_structure(self, n: int, *, seed=0, steps: int = 20) -> np.ndarray:
        """(n, L) bool part existences from a Gibbs chain of the E-G RBM started at training shapes."""
        self._check_fitted()
        rng = np.random.default_rng(seed)
        s = self.structure_
        e = self._train_exists[rng.integers(0, len(self._train_exists), size=n)].astype(np.float64)
        for _ in range(steps):
            q = expit(s["hidden"] + e @ s["weights"])
            g = (rng.random(q.shape) < q).astype(np.float64)
            p = expit(s["visible"] + g @ s["weights"].T)
            e = (rng.random(p.shape) < p).astype(np.float64)
        return e.astype(bool)

    def sample(self, n: int, *, seed=0, start: str = "data", exists=None, top=None, rounds: int = 2):
        """Synthesize ``n`` point clouds (thesis 'Shape synthesis').

        The top layer is sampled, then top-down and bottom-up mean field alternate ``rounds``
        times and the expectations of D are returned. ``start="data"`` samples the top layer from
        the posterior of a random training shape (a perturbed training shape, as in the negative
        phase); ``"prior"`` from the mean top-layer activation over the training set, unit by
        unit. ``top`` (n, units) gives the top-layer probabilities directly (e.g. interpolated
        between two shapes, thesis Fig. 3.24). Part existences come from the structure RBM
        (or ``exists``, (n, L) bool).

        Returns ``(points (n, K, 3) in the training coordinates, exists (n, L) bool)``; points of
        absent parts are NaN."""
        self._check_fitted()
        if n < 1:
            raise InputError(f"must be >= 1, got {n}", field="n")
        rng = np.random.default_rng(seed)
        if exists is None:
            e = self.sample_structure(n, seed=rng.integers(1 << 31))
        else:
            e = np.asarray(exists).astype(bool).reshape(n, self.num_labels_)
        if top is not None:
            probs = np.asarray(top, dtype=np.float64).reshape(n, self.units_[-1])
        elif start == "data":
            pick = rng.integers(0, len(self._train_d01), size=n)
            probs = self._bottom_up(self._train_d01[pick], self._train_exists[pick]).hidden[-1]
        elif start == "prior":
            probs = np.tile(self._train_top_mean, (n, 1))
        else:
            raise InputError(f"must be 'data' or 'prior', got {start!r}", field="start")
        h = (rng.random(probs.shape) < probs).astype(np.float64)
        d01 = None
        for _ in range(max(1, rounds)):
            d01 = self._top_down(h, e).points
            h = self._bottom_up(d01, e).hidden[-1]
        pts = self._denormalise(d01)
        pts[~e[:, self.point_labels_]] = np.nan
        return pts, e

    def unnormalized_log_prob(self, points, exists) -> np.ndarray:
        """(T,) ln P~_bsm(xi) of Eq. 3.4 at the mean-field assignment of the hidden layers given
        each shape (the quantity contrastive divergence compares; geometry part only)."""
        d01, e = self._prepare(points, exists)
        mf_ = self._bottom_up(d01, e)
        q1 = mf_.hidden[0]
        alpha, beta = self._beta_params(q1)
        pe = e[:, self.point_labels_][:, :, None]
        val = (((alpha - 1) * np.log(d01) + (beta - 1) * np.log1p(-d01)) * pe).sum(axis=(1, 2))
        for i, h in enumerate(mf_.hidden):
            val += h @ self.biases_[i]
            if i + 1 < len(mf_.hidden):
                val += np.einsum("tm,mn,tn->t", h, self.weights_[i], mf_.hidden[i + 1])
        return val

    # ------------------------------------------------------------------ persistence
    def state_dict(self) -> dict:
        """Arrays and settings that :meth:`from_state_dict` rebuilds the fitted model from."""
        self._check_fitted()
        out = {"config": asdict(self._cfg), "seed": self.seed, "point_labels": self.point_labels_,
               "num_labels": self.num_labels_, "units": list(self.units_), "low": self.low_, "high": self.high_,
               "a0": self.a0_, "b0": self.b0_, "train_d01": self._train_d01, "train_exists": self._train_exists,
               "train_top_mean": self._train_top_mean}
        for name, lst in (("a", self.a_), ("b", self.b_), ("c", self.c_), ("d", self.d_)):
            for i, arr in enumerate(lst):
                out[f"{name}_{i}"] = arr
        for i, arr in enumerate(self.biases_):
            out[f"bias_{i}"] = arr
        for i, arr in enumerate(self.weights_):
            out[f"weights_{i}"] = arr
        for key, arr in self.structure_.items():
            out[f"structure_{key}"] = arr
        return out

    @classmethod
    def from_state_dict(cls, state: dict) -> "BetaShapeMachine":
        model = cls(BSMConfig(**state["config"]), seed=int(state["seed"]))
        model.point_labels_ = np.asarray(state["point_labels"], dtype=np.int64)
        model.num_labels_ = int(state["num_labels"])
        model.units_ = [int(u) for u in state["units"]]
        model.low_, model.high_ = np.asarray(state["low"]), np.asarray(state["high"])
        model.a0_, model.b0_ = np.asarray(state["a0"]), np.asarray(state["b0"])
        model.parts_ = [np.flatnonzero(model.point_labels_ == lab) for lab in range(model.num_labels_)]
        model.a_, model.b_, model.c_, model.d_ = ([np.asarray(state[f"{n}_{i}"]) for i in range(model.num_labels_)]
                                                  for n in "abcd")
        starts = np.concatenate([[0], np.cumsum([a.shape[1] for a in model.a_])])
        model.h1_slices_ = [slice(int(starts[i]), int(starts[i + 1])) for i in range(model.num_labels_)]
        model.biases_ = [np.asarray(state[f"bias_{i}"]) for i in range(len(model.units_))]
        model.weights_ = [np.asarray(state[f"weights_{i}"]) for i in range(len(model.units_) - 1)]
        model.structure_ = {k: np.asarray(state[f"structure_{k}"]) for k in ("visible", "hidden", "weights")}
        model._train_d01 = np.asarray(state["train_d01"])
        model._train_exists = np.asarray(state["train_exists"]).astype(bool)
        model._train_top_mean = np.asarray(state["train_top_mean"])
        return model


def save_model(model: BetaShapeMachine, path) -> "Path":
    """Write a fitted model to one ``.npz`` file (atomically), with the library version. The file
    keeps the training points too: sampling with ``start="data"`` starts from them."""
    import json
    from pathlib import Path

    from shapefam import __version__
    from shapefam.io.atomic import atomic_open

    state = model.state_dict()
    arrays = {k: np.asarray(v) for k, v in state.items() if k not in ("config", "seed", "units")}
    meta = {"config": state["config"], "seed": state["seed"], "units": state["units"], "format": "shapefam-bsm-1",
            "library_version": __version__}
    path = Path(path)
    with atomic_open(path, "wb") as fh:
        np.savez(fh, meta=np.asarray(json.dumps(meta)), **arrays)
    return path


def load_model(path) -> BetaShapeMachine:
    """Read a model written by :func:`save_model`; a file that is not one gets an InputError."""
    import json
    from pathlib import Path

    path = Path(path)
    if not path.is_file():
        raise InputError("no such file", path=path)
    try:
        z = np.load(path, allow_pickle=False)
        meta = json.loads(str(z["meta"]))
        if meta.get("format") != "shapefam-bsm-1":
            raise ValueError(f"format {meta.get('format')!r}")
        state = {k: z[k] for k in z.files if k != "meta"}
        state.update(config=meta["config"], seed=meta["seed"], units=meta["units"])
        return BetaShapeMachine.from_state_dict(state)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InputError(f"not a Beta Shape Machine file ({exc})", path=path) from exc
