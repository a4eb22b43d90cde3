"""Deformation dissimilarity and affinity-propagation clustering (shapefam.correspond.clustering)."""
from __future__ import annotations

import logging

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from shapefam.correspond import clustering
from shapefam.correspond.clustering import (Clustering, cluster_shapes, deformation_dissimilarity,
                                            dissimilarity_matrix)
from shapefam.errors import InputError
from shapefam.geometry.sampling import points_at, sample_faces


def boxes(spec) -> trimesh.Trimesh:
    parts = []
    for size, centre in spec:
        b = trimesh.creation.box(size)
        b.apply_translation(centre)
        parts.append(b)
    return trimesh.util.concatenate(parts)


L_SHAPE = [((1.0, 0.2, 0.3), (0.5, 0.1, 0.15)), ((0.2, 0.7, 0.3), (0.1, 0.55, 0.15)),
           ((0.2, 0.2, 0.6), (0.9, 0.1, 0.5))]
TABLE = [((1.0, 0.1, 1.0), (0, 1.0, 0))] + [((0.1, 1.0, 0.1), (x, 0.5, z))
                                            for x in (-0.45, 0.45) for z in (-0.45, 0.45)]


def sample(mesh, count, seed):
    return points_at(mesh, *sample_faces(mesh, count, np.random.default_rng(seed)))


def random_affine(rng):
    R1 = Rotation.from_rotvec(rng.normal(size=3) * 0.1).as_matrix()
    R2 = Rotation.from_rotvec(rng.normal(size=3) * 0.1).as_matrix()
    return R1 @ np.diag(rng.uniform(0.7, 1.4, 3)) @ R2, rng.normal(size=3)


@pytest.fixture(scope="module")
def l_cloud():
    return sample(boxes(L_SHAPE), 600, 0)


@pytest.fixture(scope="module")
def table_cloud():
    return sample(boxes(TABLE), 500, 1)


def test_affine_copy_is_near_zero_and_a_different_shape_is_not(l_cloud, table_cloud):
    A, b = random_affine(np.random.default_rng(0))
    same = deformation_dissimilarity(l_cloud, l_cloud @ A.T + b)
    resampled = deformation_dissimilarity(l_cloud, sample(boxes(L_SHAPE), 600, 7) @ A.T + b)
    other = deformation_dissimilarity(l_cloud, table_cloud)
    assert same < 1e-6
    assert resampled < 0.05  # only the sampling differs (about the sample spacing)
    assert other > 3 * resampled


def test_dissimilarity_is_symmetric(l_cloud, table_cloud):
    assert deformation_dissimilarity(l_cloud, table_cloud) == deformation_dissimilarity(table_cloud, l_cloud)


def test_matrix_matches_pairs_and_reports_progress(l_cloud, table_cloud):
    sets = [l_cloud, table_cloud, l_cloud[:300] * 2.0]
    seen = {}

    def progress(iterable, total):
        seen["total"] = total
        return iterable

    D = dissimilarity_matrix(sets, progress=progress)
    assert seen["total"] == 2  # rows: shape 0 against 1 and 2, shape 1 against 2
    assert D.shape == (3, 3) and D.dtype == np.float64
    np.testing.assert_array_equal(D, D.T)
    np.testing.assert_array_equal(np.diag(D), 0)
    assert D[0, 1] == pytest.approx(deformation_dissimilarity(l_cloud, table_cloud), rel=1e-12)


