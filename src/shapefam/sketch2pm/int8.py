"""Integer (int8) inference of a sketch network through onnxruntime.

The shipped networks store their weights as int8 but torch runs them in float. Exported to ONNX
and quantized statically (QDQ, per-channel int8 weights, uint8 activations calibrated on
training sketches), onnxruntime runs them at batch 1 in about half the time of torch
channels-last on this CPU: a whole trees suggestion took 6.4 against 11.9 ms at one thread.
On held-out drawings containers and trees read within 0.3 points of torch's top-1; jewelry lost
0.3 points and ships without graphs (docs/sketch2pm.md, "int8 inference").

Each branch is its own graph (``regression.onnx``, ``classification.onnx``), so the second look
reads warped copies through the classifier alone and no weight is stored twice. The graphs live
in a folder beside the checkpoint (``int8/`` beside ``model.pt``) with a ``manifest.json`` that
records a fingerprint of the float weights they were made from: graphs of other weights are
never used (:func:`graphs_for`).

Reading needs only ``onnxruntime`` (a dependency); exporting also needs ``onnx`` and
``onnxscript`` (the ``int8`` extra), because torch's ONNX exporter builds on them.
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
import tempfile
from pathlib import Path

import numpy as np
import torch

from shapefam.errors import InputError
from shapefam.sketch2pm.networks import ModelOutput

log = logging.getLogger(__name__)

GRAPHS_DIR = "int8"          # beside the checkpoint
MANIFEST = "manifest.json"
FORMAT = 1
BRANCH_FILES = {"regression": "regression.onnx", "classification": "classification.onnx"}
BACKENDS = ("auto", "torch", "int8")
BACKEND_ENV = "SHAPEFAM_BACKEND"  # overrides "auto" for every predictor in the process
# onnxruntime.quantization.quantize_static settings (names of its enums' members)
QUANTIZATION = {"per_channel": True, "activation_type": "QUInt8", "weight_type": "QInt8",
                "calibrate_method": "MinMax"}


def onnxruntime_available() -> bool:
    try:
        import onnxruntime  # noqa: F401
    except ImportError:
        return False
    return True


def weights_fingerprint(model: torch.nn.Module) -> str:
    """SHA-256 of a network's float weights (names, shapes and values, in name order): the same
    for a checkpoint rewritten with other metadata, different for any other weights."""
    h = hashlib.sha256()
    for name, t in sorted(model.state_dict().items()):
        t = t.detach().contiguous().cpu()
        h.update(name.encode())
        h.update(str(tuple(t.shape)).encode())
        h.update(t.numpy().tobytes())
    return h.hexdigest()


def graphs_dir(checkpoint: str | os.PathLike) -> Path:
    return Path(checkpoint).parent / GRAPHS_DIR


def graphs_for(model: torch.nn.Module, folder: str | os.PathLike) -> Path | None:
    """``folder`` when it holds int8 graphs made from exactly ``model``'s weights, else None
    (absent, stale or damaged graphs are logged, never used)."""
    folder = Path(folder)
    path = folder / MANIFEST
    if not path.is_file():
        return None
    try:
        manifest = json.loads(path.read_text())
        fingerprint = manifest["weights_sha256"]
        branches = manifest["branches"]
    except (ValueError, KeyError, TypeError) as exc:
        log.warning("ignoring int8 graphs in %s: damaged %s (%s)", folder, MANIFEST, exc)
        return None
    if fingerprint != weights_fingerprint(model):
        log.warning("ignoring int8 graphs in %s: they were made from other weights than the "
                    "checkpoint's (re-export them: python -m shapefam.sketch2pm.int8 --help)",
                    folder)
        return None
    missing = [BRANCH_FILES[b] for b in branches if not (folder / BRANCH_FILES[b]).is_file()]
    if missing:
        log.warning("ignoring int8 graphs in %s: missing %s", folder, ", ".join(missing))
        return None
    return folder


class _Branch(torch.nn.Module):
    """One branch of a network as a graph: image (B, 1, S, S) -> continuous (B, C), or one
    logits tensor per discrete parameter."""

    def __init__(self, model: torch.nn.Module, branch: str):
        super().__init__()
        self.model, self.branch = model, branch

    def forward(self, x):
        out = self.model(x, branches=(self.branch,))
        return out.continuous if self.branch == "regression" else tuple(out.discrete)


class _Calibration:
    """onnxruntime's calibration reader over a (N, 1, S, S) float array, in small batches."""

    def __init__(self, x: np.ndarray, batch: int = 16):
        self._batches = [{"image": x[i:i + batch]} for i in range(0, len(x), batch)]
        self._next = 0

    def get_next(self):
        if self._next == len(self._batches):
            return None
        self._next += 1
        return self._batches[self._next - 1]

    def rewind(self):  # a calibrator that reads the data twice calls it
        self._next = 0


