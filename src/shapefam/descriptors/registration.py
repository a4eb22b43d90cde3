"""Part-based non-rigid registration of two consistently segmented shapes (thesis 3.1.4, Eq. 3.1).

For every label ``l`` present on both shapes A and B, the surface samples of A's part ``P_A^l``
are first mapped by an affine ``T_l`` that carries A's part oriented bounding box onto B's, then
moved by per-point offsets ``o(a)`` minimising

    sum_a ||T_l(a) + o(a) - c(a)||^2 + w * sum_{(a, a') in E} ||o(a) - o(a')||^2

where ``c(a)`` is the closest sample of ``P_B^l`` to the current deformed position and ``E`` the
symmetrised k-nearest-neighbour graph of ``P_A^l``. For fixed ``c`` this is the sparse linear
system ``(I + w L) o = c - T_l(a)`` (``L`` the graph Laplacian); the matrix does not change over
the ICP iterations, so it is factorised once per part and direction and only re-solved. B is
deformed towards A the same way (the two directions of Eq. 3.1 do not interact). The final
deformed positions give dense correspondences: each sample is matched to the closest sample of
the other shape's part with the same label.

Where this differs from the thesis text, and why (numbers: ``benchmarks/registration.py``):

* Initial affine: PCA axes have an order/sign ambiguity, and nearly equal eigenvalues (a square
  seat, four legs sharing one label) make them arbitrary. The candidates are therefore the PCA
  boxes *and* the world-axis-aligned boxes of both parts, each under the 24 proper axis
  assignments; the candidate whose mapped A part has the lowest symmetric chamfer distance to
  B's part wins, except that candidates within ``tie_tolerance`` of the best (relative) count as
  tied and the one whose rotation is closest to the identity is taken. On the consistently
  aligned, upright generated families a strong prior toward the identity is what works: with
  the thesis-like "near tie" margin of 10 % a rotated or flipped fit with a slightly lower
  chamfer wins for chair backs (ladder vs panel), airplane wings and tails and lamp arms, and
  mean errors grow (chairs 0.008 -> 0.030, airplanes 0.018 -> 0.046, lamps 0.041 -> 0.063);
  the default 4 (a rotated fit must have under 1/5 of the unrotated one's chamfer) matches a
  pure identity prior there. For collections that are *not* aligned use a small value (0.1):
  on shapes rotated at random about +y it is clearly better (airplanes median 0.02 vs 0.11).
* Smoothness: the thesis weight 1 (per edge of the symmetrised 6-NN graph) is kept; on the
  generated families w in 1..3 gives the lowest errors and w >= 10 higher ones (chairs mean
  0.008 at w = 1, 0.012 at w = 30), presumably because a stiffer field conforms less to the other
  surface. A stiffness annealing option (``anneal``: start at ``w * anneal`` and decrease)
  exists but measured no gain, so it is off. The ICP stage itself is a modest gain over the
  initial affine maps alone (``iterations=0``), largest on tables and chairs.
* Points: 4000 per shape by default instead of the thesis' 10 000; 10 000 measured no better on
  the generated families and costs about 2.5x the time.
* Sampling: area-uniform within each part, but every labelled part gets at least
  ``MIN_PART_POINTS`` samples so a small part (a propeller, a bulb) is never left without any;
  the total is therefore about ``points``. Both shapes are sampled with the same random stream,
  so a shape registered with itself gets identical samples and the identity registration.
* Queries (:func:`registration_predictor`): the default reads the correspondence off the
  B-towards-A deformation, inverted to first order (query minus the interpolated offset of B's
  samples that land near it), then snapped to B's part surface. This is better than moving the
  query with A's own deformation (``direction="forward"``, the literal reading): A's energy only
  pulls A onto B, so regions of B that A's mapped part does not reach (a wing tip beyond the
  affinely mapped tip, the corners of a rectangular top against a round one) are never
  predicted, whereas every sample of B finds its place on A. Offsets are interpolated (inverse
  distance over a few samples), not copied from one sample, to avoid the sample-spacing
  quantisation.
"""
from __future__ import annotations

import inspect
import itertools
import logging
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu
from scipy.spatial import cKDTree

from shapefam.errors import InputError, check_array
from shapefam.shape import Shape

