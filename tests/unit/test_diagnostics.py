"""ROC AUC of loss separation."""

import numpy as np
import pytest

from rllib_moeguide.diagnostics import roc_auc


def test_perfect_none_and_reversed_separation():
    assert roc_auc([0.1, 0.2], [0.5, 0.9]) == 1.0
    assert roc_auc([0.5, 0.9], [0.1, 0.2]) == 0.0
    assert roc_auc([1.0, 1.0], [1.0, 1.0]) == 0.5


def test_matches_pairwise_definition():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=50).round(1), rng.normal(0.5, size=70).round(1)
    pairwise = ((b[None, :] > a[:, None]) + 0.5 * (b[None, :] == a[:, None])).mean()
    assert roc_auc(a, b) == pytest.approx(pairwise)


def test_empty_set_is_an_error():
    with pytest.raises(ValueError, match="both sets"):
        roc_auc([], [1.0])
