"""Alpha-expansion against brute force, the min-cut step, mesh boundary costs and input errors."""
from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.sparse
import trimesh
from shapely.geometry import Polygon

from shapefam.errors import InputError
from shapefam.geometry.graphcut import (_expansion_move, _source_side, alpha_expansion,
                                        face_adjacency_weights, graphcut_faces, potts_energy)


def random_problem(rng, n, n_labels, density=0.4, duplicates=True):
    pairs = np.array([(i, j) for i in range(n) for j in range(i + 1, n)])
    edges = pairs[rng.random(len(pairs)) < density]
    # Random orientation, and a few repeated (possibly reversed) edges, which must add up.
    flip = rng.random(len(edges)) < 0.5
    edges[flip] = edges[flip][:, ::-1]
    if duplicates and len(edges):
        extra = edges[rng.integers(0, len(edges), 3)]
        edges = np.vstack([edges, extra[:, ::-1]])
    unary = rng.random((n, n_labels)) * 2.0
    weights = rng.random(len(edges)) * 1.5
    return unary, edges, weights


def brute_force(unary, edges, weights):
    n, n_labels = unary.shape
    labs = np.array(list(itertools.product(range(n_labels), repeat=n)))
    data = unary[np.arange(n), labs].sum(axis=1)
    cut = (labs[:, edges[:, 0]] != labs[:, edges[:, 1]]).astype(float) @ weights
    energy = data + cut
    return labs[np.argmin(energy)], energy.min()


@pytest.mark.parametrize("seed", range(8))
def test_two_labels_is_exact(seed):
    rng = np.random.default_rng(seed)
    unary, edges, weights = random_problem(rng, 10, 2)
    if seed % 2:
        unary = unary - rng.random((10, 1)) * 5.0  # negative costs are allowed too
    labels = alpha_expansion(unary, edges, weights)
    _, best = brute_force(unary, edges, weights)
    assert labels.shape == (10,) and labels.dtype.kind == "i"
    assert potts_energy(unary, edges, weights, labels) == pytest.approx(best, rel=1e-7)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("n_labels,n", [(3, 9), (4, 7)])
def test_multi_label_within_potts_bound(seed, n_labels, n):
    rng = np.random.default_rng(100 + seed)
    unary, edges, weights = random_problem(rng, n, n_labels)
    _, best = brute_force(unary, edges, weights)
    init = rng.integers(0, n_labels, n)
    for start in (None, init):
        labels = alpha_expansion(unary, edges, weights, init=start)
        energy = potts_energy(unary, edges, weights, labels)
        assert best - 1e-9 <= energy <= 2 * best + 1e-9
        # Never worse than the start: the unary argmin by default, else the given init.
        ref = np.argmin(unary, axis=1) if start is None else init
        assert energy <= potts_energy(unary, edges, weights, ref) + 1e-12


def best_expansion(unary, edges, weights, labels, alpha):
    """Lowest energy over all 2**n ways of switching a subset of nodes to alpha."""
    n = len(labels)
    switch = np.array(list(itertools.product([False, True], repeat=n)))
    labs = np.where(switch, alpha, labels)
    data = unary[np.arange(n), labs].sum(axis=1)
    cut = (labs[:, edges[:, 0]] != labs[:, edges[:, 1]]).astype(float) @ weights
    return (data + cut).min()


def test_one_expansion_move_is_optimal():
    # Many small cases: a wrong pair capacity only changes the best move now and then.
    for seed in range(40):
        rng = np.random.default_rng(200 + seed)
        unary, edges, weights = random_problem(rng, 8, 4, density=0.5)
        labels = rng.integers(0, 4, 8)
        for alpha in range(4):
            move = _expansion_move(unary, edges, weights, labels, alpha)
            assert ((move == labels) | (move == alpha)).all()
            assert potts_energy(unary, edges, weights, move) == pytest.approx(
                best_expansion(unary, edges, weights, labels, alpha), rel=1e-7), seed


def test_expansion_move_keep_next_to_switch():
    # Node 0 (label 0) must keep, node 1 (label 1) gains 0.5 by switching to alpha = 2 while the
    # edge costs 1 either way (0-1 and 0-2 both differ): the best move switches node 1 only.
    # Charging the edge for the differing pair it leaves behind would keep node 1 instead.
    unary = np.array([[0.0, 9.0, 9.0], [9.0, 1.0, 0.5]])
    for edges in ([[0, 1]], [[1, 0]]):
        move = _expansion_move(unary, np.array(edges), np.array([1.0]), np.array([0, 1]), 2)
        np.testing.assert_array_equal(move, [0, 2])


