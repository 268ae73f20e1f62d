"""Per-feature input standardisation fitted on demonstration states."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

__all__ = ["Normalizer"]

# A feature whose demonstration values vary by less than this is treated as constant:
# it is centred but not scaled, so that a deviation from the expert's constant value is
# measured in the feature's own units instead of being blown up by 1 / ~0.
MIN_STD = 1e-6


class Normalizer(nn.Module):
    """``(x - mean) / std`` with mean and std fitted on (possibly NaN-holed) states.

    The statistics are buffers, so they travel in ``state_dict`` and in the model file.
    A disabled normaliser keeps ``mean = 0``, ``std = 1`` and is skipped at run time.

    Args:
        obs_dim: Number of features ``d``.
        enabled: Whether :meth:`fit` estimates statistics (``False``: identity).
    """

    def __init__(self, obs_dim: int, enabled: bool = True) -> None:
        super().__init__()
        self.enabled = bool(enabled)
        self.register_buffer("mean", torch.zeros(obs_dim))
        self.register_buffer("std", torch.ones(obs_dim))

    def fit(self, states: np.ndarray) -> None:
        """Estimate per-feature mean and std, ignoring NaN entries.

        Args:
            states: ``(batch, obs_dim)``; a feature observed in no state keeps mean 0 and std 1.
        """
        if not self.enabled:
            return
        # float64: squares of float32 states above ~1e19 overflow float32 (std = inf would make
        # every standardised state 0, i.e. every state "expert-like").
        x = np.asarray(states, dtype=np.float64)
        seen = ~np.isnan(x).all(axis=0)
        if seen.all():
            mean, std = np.nanmean(x, axis=0), np.nanstd(x, axis=0)
        else:  # a feature no state observes (declared unobserved) keeps 0 / 1
            mean, std = np.zeros(x.shape[1]), np.ones(x.shape[1])
            mean[seen], std[seen] = np.nanmean(x[:, seen], axis=0), np.nanstd(x[:, seen], axis=0)
        std = np.where(std < MIN_STD, 1.0, std)
        limit = float(np.finfo(np.float32).max)
        too_large = np.flatnonzero(~(np.abs(mean) <= limit) | ~(std <= limit))
        if too_large.size:
            raise ValueError(
                f"fit(): feature(s) {too_large.tolist()} have a mean or spread beyond float32's range "
                f"({limit:.3g}); rescale them before fitting"
            )
        self.mean.copy_(torch.as_tensor(mean, dtype=torch.float32))
        self.std.copy_(torch.as_tensor(std, dtype=torch.float32))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Standardise ``x``: ``(batch, obs_dim) -> (batch, obs_dim)``."""
        if not self.enabled:
            return x
        return (x - self.mean) / self.std
