"""On-disk format of a synthetic sketch dataset: sharded ``.npz`` files plus a JSON manifest.

Layout of a dataset folder::

    manifest.json                 see MANIFEST_FORMAT below
    shards/shard-00000.npz        images (N,H,W) uint8 (255 paper, 0 ink)
                                  continuous (N,C) float32 in [0,1], mask (N,C) bool,
                                  discrete (N,R) int64, shape_id (N,) int64, variant (N,) str
    shards/shard-00000.jsonl      one provenance row per sketch: {"shape_id", "variant", "seed",
                                  "params", ...} (whatever the builder records)

``manifest.json``::

    {"format": "shapefam-sketch-dataset/1", "ruleset": str, "ruleset_version": str,
     "space": {...ParameterSpace JSON, opaque here...}, "image_size": int,
     "num_continuous": int, "discrete_sizes": [int, ...], "shard_size": int,
     "num_rows": int, "num_shapes": int, "library_version": str, "metadata": {...},
     "shards": [{"file": "shards/shard-00000.npz", "provenance": "shards/shard-00000.jsonl",
                 "rows": int, "shapes": int, "sha256": hex, "provenance_sha256": hex}, ...]}

Every file is written to a temporary name and renamed into place (``os.replace``); the manifest
is rewritten (atomically) after each shard, so it only ever lists complete shards. All rows of one
shape go into the same shard, so a shape is either wholly in the dataset or not at all; a writer
reopened after a crash knows the finished shape ids and the builder redoes the rest.

``.npz`` files are written uncompressed so :class:`SketchDataset` can memory-map the image
arrays instead of loading them (sketch images are mostly paper; compress a copy for transport).
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from shapefam.errors import InputError, check_array
from shapefam.io.atomic import atomic_open

log = logging.getLogger(__name__)

MANIFEST_FORMAT = "shapefam-sketch-dataset/1"
MANIFEST = "manifest.json"
SHARD_DIR = "shards"
ARRAY_KEYS = ("images", "continuous", "mask", "discrete", "shape_id", "variant")
# manifest fields a reopened writer must agree with
HEADER_KEYS = ("ruleset", "ruleset_version", "image_size", "num_continuous", "discrete_sizes")


# ---------------------------------------------------------------------------------------------
# small file helpers


def sha256_file(path: str | os.PathLike, chunk: int = 1 << 20) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while True:
            block = fh.read(chunk)
            if not block:
                return h.hexdigest()
            h.update(block)


def _atomic_write_bytes(path: Path, write) -> None:
    """Call ``write(fileobj)`` on a temp file beside ``path``, fsync, then rename over ``path``."""
    with atomic_open(path, "wb") as fh:
        write(fh)


def _write_json(path: Path, obj: Any) -> None:
    data = json.dumps(obj, indent=1, sort_keys=False).encode()
    _atomic_write_bytes(path, lambda fh: fh.write(data))


def read_manifest(directory: str | os.PathLike) -> dict:
    """Read and check ``manifest.json`` of a dataset folder (InputError when missing or bad)."""
    path = Path(directory) / MANIFEST
    if not path.is_file():
        raise InputError("not a sketch dataset: manifest.json not found", path=path)
    try:
        manifest = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(f"unreadable manifest ({exc})", path=path) from exc
    if not isinstance(manifest, dict) or manifest.get("format") != MANIFEST_FORMAT:
        raise InputError(f"unknown dataset format (expected {MANIFEST_FORMAT!r})", path=path,
                         field="format")
    for key in HEADER_KEYS + ("shards",):
        if key not in manifest:
            raise InputError("missing field", path=path, field=key)
    return manifest


def _npz_memmap(path: Path, key: str) -> np.ndarray:
    """Memory-map array ``key`` of an uncompressed ``.npz``; load it when it is compressed."""
    with zipfile.ZipFile(path) as zf:
        info = zf.getinfo(f"{key}.npy")
        if info.compress_type != zipfile.ZIP_STORED:
            with zf.open(info) as fh:
                return np.lib.format.read_array(fh, allow_pickle=False)
    with open(path, "rb") as fh:
        fh.seek(info.header_offset)
        local = fh.read(30)
        # local file header: name length at 26, extra length at 28
        name_len = int.from_bytes(local[26:28], "little")
        extra_len = int.from_bytes(local[28:30], "little")
        fh.seek(info.header_offset + 30 + name_len + extra_len)
        version = np.lib.format.read_magic(fh)
        read_header = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                       else np.lib.format.read_array_header_2_0)
        shape, fortran, dtype = read_header(fh)
        offset = fh.tell()
    return np.memmap(path, dtype=dtype, mode="r", offset=offset, shape=shape,
                     order="F" if fortran else "C")


# ---------------------------------------------------------------------------------------------
# writer


class ShardWriter:
    """Append sketches to a dataset folder, one atomic shard at a time; resumable.

    Parameters
    ----------
    directory : path
        Dataset folder (created when absent). When it already holds a manifest, the writer
        reopens it: the header must match, every listed shard is verified (SHA-256) and a shard
        whose file is missing or corrupt is dropped from the manifest (its shapes get redone);
        leftover temp files and shard files the manifest does not list are deleted.
    ruleset, ruleset_version : str
    space : dict
        The rule set's ParameterSpace as JSON (stored as is).
    image_size : int
        Side of the square images.
    num_continuous : int
        C, the number of continuous parameters.
    discrete_sizes : sequence of int
        Number of values of each of the R discrete parameters.
    shard_size : int
        Rows per shard (a shard closes at the first shape boundary at or past this).
    metadata : dict, optional
        Free-form builder settings stored in the manifest (views, variants, seeds ...).

    Use :meth:`add` per sketch (or :meth:`add_shape`), :attr:`done_shape_ids` to skip finished
    shapes after a restart, and :meth:`close` (or a ``with`` block) to write the last shard.
    """

    def __init__(self, directory: str | os.PathLike, *, ruleset: str, ruleset_version: str,
                 space: dict, image_size: int, num_continuous: int,
                 discrete_sizes: Iterable[int], shard_size: int = 1024,
                 metadata: dict | None = None):
        from shapefam import __version__

        self.directory = Path(directory)
        if int(image_size) <= 0 or int(num_continuous) < 0 or int(shard_size) <= 0:
            raise InputError("image_size and shard_size must be positive, num_continuous >= 0")
        header = {
            "ruleset": str(ruleset), "ruleset_version": str(ruleset_version),
            "image_size": int(image_size), "num_continuous": int(num_continuous),
            "discrete_sizes": [int(n) for n in discrete_sizes],
        }
        if any(n < 1 for n in header["discrete_sizes"]):
            raise InputError("every discrete parameter needs at least one value",
                             field="discrete_sizes")
        (self.directory / SHARD_DIR).mkdir(parents=True, exist_ok=True)
        self._buffer: list[dict] = []
        self._buffer_ids: set[int] = set()
        self._done: set[int] = set()
        if (self.directory / MANIFEST).exists():
            self.manifest = read_manifest(self.directory)
            for key, value in header.items():
                if self.manifest[key] != value:
                    raise InputError(f"existing dataset has {key}={self.manifest[key]!r}, writer "
                                     f"was given {value!r}", path=self.directory / MANIFEST,
                                     field=key)
            self._recover()
        else:
            self.manifest = {"format": MANIFEST_FORMAT, **header, "space": space,
                             "shard_size": int(shard_size), "num_rows": 0, "num_shapes": 0,
                             "library_version": __version__, "metadata": metadata or {},
                             "shards": []}
            self._clean_strays()
            _write_json(self.directory / MANIFEST, self.manifest)
        self.shard_size = int(shard_size)

    # -- state -------------------------------------------------------------------------------

    @property
    def done_shape_ids(self) -> frozenset[int]:
        """Shape ids stored in complete shards (skip these when resuming a build)."""
        return frozenset(self._done)

    @property
    def num_rows(self) -> int:
        return int(self.manifest["num_rows"])

    def _recover(self) -> None:
        kept = []
        for entry in self.manifest["shards"]:
            npz = self.directory / entry["file"]
            prov = self.directory / entry["provenance"]
            problem = None
            if not npz.is_file() or not prov.is_file():
                problem = "file missing"
            elif sha256_file(npz) != entry["sha256"] or sha256_file(prov) != entry["provenance_sha256"]:
                problem = "checksum mismatch"
            if problem:
                log.warning("dropping shard %s (%s); its shapes will be redone", entry["file"], problem)
                for p in (npz, prov):
                    if p.exists():
                        p.unlink()
                continue
            ids = _npz_memmap(npz, "shape_id")
            self._done.update(int(i) for i in np.unique(ids))
            kept.append(entry)
        self.manifest["shards"] = kept
        self.manifest["num_rows"] = sum(e["rows"] for e in kept)
        self.manifest["num_shapes"] = len(self._done)
        self._clean_strays()
        _write_json(self.directory / MANIFEST, self.manifest)

    def _clean_strays(self) -> None:
        listed = {Path(e[k]).name for e in self.manifest["shards"] for k in ("file", "provenance")}
        for p in (self.directory / SHARD_DIR).iterdir():
            if p.name not in listed:
                log.warning("removing %s (not part of a complete shard)", p)
                p.unlink()

    # -- writing -----------------------------------------------------------------------------

    def add(self, *, image: np.ndarray, continuous: np.ndarray, mask: np.ndarray,
            discrete: np.ndarray, shape_id: int, variant: str, provenance: dict | None = None) -> None:
        """Buffer one sketch.

        Parameters
        ----------
        image : (S, S) uint8
            255 paper, 0 ink; S = ``image_size``.
        continuous : (C,) float
            Normalized continuous parameters in [0, 1].
        mask : (C,) bool
            Which continuous parameters apply to this shape.
        discrete : (R,) int
            Index of each discrete parameter's value.
        shape_id : int
            Id of the generated shape (all its sketches share it; splits go by it).
        variant : str
            Which drawing of the shape (view, decimation, contraction ...).
        provenance : dict, optional
            JSON-able record to rebuild the sketch (params, seed ...).
        """
        m = self.manifest
        s, c, r = m["image_size"], m["num_continuous"], len(m["discrete_sizes"])
        image = check_array("image", image, shape=(s, s), dtype_kind="u")
        if image.dtype != np.uint8:
            raise InputError(f"expected uint8, got {image.dtype}", field="image")
        cont = check_array("continuous", continuous, shape=(c,), dtype_kind="f", finite=True)
        if c and (cont.min() < 0 or cont.max() > 1):
            raise InputError("continuous parameters must be normalized to [0, 1]", field="continuous")
        msk = check_array("mask", mask, shape=(c,), dtype_kind="b")
        disc = check_array("discrete", discrete, shape=(r,), dtype_kind="iu")
        if r and ((disc < 0).any() or (disc >= np.asarray(m["discrete_sizes"])).any()):
            raise InputError(f"discrete values {disc.tolist()} outside sizes {m['discrete_sizes']}",
                             field="discrete")
        sid = int(shape_id)
        if sid in self._done:
            raise InputError(f"shape {sid} is already stored (skip done_shape_ids when resuming)",
                             field="shape_id")
        if self._buffer and sid not in self._buffer_ids and len(self._buffer) >= self.shard_size:
            self.flush()
        self._buffer.append({"image": image, "continuous": cont.astype(np.float32),
                             "mask": msk, "discrete": disc.astype(np.int64), "shape_id": sid,
                             "variant": str(variant),
                             "provenance": {"shape_id": sid, "variant": str(variant),
                                            **(provenance or {})}})
        self._buffer_ids.add(sid)

    def add_shape(self, shape_id: int, rows: Iterable[dict]) -> None:
        """Add all sketches of one shape; each row holds :meth:`add`'s keyword arguments
        except ``shape_id``."""
        for row in rows:
            self.add(shape_id=shape_id, **row)

    def flush(self) -> None:
        """Write the buffered sketches as one shard and update the manifest (no-op when empty)."""
        if not self._buffer:
            return
        m = self.manifest
        index = 1 + max((int(Path(e["file"]).stem.split("-")[1]) for e in m["shards"]), default=-1)
        stem = f"shard-{index:05d}"
        npz = self.directory / SHARD_DIR / f"{stem}.npz"
        prov = self.directory / SHARD_DIR / f"{stem}.jsonl"
        b = self._buffer
        c, r = m["num_continuous"], len(m["discrete_sizes"])
        arrays = {
            "images": np.stack([x["image"] for x in b]).astype(np.uint8),
            "continuous": np.stack([x["continuous"] for x in b]).reshape(len(b), c).astype(np.float32),
            "mask": np.stack([x["mask"] for x in b]).reshape(len(b), c).astype(bool),
            "discrete": np.stack([x["discrete"] for x in b]).reshape(len(b), r).astype(np.int64),
            "shape_id": np.array([x["shape_id"] for x in b], dtype=np.int64),
            "variant": np.array([x["variant"] for x in b], dtype=str),
        }
        _atomic_write_bytes(npz, lambda fh: np.savez(fh, **arrays))
        lines = "".join(json.dumps(x["provenance"], sort_keys=True) + "\n" for x in b).encode()
        _atomic_write_bytes(prov, lambda fh: fh.write(lines))
        m["shards"].append({"file": f"{SHARD_DIR}/{npz.name}", "provenance": f"{SHARD_DIR}/{prov.name}",
                            "rows": len(b), "shapes": len(self._buffer_ids),
                            "sha256": sha256_file(npz), "provenance_sha256": sha256_file(prov)})
        self._done |= self._buffer_ids
        m["num_rows"] += len(b)
        m["num_shapes"] = len(self._done)
        _write_json(self.directory / MANIFEST, m)
        self._buffer, self._buffer_ids = [], set()

    def close(self) -> None:
        """Write the last (partial) shard."""
        self.flush()

    def __enter__(self) -> "ShardWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        # on an exception keep only complete shapes already flushed: the buffer may hold a
        # half-added shape, and a resumed build redoes it
        if exc_type is None:
            self.close()


# ---------------------------------------------------------------------------------------------
# reader


@dataclass(frozen=True)
class _Shard:
    path: Path
    provenance: Path
    start: int
    rows: int


class SketchDataset:
    """Read a sketch dataset folder; images are memory-mapped, labels held in memory.

    Parameters
    ----------
    directory : path
        Folder with ``manifest.json`` (see the module docstring).
    verify : bool
        Check every shard's SHA-256 against the manifest (reads each file once).

    ``len(ds)`` rows; ``ds[i]`` a dict with ``image`` (S,S) uint8, ``continuous`` (C,) float32,
    ``mask`` (C,) bool, ``discrete`` (R,) int64, ``shape_id`` int, ``variant`` str.
    :meth:`batch` gathers many rows at once; :meth:`split` splits by shape id.
    """

    def __init__(self, directory: str | os.PathLike, *, verify: bool = True):
        self.directory = Path(directory)
        self.manifest = read_manifest(self.directory)
        self._shards: list[_Shard] = []
        self._images: list[np.ndarray] = []
        cols: dict[str, list[np.ndarray]] = {k: [] for k in ARRAY_KEYS if k != "images"}
        start = 0
        s = self.image_size
        for entry in self.manifest["shards"]:
            path = self.directory / entry["file"]
            if not path.is_file():
                raise InputError("shard listed in the manifest is missing", path=path)
            if verify and sha256_file(path) != entry["sha256"]:
                raise InputError("shard is corrupt (SHA-256 differs from the manifest)", path=path)
            arrays = _read_npz_labels(path)
            try:
                images = _npz_memmap(path, "images")
            except Exception as exc:
                raise InputError(f"unreadable images ({type(exc).__name__}: {exc})", path=path) from exc
            n = len(arrays["shape_id"])
            if images.shape != (n, s, s) or n != entry["rows"]:
                raise InputError(f"images have shape {images.shape}, expected ({entry['rows']}, "
                                 f"{s}, {s})", path=path)
            for k in cols:
                cols[k].append(arrays[k])
            self._images.append(images)
            self._shards.append(_Shard(path, self.directory / entry["provenance"], start, n))
            start += n
        c, r = self.num_continuous, len(self.discrete_sizes)
        cat = (lambda k, empty: np.concatenate(cols[k]) if cols[k] else empty)
        self.continuous = cat("continuous", np.zeros((0, c), np.float32))
        self.mask = cat("mask", np.zeros((0, c), bool))
        self.discrete = cat("discrete", np.zeros((0, r), np.int64))
        self.shape_id = cat("shape_id", np.zeros(0, np.int64))
        self.variant = cat("variant", np.zeros(0, str))
        self._starts = np.array([sh.start for sh in self._shards], dtype=np.int64)
        self.indices = np.arange(start, dtype=np.int64)  # rows of this view (a split is a view)

    # -- header ------------------------------------------------------------------------------

    @property
    def image_size(self) -> int:
        return int(self.manifest["image_size"])

    @property
    def num_continuous(self) -> int:
        return int(self.manifest["num_continuous"])

    @property
    def discrete_sizes(self) -> list[int]:
        return [int(n) for n in self.manifest["discrete_sizes"]]

    @property
    def ruleset(self) -> str:
        return str(self.manifest["ruleset"])

    @property
    def space(self) -> dict:
        return self.manifest.get("space", {})

    @property
    def antialias(self) -> bool:
        """Whether the images have grey stroke edges (``preprocess_sketch(antialias=True)``),
        as the build plan in the manifest's metadata says; False where it says nothing."""
        plan = self.manifest.get("metadata", {}).get("plan") or {}
        return bool(plan.get("antialias", False))

    # -- access ------------------------------------------------------------------------------

    def __len__(self) -> int:
        return len(self.indices)

    def _locate(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        shard = np.searchsorted(self._starts, rows, side="right") - 1
        return shard, rows - self._starts[shard]

    def batch(self, positions) -> dict[str, np.ndarray]:
        """Rows at ``positions`` (indices into this view) as stacked arrays (images (B,S,S) uint8)."""
        positions = np.asarray(positions, dtype=np.int64).reshape(-1)
        if positions.size and (positions.min() < -len(self) or positions.max() >= len(self)):
            raise IndexError(f"positions outside 0..{len(self) - 1}")
        rows = self.indices[positions]
        shard, local = self._locate(rows)
        images = np.empty((len(rows), self.image_size, self.image_size), np.uint8)
        for k in np.unique(shard):
            sel = np.nonzero(shard == k)[0]
            order = np.argsort(local[sel])  # read each shard in file order
            images[sel[order]] = self._images[k][local[sel][order]]
        return {"images": images, "continuous": self.continuous[rows], "mask": self.mask[rows],
                "discrete": self.discrete[rows], "shape_id": self.shape_id[rows],
                "variant": self.variant[rows]}

    def __getitem__(self, i: int) -> dict:
        b = self.batch([i])
        return {"image": b["images"][0], "continuous": b["continuous"][0], "mask": b["mask"][0],
                "discrete": b["discrete"][0], "shape_id": int(b["shape_id"][0]),
                "variant": str(b["variant"][0])}

    def provenance(self, i: int) -> dict:
        """The provenance record (params, seed, variant ...) of row ``i`` of this view."""
        row = int(self.indices[i])
        shard, local = self._locate(np.array([row]))
        with open(self._shards[int(shard[0])].provenance) as fh:
            for k, line in enumerate(fh):
                if k == int(local[0]):
                    return json.loads(line)
        raise InputError("provenance file is shorter than its shard",
                         path=self._shards[int(shard[0])].provenance)

    # -- views -------------------------------------------------------------------------------

    def subset(self, positions) -> "SketchDataset":
        """A view on some rows (indices into this view); shares the memory maps."""
        view = object.__new__(SketchDataset)
        view.__dict__.update(self.__dict__)
        view.indices = self.indices[np.asarray(positions, dtype=np.int64)]
        return view

    def split(self, val_fraction: float = 0.2, seed: int = 0) -> tuple["SketchDataset", "SketchDataset"]:
        """Split into (train, val) by shape id: all sketches of a shape land on the same side.

        ``round(val_fraction * n_shapes)`` shapes (at least one when 0 < val_fraction and there
        are two or more shapes) go to validation, chosen with ``numpy.random.default_rng(seed)``.
        """
        if not 0.0 <= val_fraction < 1.0:
            raise InputError(f"val_fraction must be in [0, 1), got {val_fraction}", field="val_fraction")
        ids = self.shape_id[self.indices]
        unique = np.unique(ids)
        n_val = int(round(val_fraction * len(unique)))
        if val_fraction > 0 and len(unique) >= 2:
            n_val = min(max(n_val, 1), len(unique) - 1)
        rng = np.random.default_rng(seed)
        val_ids = rng.choice(unique, size=n_val, replace=False) if n_val else np.zeros(0, np.int64)
        is_val = np.isin(ids, val_ids)
        return self.subset(np.nonzero(~is_val)[0]), self.subset(np.nonzero(is_val)[0])


def _read_npz_labels(path: Path) -> dict[str, np.ndarray]:
    """The small arrays of a shard (everything but images), with InputErrors for damage."""
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in ARRAY_KEYS if k not in z.files]
            if missing:
                raise InputError(f"shard lacks arrays {missing}", path=path)
            return {k: z[k] for k in ARRAY_KEYS if k != "images"}
    except InputError:
        raise
    except Exception as exc:
        raise InputError(f"unreadable shard ({type(exc).__name__}: {exc})", path=path) from exc
