"""Gridworld studies of the paper's supplement: exploration patterns of intrinsic rewards, gap sizes."""

from rllib_moeguide.tools.gridworld.exploration import (
    EXPLORERS,
    Exploration,
    demonstration_cells,
    explore,
    fit_similarity,
)

__all__ = ["EXPLORERS", "Exploration", "explore", "demonstration_cells", "fit_similarity"]
