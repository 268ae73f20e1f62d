"""A vectorised sum-tree (with a min-tree beside it) for prioritized replay.

The tree is a flat array of ``2 * capacity`` nodes (capacity rounded up to a power of
two): leaves at ``[capacity, 2 * capacity)``, node ``i`` holding the sum of ``2i`` and
``2i + 1``, the total at node 1. Every operation takes a whole batch of indices at once
and walks the ``log2(capacity)`` levels with numpy, so one update or one draw of a
256-item batch costs ~20 numpy calls instead of 256 x 20 Python steps (RLlib's
``SumSegmentTree`` works item by item).
"""

from __future__ import annotations

import numpy as np

__all__ = ["SumTree"]


class SumTree:
    """Priorities of ``capacity`` items: batched set, total, minimum and proportional draws.

    Args:
        capacity: Number of items (leaves). Unused leaves hold priority 0 (sum) and
            +inf (min), so they are never drawn and never the minimum.
    """

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"SumTree capacity must be >= 1, got {capacity}")
        self.capacity = int(capacity)
        self._leaves = 1 << max(0, (self.capacity - 1).bit_length())
        self._depth = self._leaves.bit_length() - 1
        self._sum = np.zeros(2 * self._leaves, dtype=np.float64)
        self._min = np.full(2 * self._leaves, np.inf, dtype=np.float64)

    # ------------------------------------------------------------------ updates
    def set(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        """Set the priorities of items ``indices`` (repeated indices: the last value wins)."""
        indices = np.asarray(indices, dtype=np.int64)
        if indices.size == 0:
            return
        if indices.min() < 0 or indices.max() >= self.capacity:
            raise IndexError(
                f"SumTree.set: indices must be in [0, {self.capacity}), got [{indices.min()}, {indices.max()}]"
            )
        priorities = np.broadcast_to(np.asarray(priorities, dtype=np.float64), indices.shape)
        if not np.all(np.isfinite(priorities)) or np.any(priorities < 0):
            raise ValueError("SumTree.set: priorities must be finite and >= 0")
        if indices.size == 1:  # one new transition per env step: Python scalars beat ~80 numpy calls
            self._set_one(int(indices[0]), float(priorities[0]))
            return
        nodes = indices + self._leaves
        self._sum[nodes] = priorities  # numpy fancy assignment: the last duplicate wins
        self._min[nodes] = priorities
        # Level by level up to the root. Repeated parents are recomputed from the same,
        # already final children, so writing them more than once is harmless (cheaper
        # than deduplicating with np.unique at every level).
        for _ in range(self._depth):
            nodes = nodes >> 1
            left = 2 * nodes
            self._sum[nodes] = self._sum[left] + self._sum[left + 1]
            self._min[nodes] = np.minimum(self._min[left], self._min[left + 1])

    def _set_one(self, index: int, priority: float) -> None:
        total, low = self._sum, self._min
        node = index + self._leaves
        total[node] = low[node] = priority
        for _ in range(self._depth):
            node >>= 1
            left = 2 * node
            total[node] = total[left] + total[left + 1]
            low[node] = min(low[left], low[left + 1])

    # ------------------------------------------------------------------ queries
    def total(self) -> float:
        return float(self._sum[1])

    def min(self) -> float:
        """The smallest priority among set items (+inf if none)."""
        return float(self._min[1])

    def __getitem__(self, indices) -> np.ndarray:
        return self._sum[np.asarray(indices, dtype=np.int64) + self._leaves]

    def find(self, values: np.ndarray) -> np.ndarray:
        """For each value in ``[0, total)``: the item whose prefix-sum interval contains it."""
        values = np.array(values, dtype=np.float64)
        nodes = np.ones(values.shape, dtype=np.int64)
        left_sums = self._sum[::2]  # node i's left child 2i is entry i
        for _ in range(self._depth):
            left_sum = left_sums[nodes]
            go_right = values >= left_sum
            values -= left_sum * go_right
            nodes = 2 * nodes + go_right
        items = nodes - self._leaves
        # Rounding can step onto a zero-priority leaf at the far right; fall back to the last
        # non-empty item left of it.
        bad = self._sum[nodes] <= 0.0
        if np.any(bad):
            nonzero = np.flatnonzero(self._sum[self._leaves : self._leaves + self.capacity] > 0)
            if nonzero.size == 0:
                raise ValueError("SumTree.find: the tree is empty (all priorities are 0)")
            pos = np.searchsorted(nonzero, items[bad], side="right") - 1
            items[bad] = nonzero[np.clip(pos, 0, None)]
        return items

    def sample(self, batch_size: int, rng: np.random.Generator) -> np.ndarray:
        """``batch_size`` items drawn with probability proportional to priority (with replacement)."""
        total = self.total()
        if not total > 0:
            raise ValueError("SumTree.sample: the tree is empty (all priorities are 0)")
        return self.find(rng.random(batch_size) * total)

    # ------------------------------------------------------------------ state
    def get_state(self) -> dict:
        return {"capacity": self.capacity, "sum": self._sum.copy(), "min": self._min.copy()}

    def set_state(self, state: dict) -> None:
        if int(state["capacity"]) != self.capacity:
            raise ValueError(f"SumTree.set_state: capacity {state['capacity']} != this tree's {self.capacity}")
        self._sum[:] = state["sum"]
        self._min[:] = state["min"]
