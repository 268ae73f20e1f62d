"""The paper's SAC networks: actor and twin critics of 2 x 256 ReLU, critic on concat(obs, action).

RLlib 2.61's default SAC critic is a multi-stream encoder (separate observation and
action MLPs joined by tanh fusion layers, ~660k parameters per Q network on Hopper),
which is neither the paper's setup (RLlib SAC with "2 hidden layers of 256, ReLU") nor
fast on a CPU. :class:`PaperSACCatalog` builds the classic critic instead::

    Q(s, a) = Linear(256 -> 1)(ReLU(Linear(256))(ReLU(Linear(obs+act -> 256))(concat(s, a))))

(~70k parameters on Hopper). The actor is RLlib's default MLP encoder plus linear head,
already the classic one. Widths and activation come from the model config's
``fcnet_hiddens`` / ``fcnet_activation`` (``MoEGuideConfig`` defaults: [256, 256], relu).
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import torch
from ray.rllib.algorithms.sac.sac_catalog import SACCatalog
from ray.rllib.core.columns import Columns
from ray.rllib.core.models.base import ENCODER_OUT, Encoder
from ray.rllib.core.models.configs import MLPEncoderConfig
from ray.rllib.core.models.torch.encoder import TorchMLPEncoder

__all__ = ["PaperSACCatalog", "ConcatObsActionEncoderConfig"]


class ConcatObsActionEncoder(TorchMLPEncoder):
    """MLP on ``concat(obs, action)``: ``{obs: (B, o), actions: (B, a)} -> (B, latent)``."""

    def _forward(self, inputs: dict, **kwargs) -> dict:
        return {ENCODER_OUT: self.net(torch.cat([inputs[Columns.OBS], inputs[Columns.ACTIONS]], dim=-1))}


@dataclass
class ConcatObsActionEncoderConfig(MLPEncoderConfig):
    """:class:`MLPEncoderConfig` whose encoder reads both observations and actions."""

    def build(self, framework: str = "torch") -> Encoder:
        if framework != "torch":
            raise ValueError(f"ConcatObsActionEncoderConfig supports framework 'torch' only, got {framework!r}")
        self._validate(framework)
        return ConcatObsActionEncoder(self)


class PaperSACCatalog(SACCatalog):
    """SAC catalog with the classic concat(obs, action) critic (see module docstring)."""

    def _build_qf_encoder_continuous(self, framework: str) -> Encoder:
        obs_space, act_space = self.observation_space, self.action_space
        if not (isinstance(obs_space, gym.spaces.Box) and len(obs_space.shape) == 1):
            raise ValueError(
                f"PaperSACCatalog needs a flat Box observation space, got {obs_space}; "
                "use RLlib's default SAC networks (MoEGuideConfig.moe_guide(sac_networks='rllib')) for others"
            )
        hiddens = list(self._model_config_dict["fcnet_hiddens"])
        activation = self._model_config_dict["fcnet_activation"]
        self.qf_encoder_config = ConcatObsActionEncoderConfig(
            input_dims=[obs_space.shape[0] + act_space.shape[0]],
            hidden_layer_dims=hiddens[:-1],
            hidden_layer_activation=activation,
            output_layer_dim=self.latent_dims[0],
            output_layer_activation=activation,
        )
        return self.qf_encoder_config.build(framework=framework)
