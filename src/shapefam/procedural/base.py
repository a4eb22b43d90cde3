"""The :class:`RuleSet` base class, tagged components, and the rule-set registry.

A rule set turns a parameter set and a seed into a :class:`~shapefam.shape.Shape`. Its
:meth:`RuleSet.generate` returns a list of :class:`Component` (one mesh piece each, tagged with
its *part* and, for repeated pieces, its *symmetry group*); :meth:`RuleSet.build` validates the
parameters, runs ``generate`` with a seeded generator and assembles the pieces into one mesh whose
per-face labels are part ids (``label_names`` = :attr:`RuleSet.parts`) and whose metadata records
``ruleset``, ``version``, ``params``, ``seed`` and ``components`` (part, symmetry group, face range).

Symmetry groups feed the synthetic-sketch variant of thesis 2.3.2: "we detect groups of symmetric
components in the shape, then we uniformly remove half of the components per group",
:func:`remove_half_of_symmetric_groups`.

Registry: :data:`RULESETS` maps names to classes. The built-in modules register themselves on
import through :func:`register_ruleset`; :func:`get_ruleset` imports them on demand and also loads
third-party rule sets from the entry point group ``shapefam.rulesets``.
"""
from __future__ import annotations

import abc
import importlib
import logging
from dataclasses import dataclass
from importlib import metadata as importlib_metadata
from typing import Mapping, Sequence

import numpy as np
import trimesh

from shapefam.errors import InputError
from shapefam.procedural.space import ParameterSpace, Params
from shapefam.shape import Shape

log = logging.getLogger(__name__)

__all__ = ["Component", "ViewSpec", "RuleSet", "RULESETS", "ENTRY_POINT_GROUP", "register_ruleset",
           "get_ruleset", "available_rulesets", "remove_half_of_symmetric_groups", "assemble"]

ENTRY_POINT_GROUP = "shapefam.rulesets"


@dataclass
class Component:
    """One piece of a generated shape.

    Attributes
    ----------
    part : str
        The semantic part (must be one of the rule set's :attr:`RuleSet.parts`).
    vertices : (n, 3) float64
    faces : (m, 3) int64
        Indices into ``vertices``, counter-clockwise seen from outside.
    symmetry_group : str or None
        Pieces with the same group name are repetitions of one another (rods of a wall, legs of
        a base); ``None`` for unique pieces.
    watertight : bool
        Whether this piece is promised to be a closed 2-manifold on its own.
    """

    part: str
    vertices: np.ndarray
    faces: np.ndarray
    symmetry_group: str | None = None
    watertight: bool = True


@dataclass(frozen=True)
class ViewSpec:
    """A view direction for rendering a shape, relative to its bounding box.

    The camera looks at the bounding-box centre from ``azimuth_deg`` around +Y (0 = from +Z,
    90 = from +X) and ``elevation_deg`` above the horizon, far enough to see the whole shape.
    """

    azimuth_deg: float = 0.0
    elevation_deg: float = 20.0
    projection: str = "perspective"

    def direction(self) -> np.ndarray:
        """(3,) float64: unit vector from the target towards the eye."""
        az, el = np.radians(self.azimuth_deg), np.radians(self.elevation_deg)
        return np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])

    def camera(self, vertices, width: int = 256, height: int | None = None, **kw):
        """A :class:`shapefam.render.Camera` that frames ``vertices`` ((n, 3) float) from this view."""
        from shapefam.render.framing import frame_camera

        return frame_camera(vertices, azimuth_deg=self.azimuth_deg, elevation_deg=self.elevation_deg,
                            width=width, height=height, projection=self.projection, **kw)

    def eye_target(self, bounds, fov_y_deg: float = 30.0) -> tuple[np.ndarray, np.ndarray, float]:
        """Eye, target and distance that frame ``bounds`` ((2, 3) float) for a ``fov_y_deg`` camera."""
        b = np.asarray(bounds, dtype=np.float64)
        target = b.mean(axis=0)
        radius = 0.5 * float(np.linalg.norm(b[1] - b[0])) or 1.0
        dist = radius / np.sin(np.radians(fov_y_deg) / 2) * 1.05
        return target + dist * self.direction(), target, dist


def assemble(components: Sequence[Component], parts: Sequence[str]) -> tuple[trimesh.Trimesh, np.ndarray, list[dict]]:
    """Concatenate components into one mesh; faces stay in component order.

    Returns
    -------
    mesh : trimesh.Trimesh
        Not processed (no vertex merging), so face ``i`` of the mesh is exactly the ``i``-th face
        of the concatenation.
    labels : (m,) int64
        Part index of each face.
    records : list of dict
        ``{"part", "symmetry_group", "faces": [start, stop], "watertight"}`` per component.
    """
    part_index = {p: i for i, p in enumerate(parts)}
    verts, faces, labels, records = [], [], [], []
    nv = nf = 0
    for k, c in enumerate(components):
        if c.part not in part_index:
            raise InputError(f"part {c.part!r} is not one of {list(parts)}", field=f"components[{k}]")
        v = np.asarray(c.vertices, dtype=np.float64)
        f = np.asarray(c.faces, dtype=np.int64)
        verts.append(v)
        faces.append(f + nv)
        labels.append(np.full(len(f), part_index[c.part], dtype=np.int64))
        records.append({"part": c.part, "symmetry_group": c.symmetry_group, "faces": [nf, nf + len(f)],
                        "watertight": bool(c.watertight)})
        nv += len(v)
        nf += len(f)
    if not components:
        raise InputError("the rule set produced no components", field="components")
    mesh = trimesh.Trimesh(np.concatenate(verts), np.concatenate(faces), process=False)
    return mesh, np.concatenate(labels), records


