"""Embedded deformation (shapefam.geometry.embedded_deformation): exact on rigid motions, smooth
and conservative on a pulled bar, energy never rises."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from shapefam.errors import InputError
from shapefam.geometry.embedded_deformation import (
    DeformationGraph, build_graph, embedded_deform, embedded_energy, fit_graph)


@pytest.fixture(scope="module")
def bar() -> trimesh.Trimesh:
    """A 2-long cylinder along z, subdivided so the graph has room (about 1600 vertices)."""
    return trimesh.creation.cylinder(radius=0.25, height=2.0, sections=24).subdivide_to_size(0.15)


@pytest.fixture(scope="module")
def constraints(bar):
    v = np.asarray(bar.vertices)
    return v[np.random.default_rng(1).choice(len(v), 60, replace=False)]


def diagonal(v):
    return float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))


def test_graph_nodes_are_spread_vertices(bar):
    v = np.asarray(bar.vertices)
    g = build_graph(v, num_nodes=50, neighbours=8)
    assert g.nodes.shape == (50, 3) and g.neighbours.shape == (50, 8)
    # nodes are vertices, distinct, and no node is among its own neighbours
    assert np.abs(np.linalg.norm(v[:, None] - g.nodes[None], axis=2).min(axis=0)).max() == 0
    assert len(np.unique(g.nodes, axis=0)) == 50
    assert not (g.neighbours == np.arange(50)[:, None]).any()
    # farthest-point sampling covers the bar: every vertex is near a node
    d = np.linalg.norm(v[:, None] - g.nodes[None], axis=2).min(axis=1)
    assert d.max() < 0.2 * diagonal(v)


def test_graph_caps_at_distinct_vertices():
    v = np.array([[0.0, 0, 0], [1, 0, 0], [1, 0, 0], [0, 1, 0]])
    g = build_graph(v, num_nodes=100, neighbours=20)
    assert g.nodes.shape == (3, 3) and g.neighbours.shape == (3, 2)


def test_skinning_weights_follow_the_paper(bar):
    g = build_graph(np.asarray(bar.vertices), num_nodes=40, neighbours=6)
    p = np.array([[0.05, 0.1, 0.3], [0.2, -0.1, -0.7]])
    idx, w = g.skin(p)
    assert idx.shape == (2, 4) and np.allclose(w.sum(axis=1), 1) and (w >= 0).all()
    d = np.sort(np.linalg.norm(p[:, None] - g.nodes[None], axis=2), axis=1)
    want = (1 - d[:, :4] / d[:, 4:5]) ** 2
    assert np.allclose(w, want / want.sum(axis=1, keepdims=True))


def test_identical_targets_leave_the_shape(bar, constraints):
    v = np.asarray(bar.vertices)
    out = embedded_deform(v, constraints, constraints.copy())
    assert out.shape == v.shape
    assert np.abs(out - v).max() < 1e-9


def test_translation_is_reproduced(bar, constraints):
    v = np.asarray(bar.vertices)
    shift = np.array([0.3, -0.2, 0.5])
    out = embedded_deform(v, constraints, constraints + shift)
    assert np.abs(out - (v + shift)).max() < 1e-6


def test_rotation_is_reproduced(bar, constraints):
    v = np.asarray(bar.vertices)
    R = Rotation.from_euler("xyz", [35, -20, 15], degrees=True).as_matrix()
    c = v.mean(axis=0)
    g = build_graph(v)
    fit = fit_graph(g, constraints, (constraints - c) @ R.T + c)
    out = g.deform(v, fit.A, fit.t)
    assert np.abs(out - ((v - c) @ R.T + c)).max() < 1e-3 * diagonal(v)
    assert np.abs(fit.A - R).max() < 1e-3
    # the same through the one-call entry point
    out2 = embedded_deform(v, constraints, (constraints - c) @ R.T + c, graph=g)
    assert np.allclose(out, out2)


def pulled(bar, shift):
    """The bar with its bottom end held and its top end moved by ``shift``: vertices, sources,
    targets, deformed vertices and deformed sources."""
    v = np.asarray(bar.vertices)
    bottom = v[v[:, 2] < -0.95]
    top = v[v[:, 2] > 0.95]
    src = np.concatenate([bottom, top])
    tgt = np.concatenate([bottom, top + shift])
    g = build_graph(v)
    fit = fit_graph(g, src, tgt)
    out = g.deform(v, fit.A, fit.t)
    assert np.allclose(out, embedded_deform(v, src, tgt))
    return v, src, tgt, out, g.deform(src, fit.A, fit.t)


def test_pulled_end_moves_smoothly(bar):
    shift = np.array([0.4, 0.0, 0.0])
    v, src, tgt, out, landed = pulled(bar, shift)
    # the constrained sources land close to their targets
    miss = np.linalg.norm(landed - tgt, axis=1)
    assert miss.max() < 0.1 * np.linalg.norm(shift) and miss.mean() < 0.03 * np.linalg.norm(shift)
    disp = out - v
    top, bottom = v[:, 2] > 0.9, v[:, 2] < -0.9
    assert np.allclose(disp[top].mean(axis=0), shift, atol=0.02)
    assert np.linalg.norm(disp[bottom], axis=1).max() < 0.03
    # smooth: the pull grows steadily with height and edges keep their length within a bound
    heights = np.linspace(-1, 1, 9)
    mean_dx = [disp[(v[:, 2] >= a) & (v[:, 2] < b), 0].mean() for a, b in zip(heights, heights[1:])]
    assert np.all(np.diff(mean_dx) > -1e-3), mean_dx
    assert np.abs(np.diff(mean_dx)).max() < 0.5 * shift[0], mean_dx   # no jump in one slab
    e = bar.edges_unique
    ratio = (np.linalg.norm(out[e[:, 0]] - out[e[:, 1]], axis=1)
             / np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1))
    assert 0.75 < ratio.min() and ratio.max() < 1.35, (ratio.min(), ratio.max())


def test_energy_never_rises(bar, constraints):
    v = np.asarray(bar.vertices)
    g = build_graph(v, num_nodes=60, neighbours=10)
    R = Rotation.from_euler("z", 70, degrees=True).as_matrix()
    tgt = constraints @ R.T * np.array([1.2, 0.9, 1.0]) + np.where(constraints[:, 2:] > 0, 0.3, 0.0)
    fit = fit_graph(g, constraints, tgt, iterations=10)
    e = np.asarray(fit.energies)
    assert len(e) >= 3
    assert np.all(np.diff(e) <= 1e-12 * e[0]) and e[-1] < 0.5 * e[0]
    identity = np.broadcast_to(np.eye(3), (len(g.nodes), 3, 3)).copy()
    assert np.isclose(embedded_energy(g, identity, np.zeros((len(g.nodes), 3)), constraints, tgt), e[0])
    assert np.isclose(embedded_energy(g, fit.A, fit.t, constraints, tgt), e[-1])


def test_result_does_not_depend_on_units(bar, constraints):
    v = np.asarray(bar.vertices)
    tgt = constraints + np.where(constraints[:, 2:] > 0, 0.3, 0.0)
    g = build_graph(v)
    fit = fit_graph(g, constraints, tgt)
    out = g.deform(v, fit.A, fit.t)
    # a power of two scales exactly, so farthest-point sampling picks the same nodes
    scaled = embedded_deform(1024 * v, 1024 * constraints, 1024 * tgt)
    assert np.abs(scaled / 1024 - out).max() < 1e-9
    # a moved copy of the same graph: the energies do not see translation
    shift = np.array([5.0, -3.0, 2.0])
    moved = DeformationGraph(g.nodes + shift, g.neighbours, scale=g.scale)
    fit2 = fit_graph(moved, constraints + shift, tgt + shift)
    assert np.allclose(fit2.A, fit.A, atol=1e-9)
    assert np.abs(moved.deform(v + shift, fit2.A, fit2.t) - shift - out).max() < 1e-9


def test_single_vertex_part():
    v = np.array([[1.0, 2.0, 3.0]])
    g = build_graph(v)
    assert isinstance(g, DeformationGraph) and g.nodes.shape == (1, 3) and g.neighbours.shape == (1, 0)
    out = embedded_deform(v, v, v + [0.5, 0, 0])
    assert np.allclose(out, v + [0.5, 0, 0])


@pytest.mark.parametrize("kwargs, field", [
    ({"vertices": np.array([[0.0, np.nan, 0]])}, "vertices"),
    ({"vertices": np.zeros((4, 2))}, "vertices"),
    ({"vertices": np.zeros((0, 3))}, "vertices"),
    ({"sources": np.zeros((2, 3)), "targets": np.zeros((3, 3))}, "targets"),
    ({"sources": np.zeros((0, 3)), "targets": np.zeros((0, 3))}, "sources"),
    ({"targets": np.array([[np.inf, 0, 0]])}, "targets"),
    ({"sources": np.zeros((1, 4)), "targets": np.zeros((1, 4))}, "sources"),
    ({"w_con": -1.0}, "w_con"),
    ({"iterations": -1}, "iterations"),
    ({"num_nodes": 0}, "num_nodes"),
])
def test_bad_input(kwargs, field):
    args = {"vertices": np.eye(3), "sources": np.zeros((1, 3)), "targets": np.ones((1, 3))}
    args.update(kwargs)
    with pytest.raises(InputError) as err:
        embedded_deform(args.pop("vertices"), args.pop("sources"), args.pop("targets"), **args)
    assert err.value.field == field


def test_bad_graph():
    with pytest.raises(InputError) as err:
        DeformationGraph(np.eye(3), np.array([[1], [2], [3]]))
    assert err.value.field == "neighbours"
    with pytest.raises(InputError) as err:
        DeformationGraph(np.eye(3), np.array([[1], [2], [0]]), scale=0.0)
    assert err.value.field == "scale"
    with pytest.raises(InputError) as err:
        embedded_deform(np.eye(3), np.zeros((1, 3)), np.ones((1, 3)), graph="graph")
    assert err.value.field == "graph"
