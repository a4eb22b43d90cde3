"""View sets: the local views of sampled surface points of a generated collection, on disk.

A view set is a folder with ``config.json`` and one ``<shape>.npz`` per shape holding, for
``points`` area-uniform surface samples and for the family's feature points, the 9 rendered
local views of each point (K = 3 directions x M = 3 distances, :func:`shapefam.render.local_views`
with one rotation; the in-plane rotations are made on the fly by the network) as uint8 images.

Shapes come from the family generators (:func:`shapefam.datasets.families.make_shape`), posed
by ``rotate`` (``"so3"`` by default: the thesis's test protocol applies a random 3D rotation to
every shape, and training on posed shapes teaches the network the same invariance). Each sample
also records its face and barycentric coordinates, so its position on the *unposed* shape (same
seed, same mesh) is known: part-based registration runs on the consistently aligned shapes, as
the thesis's training shapes are, and the exact ground truth uses the same faces.

Each shape file is written atomically when its views are done, so an interrupted build resumes
where it stopped; a folder made with other settings is refused rather than mixed.
"""
from __future__ import annotations

import json
import logging
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from shapefam.errors import InputError
from shapefam.geometry.sampling import points_at, sample_faces
from shapefam.io.atomic import atomic_open

log = logging.getLogger(__name__)

__all__ = ["ViewSetConfig", "ShapeViews", "shape_views", "build_view_set",
           "load_view_set", "view_set_config"]

CONFIG_NAME = "config.json"


@dataclass(frozen=True)
class ViewSetConfig:
    """Settings of a view set.

    Parameters
    ----------
    family : str
        A generated shape family (:data:`shapefam.datasets.families.FAMILIES`).
    points : int
        Surface samples per shape (the thesis: 1024 in training, 256 per test shape).
    image_size : int
        Side of each view (the thesis: 227).
    rotate : str
        Pose of the rendered shapes: ``"so3"``, ``"up"`` or ``"none"``.
    num_directions, k, distances
        Thesis settings of the view selection (150 directions, K = 3, M = 3 distances).
    up : str
        The views' "up" (:func:`shapefam.render.local_views`): ``"centroid"`` (default: towards
        the shape's surface centroid, so a view's roll does not depend on the pose) or
        ``"world"`` (+Y, the thesis's).
    """

    family: str
    points: int = 256
    image_size: int = 48
    rotate: str = "so3"
    num_directions: int = 150
    k: int = 3
    distances: tuple = (0.25, 0.5, 0.75)
    up: str = "centroid"

    def __post_init__(self):
        from shapefam.datasets.families import FAMILIES

        object.__setattr__(self, "distances", tuple(float(d) for d in self.distances))
        if self.family not in FAMILIES:
            raise InputError(f"unknown family {self.family!r}; known: {sorted(FAMILIES)}", field="family")
        for name in ("points", "image_size", "num_directions", "k"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise InputError(f"must be a positive integer, got {value!r}", field=name)
        if self.up not in ("centroid", "world"):
            raise InputError(f"must be 'centroid' or 'world', got {self.up!r}", field="up")
        if self.rotate not in ("so3", "up", "none"):
            raise InputError(f"must be 'so3', 'up' or 'none', got {self.rotate!r}", field="rotate")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["distances"] = list(self.distances)
        return d


@dataclass
class ShapeViews:
    """The views of one shape's sampled points and feature points.

    Attributes
    ----------
    name : str
    seed : int
        Generator seed (``make_shape(family, seed)`` rebuilds the shape).
    faces : (n,) int64 and bary : (n, 3) float64
        Where each sample lies (same on the posed and the unposed shape).
    points : (n, 3) float64
        Sample positions on the posed shape.
    labels : (n,) int64
        Part label of each sample.
    views : (n, V, S, S) uint8
        Local views of the samples (255 = paper).
    feature_valid : (k,) bool
        Which of the family's feature points exist on this shape.
    feature_points : (k, 3) float64
        Feature points on the posed shape (NaN where missing).
    feature_views : (k, V, S, S) uint8
        Their views (zeros where missing).
    diagonal : float
        Bounding-box diagonal of the unposed shape: the yardstick of correspondence errors (as
        in ``benchmarks/floors.py``, so posed and unposed runs share one).
    """

    name: str
    seed: int
    faces: np.ndarray
    bary: np.ndarray
    points: np.ndarray
    labels: np.ndarray
    views: np.ndarray
    feature_valid: np.ndarray
    feature_points: np.ndarray
    feature_views: np.ndarray
    diagonal: float

    def save(self, path: Path) -> None:
        with atomic_open(path, "wb") as fh:
            np.savez(fh, name=np.array(self.name), seed=np.array(self.seed), faces=self.faces,
                     bary=self.bary, points=self.points, labels=self.labels, views=self.views,
                     feature_valid=self.feature_valid, feature_points=self.feature_points,
                     feature_views=self.feature_views, diagonal=np.array(self.diagonal))

    @classmethod
    def load(cls, path: Path) -> "ShapeViews":
        try:
            with np.load(path, allow_pickle=False) as z:
                return cls(str(z["name"]), int(z["seed"]), z["faces"], z["bary"], z["points"],
                           z["labels"], z["views"], z["feature_valid"], z["feature_points"],
                           z["feature_views"], float(z["diagonal"]))
        except (OSError, KeyError, ValueError) as exc:
            raise InputError(f"not a readable view file ({exc})", field=str(path)) from exc


def _views_uint8(mesh, points, faces, config: ViewSetConfig, seed: int, renderer=None) -> np.ndarray:
    from shapefam.render import local_views

    if len(points) == 0:
        s = config.image_size
        return np.zeros((0, config.k * len(config.distances), s, s), np.uint8)
    v = local_views(renderer if renderer is not None else mesh, points, faces,
                    resolution=config.image_size, num_directions=config.num_directions,
                    k=config.k, distances=config.distances, rotations=1, seed=seed, up=config.up)
    return np.clip(np.rint(v * 255.0), 0, 255).astype(np.uint8)


def shape_views(config: ViewSetConfig, seed: int, name: str | None = None) -> ShapeViews:
    """Generate shape ``seed`` of the family, posed, and render its samples' and feature points' views."""
    from shapefam.datasets.families import make_shape
    from shapefam.render.renderer import MeshRenderer
    from trimesh.proximity import closest_point

    shape = make_shape(config.family, int(seed), rotate=config.rotate, name=name)
    # the pose is a rotation about the origin: undo it for the unposed bounding box
    unposed = np.asarray(shape.mesh.vertices) @ np.asarray(shape.metadata["rotation"])
    diagonal = float(np.linalg.norm(np.ptp(unposed, axis=0)))
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 3101]))
    faces, bary = sample_faces(shape.mesh, config.points, rng)
    points = points_at(shape.mesh, faces, bary)
    fp = np.asarray(shape.feature_points, dtype=np.float64)
    valid = np.isfinite(fp).all(axis=1)
    with MeshRenderer(shape.mesh) as renderer:
        views = _views_uint8(shape.mesh, points, faces, config, int(seed), renderer)
        s = config.image_size
        fviews = np.zeros((len(fp), views.shape[1], s, s), np.uint8)
        if valid.any():
            _, _, ffaces = closest_point(shape.mesh, fp[valid])
            fviews[valid] = _views_uint8(shape.mesh, fp[valid], np.asarray(ffaces, np.int64), config,
                                         int(seed), renderer)
    return ShapeViews(shape.name, int(seed), faces, bary, points, shape.labels[faces], views, valid, fp,
                      fviews, diagonal)


