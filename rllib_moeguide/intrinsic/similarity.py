"""R_sim: MoE-GUIDE's intrinsic reward, a fitted similarity model composed with the mapping g."""

from __future__ import annotations

from typing import Any

import numpy as np

from rllib_moeguide.demos.io import Demonstrations
from rllib_moeguide.demos.stacking import stack_demos, stack_frames
from rllib_moeguide.rewards import RewardMapping
from rllib_moeguide.similarity import SimilarityModel

__all__ = ["SimilarityReward"]


class SimilarityReward:
    """``R_sim(s) = g(L(s))``: fixed once fitted, so it is computed once per transition.

    With ``frame_offset`` (frame stacking, :mod:`rllib_moeguide.demos.stacking`) the model scores the state together
    with its change over ``frame_offset`` env steps, ``L((s_t, s_t - s_{t-k}))``: callers pass each state's pair
    (``previous``), the state ``k`` steps back in its episode.

    Args:
        model: A fitted :class:`~rllib_moeguide.similarity.SimilarityModel` (of ``2 d`` features when stacked).
        mapping: The loss -> reward mapping ``g``.
        frame_offset: ``k`` of the stacked states the model was fitted on; None: plain states (the paper's).
    """

    def __init__(self, model: SimilarityModel, mapping: RewardMapping, frame_offset: int | None = None) -> None:
        if not model.fitted:
            raise ValueError("SimilarityReward needs a fitted similarity model (call fit() or load() first)")
        if frame_offset is not None and (int(frame_offset) < 1 or model.obs_dim % 2):
            raise ValueError(
                f"SimilarityReward: frame_offset {frame_offset!r} needs an integer >= 1 and a model of stacked states "
                f"(an even width, 2 x the state's), got a model of {model.obs_dim} features"
            )
        self.model = model
        self.mapping = mapping
        self.frame_offset = None if frame_offset is None else int(frame_offset)

    @property
    def stacked(self) -> bool:
        """Whether the model scores frame-stacked states (then every call needs ``previous``)."""
        return self.frame_offset is not None

    @property
    def obs_dim(self) -> int:
        """The width of the states it scores (the env's observation), stacked or not."""
        return self.model.obs_dim // 2 if self.stacked else self.model.obs_dim

    def features(self, states: np.ndarray, previous: np.ndarray | None = None) -> np.ndarray:
        """What the model scores: ``states`` ``(batch, obs_dim)``, or them stacked with ``previous``
        ``(batch, 2 obs_dim)``."""
        if not self.stacked:
            return states
        if previous is None:
            raise ValueError(
                f"SimilarityReward: the model scores frame-stacked states (frame_offset {self.frame_offset}): pass "
                "each state's pair, the state frame_offset env steps earlier in its episode"
            )
        return stack_frames(states, previous)

    def episode_features(self, demos: Demonstrations) -> np.ndarray:
        """What the model scores for every state of ``demos`` (whole episodes, e.g. a rollout's or the
        demonstrations at full rate): their states, or each stacked with its frame ``frame_offset`` env steps back in
        its episode (its first state while fewer precede it), ``(len(demos), model.obs_dim)``."""
        if not self.stacked:
            return demos.states
        return stack_demos(demos, self.frame_offset, check=False).states

    def __call__(self, states: np.ndarray, previous: np.ndarray | None = None) -> np.ndarray:
        """``(batch, obs_dim) [, (batch, obs_dim)] -> (batch,)`` float32 rewards in ``[0, mapping.scale]``."""
        return self.mapping(self.model.loss(self.features(states, previous)))

    def get_state(self) -> dict[str, Any]:
        """Picklable and msgpack-able state (model file bytes + mapping arguments + frame offset)."""
        state = {"model": self.model.to_bytes(), "mapping": self.mapping.to_dict()}
        if self.stacked:  # absent for plain states: older checkpoints read the same
            state["frame_offset"] = self.frame_offset
        return state

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> SimilarityReward:
        return cls(
            SimilarityModel.from_bytes(state["model"], source="checkpointed similarity model"),
            RewardMapping(**state["mapping"]),
            state.get("frame_offset"),
        )