log = logging.getLogger(__name__)

DEFAULT_POINTS = 4000
DEFAULT_NEIGHBOURS = 6
DEFAULT_SMOOTHNESS = 1.0
DEFAULT_ITERATIONS = 20
DEFAULT_ANNEAL = 1.0
DEFAULT_TIE_TOLERANCE = 4.0
MIN_PART_POINTS = 16
_CHAMFER_POINTS = 400   # samples per part used to score the candidate affine maps
_DEGENERATE = 1e-6      # an OBB half-extent below this fraction of the largest one counts as zero


@dataclass(frozen=True, eq=False)
class PartRegistration:
    """Result of :func:`register_parts`: samples of both shapes, their deformations and matches.

    Attributes
    ----------
    points_a : (n, 3) float
        Surface samples of A.
    labels_a : (n,) int
        Label of the face each sample of A lies on.
    faces_a : (n,) int
        Face index of each sample of A.
    points_b, labels_b, faces_b : (m, 3) float, (m,) int, (m,) int
        The same for B.
    offsets_a : (n, 3) float
        Total displacement of each sample of A towards B, affine part included: the deformed
        position is ``points_a + offsets_a`` (:attr:`deformed_a`). NaN rows for samples whose
        label is not on B.
    offsets_b : (m, 3) float
        The same for B deformed towards A.
    match_ab : (n,) int
        Index into ``points_b`` of the sample of B with the same label closest to A's deformed
        sample; -1 where the label is absent on B.
    match_ba : (m,) int
        Index into ``points_a``, the same for B's samples; -1 where the label is absent on A.
    transforms_ab, transforms_ba : dict of int -> (4, 4) float
        The initial affine map of each shared label, A's part onto B's and B's onto A's.
    labels : tuple of int
        The labels registered (present on both shapes).
    """

    points_a: np.ndarray
    labels_a: np.ndarray
    faces_a: np.ndarray
    points_b: np.ndarray
    labels_b: np.ndarray
    faces_b: np.ndarray
    offsets_a: np.ndarray
    offsets_b: np.ndarray
    match_ab: np.ndarray
    match_ba: np.ndarray
    transforms_ab: dict = field(default_factory=dict)
    transforms_ba: dict = field(default_factory=dict)
    labels: tuple = ()

    @property
    def deformed_a(self) -> np.ndarray:
        """(n, 3) float: A's samples after deformation towards B (NaN where unmatched)."""
        return self.points_a + self.offsets_a

    @property
    def deformed_b(self) -> np.ndarray:
        """(m, 3) float: B's samples after deformation towards A (NaN where unmatched)."""
        return self.points_b + self.offsets_b

    def mutual_pairs(self, tolerance: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Consistent correspondences: pairs whose forward and backward matches agree.

        A pair ``(i, match_ab[i])`` is kept when B's sample maps back (``match_ba``) to a sample
        of A no farther from ``points_a[i]`` than ``tolerance`` times the bounding-box diagonal
        of A's samples; with ``tolerance=0`` only strictly mutual matches are kept.

        Parameters
        ----------
        tolerance : float
            >= 0, a fraction of the bounding-box diagonal of A's samples.

        Returns
        -------
        ia : (p,) int
            Indices into ``points_a``.
        ib : (p,) int
            Indices into ``points_b``; ``(points_a[ia], points_b[ib])`` are the pairs.
        """
        tol = float(tolerance)
        if not np.isfinite(tol) or tol < 0:
            raise InputError(f"must be a finite number >= 0, got {tolerance!r}", field="tolerance")
        ia = np.flatnonzero(self.match_ab >= 0)
        ib = self.match_ab[ia]
        back = self.match_ba[ib]
        if tol == 0:
            keep = back == ia
        else:
            diag = float(np.linalg.norm(np.ptp(self.points_a, axis=0))) if len(self.points_a) else 0.0
            keep = back >= 0
            keep[keep] = np.linalg.norm(self.points_a[back[keep]] - self.points_a[ia[keep]],
                                        axis=1) <= tol * diag
        return ia[keep], ib[keep]


# ------------------------------------------------------------------------------ input

def _check_shape(shape, name: str) -> Shape:
    if not isinstance(shape, Shape):
        raise InputError(f"expected a Shape, got {type(shape).__name__}", field=name)
    if shape.mesh is None:
        raise InputError("has no mesh (part registration samples a labelled surface)", field=f"{name}.mesh")
    if shape.labels is None:
        raise InputError("has no per-face labels (part registration needs a segmentation)",
                         field=f"{name}.labels")
    if len(shape.mesh.faces) == 0 or not float(shape.mesh.area) > 0:
        raise InputError("mesh has no faces with positive area", field=f"{name}.mesh")
    return shape


def _positive_int(value, name: str, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise InputError(f"must be an integer >= {minimum}, got {value!r}", field=name)
    return int(value)


def _nonnegative(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"must be a number, got {value!r}", field=name) from None
    if not np.isfinite(v) or v < 0:
        raise InputError(f"must be a finite number >= 0, got {value!r}", field=name)
    return v


def _rng(seed) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise InputError(f"must be an int or a numpy Generator, got {type(seed).__name__}", field="seed")
    return np.random.default_rng(int(seed))


# ------------------------------------------------------------------------------ sampling

def sample_labelled_surface(shape: Shape, count: int, rng: np.random.Generator, *,
                            min_part_points: int = MIN_PART_POINTS):
    """Area-uniform samples of each labelled part of a mesh, tagged with their face labels.

    Each label (``-1`` included) gets ``round(count * its area share)`` samples, at least
    ``min_part_points`` for a label with positive area; within a label samples are uniform
    over the area (Osada et al. 2002 barycentric sampling).

    Parameters
    ----------
    shape : Shape
        A mesh with per-face ``labels``.
    count : int
        About how many samples in all.
    rng : numpy.random.Generator
    min_part_points : int

    Returns
    -------
    points : (n, 3) float
    labels : (n,) int
    faces : (n,) int
    """
    v = np.asarray(shape.mesh.vertices, dtype=np.float64)
    tri = v[np.asarray(shape.mesh.faces)]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    total = float(area.sum())
    if not np.isfinite(total) or total <= 0:
        raise InputError("mesh has zero surface area", field="mesh")
    faces = []
    for lab in np.unique(shape.labels):
        fid = np.flatnonzero(shape.labels == lab)
        a = area[fid]
        s = float(a.sum())
        if s <= 0:
            continue
        k = max(int(min_part_points), int(round(count * s / total)))
        faces.append(fid[rng.choice(len(fid), size=k, p=a / s)])
    face = np.concatenate(faces)
    r1, r2 = rng.random(len(face)), rng.random(len(face))
    s = np.sqrt(r1)
    t = tri[face]
    pts = (1 - s)[:, None] * t[:, 0] + (s * (1 - r2))[:, None] * t[:, 1] + (s * r2)[:, None] * t[:, 2]
    return pts, shape.labels[face].astype(np.int64), face.astype(np.int64)


# ------------------------------------------------------------------------------ initial affine

def _proper_assignments() -> list[np.ndarray]:
    """The 24 signed permutation matrices with determinant +1."""
    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            m = np.zeros((3, 3))
            m[np.arange(3), perm] = signs
            if np.linalg.det(m) > 0:
                out.append(m)
    return out


_ASSIGNMENTS = _proper_assignments()


def _boxes(points: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Candidate oriented boxes ``(centre, axes (3, 3) columns, half extents)``: PCA, then world."""
    boxes = []
    if len(points) >= 4:
        x = points - points.mean(axis=0)
        _, vecs = np.linalg.eigh(x.T @ x)
        u = vecs[:, ::-1].copy()            # largest variance first
        if np.linalg.det(u) < 0:
            u[:, 2] *= -1                   # a proper rotation, so proper assignments stay proper
        boxes.append(u)
    boxes.append(np.eye(3))
    out = []
    for u in boxes:
        proj = points @ u
        lo, hi = proj.min(axis=0), proj.max(axis=0)
        out.append((u @ (0.5 * (lo + hi)), u, 0.5 * (hi - lo)))
    return out


def _box_map(src, dst, s: np.ndarray) -> np.ndarray:
    """(4, 4) affine carrying box ``src`` onto box ``dst`` with axis assignment ``s`` (dst <- src).

    ``s[i, j] = +-1`` sends source axis j to destination axis i. A degenerate (flat) source
    extent keeps unit scale along it instead of dividing by zero.
    """
    c_s, u_s, h_s = src
    c_d, u_d, h_d = dst
    j = np.argmax(np.abs(s), axis=1)        # source axis feeding each destination axis
    hs = h_s[j]
    flat = hs <= _DEGENERATE * max(float(h_s.max()), 1e-300)
    scale = np.where(flat, 1.0, h_d / np.where(flat, 1.0, hs))
    lin = u_d @ np.diag(scale) @ s @ u_s.T
    m = np.eye(4)
    m[:3, :3] = lin
    m[:3, 3] = c_d - lin @ c_s
    return m


def _apply(m: np.ndarray, x: np.ndarray) -> np.ndarray:
    return x @ m[:3, :3].T + m[:3, 3]


def _subsample(x: np.ndarray, k: int) -> np.ndarray:
    # Samples are already random, so an even stride is a deterministic random subset.
    return x if len(x) <= k else x[np.linspace(0, len(x) - 1, k).astype(np.int64)]


def initial_affine(points_a: np.ndarray, points_b: np.ndarray, *, tie_tolerance: float = DEFAULT_TIE_TOLERANCE):
    """The affine maps between two parts' oriented bounding boxes, A onto B and B onto A.

    Candidates are the PCA and the world-axis boxes of both parts under each of the 24 proper
    axis assignments; the one whose mapped A has the lowest symmetric chamfer distance to B wins,
    near ties (``chamfer <= best + tie_tolerance * (best + 0.01 * part size)``) resolved toward
    the smallest rotation. The B-onto-A map uses the same boxes and the transposed assignment
    (the inverse where no extent is degenerate).

    Parameters
    ----------
    points_a : (n, 3) float
    points_b : (m, 3) float
        n, m >= 1.
    tie_tolerance : float

    Returns
    -------
    ab : (4, 4) float
    ba : (4, 4) float
    """
    if len(points_a) < 4 or len(points_b) < 4:
        # Too few points for axes: translate centroid onto centroid.
        ab = np.eye(4)
        ab[:3, 3] = points_b.mean(axis=0) - points_a.mean(axis=0)
        ba = np.eye(4)
        ba[:3, 3] = -ab[:3, 3]
        return ab, ba
    sa, sb = _subsample(points_a, _CHAMFER_POINTS), _subsample(points_b, _CHAMFER_POINTS)
    tree_b = cKDTree(sb)
    best = []
    for box_a, box_b in zip(_boxes(points_a), _boxes(points_b)):   # PCA with PCA, world with world
        for s in _ASSIGNMENTS:
            m = _box_map(box_a, box_b, s)
            ma = _apply(m, sa)
            d_ab = tree_b.query(ma)[0].mean()
            d_ba = cKDTree(ma).query(sb)[0].mean()
            rot = box_b[1] @ s @ box_a[1].T
            best.append((d_ab + d_ba, float(np.linalg.norm(rot - np.eye(3))), m, box_a, box_b, s))
    size = float(np.linalg.norm(np.ptp(sb, axis=0)))
    lowest = min(c[0] for c in best)
    near = [c for c in best if c[0] <= lowest + tie_tolerance * (lowest + 0.01 * size)]
    chosen = min(near, key=lambda c: (c[1], c[0]))
    _, _, ab, box_a, box_b, s = chosen
    return ab, _box_map(box_b, box_a, s.T)


# ------------------------------------------------------------------------------ offsets

def _laplacian(points: np.ndarray, neighbours: int) -> sp.csr_matrix:
    """Graph Laplacian of the symmetrised k-nearest-neighbour graph, unit edge weights."""
    n = len(points)
    k = min(neighbours, n - 1)
    _, nb = cKDTree(points).query(points, k + 1)
    rows = np.repeat(np.arange(n), k)
    cols = nb[:, 1:].ravel()
    adj = sp.coo_matrix((np.ones(rows.size), (rows, cols)), shape=(n, n)).tocsr()
    adj = ((adj + adj.T) > 0).astype(np.float64)
    return (sp.diags(np.asarray(adj.sum(axis=1)).ravel()) - adj).tocsr()


def _stiffness_schedule(smoothness: float, anneal: float, iterations: int) -> list[float]:
    """Per-iteration smoothness weights: ``smoothness * anneal`` down to ``smoothness``.

    The first half of the iterations anneal over four geometric levels; the rest use the final
    weight, so the factorisations stay few (one per distinct level).
    """
    if anneal <= 1 or smoothness == 0 or iterations < 2:
        return [smoothness] * iterations
    levels = smoothness * anneal ** np.linspace(1, 0, 4)[:-1]
    ramp = max(1, iterations // 2)
    sched = [float(levels[min(len(levels) - 1, i * len(levels) // ramp)]) for i in range(ramp)]
    return sched + [smoothness] * (iterations - ramp)


def deform_part(source: np.ndarray, start: np.ndarray, target: np.ndarray, *, neighbours: int,
                smoothness: float, iterations: int, anneal: float = DEFAULT_ANNEAL,
                tolerance: float = 1e-4) -> tuple[np.ndarray, int]:
    """Smooth offsets moving ``start`` (the affinely mapped ``source``) onto ``target`` by ICP.

    Minimises ``sum ||start + o - c||^2 + w sum_edges ||o_i - o_j||^2`` with ``c`` the closest
    target points, re-found each iteration; the neighbourhood graph is built on ``source`` (the
    part before the affine map, whose anisotropic scaling would distort neighbourhoods).

    Parameters
    ----------
    source : (n, 3) float
        The part's samples as sampled (defines the neighbourhood graph).
    start : (n, 3) float
        The same samples after the initial affine map.
    target : (m, 3) float
        The other shape's part samples, m >= 1.
    neighbours, smoothness, iterations, anneal : see :func:`register_parts`
    tolerance : float
        Stop when the mean offset change falls below this fraction of the target's size.

    Returns
    -------
    offsets : (n, 3) float
        Deformed positions are ``start + offsets``.
    iterations : int
        ICP iterations run.
    """
    n = len(start)
    tree = cKDTree(target)
    offsets = np.zeros_like(start)
    if n == 0 or iterations == 0:
        return offsets, 0
    lap = _laplacian(source, neighbours) if n > 1 else sp.csr_matrix((n, n))
    eye = sp.identity(n, format="csc")
    solvers = {}
    scale = float(np.linalg.norm(np.ptp(target, axis=0))) or 1.0
    run = 0
    sched = _stiffness_schedule(smoothness, anneal, iterations)
    for it, w in enumerate(sched):
        if w not in solvers:
            # constant over the iterations at this stiffness: factorise once, re-solve per rhs
            solvers[w] = splu((eye + w * lap).tocsc()).solve
        _, j = tree.query(start + offsets)
        new = solvers[w](np.ascontiguousarray(target[j] - start))
        change = float(np.linalg.norm(new - offsets, axis=1).mean())
        offsets = new
        run = it + 1
        # only stop once the final stiffness is reached: annealing changes the fixed point
        if w == sched[-1] and change < tolerance * scale:
            break
    return offsets, run


# ------------------------------------------------------------------------------ main entry

def register_parts(shape_a: Shape, shape_b: Shape, *, points: int = DEFAULT_POINTS,
                   neighbours: int = DEFAULT_NEIGHBOURS, smoothness: float = DEFAULT_SMOOTHNESS,
                   iterations: int = DEFAULT_ITERATIONS, anneal: float = DEFAULT_ANNEAL,
                   tie_tolerance: float = DEFAULT_TIE_TOLERANCE, seed=0) -> PartRegistration:
    """Non-rigidly align every pair of same-label parts of two segmented meshes (Eq. 3.1).

    Parameters
    ----------
    shape_a, shape_b : Shape
        Meshes with per-face ``labels`` from one label vocabulary (``-1`` = unlabelled, never
        registered). Labels on one shape only get no correspondences.
    points : int
        About how many surface samples per shape (the thesis uses 10 000).
    neighbours : int
        k of the k-nearest-neighbour smoothness graph (thesis: 6).
    smoothness : float
        Final weight ``w`` of the smoothness term, >= 0 (per edge of the symmetrised graph).
    iterations : int
        Maximum ICP iterations per part and direction; 0 keeps the initial affine maps only.
    anneal : float
        >= 1: the first iterations use ``smoothness * anneal`` falling to ``smoothness``
        (1 disables annealing).
    tie_tolerance : float
        Relative chamfer margin within which initial affine candidates count as tied (then the
        smallest rotation wins).
    seed : int or numpy.random.Generator
        Randomness of the surface sampling.

    Returns
    -------
    PartRegistration
    """
    shape_a = _check_shape(shape_a, "shape_a")
    shape_b = _check_shape(shape_b, "shape_b")
    points = _positive_int(points, "points")
    neighbours = _positive_int(neighbours, "neighbours")
    iterations = _positive_int(iterations, "iterations", minimum=0)
    smoothness = _nonnegative(smoothness, "smoothness")
    anneal = _nonnegative(anneal, "anneal")
    if anneal < 1:
        raise InputError(f"must be >= 1, got {anneal!r}", field="anneal")
    tie_tolerance = _nonnegative(tie_tolerance, "tie_tolerance")
    rng = _rng(seed)
    # One stream for both shapes: identical meshes get identical samples.
    state = int(rng.integers(0, 2 ** 63 - 1))
    pa, la, fa = sample_labelled_surface(shape_a, points, np.random.default_rng(state))
    pb, lb, fb = sample_labelled_surface(shape_b, points, np.random.default_rng(state))

    off_a = np.full_like(pa, np.nan)
    off_b = np.full_like(pb, np.nan)
    match_ab = np.full(len(pa), -1, dtype=np.int64)
    match_ba = np.full(len(pb), -1, dtype=np.int64)
    t_ab, t_ba = {}, {}
    shared = sorted((set(np.unique(la)) & set(np.unique(lb))) - {-1})
    settings = dict(neighbours=neighbours, smoothness=smoothness, iterations=iterations, anneal=anneal)
    for lab in shared:
        ia, ib = np.flatnonzero(la == lab), np.flatnonzero(lb == lab)
        xa, xb = pa[ia], pb[ib]
        m_ab, m_ba = initial_affine(xa, xb, tie_tolerance=tie_tolerance)
        t_ab[int(lab)], t_ba[int(lab)] = m_ab, m_ba
        sa, sb = _apply(m_ab, xa), _apply(m_ba, xb)
        oa, na = deform_part(xa, sa, xb, **settings)
        ob, nb = deform_part(xb, sb, xa, **settings)
        da, db = sa + oa, sb + ob
        off_a[ia], off_b[ib] = da - xa, db - xb
        match_ab[ia] = ib[cKDTree(xb).query(da)[1]]
        match_ba[ib] = ia[cKDTree(xa).query(db)[1]]
        log.debug("label %d: %d/%d samples, ICP %d/%d iterations", lab, len(ia), len(ib), na, nb)
    only = sorted((set(np.unique(la)) ^ set(np.unique(lb))) - {-1})
    if only:
        log.debug("labels on one shape only (no correspondences): %s", only)
    return PartRegistration(points_a=pa, labels_a=la, faces_a=fa, points_b=pb, labels_b=lb, faces_b=fb,
                            offsets_a=off_a, offsets_b=off_b, match_ab=match_ab, match_ba=match_ba,
                            transforms_ab=t_ab, transforms_ba=t_ba, labels=tuple(int(x) for x in shared))


# ------------------------------------------------------------------------------ predictor

def _part_mesh(shape: Shape, label: int):
    import trimesh

    return trimesh.Trimesh(np.asarray(shape.mesh.vertices), np.asarray(shape.mesh.faces)[shape.labels == label],
                           process=False)


def _idw(sites: np.ndarray, values: np.ndarray, query: np.ndarray, k: int) -> np.ndarray:
    """(q, 3): inverse-distance mean of ``values`` at the ``k`` sites nearest each query."""
    k = min(k, len(sites))
    d, j = cKDTree(sites).query(query, k)
    d, j = d.reshape(len(query), k), j.reshape(len(query), k)
    scale = float(np.linalg.norm(np.ptp(sites, axis=0))) or 1.0
    w = 1.0 / np.maximum(d, 1e-9 * scale)
    return np.einsum("qk,qkc->qc", w, values[j]) / w.sum(axis=1, keepdims=True)


def registration_predictor(*, query_neighbours: int = 4, label_tolerance: float = 1e-3,
                           direction: str = "backward", **settings):
    """A correspondence method for :func:`shapefam.eval.correspondence.collection_correspondence_errors`.

    ``predict(shape_a, shape_b, points_a)`` registers the pair with :func:`register_parts`
    (``settings``; the last pair is cached), then for each query point of A:

    1. its label is the shared label whose part of A is closest to the query, accepted when no
       farther than ``label_tolerance`` times A's bounding-box diagonal beyond the closest face
       of any label (so a point on a seam between two parts picks the one B also has);
    2. it is carried towards B: ``"backward"`` (default) subtracts the inverse-distance mean
       offset of the ``query_neighbours`` samples of B (that label) whose B-towards-A deformed
       positions are nearest the query, i.e. inverts B's deformation; ``"forward"`` adds the
       mean offset of its nearest samples of A, i.e. applies A's deformation; ``"both"`` averages
       the two positions;
    3. the prediction is the closest point of B's part surface with that label.

    Rows are NaN where the query is on a part B does not have.

    Parameters
    ----------
    query_neighbours : int
        >= 1 samples whose offsets are interpolated.
    label_tolerance : float
        >= 0, a fraction of A's bounding-box diagonal.
    direction : {'backward', 'forward', 'both'}
        Which deformation carries the query (see above and the module docstring).
    **settings
        Keyword arguments of :func:`register_parts`.

    Returns
    -------
    callable
        ``predict(shape_a, shape_b, points_a (q, 3)) -> points_b (q, 3)``.
    """
    import trimesh.proximity

    query_neighbours = _positive_int(query_neighbours, "query_neighbours")
    if direction not in ("forward", "backward", "both"):
        raise InputError(f"must be 'forward', 'backward' or 'both', got {direction!r}", field="direction")
    label_tolerance = _nonnegative(label_tolerance, "label_tolerance")
    known = {p for p, v in inspect.signature(register_parts).parameters.items() if v.kind == v.KEYWORD_ONLY}
    unknown = sorted(set(settings) - known)
    if unknown:
        raise InputError(f"unknown register_parts settings {unknown}; known: {sorted(known)}", field="settings")
    cache: list = []   # [(shape_a, shape_b, registration)], holding the shapes so ids stay unique

    def predict(shape_a: Shape, shape_b: Shape, points_a) -> np.ndarray:
        q = check_array("points_a", points_a, ndim=2, shape=(None, 3), dtype_kind="fiu",
                        finite=True).astype(np.float64)
        if cache and cache[0][0] is shape_a and cache[0][1] is shape_b:
            reg = cache[0][2]
        else:
            reg = register_parts(shape_a, shape_b, **settings)
            cache[:] = [(shape_a, shape_b, reg)]
        out = np.full_like(q, np.nan)
        if len(q) == 0 or not reg.labels:
            return out
        diag = float(np.linalg.norm(np.ptp(np.asarray(shape_a.mesh.vertices), axis=0)))
        _, d_any, _ = trimesh.proximity.closest_point(shape_a.mesh, q)
        dist = np.stack([trimesh.proximity.closest_point(_part_mesh(shape_a, lab), q)[1] for lab in reg.labels],
                        axis=1)
        pick = np.argmin(dist, axis=1)
        ok = dist[np.arange(len(q)), pick] <= d_any + label_tolerance * diag
        for col, lab in enumerate(reg.labels):
            rows = np.flatnonzero(ok & (pick == col))
            if rows.size == 0:
                continue
            target = np.zeros((rows.size, 3))
            if direction in ("forward", "both"):
                # A's deformation towards B, interpolated at the query
                ia = np.flatnonzero(reg.labels_a == lab)
                target += q[rows] + _idw(reg.points_a[ia], reg.offsets_a[ia], q[rows], query_neighbours)
            if direction in ("backward", "both"):
                # B's deformation towards A inverted to first order: the query minus the offset of
                # B's samples that land near it (continuous in the query, unlike their origins)
                ib = np.flatnonzero(reg.labels_b == lab)
                target += q[rows] - _idw(reg.deformed_b[ib], reg.offsets_b[ib], q[rows], query_neighbours)
            if direction == "both":
                target /= 2
            closest, _, _ = trimesh.proximity.closest_point(_part_mesh(shape_b, lab), target)
            out[rows] = closest
        return out

    return predict
