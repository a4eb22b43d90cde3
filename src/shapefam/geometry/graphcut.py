"""Multi-label graph cuts on mesh faces: alpha-expansion with Potts pairwise terms.

Used as in Kalogerakis, Hertzmann and Singh, "Learning 3D Mesh Segmentation and Labeling" (SIGGRAPH
2010) to turn per-face label probabilities into a smooth labelling: minimise

    E(l) = sum_p U[p, l_p] + sum_(p,q) w_pq [l_p != l_q]

over labellings ``l`` with alpha-expansion (Boykov, Veksler and Zabih, "Fast Approximate Energy
Minimization via Graph Cuts", PAMI 2001). Each expansion move ("every node either keeps its label
or switches to alpha") is a binary submodular problem, solved exactly as an s-t minimum cut with
:func:`scipy.sparse.csgraph.maximum_flow`. For Potts terms a local minimum with respect to
expansion moves is within a factor 2 of the global minimum (for non-negative unary costs), and for
two labels it is the global minimum.

Integer capacities: ``maximum_flow`` only takes integers (and computes in 32-bit), so each move's
float capacities are multiplied by ``2**30 / (sum of all capacities)`` and rounded to the nearest
integer. The total therefore stays about ``2**30``, well under ``2**31``, and every capacity is off
by at most half a unit, i.e. by about ``1e-9`` of the move's total energy. A move is accepted only
if it lowers the energy computed exactly in float, so rounding can at worst miss an improvement
smaller than that resolution, never make the labelling worse.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse
from scipy.sparse.csgraph import breadth_first_order, maximum_flow

from shapefam.errors import InputError, check_array

__all__ = ["alpha_expansion", "potts_energy", "face_adjacency_weights", "graphcut_faces"]

# Sum of a move's integer capacities; 2x headroom below int32's 2**31 - 1 covers the rounding.
_CAPACITY_TOTAL = 2.0 ** 30


def potts_energy(unary, edges, weights, labels) -> float:
    """Energy of a labelling under unary costs and Potts pairwise terms.

    Parameters
    ----------
    unary : (n, L) float
        ``unary[p, l]`` is the cost of giving node ``p`` label ``l``.
    edges : (m, 2) int
        Node pairs; each row is one (undirected) pairwise term, repeated rows add up.
    weights : (m,) float
        Cost paid by edge ``k`` when its two nodes have different labels.
    labels : (n,) int

    Returns
    -------
    float
        ``sum_p unary[p, labels[p]] + sum_k weights[k] * (labels[i_k] != labels[j_k])``.
    """
    unary, edges, weights = _check_problem(unary, edges, weights)
    labels = _check_labels(labels, unary.shape, "labels")
    return _energy(unary, edges, weights, labels)


def alpha_expansion(unary, edges, weights, *, init=None, max_sweeps: int = 10) -> np.ndarray:
    """Minimise a Potts energy by alpha-expansion moves, each solved as an s-t minimum cut.

    Parameters
    ----------
    unary : (n, L) float
        Finite label costs; any finite values (a per-row constant does not change the result).
    edges : (m, 2) int
        Undirected node pairs ``(i, j)`` with ``i != j``; parallel edges are summed.
    weights : (m,) float
        Non-negative Potts weights: edge ``k`` costs ``weights[k]`` when its labels differ.
    init : (n,) int, optional
        Starting labelling; defaults to the per-node argmin of ``unary``.
    max_sweeps : int
        At most this many sweeps over all labels; stops earlier when a whole sweep changes
        nothing.

    Returns
    -------
    labels : (n,) int64
        Energy never higher than that of ``init``.
    """
    unary, edges, weights = _check_problem(unary, edges, weights)
    n, n_labels = unary.shape
    if init is None:
        labels = np.argmin(unary, axis=1) if n_labels else np.zeros(n, np.int64)
    else:
        labels = _check_labels(init, unary.shape, "init").copy()
    labels = labels.astype(np.int64)
    if isinstance(max_sweeps, bool) or not isinstance(max_sweeps, (int, np.integer)) \
            or max_sweeps < 0:
        raise InputError(f"must be a non-negative integer, got {max_sweeps!r}", field="max_sweeps")
    if n == 0 or n_labels < 2:
        return labels
    # Zero-weight edges never change the energy; dropping them keeps the flow graphs small.
    keep = weights > 0
    edges, weights = edges[keep], weights[keep]

    energy = _energy(unary, edges, weights, labels)
    for _ in range(max_sweeps):
        changed = False
        for alpha in range(n_labels):
            proposal = _expansion_move(unary, edges, weights, labels, alpha)
            if proposal is None:
                continue
            new_energy = _energy(unary, edges, weights, proposal)
            # Strict decrease (beyond float noise) so the loop cannot cycle between ties.
            if new_energy < energy - 1e-12 * max(1.0, abs(energy)):
                labels, energy, changed = proposal, new_energy, True
        if not changed:
            break
    return labels


def face_adjacency_weights(mesh, *, eps: float = 1e-3, concave_factor: float = 2.0):
    """Kalogerakis-style boundary costs between faces that share an edge.

    ``weight = (l / mean_l) * -log(clip(theta' / pi, eps, 1))`` where ``l`` is the shared edge's
    length, ``mean_l`` the mean over all shared edges (so the weights do not depend on the mesh's
    units), and ``theta`` the angle between the two face normals (0 for flat neighbours).
    Flat neighbours are expensive to separate (``-log(eps)``, about 6.9 for the default), creases
    cheap. Parts tend to meet in concave creases, so, in the spirit of Shapira et al. and
    Kalogerakis et al. who weight concave angles more, a concave edge's angle is multiplied by
    ``concave_factor`` before the log: ``theta' = min(pi, concave_factor * theta)`` on concave
    edges, ``theta' = theta`` on convex ones. With the default 2, a concave right angle costs 0
    and a concave 45 degree crease costs what a convex right angle does.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    eps : float
        Lower clip of ``theta / pi``, in (0, 1]; bounds the cost of flat neighbours.
    concave_factor : float
        ``>= 1``; how much more a concave angle counts than a convex one.

    Returns
    -------
    edges : (m, 2) int64
        Face index pairs (``mesh.face_adjacency``).
    weights : (m,) float64
        Non-negative costs of giving the two faces different labels.
    """
    import trimesh

    if not isinstance(mesh, trimesh.Trimesh):
        raise InputError(f"expected a trimesh.Trimesh, got {type(mesh).__name__}", field="mesh")
    if not (np.isfinite(eps) and 0 < eps <= 1):
        raise InputError(f"must be in (0, 1], got {eps!r}", field="eps")
    if not (np.isfinite(concave_factor) and concave_factor >= 1):
        raise InputError(f"must be >= 1, got {concave_factor!r}", field="concave_factor")
    edges = np.asarray(mesh.face_adjacency, dtype=np.int64).reshape(-1, 2)
    if len(edges) == 0:
        return edges, np.zeros(0)
    theta = np.asarray(mesh.face_adjacency_angles, dtype=np.float64)
    convex = np.asarray(mesh.face_adjacency_convex, dtype=bool)
    theta = np.where(convex, theta, np.minimum(np.pi, concave_factor * theta))
    verts = np.asarray(mesh.vertices, dtype=np.float64)
    shared = np.asarray(mesh.face_adjacency_edges, dtype=np.int64)
    length = np.linalg.norm(verts[shared[:, 0]] - verts[shared[:, 1]], axis=1)
    mean = length.mean()
    length = length / mean if mean > 0 else np.ones_like(length)
    # The clip at 1 keeps the log <= 0, so weights are >= 0 (np.maximum turns -0.0 into 0.0).
    weights = np.maximum(0.0, -np.log(np.clip(theta / np.pi, eps, 1.0))) * length
    return edges, weights


def graphcut_faces(mesh, face_probabilities, *, smoothness: float = 1.0,
                   eps: float = 1e-6) -> np.ndarray:
    """Smooth per-face label probabilities into a labelling by multi-label graph cuts.

    Minimises ``sum_f -log(clip(p[f, l_f], eps, 1)) + smoothness * sum_(f,g) w_fg [l_f != l_g]``
    with :func:`alpha_expansion`, ``w`` from :func:`face_adjacency_weights`, starting from the
    per-face argmax.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    face_probabilities : (F, L) float
        Non-negative, finite, one row per face (rows need not sum to 1).
    smoothness : float
        Non-negative weight of the boundary term; 0 returns the per-face argmax.
    eps : float
        Lower clip of the probabilities before the log, in (0, 1].

    Returns
    -------
    labels : (F,) int64
    """
    import trimesh

    if not isinstance(mesh, trimesh.Trimesh):
        raise InputError(f"expected a trimesh.Trimesh, got {type(mesh).__name__}", field="mesh")
    n_faces = len(mesh.faces)
    probs = np.asarray(face_probabilities)
    if probs.ndim != 2 or probs.shape[0] != n_faces or probs.shape[1] < 1:
        raise InputError(f"expected shape (number of faces = {n_faces}, number of labels >= 1), "
                         f"got {probs.shape}", field="face_probabilities")
    if probs.dtype.kind not in "fiu":
        raise InputError(f"expected a numeric array, got {probs.dtype}", field="face_probabilities")
    probs = probs.astype(np.float64)
    if not np.isfinite(probs).all():
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(probs))[0])
        raise InputError(f"contains NaN or inf (first at {bad})", field="face_probabilities")
    if (probs < 0).any():
        bad = tuple(int(i) for i in np.argwhere(probs < 0)[0])
        raise InputError(f"contains negative values (first at {bad})", field="face_probabilities")
    if isinstance(smoothness, bool) or not np.isscalar(smoothness) \
            or not np.isfinite(smoothness) or smoothness < 0:
        raise InputError(f"must be a finite number >= 0, got {smoothness!r}", field="smoothness")
    if not (np.isscalar(eps) and np.isfinite(eps) and 0 < eps <= 1):
        raise InputError(f"must be in (0, 1], got {eps!r}", field="eps")

    argmax = np.argmax(probs, axis=1).astype(np.int64)
    if smoothness == 0 or n_faces == 0:
        return argmax
    unary = -np.log(np.clip(probs, eps, 1.0))
    edges, weights = face_adjacency_weights(mesh)
    return alpha_expansion(unary, edges, smoothness * weights, init=argmax)


# --------------------------------------------------------------------------------------------
# internals


def _check_problem(unary, edges, weights):
    unary = check_array("unary", unary, ndim=2, dtype_kind="fiu").astype(np.float64)
    if not np.isfinite(unary).all():
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(unary))[0])
        raise InputError(f"contains NaN or inf (first at {bad})", field="unary")
    n = unary.shape[0]
    edges = np.asarray(edges)
    if edges.size == 0:
        edges = edges.reshape(0, 2)
    edges = check_array("edges", edges, shape=(None, 2), dtype_kind="iu").astype(np.int64)
    weights = check_array("weights", weights, shape=(len(edges),), dtype_kind="fiu",
                          finite=True).astype(np.float64)
    if len(edges):
        if edges.min() < 0 or edges.max() >= n:
            raise InputError(f"node indices must be in [0, {n}), got range "
                             f"[{edges.min()}, {edges.max()}]", field="edges")
        loops = np.flatnonzero(edges[:, 0] == edges[:, 1])
        if len(loops):
            raise InputError(f"edge {loops[0]} joins node {edges[loops[0], 0]} to itself",
                             field="edges")
        if (weights < 0).any():
            raise InputError(f"must be >= 0 (edge {np.flatnonzero(weights < 0)[0]} is negative)",
                             field="weights")
    return unary, edges, weights


def _check_labels(labels, shape, name):
    n, n_labels = shape
    labels = check_array(name, labels, shape=(n,), dtype_kind="iu").astype(np.int64)
    if n and (labels.min() < 0 or labels.max() >= n_labels):
        raise InputError(f"labels must be in [0, {n_labels}), got range "
                         f"[{labels.min()}, {labels.max()}]", field=name)
    return labels


def _energy(unary, edges, weights, labels) -> float:
    data = unary[np.arange(len(labels)), labels].sum()
    cut = weights[labels[edges[:, 0]] != labels[edges[:, 1]]].sum()
    return float(data + cut)


def _expansion_move(unary, edges, weights, labels, alpha):
    """Best labelling (up to the integer rounding) where every node keeps its label or takes alpha.

    Binary variable ``x_p = 1``: node ``p`` switches to alpha. Nodes already labelled alpha are
    variables too; their two choices give the same label, so their costs come out equal and the
    cut leaves them free. Returns ``None`` when the move cannot change the energy.
    """
    n = len(labels)
    rows = np.arange(n)
    # Unary part: E_p(x) = U[p, cur] + (U[p, alpha] - U[p, cur]) x.
    coef = unary[:, alpha] - unary[rows, labels]

    p, q = edges[:, 0], edges[:, 1]
    lp, lq = labels[p], labels[q]
    # Pairwise energies E(x_p, x_q) of a Potts edge under the move (D = E(1, 1) = 0).
    a = weights * (lp != lq)
    b = weights * (lp != alpha)
    c = weights * (lq != alpha)
    # E = A + (C - A) x_p + (D - C) x_q + (B + C - A - D)(1 - x_p) x_q; B + C - A - D >= 0 is the
    # triangle inequality of the Potts metric, so every pair capacity is non-negative.
    coef = coef + np.bincount(p, c - a, minlength=n) - np.bincount(q, c, minlength=n)
    pair = b + c - a

    source, sink = n, n + 1
    pos = coef > 0
    neg = coef < 0
    has_pair = pair > 0
    # Cut convention: the source side is x = 0 (keep). source->p is cut when p is on the sink
    # side (x_p = 1), p->sink when x_p = 0 (the constant coef_p moves out, leaving -coef_p
    # (1 - x_p)), and p->q when x_p = 0 and x_q = 1, which is exactly the (1 - x_p) x_q term.
    src = np.concatenate([np.full(pos.sum(), source), rows[neg], p[has_pair]])
    dst = np.concatenate([rows[pos], np.full(neg.sum(), sink), q[has_pair]])
    cap = np.concatenate([coef[pos], -coef[neg], pair[has_pair]])
    total = cap.sum()
    if len(cap) == 0 or not total > 0:
        return None
    # coo -> csr sums parallel edges (repeated or opposite-oriented pairs share an entry only when
    # they run the same way); summing in float before rounding keeps one rounding per entry.
    graph = scipy.sparse.coo_matrix((cap, (src, dst)), shape=(n + 2, n + 2)).tocsr()
    graph.data = np.rint(graph.data * (_CAPACITY_TOTAL / total))
    graph.data = graph.data.astype(np.int32)
    graph.eliminate_zeros()
    if graph.nnz == 0:
        return None
    switch = ~_source_side(graph, source, sink)[:n]
    return np.where(switch, alpha, labels)


def _source_side(graph, source, sink):
    """Boolean mask of the source side of a minimum s-t cut of an integer capacity graph.

    The source side is every node reachable from ``source`` by edges with positive residual
    capacity after a maximum flow. ``maximum_flow`` returns the flow as an antisymmetric sparse
    matrix (``flow[u, v] = -flow[v, u]``, net flow), so ``capacity - flow`` is the residual of
    every ordered pair at once, reverse edges included: for an edge u->v carrying f the entry
    (v, u) is ``cap[v, u] + f``.
    """
    n = graph.shape[0]
    if graph.nnz == 0:
        mask = np.zeros(n, bool)
        mask[source] = True
        return mask
    flow = maximum_flow(graph, source, sink, method="dinic").flow
    residual = (graph.astype(np.int64) - flow.astype(np.int64)).tocsr()
    residual.data = (residual.data > 0).astype(np.int8)
    residual.eliminate_zeros()
    reached = breadth_first_order(residual, source, directed=True, return_predecessors=False)
    mask = np.zeros(n, bool)
    mask[reached] = True
    return mask
