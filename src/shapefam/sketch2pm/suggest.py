"""Ranked shape suggestions from a sketch (thesis section 2.3.3).

A trained network gives a softmax per discrete parameter and one vector of continuous
parameters (its regression branch). A suggestion is a *valid* discrete combination - ranked by
its joint probability (the product of the marginals, renormalized over the valid combinations:
jewelry has 13 of its 4 x 4) - together with the regressed continuous values, mapped back to
physical units. Every suggestion is a complete parameter set for ``RuleSet.build``.

>>> from shapefam.sketch2pm.suggest import Suggester
>>> s = Suggester.load("containers")                        # doctest: +SKIP
>>> best = s.suggest("vase.png", k=3)[0]                    # doctest: +SKIP
>>> shape = s.build(best)                                   # doctest: +SKIP
"""
from __future__ import annotations

import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np

from shapefam.errors import InputError

log = logging.getLogger(__name__)

MODELS_DIR = Path(__file__).resolve().parent.parent / "data" / "models"
MODEL_FILE = "model.pt"
MESH_FORMATS = ("obj", "glb", "stl", "ply", "off")


# ---------------------------------------------------------------------------------------------
# ranking valid combinations


def valid_combinations(ruleset) -> list[dict]:
    """The rule set's valid discrete combinations (all of them unless it restricts them)."""
    fn = getattr(ruleset, "valid_combinations", None)
    return list(fn()) if callable(fn) else ruleset.space.combinations()


def valid_combination_table(ruleset) -> np.ndarray:
    """(K, R) int64: the value index of every discrete parameter for each valid combination."""
    space = ruleset.space
    if not space.discrete:
        return np.zeros((1, 0), np.int64)
    return np.stack([space.discrete_indices(c) for c in valid_combinations(ruleset)]).astype(np.int64)


