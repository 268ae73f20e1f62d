"""Synthetic state sets with known structure, shared by the similarity-model tests."""

import numpy as np


def curve_in_8d(n: int, seed: int = 0) -> np.ndarray:
    """Points on a closed 1-D curve embedded in 8-D by a fixed random linear map, ``(n, 8)``."""
    rng = np.random.default_rng(seed)
    t = rng.uniform(0, 2 * np.pi, size=n)
    features = np.stack([np.cos(t), np.sin(t), np.cos(2 * t), np.sin(2 * t)], axis=1)
    embed = np.random.default_rng(1234).normal(size=(4, 8))
    return (features @ embed).astype(np.float32)


def off_curve_8d(n: int, seed: int = 1) -> np.ndarray:
    """Gaussian points with the curve's mean and per-feature spread, but off the curve."""
    ref = curve_in_8d(4000, seed=99)
    rng = np.random.default_rng(seed)
    return (ref.mean(0) + rng.normal(size=(n, 8)) * ref.std(0)).astype(np.float32)


def three_lines_in_8d(n: int, seed: int = 0) -> np.ndarray:
    """Three clusters, each on a different line through a different centre in 8-D, ``(n, 8)``."""
    rng = np.random.default_rng(seed)
    geometry = np.random.default_rng(4321)
    centres = geometry.normal(scale=3.0, size=(3, 8))
    directions = geometry.normal(size=(3, 8))
    cluster = rng.integers(0, 3, size=n)
    t = rng.uniform(-1, 1, size=(n, 1))
    return (centres[cluster] + t * directions[cluster]).astype(np.float32)