def branch_side(spec, branch: str) -> int:
    """The input side a branch's graph reads: the regression branch's own side (the area
    reduction is done before the graph, in torch, as the network does it: exported, the
    non-integer area resize became index tables of 1.4 MB)."""
    if branch == "regression" and spec.regression_image_size:
        return int(spec.regression_image_size)
    return int(spec.image_size)


def branch_input(x: torch.Tensor, spec, branch: str) -> torch.Tensor:
    side = branch_side(spec, branch)
    if x.shape[-1] == side:
        return x
    return torch.nn.functional.interpolate(x, size=(side, side), mode="area")


def _branches_of(model) -> list[str]:
    spec = model.spec
    return [b for b, present in (("regression", spec.num_continuous > 0),
                                 ("classification", bool(spec.discrete_sizes))) if present]


def export_int8(model: torch.nn.Module, calibration: torch.Tensor, folder: str | os.PathLike
                ) -> Path:
    """Write int8 graphs of ``model`` (each branch) and their manifest into ``folder``.

    ``calibration``: (N, 1, S, S) network inputs (training sketches; 64 are plenty) from which
    the activation ranges are measured. Files are written to a temporary folder and moved into
    place at the end, so an interrupted export leaves the old graphs whole.
    """
    try:
        from onnxruntime.quantization import CalibrationMethod, QuantFormat, QuantType, quantize_static
    except ImportError as exc:
        raise InputError("exporting int8 graphs needs onnxruntime, onnx and onnxscript "
                         "(pip install 'shapefam[int8]')", field="backend") from exc
    from shapefam.nn.blocks import fuse_conv_bn

    s = model.spec.image_size
    if calibration.ndim != 4 or tuple(calibration.shape[1:]) != (1, s, s) or len(calibration) == 0:
        raise InputError(f"calibration inputs must be (N, 1, {s}, {s}), got "
                         f"{tuple(calibration.shape)}", field="calibration")
    folder = Path(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    net = fuse_conv_bn(model).float().eval()
    branches = _branches_of(model)
    with tempfile.TemporaryDirectory(dir=folder.parent, prefix=f".{folder.name}-") as tmp:
        tmp = Path(tmp)
        done = tmp / "out"
        done.mkdir()
        for branch in branches:
            wrapped = _Branch(net, branch).eval()
            n_out = 1 if branch == "regression" else len(model.spec.discrete_sizes)
            float_path = tmp / f"{branch}.float.onnx"
            bx = branch_input(calibration.float(), model.spec, branch).contiguous().numpy()
            example = torch.from_numpy(bx[:2].copy())
            with torch.inference_mode(False), torch.no_grad():
                _quiet_export(wrapped, (example,), str(float_path), dynamo=True,
                              input_names=["image"],
                              output_names=[f"out{i}" for i in range(n_out)],
                              dynamic_shapes=({0: torch.export.Dim("batch", min=1)},),
                              verbose=False)
            q = QUANTIZATION
            # the first convolution stays in float: quantized, it cost the trees classifier
            # 0.5 points of top-1 on 3000 tuning drawings (95.6 -> 95.1 %); kept in float the
            # int8 graph scored 95.8 % at the same speed
            quantize_static(str(float_path), str(done / BRANCH_FILES[branch]),
                            _Calibration(bx), quant_format=QuantFormat.QDQ,
                            per_channel=q["per_channel"],
                            activation_type=getattr(QuantType, q["activation_type"]),
                            weight_type=getattr(QuantType, q["weight_type"]),
                            calibrate_method=getattr(CalibrationMethod, q["calibrate_method"]),
                            nodes_to_exclude=_first_conv(float_path))
        manifest = {"format": FORMAT, "weights_sha256": weights_fingerprint(model),
                    "branches": branches, "image_size": s,
                    "discrete_sizes": list(model.spec.discrete_sizes),
                    "num_continuous": model.spec.num_continuous,
                    "calibration_sketches": int(len(calibration)),
                    "input_sizes": {b: branch_side(model.spec, b) for b in branches},
                    "quantization": dict(QUANTIZATION, format="QDQ", in_float="the first convolution")}
        (done / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n")
        old = tmp / "old"
        if folder.exists():
            folder.rename(old)
        done.rename(folder)
    return folder


def _first_conv(path: Path) -> list[str]:
    import onnx

    graph = onnx.load(str(path), load_external_data=False).graph
    return next(([n.name] for n in graph.node if n.op_type == "Conv"), [])


def _quiet_export(*args, **kwargs) -> None:
    """torch.onnx.export without its progress prints and torchvision notices."""
    import contextlib
    import io
    import warnings

    noisy = logging.getLogger("torch.onnx")
    level = noisy.level
    noisy.setLevel(logging.ERROR)
    try:
        with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            torch.onnx.export(*args, **kwargs)
    finally:
        noisy.setLevel(level)


class Int8Network:
    """Int8 graphs called like the torch network: ``net(x, branches) -> ModelOutput``.

    One onnxruntime session per branch and thread count: the session's thread count is torch's
    at call time, so :class:`~shapefam.sketch2pm.suggest.Suggester`'s ``threads`` holds for both
    backends. Those for the current count are made at once, so a damaged file fails here.
    """

    backend = "int8"

    def __init__(self, folder: str | os.PathLike, spec):
        self.folder = Path(folder)
        self.spec = spec
        manifest = json.loads((self.folder / MANIFEST).read_text())
        self.branches = tuple(manifest["branches"])
        self._sessions: dict = {}
        for branch in self.branches:  # open each graph now: a damaged file fails here, named
            try:
                self._session(branch)
            except Exception as exc:  # onnxruntime raises its own types
                raise InputError(f"cannot load int8 graph ({type(exc).__name__}: "
                                 f"{str(exc).splitlines()[0][:200]})",
                                 path=self.folder / BRANCH_FILES[branch]) from exc

    def _feed(self, x: torch.Tensor, branch: str) -> dict:
        x = branch_input(x.detach().float(), self.spec, branch)
        return {"image": np.ascontiguousarray(x.numpy())}

    def _session(self, branch: str):
        import onnxruntime as ort

        threads = torch.get_num_threads()
        key = (branch, threads)
        if key not in self._sessions:
            opts = ort.SessionOptions()
            opts.intra_op_num_threads = threads
            opts.inter_op_num_threads = 1
            opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
            opts.log_severity_level = 3
            # no busy-waiting between runs: on a 2-core machine onnxruntime's spinning workers
            # took the cores from torch and from the next sketch's preprocessing
            opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
            self._sessions[key] = ort.InferenceSession(str(self.folder / BRANCH_FILES[branch]),
                                                       opts, providers=["CPUExecutionProvider"])
        return self._sessions[key]

    def __call__(self, x: torch.Tensor, branches=("regression", "classification")) -> ModelOutput:
        cont = torch.zeros((x.shape[0], 0))
        disc: list[torch.Tensor] = []
        if "regression" in branches and "regression" in self.branches:
            cont = torch.from_numpy(self._session("regression").run(None, self._feed(x, "regression"))[0])
        if "classification" in branches and "classification" in self.branches:
            disc = [torch.from_numpy(z) for z in
                    self._session("classification").run(None, self._feed(x, "classification"))]
        return ModelOutput(cont, disc)


def resolve_backend(backend: str | None) -> str:
    """The backend a predictor asked for ``backend`` uses, before looking for graphs: the
    ``SHAPEFAM_BACKEND`` setting replaces "auto"."""
    backend = backend or "auto"
    if backend == "auto":
        backend = os.environ.get(BACKEND_ENV, "auto") or "auto"
        where = f"the {BACKEND_ENV} setting"
    else:
        where = "backend"
    if backend not in BACKENDS:
        raise InputError(f"{where} must be one of {', '.join(BACKENDS)}, got {backend!r}",
                         field="backend")
    return backend


# -- command line ----------------------------------------------------------------------------

def calibration_inputs(data_dir: str | os.PathLike, size: int, count: int = 64,
                       seed: int = 0) -> torch.Tensor:
    """``count`` sketches drawn at random from a dataset folder, as network inputs."""
    from shapefam.sketch.shards import SketchDataset
    from shapefam.sketch2pm.train import images_to_input

    ds = SketchDataset(data_dir)
    if len(ds) == 0:
        raise InputError("no sketches to calibrate on", path=data_dir)
    rows = np.sort(np.random.default_rng(seed).choice(len(ds), min(count, len(ds)), replace=False))
    return images_to_input(ds.batch(rows)["images"], size)


def main(argv=None) -> None:
    import argparse

    from shapefam.sketch2pm.suggest import load_network

    ap = argparse.ArgumentParser(
        prog="python -m shapefam.sketch2pm.int8",
        description="Export a sketch2pm checkpoint's int8 graphs into the int8/ folder beside "
                    "it, calibrated on sketches of a dataset folder (use training sketches).")
    ap.add_argument("checkpoint")
    ap.add_argument("--calibration", required=True, help="a dataset folder (e.g. WORK/R/train)")
    ap.add_argument("--count", type=int, default=64, help="calibration sketches (default 64)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    model = load_network(args.checkpoint)
    x = calibration_inputs(args.calibration, model.spec.image_size, args.count)
    out = export_int8(model, x, graphs_dir(args.checkpoint))
    log.info("wrote %s (%s)", out, ", ".join(f"{p.name} {p.stat().st_size / 1e6:.1f} MB"
                                             for p in sorted(out.glob("*.onnx"))))


if __name__ == "__main__":
    main()
