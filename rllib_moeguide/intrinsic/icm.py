"""Intrinsic Curiosity Module, forward model only (Pathak et al., 2017; Li et al., 2019).

The paper's ER+ICM baseline uses only ICM's forward model in the off-policy setting.
Without the inverse model there is nothing to shape the features, so they come from a
fixed random encoder ``phi: obs -> 256 -> 128`` (learned features would collapse to a
constant the forward model predicts trivially). The forward model
``concat(phi(s), a) -> 256 -> 256 -> 128`` predicts ``phi(s')``; the intrinsic reward is
its error ``0.5 * mean((f(phi(s), a) - phi(s'))**2)``, large for surprising transitions.
"""

from __future__ import annotations

import torch

from rllib_moeguide.intrinsic.online import OnlineIntrinsicReward, mlp

__all__ = ["ICM"]


class ICM(OnlineIntrinsicReward):
    def __init__(self, obs_dim: int, action_dim: int, **kwargs) -> None:
        super().__init__(obs_dim, action_dim, **kwargs)
        self.encoder = mlp([self.obs_dim, self.hidden, self.feature_dim], self.generator).requires_grad_(False)
        self.forward_model = mlp(
            [self.feature_dim + self.action_dim, self.hidden, self.hidden, self.feature_dim], self.generator
        )
        self._make_optimizer()

    def raw_reward_and_loss(self, obs, actions, next_obs):
        with torch.no_grad():
            phi, phi_next = self.encoder(obs), self.encoder(next_obs)
        error = 0.5 * (self.forward_model(torch.cat([phi, actions], dim=1)) - phi_next).square().mean(dim=1)
        return error.detach(), error.mean()
