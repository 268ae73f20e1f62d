"""R_sim: MoE-GUIDE's intrinsic reward, a fitted similarity model composed with the mapping g."""

from __future__ import annotations

from typing import Any

import numpy as np

from rllib_moeguide.rewards import RewardMapping
from rllib_moeguide.similarity import SimilarityModel

__all__ = ["SimilarityReward"]


class SimilarityReward:
    """``R_sim(s) = g(L(s))``: fixed once fitted, so it is computed once per transition.

    Args:
        model: A fitted :class:`~rllib_moeguide.similarity.SimilarityModel`.
        mapping: The loss -> reward mapping ``g``.
    """

    def __init__(self, model: SimilarityModel, mapping: RewardMapping) -> None:
        if not model.fitted:
            raise ValueError("SimilarityReward needs a fitted similarity model (call fit() or load() first)")
        self.model = model
        self.mapping = mapping

    @property
    def obs_dim(self) -> int:
        return self.model.obs_dim

    def __call__(self, states: np.ndarray) -> np.ndarray:
        """``(batch, obs_dim) -> (batch,)`` float32 rewards in ``[0, mapping.scale]``."""
        return self.mapping(self.model.loss(states))

    def get_state(self) -> dict[str, Any]:
        """Picklable and msgpack-able state (model file bytes + mapping arguments)."""
        return {"model": self.model.to_bytes(), "mapping": self.mapping.to_dict()}

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> SimilarityReward:
        return cls(
            SimilarityModel.from_bytes(state["model"], source="checkpointed similarity model"),
            RewardMapping(**state["mapping"]),
        )
