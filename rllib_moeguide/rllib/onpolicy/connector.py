"""The learner connector piece that adds MoE-GUIDE's bonus to the rewards, right before RLlib's GAE.

RLlib's PPO learner pipeline builds the train batch from episodes (every
``extra_model_outputs`` column becomes a batch column, so the driver's :data:`~.guidance.BONUS`
arrives as one), appends one artificial step to each chunk for value bootstrapping
(``AddOneTsToEpisodesAndTruncate``: reward 0, ``loss_mask`` False, the last step's model
outputs repeated) and ends with ``GeneralAdvantageEstimation``, which reads
``rewards``. :class:`AddGuidanceBonus` goes just before it and sets

    rewards <- method.compose(rewards, loss_mask * bonus, 1)

(the method's one composition, :mod:`rllib_moeguide.methods`: ``rewards + bonus``, or the bonus
alone for ``ir``, which trains on the intrinsic reward alone), so the artificial steps get no bonus and
advantages and value targets see the guided reward. The
column is removed from the batch afterwards. Elementwise, so it works on flat and
time-padded (recurrent) batches alike. Batches without the column (``er``) pass unchanged.
"""

from __future__ import annotations

from typing import Any

import torch
from ray.rllib.connectors.connector_v2 import ConnectorV2
from ray.rllib.core.columns import Columns

from rllib_moeguide.methods import DEFAULT_METHOD, get_method
from rllib_moeguide.rllib.onpolicy.guidance import BONUS

__all__ = ["AddGuidanceBonus"]


class AddGuidanceBonus(ConnectorV2):
    """``rewards <- method.compose(rewards, loss_mask * bonus, 1)`` per module batch (module docstring): the bonus is
    already ``beta_t * R_sim``."""

    def __init__(
        self, input_observation_space=None, input_action_space=None, *, method: str = DEFAULT_METHOD, **kwargs
    ) -> None:
        super().__init__(input_observation_space, input_action_space, **kwargs)
        self.method = get_method(method)

    def __call__(
        self, *, rl_module, batch: dict, episodes, explore=None, shared_data: dict | None = None, **kwargs
    ) -> Any:
        for module_batch in batch.values():
            if not isinstance(module_batch, dict) or BONUS not in module_batch:
                continue
            rewards = module_batch[Columns.REWARDS]
            as_tensor = torch.as_tensor(rewards)
            bonus = torch.as_tensor(module_batch.pop(BONUS)).to(device=as_tensor.device, dtype=as_tensor.dtype)
            mask = module_batch.get(Columns.LOSS_MASK)
            if mask is not None:  # the artificial bootstrap steps get no bonus
                bonus = bonus * torch.as_tensor(mask, device=as_tensor.device).to(as_tensor.dtype)
            guided = self.method.compose(as_tensor, bonus, 1.0)
            module_batch[Columns.REWARDS] = guided if torch.is_tensor(rewards) else guided.cpu().numpy()
        return batch