class RuleSet(abc.ABC):
    """Base class of procedural rule sets.

    A subclass sets the class attributes and implements :meth:`generate`; everything else
    (validation, seeding, assembly, labels, metadata) is done here.

    Class attributes
    ----------------
    name : str
        Registry name.
    version : str
        Bump when the same parameters and seed would give a different shape.
    dimension : int
        3 for solids, 2 for flat shapes (drawn in the XY plane, z = 0, seen from +Z).
    space : ParameterSpace
    parts : tuple of str
        The label vocabulary (``Shape.label_names``), the same for every shape of the rule set.
    watertight : bool
        Whether every component of every shape is promised to be a closed 2-manifold.
    mirror_sided : tuple of str or None
        ``None``: a mirrored drawing need not be a drawing of the rule set (a mug's handle is on
        one side). A tuple: the rule set's shapes are as likely as their mirror images, and these
        continuous parameters (ranges symmetric about 0) change sign under the mirror; training
        may then augment with mirrored drawings.
    lengths : tuple of str
        Continuous parameters measured in the shape's own length unit: multiplying all of them
        by s builds (nearly) the same shape scaled by s, which a sketch fitted to its square
        cannot show (:func:`shapefam.sketch2pm.identifiability.shape_scale_slice`). Empty when
        the rule set fixes its scale (jewelry: the body is 1 high).
    """

    name: str = ""
    version: str = "1"
    dimension: int = 3
    space: ParameterSpace
    parts: tuple[str, ...] = ()
    watertight: bool = False
    mirror_sided: tuple[str, ...] | None = None
    lengths: tuple[str, ...] = ()

    @abc.abstractmethod
    def generate(self, params: Params, rng: np.random.Generator) -> list[Component]:
        """Build the components for validated ``params``; all randomness must come from ``rng``."""

    def build(self, params: Mapping, seed: int = 0) -> Shape:
        """Build the shape for ``params`` (a complete, valid parameter set) and ``seed``.

        Deterministic: the same parameters, seed and :attr:`version` give an identical mesh.
        """
        p = self.space.validate(params)
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise InputError(f"seed must be a non-negative integer, got {seed!r}", field="seed")
        rng = np.random.default_rng(int(seed))
        components = self.generate(p, rng)
        mesh, labels, records = assemble(components, self.parts)
        return Shape(mesh=mesh, labels=labels, label_names=tuple(self.parts),
                     name=f"{self.name}-{self.space.combination_index(p)}-{int(seed)}",
                     metadata={"ruleset": self.name, "version": self.version, "params": p,
                               "seed": int(seed), "components": records,
                               "rotationally_symmetric": bool(self.is_rotationally_symmetric(p))})

    def is_rotationally_symmetric(self, params: Mapping) -> bool:
        """Whether the shape looks the same from every side around +Y (one sketch view suffices)."""
        return False

    def canonical_views(self, params: Mapping | None = None) -> list[ViewSpec]:
        """The views synthetic sketches are drawn from (thesis 2.3.2).

        2D rule sets: one orthographic front view. 3D, rotationally symmetric about +Y: one side
        view from slightly above (elevation 20 deg). Otherwise three views around the shape.
        """
        if self.dimension == 2:
            return [ViewSpec(0.0, 0.0, "orthographic")]
        if params is not None and self.is_rotationally_symmetric(params):
            return [ViewSpec(0.0, 20.0)]
        return [ViewSpec(0.0, 20.0), ViewSpec(45.0, 20.0), ViewSpec(90.0, 20.0)]

    def sample(self, rng: np.random.Generator | int | None = None, discrete_values: Mapping | None = None) -> Params:
        """Uniform random parameters (see :meth:`ParameterSpace.sample`)."""
        return self.space.sample(rng, discrete_values)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, version={self.version!r})"