def test_result_is_an_expansion_local_minimum():
    # Random starts and weak edges: some of these need a second sweep to converge.
    for seed in range(60):
        rng = np.random.default_rng(300 + seed)
        unary, edges, weights = random_problem(rng, 8, 4, density=0.5)
        weights = weights * 0.3
        labels = alpha_expansion(unary, edges, weights, init=rng.integers(0, 4, 8))
        energy = potts_energy(unary, edges, weights, labels)
        for alpha in range(4):
            assert best_expansion(unary, edges, weights, labels, alpha) >= energy - 1e-9, seed


def test_expansion_improves_on_unary_argmin_when_smoothing_pays():
    # A chain where the middle node prefers label 1 a little but both neighbours hold label 0.
    unary = np.array([[0.0, 5.0], [0.3, 0.0], [0.0, 5.0]])
    edges = np.array([[0, 1], [1, 2]])
    weights = np.array([1.0, 1.0])
    np.testing.assert_array_equal(alpha_expansion(unary, edges, weights), [0, 0, 0])
    np.testing.assert_array_equal(alpha_expansion(unary, edges, 0.1 * weights), [0, 1, 0])


def test_zero_weights_give_unary_argmin():
    rng = np.random.default_rng(7)
    unary, edges, _ = random_problem(rng, 30, 5, density=0.3)
    labels = alpha_expansion(unary, edges, np.zeros(len(edges)))
    np.testing.assert_array_equal(labels, np.argmin(unary, axis=1))
    # No edges at all is the same problem.
    np.testing.assert_array_equal(alpha_expansion(unary, np.zeros((0, 2), int), np.zeros(0)),
                                  np.argmin(unary, axis=1))


def test_huge_weights_give_one_label():
    rng = np.random.default_rng(3)
    n = 40
    chain = np.column_stack([np.arange(n - 1), np.arange(1, n)])  # connected
    unary = rng.random((n, 4))
    labels = alpha_expansion(unary, chain, np.full(n - 1, 1e6))
    assert len(np.unique(labels)) == 1
    # And it is the label with the lowest total unary cost.
    assert labels[0] == np.argmin(unary.sum(axis=0))


def test_potts_energy_by_hand():
    unary = np.array([[1.0, 2.0, 3.0], [0.5, 0.0, 4.0], [2.0, 2.0, 0.25]])
    edges = np.array([[0, 1], [1, 2], [0, 2], [2, 0]])
    weights = np.array([10.0, 20.0, 40.0, 80.0])
    labels = np.array([0, 0, 2])
    # unary: 1 + 0.5 + 0.25; edges differing: (1,2), (0,2), (2,0) -> 20 + 40 + 80.
    assert potts_energy(unary, edges, weights, labels) == pytest.approx(1.75 + 140.0)
    assert potts_energy(unary, edges, weights, [1, 1, 1]) == pytest.approx(2 + 0 + 2)


def brute_min_cut(cap, source, sink):
    n = cap.shape[0]
    others = [v for v in range(n) if v not in (source, sink)]
    best = np.inf
    for bits in itertools.product([False, True], repeat=len(others)):
        side = np.zeros(n, bool)
        side[source] = True
        side[others] = bits
        best = min(best, cap[side][:, ~side].sum())
    return best


@pytest.mark.parametrize("seed", range(6))
def test_source_side_is_a_minimum_cut(seed):
    # Dense random digraphs with edges both ways, so the flow uses reverse residuals.
    rng = np.random.default_rng(seed)
    n = 8
    cap = rng.integers(0, 10, (n, n)) * (rng.random((n, n)) < 0.6)
    np.fill_diagonal(cap, 0)
    graph = scipy.sparse.csr_matrix(cap.astype(np.int32))
    side = _source_side(graph, 0, n - 1)
    assert side[0] and not side[n - 1]
    flow = scipy.sparse.csgraph.maximum_flow(graph, 0, n - 1, method="dinic")
    # The representation _source_side relies on: net flow, antisymmetric, within capacity.
    f = flow.flow.toarray()
    assert (f == -f.T).all() and (f <= cap).all()
    assert cap[side][:, ~side].sum() == flow.flow_value == brute_min_cut(cap, 0, n - 1)


def l_block():
    """An L-shaped prism: one concave vertical crease, convex right angles elsewhere."""
    shape = Polygon([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)])
    return trimesh.creation.extrude_polygon(shape, 1.0)


def hinge(angle, up):
    """Two unit right triangles sharing the edge x = 0 on the y axis, folded up or down."""
    c, s = np.cos(angle), np.sin(angle) * (1 if up else -1)
    verts = np.array([[0, 0, 0], [0, 1, 0], [-1, 0, 0], [c, 0, s]], float)
    faces = np.array([[0, 1, 2], [1, 0, 3]])
    return trimesh.Trimesh(verts, faces, process=False)


