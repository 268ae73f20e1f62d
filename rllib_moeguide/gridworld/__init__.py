"""Gridworld studies of the paper's supplement: exploration patterns of intrinsic rewards, gap sizes."""

from rllib_moeguide.gridworld.exploration import METHODS, Exploration, demonstration_cells, explore, fit_similarity

__all__ = ["METHODS", "Exploration", "explore", "demonstration_cells", "fit_similarity"]