def remove_half_of_symmetric_groups(shape: Shape, rng: np.random.Generator | int | None = None) -> Shape:
    """A copy of ``shape`` without half of the components of each symmetry group (thesis 2.3.2).

    In each group of ``n >= 2`` components, ``n // 2`` chosen uniformly at random are removed;
    unique components stay. Labels, the component records (renumbered face ranges) and metadata
    follow; ``metadata["removed_components"]`` lists the indices removed from the original.

    Parameters
    ----------
    shape : Shape
        A mesh built by :meth:`RuleSet.build` (needs ``metadata["components"]``).
    rng : numpy.random.Generator or int
    """
    records = shape.metadata.get("components") if isinstance(shape.metadata, dict) else None
    if not shape.is_mesh or records is None:
        raise InputError("needs a mesh built by a rule set (metadata['components'])", field="shape")
    rng = np.random.default_rng(rng)
    groups: dict[str, list[int]] = {}
    for i, r in enumerate(records):
        if r.get("symmetry_group") is not None:
            groups.setdefault(r["symmetry_group"], []).append(i)
    removed: set[int] = set()
    for g in sorted(groups):
        members = groups[g]
        if len(members) >= 2:
            removed.update(int(i) for i in rng.choice(members, size=len(members) // 2, replace=False))
    keep_faces, new_records, start = [], [], 0
    for i, r in enumerate(records):
        if i in removed:
            continue
        a, b = r["faces"]
        keep_faces.append(np.arange(a, b))
        new_records.append({**r, "faces": [start, start + (b - a)]})
        start += b - a
    faces_idx = np.concatenate(keep_faces) if keep_faces else np.zeros(0, dtype=np.int64)
    old_faces = np.asarray(shape.mesh.faces)[faces_idx]
    used, inverse = np.unique(old_faces.reshape(-1), return_inverse=True)
    mesh = trimesh.Trimesh(np.asarray(shape.mesh.vertices)[used], inverse.reshape(-1, 3), process=False)
    labels = None if shape.labels is None else shape.labels[faces_idx]
    meta = dict(shape.metadata)
    meta["components"] = new_records
    meta["removed_components"] = sorted(removed)
    return Shape(mesh=mesh, labels=labels, label_names=shape.label_names, name=shape.name + "-half",
                 metadata=meta)


# --------------------------------------------------------------------------- registry
RULESETS: dict[str, type[RuleSet]] = {}

# Built-in rule sets: name -> module that registers it on import (explicit, no import magic).
_BUILTIN_MODULES: dict[str, str] = {
    "containers": "shapefam.procedural.containers",
    "jewelry": "shapefam.procedural.jewelry",
    "trees": "shapefam.procedural.trees",
}
_entry_points_loaded = False


def register_ruleset(cls: type[RuleSet]) -> type[RuleSet]:
    """Class decorator: add a :class:`RuleSet` subclass to :data:`RULESETS` under ``cls.name``."""
    if not (isinstance(cls, type) and issubclass(cls, RuleSet)):
        raise InputError(f"expected a RuleSet subclass, got {cls!r}", field="ruleset")
    if not cls.name:
        raise InputError(f"{cls.__name__} has no name", field="ruleset")
    if not isinstance(getattr(cls, "space", None), ParameterSpace):
        raise InputError(f"{cls.__name__}.space must be a ParameterSpace", field="ruleset")
    if cls.dimension not in (2, 3):
        raise InputError(f"{cls.__name__}.dimension must be 2 or 3, got {cls.dimension}", field="ruleset")
    old = RULESETS.get(cls.name)
    if old is not None and old is not cls and (old.__module__, old.__qualname__) != (cls.__module__, cls.__qualname__):
        raise InputError(f"a rule set named {cls.name!r} is already registered ({old.__module__}.{old.__qualname__})",
                         field="ruleset")
    RULESETS[cls.name] = cls
    return cls


def _load_builtins(names: Sequence[str] | None = None) -> None:
    for name in (_BUILTIN_MODULES if names is None else names):
        module = _BUILTIN_MODULES[name]
        if name in RULESETS:
            continue
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name != module:  # a real missing dependency, not an unwritten module
                raise


def _load_entry_points() -> None:
    global _entry_points_loaded
    if _entry_points_loaded:
        return
    _entry_points_loaded = True
    for ep in importlib_metadata.entry_points(group=ENTRY_POINT_GROUP):
        if ep.name in RULESETS:
            continue
        try:
            obj = ep.load()
        except Exception as exc:  # a broken plug-in must not break the built-ins
            log.warning("cannot load rule set entry point %s = %s: %s", ep.name, ep.value, exc)
            continue
        cls = obj if isinstance(obj, type) else type(obj)
        if not issubclass(cls, RuleSet):
            log.warning("entry point %s = %s is not a RuleSet subclass; ignored", ep.name, ep.value)
            continue
        if cls.name != ep.name:
            log.warning("entry point %s names rule set %r; registering it as %r", ep.name, cls.name, ep.name)
        RULESETS[ep.name] = cls


def available_rulesets() -> list[str]:
    """Sorted names of all rule sets: built-in, registered in-process and from entry points."""
    _load_builtins()
    _load_entry_points()
    return sorted(RULESETS)


def get_ruleset(name: str) -> RuleSet:
    """A fresh instance of the rule set ``name``; :class:`InputError` listing the choices if unknown."""
    if name not in RULESETS:
        if name in _BUILTIN_MODULES:
            _load_builtins([name])
        if name not in RULESETS:
            _load_entry_points()
    if name not in RULESETS:
        raise InputError(f"unknown rule set {name!r}; available: {', '.join(available_rulesets()) or 'none'}",
                         field="ruleset")
    return RULESETS[name]()