def test_crease_edges_cheaper_than_flat_ones():
    mesh = l_block()
    edges, weights = face_adjacency_weights(mesh)
    np.testing.assert_array_equal(edges, mesh.face_adjacency)
    angle = mesh.face_adjacency_angles
    flat, crease = angle < 1e-6, angle > 1.0
    assert flat.any() and crease.any()
    assert weights[crease].max() < weights[flat].min()
    assert (weights >= 0).all()
    # Scale-free: the same shape in other units gives the same weights.
    big = mesh.copy()
    big.apply_scale(37.0)
    np.testing.assert_allclose(face_adjacency_weights(big)[1], weights)
    # The concave crease of the L costs less than its convex right angles.
    convex = mesh.face_adjacency_convex
    right = np.abs(angle - np.pi / 2) < 1e-6
    assert (right & ~convex).sum() >= 1
    assert weights[right & ~convex].max() < weights[right & convex].min()


def test_concave_cheaper_than_convex_of_same_angle():
    w = {}
    for up in (True, False):
        mesh = hinge(np.radians(30), up)
        assert mesh.face_adjacency_angles[0] == pytest.approx(np.radians(30))
        w[bool(mesh.face_adjacency_convex[0])] = face_adjacency_weights(mesh)[1][0]
    assert set(w) == {True, False}  # one hinge is convex, the other concave
    assert w[False] < w[True]
    # Convex: -log(30/180); concave with factor 2: -log(60/180).
    assert w[True] == pytest.approx(np.log(6))
    assert w[False] == pytest.approx(np.log(3))


def noisy_probabilities(truth, n_labels, rng, flip=0.3):
    n = len(truth)
    shown = np.where(rng.random(n) < flip, rng.integers(0, n_labels, n), truth)
    probs = rng.random((n, n_labels)) * 0.3
    probs[np.arange(n), shown] += 0.5
    return probs / probs.sum(axis=1, keepdims=True)


def test_graphcut_cleans_up_noisy_box_labelling():
    box = trimesh.creation.box((1, 1, 1)).subdivide().subdivide().subdivide()
    normals = box.face_normals
    # Two parts meeting along creases: the +x, +y, +z sides against the other three.
    truth = (normals.max(axis=1) > 0.5).astype(np.int64)
    rng = np.random.default_rng(0)
    probs = noisy_probabilities(truth, 2, rng, flip=0.5)
    argmax_acc = (probs.argmax(axis=1) == truth).mean()
    labels = graphcut_faces(box, probs, smoothness=1.0)
    acc = (labels == truth).mean()
    assert argmax_acc < 0.85
    assert acc > 0.97 and acc > argmax_acc + 0.1
    np.testing.assert_array_equal(graphcut_faces(box, probs, smoothness=0.0), probs.argmax(axis=1))


def test_graphcut_three_parts_on_l_block():
    mesh = l_block().subdivide().subdivide().subdivide()
    c = mesh.triangles_center
    # Each arm of the L and the corner square; true boundaries are flat, so this checks the
    # smoothing itself, not the crease preference.
    truth = np.where(c[:, 0] > 1, 1, np.where(c[:, 1] > 1, 2, 0))
    rng = np.random.default_rng(1)
    probs = noisy_probabilities(truth, 3, rng, flip=0.4)
    argmax_acc = (probs.argmax(axis=1) == truth).mean()
    acc = (graphcut_faces(mesh, probs, smoothness=0.5) == truth).mean()
    assert acc > argmax_acc + 0.1


def test_input_errors_name_the_field():
    box = trimesh.creation.box()
    good = np.full((len(box.faces), 2), 0.5)
    cases = [
        (lambda: graphcut_faces(box, good[:-1]), "face_probabilities"),
        (lambda: graphcut_faces(box, good[:, 0]), "face_probabilities"),
        (lambda: graphcut_faces(box, -good), "face_probabilities"),
        (lambda: graphcut_faces(box, np.where(good > 0, np.nan, 0)), "face_probabilities"),
        (lambda: graphcut_faces(box, good, smoothness=-1.0), "smoothness"),
        (lambda: graphcut_faces(box.vertices, good), "mesh"),
        (lambda: alpha_expansion(np.zeros((3, 2)), [[0, 3]], [1.0]), "edges"),
        (lambda: alpha_expansion(np.zeros((3, 2)), [[1, 1]], [1.0]), "edges"),
        (lambda: alpha_expansion(np.zeros((3, 2)), [[0, 1]], [-1.0]), "weights"),
        (lambda: alpha_expansion(np.zeros((3, 2)), [[0, 1]], [1.0, 2.0]), "weights"),
        (lambda: alpha_expansion(np.zeros((3, 2)), [[0, 1]], [1.0], init=[0, 2, 0]), "init"),
        (lambda: alpha_expansion(np.array([[0.0, np.inf]]), np.zeros((0, 2), int), []), "unary"),
        (lambda: potts_energy(np.zeros((3, 2)), [[0, 1]], [1.0], [0, 1]), "labels"),
    ]
    for call, field in cases:
        with pytest.raises(InputError) as err:
            call()
        assert err.value.field == field, (field, str(err.value))
