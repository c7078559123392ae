"""Skeleton data and the graph pyramid against the authors' recorded matrices."""

import json

import numpy as np
import pytest

from model_runtime.graph import Graph, hop_distance, spatial_partitions, upsample_matrix
from model_runtime.skeletons import SKELETONS, get_skeleton

FIXTURE = "ntu60_mlp4_t64"


@pytest.fixture(scope="module")
def ref(fixture_dir):
    npz = np.load(fixture_dir / f"{FIXTURE}.npz")
    meta = json.loads((fixture_dir / f"{FIXTURE}.json").read_text())
    return {k: npz[k] for k in npz.files if k.startswith("graph/")}, meta


def test_ntu_adjacency_equals_fixture(ref):
    arrays, meta = ref
    g = Graph("ntu25")
    assert [lv.num_nodes for lv in g.levels] == meta["graph"]["num_nodes_per_level"]
    assert [lv.center for lv in g.levels] == meta["graph"]["center_node_per_level"]
    for lvl in range(4):
        want = arrays[f"graph/A/{lvl}"]
        assert g.levels[lvl].A.shape == want.shape
        assert g.levels[lvl].A.dtype == np.float32
        np.testing.assert_array_equal(g.levels[lvl].A, want)


def test_ntu_upsample_entries_equal_fixture(ref):
    _, meta = ref
    recorded = meta["graph"]["upsample_mapping_per_level"]
    sk = get_skeleton("ntu25")
    for lvl in range(3):
        ours = [list(e) for e in sk.coarse_levels[lvl].upsample]
        assert ours == recorded[str(lvl)]


def test_upsample_rule_coarsest_level_is_halved():
    g = Graph("ntu25")
    x = np.array([[[[3.0]]]], np.float32)  # (N, C, T, V=1)
    y = g.upsample(x, to_level=2)
    np.testing.assert_allclose(y[0, 0, 0], [1.5, 1.5, 1.5, 1.5, 3.0])
    h = Graph("h36m16").upsample(x, to_level=2)
    np.testing.assert_allclose(h[0, 0, 0], [1.5, 3.0])


def test_upsample_means_and_keeps_order():
    sk = get_skeleton("ntu25")
    g = Graph(sk)
    coarse = np.arange(11, dtype=np.float32) * 10 + 1  # joint j of level 1 has value 10 j + 1
    fine = g.upsample(coarse, to_level=0)
    entries = {e[0]: e[1:] for e in sk.coarse_levels[0].upsample}
    kept_pos = [p for p in range(25) if p not in entries]
    np.testing.assert_allclose(fine[kept_pos], coarse)
    for idx, src in entries.items():
        assert fine[idx] == pytest.approx(np.mean(coarse[list(src)]))


def test_downsample_keeps_listed_joints():
    g = Graph("ntu25")
    x = np.arange(25, dtype=np.float32)
    np.testing.assert_array_equal(g.downsample(x, 1), [0, 2, 5, 7, 9, 11, 13, 14, 17, 18, 20])
    assert g.downsample(g.downsample(g.downsample(x, 1), 2), 3).tolist() == [20.0]


@pytest.mark.parametrize("name", sorted(SKELETONS))
def test_partitions_are_column_normalised(name):
    for lv in Graph(name).levels:
        deg = 1 + np.array(
            [sum(i == j or k == j for i, k in lv.edges) for j in range(lv.num_nodes)]
        )
        np.testing.assert_allclose(lv.A.sum(axis=(0, 1)), 1.0, rtol=1e-6)  # every target column
        np.testing.assert_allclose(np.diag(lv.A[0]), 1.0 / deg, rtol=1e-6)
        assert lv.A.shape == (3, lv.num_nodes, lv.num_nodes)


@pytest.mark.parametrize("name", sorted(SKELETONS))
def test_skeleton_parents_form_the_level0_tree(name):
    sk = SKELETONS[name]
    assert len(sk.parents) == sk.num_joints == len(set(sk.joint_names))
    assert sk.parents.count(-1) == 1
    parent_edges = {frozenset((j, p)) for j, p in enumerate(sk.parents) if p >= 0}
    assert parent_edges == {frozenset(e) for e in sk.edges}


def test_h36m_pyramid_sizes_and_centres():
    g = Graph("h36m16")
    assert [lv.num_nodes for lv in g.levels] == [16, 7, 2, 1]
    assert [lv.center for lv in g.levels] == [8, 3, 1, 0]
    # the kept joints of each coarser level include the finer centre, which becomes its centre
    for lvl in range(1, 4):
        keep = g.levels[lvl].keep
        assert keep[g.levels[lvl].center] == g.levels[lvl - 1].center


def test_partition_rule_on_a_chain():
    # chain 0-1-2 with centre 0: edge 1->0 (source farther) goes to k=1, 0->1 to k=2,
    # 2->1 (source beyond one hop, target at one hop) to k=1, 1->2 (source closer) to k=2
    A = spatial_partitions(3, [(0, 1), (1, 2)], center=0)
    assert A[1, 1, 0] > 0 and A[2, 1, 0] == 0
    assert A[2, 0, 1] > 0 and A[1, 0, 1] == 0
    assert A[1, 2, 1] > 0 and A[2, 1, 2] > 0 and A[1, 1, 2] == 0
    assert np.isinf(hop_distance(3, [(0, 1), (1, 2)])[0, 2])


def test_bad_upsample_entries_are_refused():
    with pytest.raises(ValueError, match="do not build"):
        upsample_matrix(2, 5, [(0, 0)])
    with pytest.raises(ValueError, match="outside"):
        upsample_matrix(1, 2, [(0, 3)])
