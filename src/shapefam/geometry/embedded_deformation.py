"""Embedded deformation (Sumner, Schmid & Pauly 2007, "Embedded Deformation for Shape
Manipulation"), used by shape synthesis (thesis 3.3.2) to move a mesh part smoothly and
conservatively onto sampled points: "A deformation graph of 100 nodes is constructed per part ...
We use the parameters w_rot = 3, w_reg = 15, w_con = 120 and set the deformation node
neighborhood size equal to 20."

A deformation graph has nodes ``g_j`` (farthest-point samples of the vertices), each with an
affine map ``A_j`` (3x3) and translation ``t_j``; node ``j`` maps a point ``v`` to
``A_j (v - g_j) + g_j + t_j``, and a point is deformed by the blend of its ``influence`` nearest
nodes with weights ``(1 - d_j / d_max)^2``, normalised, ``d_max`` the distance to the next nearest
node (as in the paper). The maps minimise

    w_rot E_rot + w_reg E_reg + w_con E_con

    E_rot = sum_j (c1.c2)^2 + (c1.c3)^2 + (c2.c3)^2 + (1-c1.c1)^2 + (1-c2.c2)^2 + (1-c3.c3)^2
    E_reg = sum_j sum_{k in N(j)} |A_j (g_k - g_j) + g_j + t_j - (g_k + t_k)|^2
    E_con = sum_l |deformed(s_l) - q_l|^2

(``c_i`` the columns of ``A_j``, ``N(j)`` the graph neighbours of node ``j``, sources ``s_l``
skinned by the same graph as the vertices, targets ``q_l``), by Gauss-Newton from ``A = I, t = 0``.
E_reg and E_con are linear in the unknowns, so their part of the Jacobian is built once; only
the 6x9 block of E_rot per node changes between iterations. A step that does not lower the energy
is halved (at most 20 times) and the iteration stops when the step or the energy change is tiny.

Units: E_reg and E_con grow with the square of the shape's size while E_rot is unitless, so the
same weights would mean a stiffer part the smaller its coordinates. The thesis does not say in
what units its weights hold; here all lengths are divided by the graph's scale (the bounding-box
diagonal of the vertices it was built from) before the energies are formed, so a part deforms the
same way at any size and the weights mean the same for a chair's leg as for its seat.
"""
from __future__ import annotations

import numbers
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.spatial import cKDTree

from shapefam.errors import InputError, check_array

__all__ = ["DeformationGraph", "GraphFit", "build_graph", "fit_graph", "embedded_energy",
           "embedded_deform"]

_UNKNOWNS = 12           # per node: A_j row-major (9), then t_j (3)
_DAMPING = 1e-9          # relative Levenberg damping: keeps an under-determined rotation solvable
_STEP_TOL = 1e-10        # stop when no unknown moves by more than this (lengths in graph scale)
_ENERGY_TOL = 1e-14      # ... or the energy drops by less than this fraction of its start value
_HALVINGS = 20
_ROT_PAIRS = ((0, 1), (0, 2), (1, 2))