def view_set_config(folder) -> ViewSetConfig:
    """The :class:`ViewSetConfig` a view-set folder was made with."""
    path = Path(folder) / CONFIG_NAME
    if not path.is_file():
        raise InputError("not a view set (no config.json)", field=str(folder))
    try:
        d = json.loads(path.read_text())
        d.setdefault("up", "world")  # view sets made before the setting existed
        return ViewSetConfig(**d)
    except (ValueError, TypeError) as exc:
        raise InputError(f"unreadable view-set settings ({exc})", field=str(path)) from exc


def build_view_set(folder, config: ViewSetConfig, seeds: Iterable[int], *,
                   progress: Callable | None = None) -> list[Path]:
    """Render the views of every shape seed into ``folder`` (resumable; see the module docstring).

    Returns the shape files in seed order.
    """
    from shapefam.datasets.families.generate import shape_name

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    cfg_path = folder / CONFIG_NAME
    if cfg_path.exists():
        old = view_set_config(folder)
        if old != config:
            raise InputError(f"the folder holds a view set made with other settings ({old.to_dict()}); "
                             "use a new folder", field=str(folder))
    else:
        with atomic_open(cfg_path, "w", encoding="utf-8") as fh:
            json.dump(config.to_dict(), fh, indent=2)
    seeds = [int(s) for s in seeds]
    paths = [folder / f"{shape_name(config.family, s)}.npz" for s in seeds]
    todo = [(s, p) for s, p in zip(seeds, paths) if not p.exists()]
    if len(todo) < len(seeds):
        log.info("view set %s: %d of %d shapes already rendered", folder, len(seeds) - len(todo), len(seeds))
    it = progress(todo, total=len(todo), desc="views", unit="shape") if progress else todo
    for s, p in it:
        shape_views(config, s, name=p.stem).save(p)
    return paths


def load_view_set(folder, seeds: Iterable[int] | None = None) -> tuple[ViewSetConfig, list[ShapeViews]]:
    """Read a view set (every shape file, or those of ``seeds``, in seed order)."""
    from shapefam.datasets.families.generate import shape_name

    folder = Path(folder)
    config = view_set_config(folder)
    if seeds is None:
        paths = sorted(p for p in folder.glob("*.npz"))
    else:
        paths = [folder / f"{shape_name(config.family, int(s))}.npz" for s in seeds]
        missing = [p.name for p in paths if not p.exists()]
        if missing:
            raise InputError(f"{len(missing)} shapes are not rendered yet (first: {missing[0]})",
                             field=str(folder))
    shapes = [ShapeViews.load(p) for p in paths]
    shapes.sort(key=lambda v: v.seed)
    return config, shapes
