"""Random Network Distillation (Burda et al., 2019), the paper's ER+RND baseline.

A fixed random target network ``f`` and a trained predictor ``f_hat``, both
``obs -> 256 -> 256 -> 128``; the intrinsic reward of a transition is the predictor's
error on the next state, ``mean((f_hat(s') - f(s'))**2)``, large for rarely seen states.
"""

from __future__ import annotations

import torch

from rllib_moeguide.intrinsic.online import OnlineIntrinsicReward, mlp

__all__ = ["RND"]


class RND(OnlineIntrinsicReward):
    def __init__(self, obs_dim: int, action_dim: int, **kwargs) -> None:
        super().__init__(obs_dim, action_dim, **kwargs)
        sizes = [self.obs_dim, self.hidden, self.hidden, self.feature_dim]
        self.target = mlp(sizes, self.generator).requires_grad_(False)
        self.predictor = mlp(sizes, self.generator)
        self._make_optimizer()

    def raw_reward_and_loss(self, obs, actions, next_obs):
        with torch.no_grad():
            target = self.target(next_obs)
        error = (self.predictor(next_obs) - target).square().mean(dim=1)
        return error.detach(), error.mean()
