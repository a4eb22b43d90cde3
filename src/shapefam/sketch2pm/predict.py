"""Run a trained network on a sketch: discrete probabilities, continuous values and the top-k
discrete combinations ranked by joint probability (thesis section 2.3.3)."""
from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from shapefam.errors import InputError
from shapefam.nn.blocks import fuse_conv_bn
from shapefam.sketch2pm import int8
from shapefam.sketch2pm.losses import top_k_combinations
from shapefam.sketch2pm.networks import discrete_probabilities
from shapefam.sketch2pm.preprocess import DEFAULT_STROKE_WIDTH, preprocess_sketch
from shapefam.sketch2pm.train import images_to_input
from shapefam.sketch2pm.views import SecondLook, second_look_probabilities

log = logging.getLogger(__name__)

MODEL_SETTING = "model"  # second_look default: the setting stored with the model, if any
# a regression network that reads a finer drawing than the classifiers, in a folder of this
# name beside a model file (docs/suggest.md, "A finer regression network")
REGRESSOR_DIR = "regression"


def regressor_beside(checkpoint: str | os.PathLike) -> Path | None:
    """The finer regression network stored beside a model file
    (``REGRESSOR_DIR/<same file name>``), or None when there is none."""
    path = Path(checkpoint).parent / REGRESSOR_DIR / Path(checkpoint).name
    return path if path.is_file() else None


@dataclass(frozen=True)
class Prediction:
    """Network output for one sketch.

    Attributes
    ----------
    continuous : (C,) float32
        Continuous parameters, normalized to [0, 1] (map back with the rule set's space).
    discrete_probs : list of (n_r,) float32
        Softmax over each discrete parameter's values.
    top_k : list of (tuple of int, float)
        Discrete value combinations (one index per parameter) with their joint probability,
        best first.
    image : (S, S) uint8
        The classifiers' input (after preprocessing), 255 paper, 0 ink.
    regression_image : (F, F) uint8 or None
        The regression network's own, finer input, where the predictor has one.
    """

    continuous: np.ndarray
    discrete_probs: list[np.ndarray]
    top_k: list[tuple[tuple[int, ...], float]]
    image: np.ndarray
    regression_image: np.ndarray | None = None