@dataclass(eq=False)
class DeformationGraph:
    """Nodes of an embedded deformation and their graph edges.

    Attributes
    ----------
    nodes : (n, 3) float64
        Node positions ``g_j``.
    neighbours : (n, k) int64
        Each node's ``k`` nearest other nodes (the edges of E_reg); ``k`` may be 0 for one node.
    scale : float
        The length the energies are measured in (bounding-box diagonal of the graph's vertices).
    influence : int
        How many nearest nodes deform a point.
    """
    nodes: np.ndarray
    neighbours: np.ndarray
    scale: float = 1.0
    influence: int = 4
    _tree: cKDTree = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        self.nodes = _points("nodes", self.nodes)
        n = len(self.nodes)
        if n == 0:
            raise InputError("needs at least one node", field="nodes")
        nb = check_array("neighbours", self.neighbours, ndim=2, dtype_kind="iu")
        if len(nb) != n or (nb.size and (nb.min() < 0 or nb.max() >= n)):
            raise InputError(f"expected shape ({n}, k) with indices in [0, {n}), got {nb.shape}",
                             field="neighbours")
        self.neighbours = np.asarray(nb, dtype=np.int64)
        if not (np.isfinite(self.scale) and self.scale > 0):
            raise InputError(f"must be a positive length, got {self.scale!r}", field="scale")
        self.scale = float(self.scale)
        self.influence = _count("influence", self.influence, 1)
        self._tree = cKDTree(self.nodes)

    def skin(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Node indices (p, m) and weights (p, m) of each point, ``m = min(influence, n - 1)``
        (1 for a one-node graph); weights are non-negative and sum to 1 per point."""
        p = _points("points", points)
        n = len(self.nodes)
        if n == 1:
            return np.zeros((len(p), 1), np.int64), np.ones((len(p), 1))
        m = max(1, min(self.influence, n - 1))
        d, idx = self._tree.query(p, k=m + 1)
        w = np.clip(1.0 - d[:, :m] / np.maximum(d[:, m:], 1e-300), 0.0, None) ** 2
        total = w.sum(axis=1, keepdims=True)
        # a point as far from its m nearest nodes as from the next one: blend them equally
        w = np.where(total > 0, w / np.where(total > 0, total, 1.0), 1.0 / m)
        return idx[:, :m].astype(np.int64), w

    def deform(self, points, A, t) -> np.ndarray:
        """``sum_j w_j(v) [A_j (v - g_j) + g_j + t_j]`` for every point ``v`` (p, 3)."""
        p = _points("points", points)
        A = check_array("A", A, shape=(len(self.nodes), 3, 3), dtype_kind="f", finite=True)
        t = check_array("t", t, shape=(len(self.nodes), 3), dtype_kind="f", finite=True)
        idx, w = self.skin(p)
        return _blend(self.nodes, idx, w, p, A, t)


@dataclass
class GraphFit:
    """Solved node maps: ``A`` (n, 3, 3), ``t`` (n, 3) in the input's units, and the energy
    (in graph-scale units, see the module docstring) at the start and after every step taken."""
    A: np.ndarray
    t: np.ndarray
    energies: list[float]


def _points(name, value) -> np.ndarray:
    return np.asarray(check_array(name, value, shape=(None, 3), dtype_kind="f", finite=True),
                      dtype=np.float64)


def _count(name, value, minimum) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise InputError(f"must be an integer >= {minimum}, got {value!r}", field=name)
    return int(value)


def _weight(name, value) -> float:
    if (isinstance(value, bool) or not isinstance(value, numbers.Real) or not np.isfinite(value)
            or value < 0):
        raise InputError(f"must be a finite non-negative number, got {value!r}", field=name)
    return float(value)


def _blend(nodes, idx, w, p, A, t):
    diff = p[:, None, :] - nodes[idx]                                     # (p, m, 3)
    moved = np.einsum("pmrc,pmc->pmr", A[idx], diff) + nodes[idx] + t[idx]
    return np.einsum("pm,pmr->pr", w, moved)


def _farthest_points(v: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """Indices of up to ``count`` farthest-point samples; stops early at duplicate positions."""
    chosen = [int(rng.integers(len(v)))]
    dist = np.einsum("ij,ij->i", v - v[chosen[0]], v - v[chosen[0]])   # squared: same order
    while len(chosen) < count:
        i = int(np.argmax(dist))
        if dist[i] == 0.0:   # every remaining vertex coincides with a node
            break
        chosen.append(i)
        d = v - v[i]
        np.minimum(dist, np.einsum("ij,ij->i", d, d), out=dist)
    return np.asarray(chosen, dtype=np.int64)


def build_graph(vertices, num_nodes: int = 100, neighbours: int = 20, seed: int = 0) -> DeformationGraph:
    """A deformation graph on ``vertices`` (n, 3).

    Nodes are farthest-point samples starting at a vertex drawn with ``seed``; there are at most
    ``num_nodes`` of them and never more than the distinct vertex positions. Each node's edges go
    to its ``min(neighbours, nodes - 1)`` nearest other nodes; a single vertex gives a one-node
    graph without edges.
    """
    v = _points("vertices", vertices)
    if len(v) == 0:
        raise InputError("needs at least one vertex", field="vertices")
    num_nodes = _count("num_nodes", num_nodes, 1)
    neighbours = _count("neighbours", neighbours, 1)
    rng = np.random.default_rng(seed)
    nodes = v[_farthest_points(v, min(num_nodes, len(v)), rng)]
    k = min(neighbours, len(nodes) - 1)
    if k == 0:
        nb = np.zeros((len(nodes), 0), np.int64)
    else:
        _, idx = cKDTree(nodes).query(nodes, k=k + 1)
        own = np.arange(len(nodes))[:, None]
        # drop each node itself (distinct positions, so it is the one at distance 0)
        nb = np.array([row[row != i][:k] for row, i in zip(idx, own[:, 0])], dtype=np.int64)
    diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    return DeformationGraph(nodes, nb, scale=diag if diag > 0 else 1.0)


def _linear_system(graph: DeformationGraph, sources, targets, w_reg, w_con):
    """Sparse ``J`` and ``b`` with the weighted E_reg and E_con residuals ``J x + b``, in graph
    scale around the node centroid (the energies do not change under translation)."""
    n = len(graph.nodes)
    centre = graph.nodes.mean(axis=0)
    g = (graph.nodes - centre) / graph.scale
    s = (sources - centre) / graph.scale
    q = (targets - centre) / graph.scale
    r3 = np.arange(3)
    rows, cols, vals, consts = [], [], [], []

    # E_reg: edge e = (j, k), component r: (g_k - g_j)[c] A_j[r, c] + t_j[r] - t_k[r] + g_j[r] - g_k[r]
    j = np.repeat(np.arange(n), graph.neighbours.shape[1])
    k = graph.neighbours.ravel()
    if len(j):
        sw = np.sqrt(w_reg)
        d = g[k] - g[j]                                                     # (e, 3)
        row = 3 * np.arange(len(j))[:, None] + r3                           # (e, 3)
        a_col = _UNKNOWNS * j[:, None, None] + 3 * r3[None, :, None] + r3[None, None, :]
        rows += [np.broadcast_to(row[:, :, None], a_col.shape).ravel(), row.ravel(), row.ravel()]
        cols += [a_col.ravel(), (_UNKNOWNS * j[:, None] + 9 + r3).ravel(),
                 (_UNKNOWNS * k[:, None] + 9 + r3).ravel()]
        vals += [sw * np.broadcast_to(d[:, None, :], a_col.shape).ravel(),
                 np.full(row.size, sw), np.full(row.size, -sw)]
        consts.append(sw * (g[j] - g[k]).ravel())
    offset = 3 * len(j)

    # E_con: constraint l, component r: sum_j w_lj [(s_l - g_j)[c] A_j[r, c] + t_j[r] + g_j[r]] - q_l[r]
    idx, w = graph.skin(sources)
    sw = np.sqrt(w_con)
    d = s[:, None, :] - g[idx]                                              # (c, m, 3)
    row = offset + 3 * np.arange(len(s))[:, None] + r3                      # (c, 3)
    a_row = np.broadcast_to(row[:, None, :, None], idx.shape + (3, 3))
    a_col = (_UNKNOWNS * idx[:, :, None, None] + 3 * r3[None, None, :, None]
             + r3[None, None, None, :])
    a_val = sw * w[:, :, None, None] * np.broadcast_to(d[:, :, None, :], a_col.shape)
    t_row = np.broadcast_to(row[:, None, :], idx.shape + (3,))
    t_col = _UNKNOWNS * idx[:, :, None] + 9 + r3
    t_val = sw * np.broadcast_to(w[:, :, None], t_col.shape)
    rows += [a_row.ravel(), t_row.ravel()]
    cols += [a_col.ravel(), t_col.ravel()]
    vals += [a_val.ravel(), t_val.ravel()]
    consts.append(sw * (np.einsum("cm,cmr->cr", w, g[idx]) - q).ravel())

    m = offset + 3 * len(s)
    J = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(m, _UNKNOWNS * n))
    return J, np.concatenate(consts)


def _rotation_terms(A: np.ndarray):
    """E_rot residuals (n, 6) and their Jacobian (n, 6, 9) w.r.t. the row-major entries of A_j."""
    n = len(A)
    res = np.empty((n, 6))
    jac = np.zeros((n, 6, 3, 3))     # jac[:, p, r, i] = d res_p / d A[r, i]; column i is A[:, :, i]
    for p, (i, k) in enumerate(_ROT_PAIRS):
        res[:, p] = np.einsum("nr,nr->n", A[:, :, i], A[:, :, k])
        jac[:, p, :, i] = A[:, :, k]
        jac[:, p, :, k] = A[:, :, i]
    for i in range(3):
        res[:, 3 + i] = 1.0 - np.einsum("nr,nr->n", A[:, :, i], A[:, :, i])
        jac[:, 3 + i, :, i] = -2.0 * A[:, :, i]
    return res, jac.reshape(n, 6, 9)


def _energy(x, J, b, w_rot):
    A = x.reshape(-1, _UNKNOWNS)[:, :9].reshape(-1, 3, 3)
    r_lin = J @ x + b
    r_rot, _ = _rotation_terms(A)
    return float(r_lin @ r_lin + w_rot * np.sum(r_rot * r_rot))


def _solve_normal(H_lin: sp.csr_matrix, blocks: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve ``(H_lin + blockdiag(blocks) + damping) dx = rhs``; blocks (n, 9, 9) act on A_j.

    Sparse LU in symmetric mode (the matrix is SPD, so diagonal pivots suffice and fill in least).
    It is single-threaded: a dense Cholesky is quicker on an idle machine, but multithreaded BLAS
    slowed down 30-fold here whenever another process held a core.
    """
    n = len(blocks)
    size = _UNKNOWNS * n
    a_idx = (_UNKNOWNS * np.arange(n)[:, None] + np.arange(9)).astype(np.int64)   # (n, 9)
    r = np.broadcast_to(a_idx[:, :, None], blocks.shape).ravel()
    c = np.broadcast_to(a_idx[:, None, :], blocks.shape).ravel()
    H = H_lin + sp.csr_matrix((blocks.ravel(), (r, c)), shape=(size, size))
    H = (H + _DAMPING * max(float(H.diagonal().max()), 1e-300) * sp.identity(size)).tocsc()
    try:
        out = spla.splu(H, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                        options={"SymmetricMode": True}).solve(rhs)
        if np.isfinite(out).all():
            return out
    except RuntimeError:
        pass
    return spla.spsolve(H, rhs)


def _check_constraints(sources, targets):
    s = _points("sources", sources)
    q = _points("targets", targets)
    if s.shape != q.shape:
        raise InputError(f"must have the shape of sources {s.shape}, got {q.shape}", field="targets")
    if len(s) == 0:
        raise InputError("needs at least one constraint", field="sources")
    return s, q


def _identity(n):
    x = np.zeros((n, _UNKNOWNS))
    x[:, [0, 4, 8]] = 1.0
    return x.ravel()


def _unpack(x, n, scale):
    X = x.reshape(n, _UNKNOWNS)
    return X[:, :9].reshape(n, 3, 3).copy(), X[:, 9:] * scale


def fit_graph(graph: DeformationGraph, sources, targets, *, w_rot: float = 3.0,
              w_reg: float = 15.0, w_con: float = 120.0, iterations: int = 6) -> GraphFit:
    """Node maps of ``graph`` that move ``sources`` (c, 3) onto ``targets`` (c, 3).

    Gauss-Newton on ``w_rot E_rot + w_reg E_reg + w_con E_con`` (module docstring) from the
    identity, at most ``iterations`` steps; ``GraphFit.energies`` never increases.
    """
    if not isinstance(graph, DeformationGraph):
        raise InputError(f"expected a DeformationGraph, got {type(graph).__name__}", field="graph")
    s, q = _check_constraints(sources, targets)
    w_rot, w_reg, w_con = (_weight(nm, v) for nm, v in
                           (("w_rot", w_rot), ("w_reg", w_reg), ("w_con", w_con)))
    iterations = _count("iterations", iterations, 0)
    n = len(graph.nodes)
    J, b = _linear_system(graph, s, q, w_reg, w_con)
    H_lin = (J.T @ J).tocsr()
    x = _identity(n)
    energy = _energy(x, J, b, w_rot)
    energies = [energy]
    for _ in range(iterations):
        if energy <= _ENERGY_TOL * energies[0] or energy == 0.0:
            break
        A = x.reshape(n, _UNKNOWNS)[:, :9].reshape(n, 3, 3)
        r_rot, j_rot = _rotation_terms(A)
        grad = J.T @ (J @ x + b)
        grad.reshape(n, _UNKNOWNS)[:, :9] += w_rot * np.einsum("npi,np->ni", j_rot, r_rot)
        blocks = w_rot * np.einsum("npi,npk->nik", j_rot, j_rot)
        step = -_solve_normal(H_lin, blocks, grad)
        for _ in range(_HALVINGS):       # Gauss-Newton may overshoot on the nonlinear E_rot
            trial = _energy(x + step, J, b, w_rot)
            if trial <= energy:
                break
            step *= 0.5
        else:
            break
        x = x + step
        drop = energy - trial
        energy = trial
        energies.append(energy)
        if np.abs(step).max() < _STEP_TOL or drop <= _ENERGY_TOL * energies[0]:
            break
    A, t = _unpack(x, n, graph.scale)
    return GraphFit(A, t, energies)


def embedded_energy(graph: DeformationGraph, A, t, sources, targets, *, w_rot: float = 3.0,
                    w_reg: float = 15.0, w_con: float = 120.0) -> float:
    """``w_rot E_rot + w_reg E_reg + w_con E_con`` of node maps ``A`` (n, 3, 3), ``t`` (n, 3)
    (input units), with lengths measured in ``graph.scale`` as :func:`fit_graph` does."""
    if not isinstance(graph, DeformationGraph):
        raise InputError(f"expected a DeformationGraph, got {type(graph).__name__}", field="graph")
    n = len(graph.nodes)
    A = check_array("A", A, shape=(n, 3, 3), dtype_kind="f", finite=True)
    t = check_array("t", t, shape=(n, 3), dtype_kind="f", finite=True)
    s, q = _check_constraints(sources, targets)
    J, b = _linear_system(graph, s, q, _weight("w_reg", w_reg), _weight("w_con", w_con))
    x = np.concatenate([np.reshape(A, (n, 9)), np.asarray(t) / graph.scale], axis=1).ravel()
    return _energy(x, J, b, _weight("w_rot", w_rot))


def embedded_deform(vertices, sources, targets, *, graph: DeformationGraph | None = None,
                    num_nodes: int = 100, neighbours: int = 20, w_rot: float = 3.0,
                    w_reg: float = 15.0, w_con: float = 120.0, iterations: int = 6) -> np.ndarray:
    """Deform ``vertices`` (n, 3) so that ``sources`` (c, 3) move onto ``targets`` (c, 3).

    Parameters
    ----------
    vertices : (n, 3) float
        The shape to deform.
    sources, targets : (c, 3) float
        Positions on or near the undeformed shape and where they must go (c >= 1).
    graph : DeformationGraph, optional
        A graph to use; by default ``build_graph(vertices, num_nodes, neighbours)``.
    num_nodes, neighbours : int, optional
        Graph size and edges per node when ``graph`` is not given (thesis: 100 and 20).
    w_rot, w_reg, w_con : float, optional
        Energy weights (thesis: 3, 15, 120).
    iterations : int, optional
        At most this many Gauss-Newton steps.

    Returns
    -------
    (n, 3) float64
        The deformed vertices, in the input's order.
    """
    v = _points("vertices", vertices)
    if len(v) == 0:
        raise InputError("needs at least one vertex", field="vertices")
    _check_constraints(sources, targets)
    if graph is None:
        graph = build_graph(v, num_nodes=num_nodes, neighbours=neighbours)
    fit = fit_graph(graph, sources, targets, w_rot=w_rot, w_reg=w_reg, w_con=w_con,
                    iterations=iterations)
    idx, w = graph.skin(v)
    return _blend(graph.nodes, idx, w, v, fit.A, fit.t)
