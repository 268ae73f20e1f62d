"""Small statistics for judging a similarity model: how well its loss separates states."""

from __future__ import annotations

import numpy as np

__all__ = ["roc_auc", "quantiles"]


def roc_auc(expert_losses: np.ndarray, other_losses: np.ndarray) -> float:
    """Probability that a random non-expert state has a higher loss than a random expert state.

    1.0: the loss separates the two sets perfectly; 0.5: no better than chance. Ties
    count one half (the Mann-Whitney U statistic, computed from ranks in O(n log n)).

    Args:
        expert_losses: ``(n,)`` losses of expert (demonstration) states.
        other_losses: ``(m,)`` losses of other states (e.g. random-policy states).
    """
    a = np.asarray(expert_losses, dtype=np.float64).ravel()
    b = np.asarray(other_losses, dtype=np.float64).ravel()
    if a.size == 0 or b.size == 0:
        raise ValueError(f"roc_auc needs losses in both sets, got {a.size} and {b.size}")
    both = np.concatenate([a, b])
    order = np.argsort(both, kind="mergesort")
    ranks = np.empty(both.size)
    sorted_values = both[order]
    # Average ranks over ties.
    _, first, counts = np.unique(sorted_values, return_index=True, return_counts=True)
    average = first + (counts + 1) / 2.0
    ranks[order] = np.repeat(average, counts)
    rank_sum_other = ranks[a.size :].sum()
    u = rank_sum_other - b.size * (b.size + 1) / 2.0
    return float(u / (a.size * b.size))


def quantiles(values: np.ndarray, qs=(0.05, 0.5, 0.95)) -> np.ndarray:
    """Quantiles of ``values`` (``(len(qs),)``)."""
    return np.quantile(np.asarray(values, dtype=np.float64), qs)