class SketchPredictor:
    """A trained sketch -> parameters network bound for repeated predictions.

    Parameters
    ----------
    model : torch.nn.Module
        A network from :func:`shapefam.sketch2pm.train.load`.
    top_k : int
        How many discrete combinations to rank.
    preprocess : bool
        Normalize inputs with :func:`preprocess_sketch` (crop, centre, stroke width). Turn off
        for images already in the dataset format.
    stroke_width : int
        Stroke width used by preprocessing (match the training drawings).
    second_look : SecondLook, None or "model"
        Read uncertain sketches again, slightly rotated (:mod:`shapefam.sketch2pm.views`).
        "model" (default): as the model's checkpoint says (``meta["second_look"]``; off when
        it says nothing); None: never.
    backend : "auto", "torch" or "int8"
        Who runs the network. "int8": the int8 graphs beside the checkpoint
        (:mod:`shapefam.sketch2pm.int8`), about twice as fast; InputError when there are none
        for these weights or onnxruntime is missing. "torch": torch in float. "auto" (default):
        int8 where it can, else torch; the ``SHAPEFAM_BACKEND`` setting replaces it.
        :attr:`backend` says which one runs.
    graphs : path or None
        The folder of int8 graphs; default: ``int8/`` beside the checkpoint the model was loaded
        from (:func:`shapefam.sketch2pm.suggest.load_network` records it).
    regressor : torch.nn.Module or None
        A network (:func:`~shapefam.sketch2pm.suggest.load_network`) whose regression branch
        gives the continuous parameters in place of ``model``'s, reading the sketch prepared at
        its own, finer side (``regression_side``): drawings a few pixels apart at 128 px are
        told apart at 192 px. It runs on the same backend (its own int8 graphs, where it has
        them). None (default): ``model``'s own regression branch.
    """

    def __init__(self, model: torch.nn.Module, *, top_k: int = 3, preprocess: bool = True,
                 stroke_width: int = DEFAULT_STROKE_WIDTH,
                 second_look: SecondLook | None | str = MODEL_SETTING, backend: str = "auto",
                 graphs: str | os.PathLike | None = None, regressor: torch.nn.Module | None = None):
        backend = int8.resolve_backend(backend)
        self.model = self._network(model, backend, graphs)
        self.backend = getattr(self.model, "backend", "torch")
        self.spec = model.spec
        self.meta = getattr(model, "meta", {})
        self.regressor = self.regression_side = None
        self.regressor_meta: dict = {}
        if regressor is not None:
            _check_regressor(model, regressor)
            self.regressor = self._network(regressor, backend, None)
            self.regression_side = int(regressor.spec.image_size)
            self.regressor_meta = getattr(regressor, "meta", {})
        self.top_k = int(top_k)
        self.preprocess = preprocess
        self.stroke_width = stroke_width
        if isinstance(second_look, str):
            if second_look != MODEL_SETTING:
                raise InputError(f"second_look must be a SecondLook, None or {MODEL_SETTING!r}, "
                                 f"got {second_look!r}", field="second_look")
            second_look = SecondLook.from_dict(self.meta.get("second_look"))
        self.second_look = second_look

    @staticmethod
    def _network(model, backend: str, graphs):
        """The callable that reads inputs: int8 graphs or an inference copy of ``model``."""
        if backend != "torch":
            source = getattr(model, "checkpoint_path", None)
            folder = graphs if graphs is not None else (
                int8.graphs_dir(source) if source is not None else None)
            why = None
            if folder is None:
                why = "the model was not loaded from a checkpoint file; pass graphs="
            elif not int8.onnxruntime_available():
                why = "onnxruntime is not installed"
            elif int8.graphs_for(model, folder) is None:
                why = f"no int8 graphs for these weights in {folder}"
            if why is None:
                try:
                    return int8.Int8Network(folder, model.spec)
                except InputError as exc:
                    why = str(exc)
                    if backend != "int8":
                        log.warning("running in torch: %s", why)
            if backend == "int8":
                raise InputError(f"backend 'int8': {why}", field="backend")
        return fuse_conv_bn(model)  # an inference copy: batch norms folded

    @classmethod
    def load(cls, checkpoint: str | os.PathLike, **kwargs) -> "SketchPredictor":
        """A predictor for a model file; the finer regression network stored beside it
        (:func:`regressor_beside`) is used unless ``regressor`` is passed."""
        from shapefam.sketch2pm.suggest import load_network

        if "regressor" not in kwargs:
            beside = regressor_beside(checkpoint)
            kwargs["regressor"] = load_network(beside) if beside is not None else None
        return cls(load_network(checkpoint), **kwargs)

    def prepare(self, image) -> np.ndarray:
        """The network input for ``image`` (path, bytes, PIL image or array): (S, S) uint8."""
        return self._prepare(image, self.spec.image_size, self.meta)

    def prepare_regression(self, image) -> np.ndarray:
        """The regression network's own input for ``image``: (F, F) uint8, F =
        ``regression_side`` (InputError when the predictor has no regression network)."""
        if self.regressor is None:
            raise InputError("this predictor reads the continuous parameters from its model's "
                             "own input (no regression network of its own)", field="regressor")
        if not self.preprocess:
            raise InputError(f"the regression network reads {self.regression_side} px drawings "
                             "of the sketch: with preprocess=False pass them to read(x, fine=...)",
                             field="preprocess")
        return self._prepare(image, self.regression_side, self.regressor_meta)

    def _same_drawing(self) -> bool:
        """Whether the regression network reads the very drawing the classifiers read (same
        side, same stroke edges): then the sketch is prepared once."""
        return (self.regression_side == self.spec.image_size and
                bool(self.regressor_meta.get("antialias", False)) == bool(self.meta.get("antialias", False)))

    def _prepare(self, image, size: int, meta: dict) -> np.ndarray:
        if self.preprocess:
            return preprocess_sketch(image, size, stroke_width=self.stroke_width,
                                     antialias=meta.get("antialias", False))
        arr = np.asarray(image)
        if arr.ndim != 2 or arr.dtype != np.uint8:
            raise InputError(f"expected a (H, W) uint8 image when preprocess=False, got "
                             f"{arr.dtype} {arr.shape}", field="image")
        return arr

    @torch.inference_mode()
    def predict_batch(self, images) -> list[Prediction]:
        """Predict many sketches at once."""
        images = list(images)
        prepared = [self.prepare(im) for im in images]
        if not prepared:
            return []
        sizes = {p.shape for p in prepared}
        if len(sizes) != 1:
            raise InputError(f"images differ in size {sorted(sizes)}", field="images")
        fine_images = fine = None
        if self.regressor is not None:
            fine_images = (prepared if self._same_drawing() else
                           [self.prepare_regression(im) for im in images])
            fine = images_to_input(np.stack(fine_images), self.regression_side)
        cont, probs_t = self.read(images_to_input(np.stack(prepared), self.spec.image_size), fine)
        cont = cont.numpy()
        probs = [p.numpy() for p in probs_t]
        if probs:
            combos, joint = top_k_combinations(probs, self.top_k)
        result = []
        for i, img in enumerate(prepared):
            top = ([(tuple(int(v) for v in combos[i, j]), float(joint[i, j]))
                    for j in range(combos.shape[1])] if probs else [((), 1.0)])
            result.append(Prediction(cont[i].astype(np.float32), [p[i] for p in probs], top, img,
                                     None if fine_images is None else fine_images[i]))
        return result

    @torch.inference_mode()
    def read(self, x: torch.Tensor, fine: torch.Tensor | None = None
             ) -> tuple[torch.Tensor, list[torch.Tensor]]:
        """The network's reading of a batch of inputs (B, 1, S, S): continuous outputs (B, C)
        and each discrete parameter's probabilities (B, n_r), with the second look taken where
        it is set and the reading is unsure. ``fine`` (B, 1, F, F): the same sketches prepared
        for the regression network, required when the predictor has one."""
        if self.regressor is None:
            out = self.model(x)
            continuous = out.continuous
        else:
            f = self.regression_side
            if fine is None or fine.ndim != 4 or tuple(fine.shape[1:]) != (1, f, f) \
                    or len(fine) != len(x):
                got = "nothing" if fine is None else str(tuple(fine.shape))
                raise InputError(f"the regression network reads the sketches at {f} px: pass "
                                 f"them as fine=({len(x)}, 1, {f}, {f}), got {got}", field="fine")
            out = self.model(x, branches=("classification",))
            continuous = self.regressor(fine, branches=("regression",)).continuous
        probs = discrete_probabilities(out)
        if probs and self.second_look is not None:
            best = torch.stack([p.max(1).values for p in probs]).prod(0)
            rows = torch.nonzero(self.second_look.unsure(best)).squeeze(1)
            probs = second_look_probabilities(self.classify, x, probs, self.second_look, rows)
        return continuous, probs

    @torch.inference_mode()
    def classify(self, x: torch.Tensor) -> list[torch.Tensor]:
        """Each discrete parameter's probabilities for inputs (B, 1, S, S), as drawn: the
        classification branch alone, no second look."""
        return discrete_probabilities(self.model(x, branches=("classification",)))

    def predict(self, image) -> Prediction:
        """Predict one sketch (path, bytes, PIL image or array)."""
        return self.predict_batch([image])[0]


def _check_regressor(model, regressor) -> None:
    """A regression network must predict the model's continuous parameters, of the same rule
    set and parameter space, from a drawing made the same way."""
    spec, theirs = model.spec, regressor.spec
    if not theirs.num_continuous or theirs.num_continuous != spec.num_continuous:
        raise InputError(f"the regression network predicts {theirs.num_continuous} continuous "
                         f"values, the model {spec.num_continuous}", field="regressor")
    mine, other = getattr(model, "meta", {}), getattr(regressor, "meta", {})
    for key in ("ruleset", "space"):
        if mine.get(key) is not None and other.get(key) is not None and mine[key] != other[key]:
            raise InputError(f"the regression network was trained for another {key} than the "
                             "model", field="regressor")
