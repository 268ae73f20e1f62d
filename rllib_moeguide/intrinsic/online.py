"""Base of the intrinsic-reward baselines that keep learning during RL (RND, ICM).

Unlike R_sim, their reward changes as they train, so it is computed on every sampled
replay batch, not stored. Shared choices (paper appendix "RND & ICM", after RLeXplore):
observations standardised with running statistics (clipped to +-5), rewards divided by
a running std of the raw intrinsic reward, Adam with lr 3e-4, MLPs with hidden width 256
and 128-d features, orthogonal initialisation.
"""

from __future__ import annotations

import io
from typing import Any

import numpy as np
import torch
from torch import nn

from rllib_moeguide.intrinsic.running_stats import RunningMeanStd

__all__ = ["OnlineIntrinsicReward", "mlp"]


def mlp(sizes: list[int], generator: torch.Generator) -> nn.Sequential:
    """ReLU MLP with orthogonal weights (gain sqrt 2, last layer 1) and zero biases."""
    layers: list[nn.Module] = []
    for i, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:])):
        layer = nn.Linear(n_in, n_out)
        last = i == len(sizes) - 2
        with torch.no_grad():
            weight = torch.empty(n_out, n_in)
            # nn.init.orthogonal_ has no generator argument: draw the Gaussian ourselves.
            weight.normal_(generator=generator)
            q, r = torch.linalg.qr(weight if n_out >= n_in else weight.T)
            q = q * torch.sign(torch.diagonal(r))
            layer.weight.copy_((q if n_out >= n_in else q.T) * (1.0 if last else np.sqrt(2.0)))
            layer.bias.zero_()
        layers.append(layer)
        if not last:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class OnlineIntrinsicReward(nn.Module):
    """Shared machinery: normalisers, optimiser, :meth:`reward_and_update`, state.

    Subclasses implement :meth:`raw_reward_and_loss`.

    Args:
        obs_dim: Observation width.
        action_dim: Action width (used by ICM's forward model).
        feature_dim: Width of the (random or predicted) features.
        hidden: Hidden width of every MLP.
        lr: Adam learning rate.
        seed: Seed of the initialisation.
    """

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        *,
        feature_dim: int = 128,
        hidden: int = 256,
        lr: float = 3e-4,
        seed: int = 0,
    ) -> None:
        super().__init__()
        self.obs_dim, self.action_dim = int(obs_dim), int(action_dim)
        self.feature_dim, self.hidden, self.lr = int(feature_dim), int(hidden), float(lr)
        self.generator = torch.Generator().manual_seed(int(seed))
        self.obs_rms = RunningMeanStd((self.obs_dim,))
        self.reward_rms = RunningMeanStd(())
        self.num_updates = 0

    def _make_optimizer(self) -> None:
        self.optimizer = torch.optim.Adam([p for p in self.parameters() if p.requires_grad], lr=self.lr)

    def _normalise(self, obs: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(np.clip((obs - self.obs_rms.mean) / self.obs_rms.std, -5.0, 5.0), dtype=torch.float32)

    def raw_reward_and_loss(
        self, obs: torch.Tensor, actions: torch.Tensor, next_obs: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-transition raw reward ``(B,)`` (no grad needed) and the training loss (scalar)."""
        raise NotImplementedError

    def reward_and_update(self, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray) -> np.ndarray:
        """Normalised intrinsic rewards of a sampled batch, then one training step on it.

        Args:
            obs, actions, next_obs: ``(B, obs_dim)``, ``(B, action_dim)``, ``(B, obs_dim)``.

        Returns:
            ``(B,)`` float32 rewards, each raw reward divided by the running std.
        """
        self.obs_rms.update(next_obs)
        o, n = self._normalise(obs), self._normalise(next_obs)
        a = torch.as_tensor(actions, dtype=torch.float32).reshape(len(o), -1)
        raw, loss = self.raw_reward_and_loss(o, a, n)
        raw_np = raw.detach().numpy().astype(np.float64)
        self.reward_rms.update(raw_np)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        self.num_updates += 1
        return (raw_np / self.reward_rms.std).astype(np.float32)

    def score(self, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray) -> np.ndarray:
        """Normalised rewards of candidate transitions, without training or updating statistics."""
        with torch.no_grad():
            o, n = self._normalise(obs), self._normalise(next_obs)
            a = torch.as_tensor(actions, dtype=torch.float32).reshape(len(o), -1)
            raw, _ = self.raw_reward_and_loss(o, a, n)
        return (raw.numpy() / self.reward_rms.std).astype(np.float32)

    def get_state(self) -> dict[str, Any]:
        buffer = io.BytesIO()
        torch.save({"module": self.state_dict(), "optimizer": self.optimizer.state_dict()}, buffer)
        return {
            "torch": buffer.getvalue(),
            "obs_rms": self.obs_rms.get_state(),
            "reward_rms": self.reward_rms.get_state(),
            "num_updates": self.num_updates,
        }

    def set_state(self, state: dict[str, Any]) -> None:
        payload = torch.load(io.BytesIO(state["torch"]), map_location="cpu", weights_only=True)
        self.load_state_dict(payload["module"])
        self.optimizer.load_state_dict(payload["optimizer"])
        self.obs_rms.set_state(state["obs_rms"])
        self.reward_rms.set_state(state["reward_rms"])
        self.num_updates = int(state["num_updates"])
