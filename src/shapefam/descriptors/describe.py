"""Learned descriptors of surface points of any mesh (a solver object bound to one network).

    describer = load_describer("runs/chairs/model.pt")
    desc = describer.describe(mesh, points)          # (n, 128) float32

The views are rendered with the settings the network was trained on (stored in its file:
view size, 150 directions, K = 3, distances 0.25 / 0.5 / 0.75, the views' "up"), then pooled
by the network.
"""
from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from shapefam.errors import InputError

log = logging.getLogger(__name__)

__all__ = ["PointDescriber", "load_describer", "shipped_describers", "SHIPPED_DIR"]

SHIPPED_DIR = Path(__file__).resolve().parent.parent / "data" / "models" / "descriptors"


class PointDescriber:
    """A trained :class:`~shapefam.descriptors.network.ViewPoolDescriptor` and its view settings."""

    def __init__(self, model, views: dict, *, family: str | None = None, metrics: dict | None = None):
        self.model = model.eval()
        self.views = dict(views)
        self.family = family
        self.metrics = metrics or {}

    @property
    def dim(self) -> int:
        return self.model.config.out_dim

    def render(self, mesh, points, face_ids=None, *, seed: int = 0, front=None) -> np.ndarray:
        """(n, V, S, S) uint8 local views of ``points`` on ``mesh``, as the network was trained on
        (``front``: normals to keep the cameras in front of, for one-sided surfaces such as scans)."""
        from shapefam.render import local_views

        v = self.views
        imgs = local_views(mesh, points, face_ids, resolution=int(v["image_size"]),
                           num_directions=int(v["num_directions"]), k=int(v["k"]),
                           distances=tuple(v["distances"]), rotations=1, seed=seed,
                           up=v.get("up", "world"), front=front)
        return np.clip(np.rint(imgs * 255.0), 0, 255).astype(np.uint8)

    def describe_views(self, views: np.ndarray, *, batch: int = 64) -> np.ndarray:
        """(n, V, S, S) uint8 views -> (n, dim) float32."""
        from shapefam.descriptors.train import describe_views

        s = int(self.views["image_size"])
        if views.ndim != 4 or views.shape[2:] != (s, s) or views.dtype != np.uint8:
            raise InputError(f"expected (n, views, {s}, {s}) uint8 images, got {views.shape} {views.dtype}",
                             field="views")
        return describe_views(self.model, views, batch=batch)

    def describe(self, mesh, points, face_ids=None, *, seed: int = 0, batch: int = 64, front=None) -> np.ndarray:
        """(n, dim) float32 descriptors of surface points (or face ids) of a mesh (``front``: see
        :meth:`render`)."""
        return self.describe_views(self.render(mesh, points, face_ids, seed=seed, front=front), batch=batch)


def shipped_describers() -> dict[str, Path]:
    """Family name -> the descriptor network shipped for it (``data/models/descriptors/<family>/model.pt``)."""
    if not SHIPPED_DIR.is_dir():
        return {}
    return {p.parent.name: p for p in sorted(SHIPPED_DIR.glob("*/model.pt"))}


def load_describer(path) -> PointDescriber:
    """Read a descriptor network file (``model.pt`` of a training run), or a family name whose
    network ships with the library (:func:`shipped_describers`)."""
    shipped = shipped_describers()
    if isinstance(path, str) and path in shipped:
        path = shipped[path]
    from shapefam.descriptors.network import DescriptorNetConfig, ViewPoolDescriptor
    from shapefam.nn.checkpoint import load_checkpoint

    ck = load_checkpoint(path)
    if ck.get("kind") != "point-descriptor":
        raise InputError(f"not a point-descriptor network (kind {ck.get('kind')!r})", field=str(path))
    model = ViewPoolDescriptor(DescriptorNetConfig(**ck["net"]))
    model.load_state_dict(ck["model"])
    metrics = json.loads(ck["metrics"]) if "metrics" in ck else {}
    return PointDescriber(model, ck["views"], family=ck.get("family"), metrics=metrics)