def test_matrix_from_worker_processes_equals_the_serial_one(l_cloud, table_cloud):
    from shapefam.correspond.clustering import MIN_SHAPES_FOR_WORKERS

    rng = np.random.default_rng(3)
    sets = [c[:150] * rng.uniform(0.5, 2.0) + rng.normal(0, 0.01, (150, 3))
            for c in [l_cloud, table_cloud] * (MIN_SHAPES_FOR_WORKERS // 2)]
    np.testing.assert_array_equal(dissimilarity_matrix(sets, workers=2), dissimilarity_matrix(sets))
    with pytest.raises(InputError, match="workers"):
        dissimilarity_matrix(sets, workers=0)


def test_bad_point_sets_raise(l_cloud):
    with pytest.raises(InputError, match=r"point_sets\[1\]"):
        dissimilarity_matrix([l_cloud, l_cloud[:, :2]])
    with pytest.raises(InputError, match="point_sets"):
        dissimilarity_matrix([])
    with pytest.raises(InputError, match="points_b"):
        deformation_dissimilarity(l_cloud, np.ones((10, 3)))  # zero extent
    with pytest.raises(InputError, match="iterations"):
        deformation_dissimilarity(l_cloud, l_cloud, iterations=-2)


def test_well_separated_groups_are_recovered():
    """Three shape types, three affine copies of each (independently sampled): three clusters."""
    meshes = [boxes(L_SHAPE), boxes(TABLE), trimesh.creation.annulus(0.3, 0.5, 0.2)]
    rng = np.random.default_rng(4)
    sets, truth = [], []
    for k in range(3):
        for copy in range(3):
            A, b = random_affine(rng)
            sets.append(sample(meshes[k], 300, 10 * k + copy) @ A.T + b)
            truth.append(k)
    D = dissimilarity_matrix(sets)
    result = cluster_shapes(D, seed=0)
    assert result.n_clusters == 3
    truth = np.array(truth)
    for k in range(3):  # each true group is exactly one cluster
        assert len(set(result.labels[truth == k])) == 1
    assert len(set(result.labels.tolist())) == 3
    for k, e in enumerate(result.exemplars):
        assert result.labels[e] == k


def test_chair_fine_classes():
    """On 9 generated chairs, affinity propagation puts all swivel chairs, and only them, in one
    cluster; benches and four-legged chairs are affinely alike (a bench is a wide chair) and are
    not fully separated, so only purity is asserted for them."""
    from shapefam.datasets.families import make_collection

    collection = make_collection("chairs", 9, 0)
    rng = np.random.default_rng(0)
    sets = [points_at(s.mesh, *sample_faces(s.mesh, 500, rng)) for s in collection]
    fine = np.array([s.metadata["fine_class"] for s in collection])
    result = cluster_shapes(dissimilarity_matrix(sets), seed=0)
    swivel = set(result.labels[fine == "swivel"].tolist())
    assert len(swivel) == 1
    assert set(fine[result.labels == swivel.pop()]) == {"swivel"}
    majority = sum(np.unique(fine[result.labels == k], return_counts=True)[1].max()
                   for k in range(result.n_clusters))
    assert majority / len(fine) >= 0.75


def line_dissimilarity(x):
    x = np.asarray(x, dtype=float)
    return np.abs(x[:, None] - x[None, :])


def test_part_counts_choose_the_exemplar():
    x = [0.0, 0.1, 0.2, 0.35, 0.4, 10.0, 10.1, 10.3]
    D = line_dissimilarity(x)
    plain = cluster_shapes(D)
    np.testing.assert_array_equal(plain.labels, [0, 0, 0, 0, 0, 1, 1, 1])
    np.testing.assert_array_equal(plain.exemplars, [2, 6])  # the medoids
    # cluster 0: shapes 0 and 3 have the most parts; 3 is closer to the others (0.8 < 1.05)
    # cluster 1: shapes 5 and 7 have the most parts; 5 is closer to the others (0.4 < 0.5)
    counts = np.array([4, 1, 2, 4, 1, 5, 1, 5])
    parts = cluster_shapes(D, part_counts=counts)
    np.testing.assert_array_equal(parts.labels, plain.labels)
    np.testing.assert_array_equal(parts.exemplars, [3, 5])


def test_preference_controls_the_number_of_clusters():
    D = line_dissimilarity([0.0, 0.1, 0.2, 0.35, 0.4, 10.0, 10.1, 10.3])
    assert cluster_shapes(D, preference=0.0).n_clusters == 8
    assert cluster_shapes(D, preference=-1e3).n_clusters == 1


def test_non_convergence_falls_back_to_one_cluster(caplog):
    """Two identical shapes make affinity propagation oscillate between them (sklearn finds no
    exemplar); the result is one cluster around the medoid."""
    D = np.array([[0.0, 0.0, 2.0], [0.0, 0.0, 2.0], [2.0, 2.0, 0.0]])
    with caplog.at_level(logging.WARNING, logger="shapefam.correspond.clustering"):
        result = cluster_shapes(D, seed=0)
    assert "did not converge" in caplog.text
    np.testing.assert_array_equal(result.labels, [0, 0, 0])
    np.testing.assert_array_equal(result.exemplars, [0])
    with_parts = cluster_shapes(D, part_counts=[1, 2, 1], seed=0)
    np.testing.assert_array_equal(with_parts.exemplars, [1])


def test_non_convergence_with_exemplars_also_falls_back(caplog):
    """sklearn may return exemplars with a ConvergenceWarning; those are not trusted either."""
    D = np.array([[0, 1, 4, 0, 1], [1, 0, 0, 4, 1], [4, 0, 0, 1, 3], [0, 4, 1, 0, 2], [1, 1, 3, 2, 0]],
                 dtype=float)
    with caplog.at_level(logging.WARNING, logger="shapefam.correspond.clustering"):
        result = cluster_shapes(D, seed=0)
    assert "did not converge" in caplog.text
    assert result.n_clusters == 1
    np.testing.assert_array_equal(result.exemplars, [int(np.argmin(D.sum(axis=1)))])


def test_a_fake_estimator_without_exemplars_falls_back(monkeypatch, caplog):
    class NoExemplars:
        def __init__(self, **kwargs):
            pass

        def fit(self, S):
            self.cluster_centers_indices_ = np.array([], dtype=int)
            self.labels_ = np.full(len(S), -1)
            self.n_iter_ = 200
            return self

    monkeypatch.setattr(clustering, "AffinityPropagation", NoExemplars)
    D = line_dissimilarity([0.0, 1.0, 3.0, 3.5, 4.0])
    with caplog.at_level(logging.WARNING, logger="shapefam.correspond.clustering"):
        result = cluster_shapes(D)
    assert "did not converge" in caplog.text
    np.testing.assert_array_equal(result.labels, 0)
    np.testing.assert_array_equal(result.exemplars, [2])  # summed dissimilarities 11.5, 8.5, 6.5, 7, 8.5


def test_one_shape_is_one_cluster():
    result = cluster_shapes(np.zeros((1, 1)))
    assert isinstance(result, Clustering)
    np.testing.assert_array_equal(result.labels, [0])
    np.testing.assert_array_equal(result.exemplars, [0])
    with pytest.raises(Exception):
        result.labels = np.zeros(1)  # frozen


@pytest.mark.parametrize("D, kwargs, field, words", [
    (np.zeros((2, 3)), {}, "dissimilarity", "square"),
    (np.zeros(3), {}, "dissimilarity", "2-D"),
    (np.zeros((0, 0)), {}, "dissimilarity", "at least one"),
    (np.array([[0.0, 1.0], [1.1, 0.0]]), {}, "dissimilarity", "symmetric"),
    (np.array([[0.0, -1.0], [-1.0, 0.0]]), {}, "dissimilarity", "non-negative"),
    (np.array([[0.0, np.nan], [np.nan, 0.0]]), {}, "dissimilarity", "NaN"),
    (np.zeros((2, 2)), dict(part_counts=[1, 2, 3]), "part_counts", "shape"),
    (np.zeros((2, 2)), dict(part_counts=[1.0, 2.0]), "part_counts", "dtype"),
    (np.zeros((2, 2)), dict(part_counts=[1, -2]), "part_counts", "non-negative"),
    (np.zeros((2, 2)), dict(preference=float("nan")), "preference", "finite"),
    (np.zeros((2, 2)), dict(seed=-1), "seed", "integer"),
])
def test_bad_cluster_input_raises(D, kwargs, field, words):
    with pytest.raises(InputError, match=words) as err:
        cluster_shapes(D, **kwargs)
    assert err.value.field == field
