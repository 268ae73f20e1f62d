"""RLlib's PPO torch learner with :class:`~.connector.AddGuidanceBonus` placed before its GAE piece."""

from __future__ import annotations

from ray.rllib.algorithms.ppo.torch.ppo_torch_learner import PPOTorchLearner
from ray.rllib.connectors.learner import GeneralAdvantageEstimation
from ray.rllib.utils.annotations import override

from rllib_moeguide.methods import DEFAULT_METHOD
from rllib_moeguide.rllib.onpolicy.connector import AddGuidanceBonus

__all__ = ["MoEGuidePPOTorchLearner"]


class MoEGuidePPOTorchLearner(PPOTorchLearner):
    """``PPOTorchLearner`` whose learner pipeline adds MoE-GUIDE's per-transition bonus to the rewards before GAE."""

    @override(PPOTorchLearner)
    def build(self) -> None:
        super().build()
        pipeline = self._learner_connector
        if pipeline is None or not any(isinstance(piece, GeneralAdvantageEstimation) for piece in pipeline.connectors):
            raise ValueError(
                "MoEGuidePPOTorchLearner: the learner pipeline has no GeneralAdvantageEstimation piece to put "
                "MoE-GUIDE's bonus before (keep training(add_default_connectors_to_learner_pipeline=True))"
            )
        pipeline.insert_before(
            GeneralAdvantageEstimation, AddGuidanceBonus(method=getattr(self.config, "method", DEFAULT_METHOD))
        )
