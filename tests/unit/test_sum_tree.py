"""The vectorised sum-tree behind the flat path's prioritized replay."""

import numpy as np
import pytest

from rllib_moeguide.rllib.replay.sum_tree import SumTree


@pytest.mark.parametrize("capacity", [1, 5, 8, 1000])
def test_total_min_and_leaves_follow_batched_sets(capacity):
    rng = np.random.default_rng(capacity)
    tree, reference = SumTree(capacity), np.zeros(capacity)
    for _ in range(20):
        idx = rng.integers(0, capacity, size=min(capacity, 7))
        values = rng.uniform(0.1, 5.0, size=len(idx))
        tree.set(idx, values)
        for i, v in zip(idx, values):  # numpy assignment: the last duplicate wins
            reference[i] = v
        assert tree.total() == pytest.approx(reference.sum(), rel=1e-12)
        assert tree.min() == reference[reference > 0].min()
        np.testing.assert_array_equal(tree[np.arange(capacity)], reference)


@pytest.mark.parametrize("capacity", [1, 6, 1024])
def test_one_item_sets_build_the_tree_a_batched_set_builds(capacity):
    # set() takes a scalar path for one index (one new transition per env step): the same nodes, bit for bit.
    rng = np.random.default_rng(capacity)
    one_by_one, batched = SumTree(capacity), SumTree(capacity)
    idx = rng.integers(0, capacity, size=50)
    values = rng.uniform(0.0, 5.0, size=50)
    for i, v in zip(idx, values):
        one_by_one.set(np.array([i]), v)
        batched.set(np.array([i, i]), np.array([v, v]))  # two items: the vectorised path
    np.testing.assert_array_equal(one_by_one._sum, batched._sum)
    np.testing.assert_array_equal(one_by_one._min, batched._min)
    with pytest.raises(IndexError):
        one_by_one.set(np.array([capacity]), 1.0)
    with pytest.raises(ValueError):
        one_by_one.set(np.array([0]), float("nan"))


def test_find_returns_the_item_whose_prefix_interval_holds_the_value():
    tree = SumTree(6)
    priorities = np.array([1.0, 0.0, 2.0, 0.5, 0.0, 3.0])
    tree.set(np.arange(6), priorities)
    bounds = np.cumsum(priorities)
    values = np.linspace(0, bounds[-1], 500, endpoint=False)
    expected = np.searchsorted(bounds, values, side="right")
    np.testing.assert_array_equal(tree.find(values), expected)
    assert not np.isin(tree.find(values), [1, 4]).any()  # zero priority: never found


def test_sampling_is_proportional_to_priority():
    tree = SumTree(4)
    tree.set(np.arange(4), [1.0, 2.0, 3.0, 4.0])
    counts = np.bincount(tree.sample(200_000, np.random.default_rng(0)), minlength=4)
    np.testing.assert_allclose(counts / counts.sum(), [0.1, 0.2, 0.3, 0.4], atol=0.005)


def test_bad_input_is_refused():
    tree = SumTree(4)
    with pytest.raises(IndexError, match=r"\[0, 4\)"):
        tree.set([4], [1.0])
    with pytest.raises(ValueError, match="finite and >= 0"):
        tree.set([0], [np.nan])
    with pytest.raises(ValueError, match="empty"):
        tree.sample(3, np.random.default_rng(0))
    with pytest.raises(ValueError, match="capacity"):
        SumTree(0)


def test_state_round_trip():
    tree = SumTree(10)
    tree.set(np.arange(10), np.arange(1, 11, dtype=float))
    other = SumTree(10)
    other.set_state(tree.get_state())
    values = np.random.default_rng(1).uniform(0, tree.total(), 100)
    np.testing.assert_array_equal(other.find(values), tree.find(values))
    with pytest.raises(ValueError, match="capacity"):
        SumTree(11).set_state(tree.get_state())