def rank_combinations(probs: Sequence[np.ndarray], table: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` most probable valid discrete combinations of each sketch.

    Parameters
    ----------
    probs : list of R arrays (B, n_r)
        Per-parameter probabilities (independent softmaxes).
    table : (K, R) int
        Valid combinations (:func:`valid_combination_table`).
    k : int

    Returns
    -------
    combos : (B, k', R) int64
        Best first, ``k' = min(k, K)``; ties keep the table's order.
    joint : (B, k') float64
        Joint probability (product of the marginals) renormalized over the valid set.
    """
    table = np.asarray(table, np.int64)
    if k < 1:
        raise InputError(f"k must be at least 1, got {k}", field="k")
    if not len(probs):
        return np.zeros((0, 1, 0), np.int64), np.ones((0, 1))
    b = np.asarray(probs[0]).shape[0]
    logp = np.zeros((b, len(table)))
    for r, p in enumerate(probs):
        logp += np.log(np.maximum(np.asarray(p, np.float64), 1e-300))[:, table[:, r]]
    logp -= logp.max(axis=1, keepdims=True)
    joint = np.exp(logp)
    joint /= joint.sum(axis=1, keepdims=True)
    keep = min(int(k), len(table))
    order = np.argsort(-joint, axis=1, kind="stable")[:, :keep]
    return table[order], np.take_along_axis(joint, order, 1)


# ---------------------------------------------------------------------------------------------
# suggestions


@dataclass(frozen=True)
class Suggestion:
    """One ranked suggestion.

    Attributes
    ----------
    rank : int
        1-based.
    probability : float
        Joint probability of the discrete combination (over the valid combinations).
    discrete : dict
        ``{discrete parameter name: value name}``.
    params : dict
        The full validated parameter set (physical units) for ``RuleSet.build``.
    continuous_normalized : (C,) float64
        The regressed (or fitted) continuous parameters in [0, 1].
    drawing_distance : float or None
        After :meth:`Suggester.fit`: chamfer distance between the sketch and the suggestion's
        drawing (fraction of the image side; :mod:`shapefam.sketch2pm.fit`). None otherwise.
    """

    rank: int
    probability: float
    discrete: dict
    params: dict
    continuous_normalized: np.ndarray
    drawing_distance: float | None = None

    def to_dict(self) -> dict:
        """JSON-able summary."""
        out = {"rank": self.rank, "probability": self.probability, "discrete": dict(self.discrete),
               "params": dict(self.params),
               "continuous_normalized": [float(v) for v in self.continuous_normalized]}
        if self.drawing_distance is not None:
            out["drawing_distance"] = float(self.drawing_distance)
        return out


COMPACT_KIND = "sketch2pm-int8"


def compress_checkpoint(src: str | os.PathLike, dst: str | os.PathLike) -> Path:
    """Write a small copy of a sketch2pm checkpoint for shipping: weight matrices and kernels
    as int8 with one float scale per output channel (symmetric, absmax), everything else as
    float16. About a quarter of the float32 size; :func:`load_network` reads it back."""
    import torch

    from shapefam.nn.checkpoint import load_checkpoint, save_checkpoint

    ck = load_checkpoint(src)
    if ck.get("kind") != "sketch2pm":
        raise InputError("not a sketch2pm model checkpoint", path=src)
    packed = {}
    for name, t in ck["model_state"].items():
        if t.is_floating_point() and t.ndim >= 2:
            flat = t.reshape(t.shape[0], -1).float()
            scale = flat.abs().amax(1).clamp_min(1e-12) / 127.0
            q = torch.round(flat / scale[:, None]).clamp(-127, 127).to(torch.int8)
            packed[name] = {"q": q.reshape(t.shape), "scale": scale}
        elif t.is_floating_point():
            packed[name] = {"half": t.half()}
        else:
            packed[name] = {"raw": t}
    out = {k: v for k, v in ck.items() if k not in ("model_state", "format", "library_version")}
    out["kind"] = COMPACT_KIND
    out["packed_state"] = packed
    return save_checkpoint(dst, out)


ENSEMBLE_KIND = "sketch2pm-ensemble"


def ensemble_checkpoint(members: list, dst: str | os.PathLike) -> Path:
    """Bundle trained networks of one rule set into one file that :func:`load_network` reads
    as a :class:`~shapefam.sketch2pm.networks.ClassifierEnsemble` (class probabilities
    averaged, continuous parameters from the first). Members are compressed as in
    :func:`compress_checkpoint` unless they already are; a member that is itself an ensemble
    contributes each of its networks."""
    import tempfile

    from shapefam.nn.checkpoint import load_checkpoint, save_checkpoint

    packed, sources = [], []
    for src in members:
        ck = load_checkpoint(src)
        if ck.get("kind") == "sketch2pm":
            with tempfile.TemporaryDirectory() as tmp:
                ck = load_checkpoint(compress_checkpoint(src, Path(tmp) / "member.pt"))
        nets = ck.get("members", []) if ck.get("kind") == ENSEMBLE_KIND else [ck]
        for net in nets:
            if net.get("kind") != COMPACT_KIND:
                raise InputError("not a sketch2pm model checkpoint", path=src)
            if packed:  # only the first network's regression is read: keep the others' classifiers
                net = dict(net, spec=dict(net["spec"], num_continuous=0, regression_pool=None,
                                          regression_image_size=None),
                           packed_state={k: v for k, v in net["packed_state"].items()
                                         if not k.startswith(("regression_trunk.", "heads.regression."))})
            packed.append(net)
            sources.append(src)
    first = packed[0]
    for src, ck in zip(sources[1:], packed[1:]):
        if bool(ck.get("antialias", False)) != bool(first.get("antialias", False)):
            raise InputError("trained on drawings with other stroke edges (grey or binary) than "
                             f"{members[0]}: the ensemble reads one prepared drawing",
                             path=src, field="antialias")
        if ck.get("ruleset") != first.get("ruleset") or ck.get("space") != first.get("space"):
            raise InputError(f"trained for another rule set or parameter space than {members[0]}",
                             path=src, field="ruleset")
    out = {k: first.get(k) for k in ("spec", "config", "ruleset", "ruleset_version", "space",
                                     "antialias")}
    out.update(kind=ENSEMBLE_KIND, members=packed)
    ensemble = save_checkpoint(dst, out)
    _ensemble_from(load_checkpoint(ensemble), ensemble)  # fail here, not at the first sketch
    return ensemble


def regression_checkpoint(src: str | os.PathLike, dst: str | os.PathLike) -> Path:
    """Write the regression branch of a two-branch checkpoint alone, compressed as in
    :func:`compress_checkpoint`: a network with no discrete outputs, to sit beside a model
    file as its finer regression network (``regression/model.pt``; see
    :class:`~shapefam.sketch2pm.predict.SketchPredictor`'s ``regressor``)."""
    import tempfile

    from shapefam.nn.checkpoint import load_checkpoint, save_checkpoint

    with tempfile.TemporaryDirectory() as tmp:
        ck = load_checkpoint(src)
        if ck.get("kind") == "sketch2pm":
            ck = load_checkpoint(compress_checkpoint(src, Path(tmp) / "net.pt"))
        if ck.get("kind") != COMPACT_KIND:
            raise InputError("not a sketch2pm model checkpoint", path=src)
        spec = ck.get("spec", {})
        if spec.get("architecture") != "two_branch" or not spec.get("num_continuous"):
            raise InputError("needs a two-branch network with continuous outputs", path=src,
                             field="architecture")
        out = dict(ck, spec=dict(spec, discrete_sizes=[], classification_pool=None),
                   packed_state={k: v for k, v in ck["packed_state"].items()
                                 if k.startswith(("regression_trunk.", "heads.regression."))})
        out.pop("second_look", None)  # a setting of the classifiers
        path = save_checkpoint(dst, out)
    _network_from_compressed(load_checkpoint(path), path)  # fail here, not at the first sketch
    return path


def ensemble_member(src: str | os.PathLike, index: int, dst: str | os.PathLike) -> Path:
    """Write network ``index`` of an ensemble file as a checkpoint of its own (compressed, as
    the ensemble holds it), e.g. to start a training run from it: member 0 is the one whose
    regression branch the ensemble reads."""
    from shapefam.nn.checkpoint import load_checkpoint, save_checkpoint

    ck = load_checkpoint(src)
    if ck.get("kind") != ENSEMBLE_KIND:
        raise InputError("not an ensemble checkpoint", path=src)
    members = ck.get("members", [])
    if not 0 <= index < len(members):
        raise InputError(f"the ensemble has {len(members)} members, no member {index}",
                         path=src, field="index")
    out = dict(members[index])
    # a member keeps what it was trained for, which the ensemble file holds once
    for key in ("ruleset", "ruleset_version", "space", "antialias"):
        out.setdefault(key, ck.get(key))
    return save_checkpoint(dst, out)


def _ensemble_from(ck: dict, path):
    from shapefam.sketch2pm.networks import ClassifierEnsemble

    try:
        members = [_network_from_compressed(m, path) for m in ck["members"]]
    except KeyError as exc:
        raise InputError(f"damaged ensemble checkpoint (no {exc})", path=path) from exc
    model = ClassifierEnsemble(members).eval()
    model.meta = dict(members[0].meta, members=[m.meta for m in members],
                      second_look=ck.get("second_look"))
    return model


def set_second_look(path: str | os.PathLike, look) -> Path:
    """Store (or, with None, remove) a model's second-look setting
    (:class:`~shapefam.sketch2pm.views.SecondLook`) in its checkpoint, rewritten in place
    atomically; :class:`~shapefam.sketch2pm.predict.SketchPredictor` follows it by default."""
    from shapefam.nn.checkpoint import load_checkpoint, save_checkpoint
    from shapefam.sketch2pm.views import SecondLook

    ck = load_checkpoint(path)
    if ck.get("kind") not in ("sketch2pm", COMPACT_KIND, ENSEMBLE_KIND):
        raise InputError("not a sketch2pm model checkpoint", path=path)
    if look is not None and not isinstance(look, SecondLook):
        raise InputError(f"expected a SecondLook or None, got {type(look).__name__}",
                         field="second_look")
    ck.pop("second_look", None)
    if look is not None:
        ck["second_look"] = look.to_dict()
    return save_checkpoint(path, ck)


def load_network(path: str | os.PathLike):
    """A network from a sketch2pm checkpoint (:func:`shapefam.sketch2pm.train.load`), a
    compressed one (:func:`compress_checkpoint`) or an ensemble (:func:`ensemble_checkpoint`),
    in eval mode with its ``meta`` dict and ``checkpoint_path``."""
    from shapefam.nn.checkpoint import load_checkpoint
    from shapefam.sketch2pm.train import load

    ck = load_checkpoint(path)
    if ck.get("kind") == ENSEMBLE_KIND:
        model = _ensemble_from(ck, path)
    elif ck.get("kind") != COMPACT_KIND:
        model = load(path)
    else:
        model = _network_from_compressed(ck, path)
    model.checkpoint_path = Path(path)  # where SketchPredictor looks for int8 graphs
    return model


def _network_from_compressed(ck: dict, path):
    from shapefam.sketch2pm.networks import ModelSpec, build_model
    from shapefam.sketch2pm.train import checkpoint_meta

    try:
        spec = ModelSpec.from_dict(ck["spec"])
        model = build_model(spec)
        state = {}
        for name, entry in ck["packed_state"].items():
            if "q" in entry:
                q = entry["q"].float()
                state[name] = (q.reshape(q.shape[0], -1) * entry["scale"][:, None]).reshape(q.shape)
            else:
                state[name] = entry["half"].float() if "half" in entry else entry["raw"]
        model.load_state_dict(state)
    except (KeyError, TypeError, RuntimeError) as exc:
        raise InputError(f"damaged compressed checkpoint ({type(exc).__name__}: {exc})",
                         path=path) from exc
    model.eval()
    model.meta = checkpoint_meta(ck, spec)
    return model


BESIDE = "beside"  # Suggester.load: the regression network stored beside the model file


def shipped_models() -> dict[str, Path]:
    """``{rule set name: checkpoint path}`` of the models shipped in ``shapefam/data/models``."""
    if not MODELS_DIR.is_dir():
        return {}
    return {d.name: d / MODEL_FILE for d in sorted(MODELS_DIR.iterdir())
            if (d / MODEL_FILE).is_file()}


class Suggester:
    """A trained sketch -> parameters network bound to its rule set, for repeated suggestions.

    Parameters
    ----------
    ruleset : RuleSet
    predictor : shapefam.sketch2pm.predict.SketchPredictor
        Its checkpoint must be for ``ruleset`` (same continuous and discrete sizes).
    threads : int or None
        Torch threads for the network call (restored afterwards). One is the default: at
        batch 1 the small network gains nothing from more, and on a busy 2-core machine two
        threads measured 10-20x slower (oneDNN workers wait on each other). None: leave torch's
        setting alone.

    Use :meth:`load` to get one for a shipped model or a checkpoint file.
    """

    def __init__(self, ruleset, predictor, *, threads: int | None = 1):
        space = ruleset.space
        spec = predictor.spec
        sizes = tuple(len(p.values) for p in space.discrete)
        if spec.num_continuous != space.num_continuous or tuple(spec.discrete_sizes) != sizes:
            raise InputError(f"the model predicts {spec.num_continuous} continuous and "
                             f"{tuple(spec.discrete_sizes)} discrete values; rule set "
                             f"{ruleset.name!r} has {space.num_continuous} and {sizes}",
                             field="model")
        self.ruleset = ruleset
        self.predictor = predictor
        self.threads = threads
        self.model_path: Path | None = None
        self._table = valid_combination_table(ruleset)
        self._refiners: dict[str, object] = {}  # path -> loaded refiner (the web app asks often)

    @classmethod
    def load(cls, ruleset: str, model_path: str | os.PathLike | None = None, *,
             threads: int | None = 1, backend: str = "auto",
             regressor: str | os.PathLike | None = BESIDE) -> "Suggester":
        """A suggester for rule set ``ruleset`` (a name); ``model_path`` defaults to the shipped
        model. InputError when there is none or the checkpoint is for another rule set.
        ``backend``: as :class:`~shapefam.sketch2pm.predict.SketchPredictor`'s.
        ``regressor``: a network file whose regression branch reads a finer drawing and gives
        the continuous parameters; "beside" (default): the one stored beside the model file
        (``regression/model.pt``), if any; None: the model's own regression branch."""
        from shapefam.procedural import get_ruleset
        from shapefam.sketch2pm.predict import SketchPredictor, regressor_beside

        rs = get_ruleset(ruleset)
        if model_path is None:
            models = shipped_models()
            if rs.name not in models:
                raise InputError(f"no shipped model for rule set {rs.name!r} (shipped: "
                                 f"{', '.join(models) or 'none'}); pass a checkpoint path",
                                 field="ruleset")
            model_path = models[rs.name]
        if isinstance(regressor, str) and regressor == BESIDE:
            regressor = regressor_beside(model_path)
        predictor = SketchPredictor(load_network(model_path), backend=backend,
                                    regressor=None if regressor is None else load_network(regressor))
        trained_for = predictor.meta.get("ruleset")
        if trained_for and trained_for != rs.name:
            raise InputError(f"checkpoint is for rule set {trained_for!r}, not {rs.name!r}",
                             path=model_path, field="ruleset")
        version = predictor.meta.get("ruleset_version")
        if version is not None and str(version) != str(rs.version):
            log.warning("model trained on %s version %s; the rule set is version %s",
                        rs.name, version, rs.version)
        out = cls(rs, predictor, threads=threads)
        out.model_path = Path(model_path)
        return out

    # -- suggesting --------------------------------------------------------------------------

    def suggest(self, image, k: int = 3) -> list[Suggestion]:
        """Ranked suggestions for a sketch.

        Parameters
        ----------
        image : path, bytes, PIL.Image or (H, W) / (H, W, 3|4) array
            Any size, colour, stroke width and position (preprocessing crops, centres, scales
            and normalizes the strokes).
        k : int
            How many suggestions (at most the number of valid combinations).

        Raises
        ------
        InputError
            Unreadable file, not an image, or an image without strokes.
        """
        return self.suggest_many([image], k)[0]

    def suggest_many(self, images: Sequence, k: int = 3) -> list[list[Suggestion]]:
        """:meth:`suggest` for many sketches in one network call."""
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
            raise InputError(f"k must be a positive integer, got {k!r}", field="k")
        with self._torch_threads():
            preds = self.predictor.predict_batch(list(images))
        return [self._suggestions(p.continuous, p.discrete_probs, k) for p in preds]

    def _torch_threads(self):
        import contextlib

        import torch

        @contextlib.contextmanager
        def scope():
            before = torch.get_num_threads()
            if self.threads:
                torch.set_num_threads(int(self.threads))
            try:
                yield
            finally:
                torch.set_num_threads(before)

        return scope()

    def suggest_prepared(self, images: np.ndarray, k: int = 3,
                         fine: np.ndarray | None = None) -> list[list[Suggestion]]:
        """Suggestions for images already in the network's format ((B, S, S) uint8, 255 paper,
        e.g. dataset rows): no preprocessing. ``fine`` (B, F, F) uint8: the same sketches
        prepared for the predictor's regression network, required when it has one."""
        from shapefam.sketch2pm.train import images_to_input

        images = np.asarray(images)
        if images.ndim != 3 or images.dtype != np.uint8:
            raise InputError(f"expected (B, S, S) uint8, got {images.dtype} {images.shape}",
                             field="images")
        side = self.predictor.regression_side
        if fine is not None:
            fine = np.asarray(fine)
            if fine.ndim != 3 or fine.dtype != np.uint8:
                raise InputError(f"expected (B, F, F) uint8, got {fine.dtype} {fine.shape}",
                                 field="fine")
            fine = images_to_input(fine, side or fine.shape[-1])
        with self._torch_threads():
            cont, probs_t = self.predictor.read(images_to_input(images, self.predictor.spec.image_size),
                                                fine)
        probs = [p.numpy() for p in probs_t]
        cont = cont.numpy()
        return [self._suggestions(cont[i], [p[i] for p in probs], k) for i in range(len(images))]

    def suggest_strokes(self, strokes: list, canvas_size: tuple[int, int], stroke_width: float = 3.0,
                        k: int = 3) -> list[Suggestion]:
        """Suggestions for a sketch given as polylines (e.g. from a drawing canvas).

        Parameters
        ----------
        strokes : list of (n, 2) float
            Pixel coordinates (x right, y down) of each stroke's points; a one-point stroke is
            a dot.
        canvas_size : (width, height) int
        stroke_width : float
            Pen width in pixels.
        k : int
        """
        image = rasterize_strokes(strokes, canvas_size, stroke_width)
        return self.suggest(image, k)

    def _suggestions(self, continuous: np.ndarray, probs: Sequence[np.ndarray], k: int) -> list[Suggestion]:
        space = self.ruleset.space
        cont = np.clip(np.asarray(continuous, np.float64), 0.0, 1.0)
        combos, joint = rank_combinations([np.asarray(p)[None] for p in probs], self._table, k)
        out = []
        for rank, (combo, prob) in enumerate(zip(combos[0], joint[0]), start=1):
            discrete = {p.name: p.values[int(i)] for p, i in zip(space.discrete, combo)}
            params = space.validate(space.denormalize(cont, discrete))
            out.append(Suggestion(rank, float(prob), discrete, params, cont.copy()))
        return out

    # -- fitting to the sketch ----------------------------------------------------------------

    def fit(self, image, suggestions: Sequence[Suggestion], config=None, *, below: float = 1.0,
            seed: int = 0, backend: str | None = None, prepared: bool = False) -> list[Suggestion]:
        """Re-rank suggestions by how closely their drawings match the sketch, fitting their
        continuous parameters first (:mod:`shapefam.sketch2pm.fit`; seconds, not milliseconds).

        Parameters
        ----------
        image : image
            The sketch (as for :meth:`suggest`).
        suggestions : list of Suggestion
            E.g. :meth:`suggest`'s output.
        config : FitConfig, optional
            Search settings; ``FitConfig(max_evaluations=1)`` only compares the drawings of the
            network's parameters (a fraction of a second).
        below : float
            Fit only when the first suggestion's probability is below this (the network is
            unsure); otherwise the suggestions come back unchanged. 1.0 (default): always.
        seed : int
            Build seed of the drawings.
        backend : str, optional
            Render backend of the drawings (:class:`~shapefam.sketch2pm.fit.SketchDrawer`;
            ``"embree"`` from a thread other than the one that first rendered).
        prepared : bool
            ``image`` is already in the network's format (e.g. a dataset row or the
            ``sketch.png`` of :func:`suggest_to_folder`): no preprocessing.

        Returns
        -------
        list of Suggestion
            Nearest drawing first (the network's first keeps its place unless another is
            clearly nearer: ``FitConfig.switch_margin``), ranks renumbered, each with its
            ``drawing_distance``.
        """
        from shapefam.sketch2pm.fit import FitConfig, SketchFitter, fit_recommended, sketch_views

        suggestions = list(suggestions)
        if not suggestions or suggestions[0].probability >= below:
            return suggestions
        if not fit_recommended(self.ruleset):
            log.warning("fitting %s suggestions measured no better than the network alone "
                        "(benchmarks/results/sketch2pm_fit.md)", self.ruleset.name)
        if not prepared:
            from shapefam.sketch2pm.preprocess import preprocess_sketch

            image = preprocess_sketch(image, self.predictor.spec.image_size)
        fitter = SketchFitter(self.ruleset, self.predictor.spec.image_size,
                              config or FitConfig(), views=sketch_views(self.ruleset), backend=backend)
        return [s for s, _ in fitter.rerank(image, suggestions, seed=seed)]

    # -- learned refinement ------------------------------------------------------------------

    def refine(self, image, suggestions: Sequence[Suggestion], steps: int = 2, *,
               refiner=None, prepared: bool = False, backend: str | None = None) -> list[Suggestion]:
        """Correct the suggestions' continuous parameters with a refiner
        (:mod:`shapefam.sketch2pm.refine`): each step draws a suggestion and the refiner, reading
        the sketch beside that drawing, moves its parameters. About 0.1-0.2 s per step and
        suggestion for a 3D rule set. Ranks and probabilities stay as they were.

        Parameters
        ----------
        image : image
            The sketch (as for :meth:`suggest`); ``prepared``: already preprocessed at the
            refiner's drawing size.
        suggestions : list of Suggestion
        steps : int
        refiner : path or RefinerNet, optional
            Default: the shipped refiner of the rule set (InputError when there is none).
        """
        from shapefam.sketch2pm.fit import sketch_views
        from shapefam.sketch2pm.refine import Refiner, RefinerNet, load_refiner, shipped_refiner

        if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 0:
            raise InputError(f"steps must be a non-negative integer, got {steps!r}", field="steps")
        suggestions = list(suggestions)
        if not suggestions or steps == 0:
            return suggestions
        if refiner is None:
            refiner = shipped_refiner(self.ruleset.name)
        if isinstance(refiner, RefinerNet):
            net = refiner
        else:
            key = str(Path(refiner).resolve())
            if key not in self._refiners:
                self._refiners[key] = load_refiner(refiner)
            net = self._refiners[key]
        if net.spec.ruleset != self.ruleset.name:
            raise InputError(f"the refiner is for rule set {net.spec.ruleset!r}, not "
                             f"{self.ruleset.name!r}", field="refiner")
        if not prepared:
            from shapefam.sketch2pm.preprocess import preprocess_sketch

            image = preprocess_sketch(image, net.spec.draw_size)
        image = np.asarray(image)
        if image.shape != (net.spec.draw_size, net.spec.draw_size):
            raise InputError(f"a prepared sketch must be {net.spec.draw_size} px square, got "
                             f"{image.shape}", field="image")
        ref = Refiner(self.ruleset, net, backend=backend)
        views = [ref.closest_view(image, s.continuous_normalized, s.discrete, sketch_views(self.ruleset))
                 for s in suggestions]
        with self._torch_threads():
            x, _ = ref.refine(np.stack([image] * len(suggestions)),
                              np.stack([s.continuous_normalized for s in suggestions]),
                              [s.discrete for s in suggestions], steps=steps, views=views)
        space = self.ruleset.space
        return [Suggestion(s.rank, s.probability, dict(s.discrete),
                           space.validate(space.denormalize(x[i], s.discrete)), x[i].copy())
                for i, s in enumerate(suggestions)]

    # -- building ----------------------------------------------------------------------------

    def build(self, suggestion_or_params, seed: int = 0):
        """The shape of a suggestion (or of a parameter dict): ``RuleSet.build(params, seed)``.
        For 2D trees the mesh is the extruded slab."""
        params = (suggestion_or_params.params if isinstance(suggestion_or_params, Suggestion)
                  else suggestion_or_params)
        return self.ruleset.build(params, seed=seed)


# ---------------------------------------------------------------------------------------------
# pictures


def rasterize_strokes(strokes, canvas_size, stroke_width: float = 3.0) -> np.ndarray:
    """Draw polylines on white paper: (height, width) uint8, 255 paper, 0 ink.

    Parameters
    ----------
    strokes : list of (n, 2) float
        Pixel xy of each stroke.
    canvas_size : (width, height) int
    stroke_width : float
    """
    try:
        w, h = (int(v) for v in canvas_size)
    except (TypeError, ValueError):
        raise InputError(f"canvas_size must be (width, height), got {canvas_size!r}",
                         field="canvas_size") from None
    if not (1 <= w <= 8192 and 1 <= h <= 8192):
        raise InputError(f"canvas_size must be within 1..8192 pixels, got {(w, h)}", field="canvas_size")
    if not (np.isfinite(stroke_width) and 0 < stroke_width <= 256):
        raise InputError(f"stroke_width must be in (0, 256], got {stroke_width!r}", field="stroke_width")
    if not isinstance(strokes, (list, tuple)) or not strokes:
        raise InputError("no strokes found", field="strokes")
    img = np.full((h, w), 255, np.uint8)
    thick = max(1, int(round(stroke_width)))
    shift = 4
    for i, s in enumerate(strokes):
        pts = np.asarray(s, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) == 0:
            raise InputError(f"stroke {i} must be an (n, 2) array of points, got shape {pts.shape}",
                             field="strokes")
        if not np.isfinite(pts).all():
            raise InputError(f"stroke {i} has NaN or inf coordinates", field="strokes")
        q = np.round(pts * (1 << shift)).astype(np.int32)
        if len(q) == 1:
            cv2.circle(img, tuple(int(v) for v in q[0]), max(1, thick // 2) << shift, 0, -1,
                       cv2.LINE_AA, shift)
        else:
            cv2.polylines(img, [q.reshape(-1, 1, 2)], False, 0, thick, cv2.LINE_AA, shift)
    return img


class FrontView:
    """A rule set seen from its first canonical view only (the view suggestions are drawn
    from; jewelry's other two views see a pendant edge-on)."""

    def __init__(self, ruleset):
        self._rs = ruleset

    def __getattr__(self, name):
        return getattr(self._rs, name)

    def canonical_views(self, params=None):
        return self._rs.canonical_views(params)[:1]


# How a suggestion is drawn (its preview line drawing, the agreement score, the fit): as
# people draw the shape. For a palm that is one outline per frond, not a ball of leaflet
# edges; the training sets hold both styles (``--frond-outlines``).
SUGGESTION_DRAWING = {"frond_outline_p": 1.0}


def line_drawing(ruleset, params, seed: int = 0, size: int | None = 96) -> np.ndarray:
    """The synthetic line drawing of a shape from its first canonical view, normalized like a
    user sketch: (size, size) uint8, 255 paper, 0 ink (the training sketches' pipeline, with
    :data:`SUGGESTION_DRAWING`). ``size=None`` gives the drawing before stroke normalization
    (192 px, anti-aliased)."""
    from shapefam.sketch.synthetic import SketchConfig, SketchGenerator
    from shapefam.sketch2pm.preprocess import preprocess_sketch

    gen = SketchGenerator(FrontView(ruleset), SketchConfig(image_size=192, render_size=256,
                                                           variants_per_shape=1,
                                                           **SUGGESTION_DRAWING))
    sketches = gen.sketches(params, seed=seed)
    if not sketches:
        raise InputError("the shape's line drawing is empty", field="params")
    return sketches[0].image if size is None else preprocess_sketch(sketches[0].image, size)


def preview_image(ruleset, shape, size: int = 256) -> np.ndarray:
    """A picture of a built shape: the 2D image for a 2D rule set, else a shaded render from
    the first canonical view. (size, size) uint8."""
    if ruleset.dimension == 2 and hasattr(ruleset, "preview"):
        img = np.asarray(ruleset.preview(shape, size=size))
        return np.clip(np.round(img * 255 if img.dtype.kind == "f" else img), 0, 255).astype(np.uint8)
    from shapefam.render import MeshRenderer

    view = ruleset.canonical_views(shape.metadata.get("params"))[0]
    cam = view.camera(np.asarray(shape.mesh.vertices), width=size)
    with MeshRenderer(shape.mesh) as r:
        shaded = r.render(cam, outputs=("shaded",))["shaded"][0]
    return np.clip(np.round(shaded * 255), 0, 255).astype(np.uint8)


# ---------------------------------------------------------------------------------------------
# folder output


def suggest_to_folder(suggester: Suggester, image, out_dir: str | os.PathLike, k: int = 3,
                      formats: Sequence[str] = ("obj", "glb", "stl"), *, seed: int = 0,
                      preview_size: int = 256, fit=None, fit_below: float = 1.0,
                      refine: int = 0, refiner=None) -> list[dict]:
    """Write the top-``k`` suggestions of a sketch to a folder.

    Files: ``sketch.png`` (the network input), per rank ``r``: ``suggestion_<r>.<fmt>`` meshes,
    ``suggestion_<r>.png`` (preview), and ``summary.json`` (rule set, model, and per suggestion
    rank, probability, discrete values, parameters and file names).

    ``fit`` (a :class:`~shapefam.sketch2pm.fit.FitConfig`) re-ranks the suggestions by
    :meth:`Suggester.fit` when the first one's probability is below ``fit_below``; the summary
    then holds each one's ``drawing_distance`` and ``"fit"`` the settings. ``refine`` steps of
    :meth:`Suggester.refine` (with ``refiner``, default the shipped one) correct the continuous
    parameters first; the summary's ``"refine"`` says how many.

    Returns
    -------
    list of dict
        The per-suggestion entries of ``summary.json``.
    """
    from shapefam.io.mesh import write_mesh
    from shapefam.viz.images import save_png

    formats = tuple(str(f).lower().lstrip(".") for f in formats)
    bad = [f for f in formats if f not in MESH_FORMATS]
    if bad:
        raise InputError(f"unknown mesh format(s) {bad}; choose from {', '.join(MESH_FORMATS)}",
                         field="formats")
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise InputError(f"k must be a positive integer, got {k!r}", field="k")
    with suggester._torch_threads():
        pred = suggester.predictor.predict(image)
    prepared = pred.image
    suggestions = suggester._suggestions(pred.continuous, pred.discrete_probs, k)
    if refine:
        suggestions = suggester.refine(image, suggestions, refine, refiner=refiner)
    if fit is not None:
        suggestions = suggester.fit(prepared, suggestions, fit, below=fit_below, seed=seed,
                                    prepared=True)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    save_png(out / "sketch.png", prepared)
    entries = []
    for s in suggestions:
        shape = suggester.build(s, seed=seed)
        files = {}
        for fmt in formats:
            files[fmt] = write_mesh(out / f"suggestion_{s.rank}.{fmt}", shape.mesh).name
        files["preview"] = save_png(out / f"suggestion_{s.rank}.png",
                                    preview_image(suggester.ruleset, shape, preview_size)).name
        entries.append({**s.to_dict(), "seed": int(seed), "files": files})
    summary = {"ruleset": suggester.ruleset.name, "ruleset_version": suggester.ruleset.version,
               "model": str(suggester.model_path or ""),
               "backend": getattr(suggester.predictor, "backend", "torch"), "k": int(k),
               "sketch": "sketch.png", "suggestions": entries}
    if refine:
        summary["refine"] = {"steps": int(refine)}
    if fit is not None:
        summary["fit"] = {"steps": list(fit.steps), "max_evaluations": int(fit.max_evaluations),
                          "switch_margin": float(fit.switch_margin), "below": float(fit_below),
                          "applied": any(s.drawing_distance is not None for s in suggestions)}
    tmp = out / ".summary.json.tmp"
    tmp.write_text(json.dumps(summary, indent=1))
    os.replace(tmp, out / "summary.json")
    return entries
