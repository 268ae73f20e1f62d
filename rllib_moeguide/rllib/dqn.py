"""MoE-GUIDE beyond SAC: RLlib's DQN with the plugin's replay buffer (discrete actions).

::

    from rllib_moeguide.rllib import MoEGuideDQNConfig

    config = (MoEGuideDQNConfig()
              .environment("rllib_moeguide/GridWorld-v0")
              .moe_guide(method="moe_guide", demos="grid_demo.npz", l_min=5e-4, l_max=0.01, steepness=5))

What carries over unchanged from :mod:`rllib_moeguide.rllib.sac`: the ``.moe_guide(...)``
section (methods ``er``, ``moe_guide``, ``ir``), R_sim computed once per transition at
buffer entry, beta_t at sample time, metrics, checkpoints, Tune. Supported for DQN:
``method`` in ``er`` / ``moe_guide`` / ``ir``. Not supported (clear errors): the RND /
ICM baselines (their modules take continuous actions) and pretraining (expert-state
resets need a MuJoCo simulator); ``sac_networks`` does not apply. DQN's own defaults are
RLlib's.
"""

from __future__ import annotations

from ray.rllib.algorithms.dqn.dqn import DQN, DQNConfig
from ray.rllib.utils.annotations import override

from rllib_moeguide.methods import get_method, method_names
from rllib_moeguide.rllib.guided import GuidedAlgorithmMixin
from rllib_moeguide.rllib.section import MoEGuideSection

__all__ = ["MoEGuideDQNConfig", "MoEGuideDQN", "DQN_METHODS"]

#: The methods DQN takes (rllib_moeguide.methods: RND/ICM modules take continuous actions; pretraining needs MuJoCo).
DQN_METHODS = tuple(method_names("dqn"))


class MoEGuideDQNConfig(MoEGuideSection, DQNConfig):
    """RLlib's DQNConfig plus the ``.moe_guide(...)`` section."""

    _supports_pretraining = False  # pretrain_steps 'auto' is 0; a number > 0 is refused by the section's validation

    def __init__(self, algo_class: type | None = None) -> None:
        super().__init__(algo_class=algo_class or MoEGuideDQN)
        self._init_moe_guide()

    @override(DQNConfig)
    def validate(self) -> None:
        self.validate_training_keys()  # before RLlib's: it divides by some of them
        super().validate()
        self.validate_moe_guide()
        if "dqn" not in get_method(self.method).algorithms:
            raise ValueError(
                f"MoEGuideDQNConfig.moe_guide(method={self.method!r}): DQN supports {method_names('dqn')} "
                "(RND/ICM and pretraining need continuous actions / a MuJoCo simulator)"
            )
        if self.sac_networks != "paper":
            raise ValueError(
                f"MoEGuideDQNConfig.moe_guide(sac_networks={self.sac_networks!r}): a SAC setting; DQN uses "
                "RLlib's networks"
            )


class MoEGuideDQN(GuidedAlgorithmMixin, DQN):
    """DQN with MoE-GUIDE's intrinsic reward."""

    @classmethod
    @override(DQN)
    def get_default_config(cls) -> MoEGuideDQNConfig:
        return MoEGuideDQNConfig()
