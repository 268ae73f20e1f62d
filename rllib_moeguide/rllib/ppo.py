"""MoE-GUIDE on RLlib's PPO (new API stack): ``MoEGuidePPOConfig(PPOConfig)`` and ``MoEGuidePPO(PPO)``.

::

    from rllib_moeguide.rllib import MoEGuidePPOConfig

    config = (
        MoEGuidePPOConfig()
        .environment("Swimmer-v5")
        .moe_guide(demos="shipped:Swimmer-v5")        # the default recipe, as for SAC
    )
    algo = config.build_algo()
    algo.train()

The same ``.moe_guide(...)`` section and validation as the SAC and DQN classes. Per
sampled transition, once, on the driver: R_sim on s_{t+1} and ``beta_t`` at that
transition's global env-step index (:mod:`rllib_moeguide.rllib.onpolicy.guidance`); on the
Learner, the bonus is added to the rewards right before GAE
(:mod:`rllib_moeguide.rllib.onpolicy.connector`), so advantages and value targets see
``r_env + beta_t R_sim`` while ``env_runners/episode_return_mean`` stays the env's return.
Methods: ``er``, ``moe_guide``, ``ir`` and the pretraining variants (episodes start from
demonstration states for ``pretrain_steps``); RND/ICM are refused (their online modules
train on replayed batches). Metrics under ``moe_guide/`` as for SAC (``beta``,
``num_r_sim_computed_lifetime``, ``added_r_sim_mean``, ``sampled_bonus_mean`` = the mean
bonus over the transitions trained on, ``episodes`` records); checkpoints hold the fitted
model and the guidance state (a restore needs no demo file; beta continues from RLlib's
restored env-step count). PPO's own hyperparameters are RLlib's defaults.
"""

from __future__ import annotations

from ray.rllib.algorithms.ppo.ppo import PPO, PPOConfig
from ray.rllib.utils.annotations import override
from ray.rllib.utils.metrics import NUM_ENV_STEPS_SAMPLED_LIFETIME

from rllib_moeguide.log import get_logger
from rllib_moeguide.methods import get_method, method_names
from rllib_moeguide.rllib.guided import GuidedAlgorithmMixin
from rllib_moeguide.rllib.onpolicy.guidance import EpisodeGuidance
from rllib_moeguide.rllib.pieces import build_regions, build_schedule, build_similarity_reward
from rllib_moeguide.rllib.section import MoEGuideSection

__all__ = ["MoEGuidePPOConfig", "MoEGuidePPO", "PPO_METHODS"]

logger = get_logger(__name__)

#: The methods PPO takes (rllib_moeguide.methods: RND/ICM need replayed batches to train their online modules).
PPO_METHODS = tuple(method_names("ppo"))


class MoEGuidePPOConfig(MoEGuideSection, PPOConfig):
    """RLlib's PPOConfig plus the ``.moe_guide(...)`` section."""

    _uses_replay_buffer = False

    def __init__(self, algo_class: type | None = None) -> None:
        super().__init__(algo_class=algo_class or MoEGuidePPO)
        self._init_moe_guide()

    @override(PPOConfig)
    def get_default_learner_class(self):
        if self.framework_str == "torch":
            from rllib_moeguide.rllib.onpolicy.learner import MoEGuidePPOTorchLearner

            return MoEGuidePPOTorchLearner
        raise ValueError(f"MoEGuidePPOConfig.framework({self.framework_str!r}): MoE-GUIDE's PPO learner is torch only")

    @override(PPOConfig)
    def validate(self) -> None:
        self.validate_training_keys()  # before RLlib's
        super().validate()
        name = type(self).__name__
        if self.method in method_names() and "ppo" not in get_method(self.method).algorithms:
            raise ValueError(
                f"{name}.moe_guide(method={self.method!r}): PPO supports {method_names('ppo')} "
                "(er_rnd / er_icm train their online modules on replayed batches: use MoEGuideConfig, SAC)"
            )
        self.validate_moe_guide()
        if self.sac_networks != "paper":
            raise ValueError(
                f"{name}.moe_guide(sac_networks={self.sac_networks!r}): a SAC setting; PPO uses RLlib's networks"
            )
        if not self.add_default_connectors_to_learner_pipeline:
            raise ValueError(
                f"{name}.training(add_default_connectors_to_learner_pipeline=False): MoE-GUIDE's bonus goes "
                "before RLlib's GAE piece, which only the default learner pipeline has"
            )


class MoEGuidePPO(GuidedAlgorithmMixin, PPO):
    """PPO with MoE-GUIDE's intrinsic reward (module docstring)."""

    @classmethod
    @override(PPO)
    def get_default_config(cls) -> MoEGuidePPOConfig:
        return MoEGuidePPOConfig()

    @override(PPO)
    def _create_local_replay_buffer_if_necessary(self, config):
        # No replay buffer: the guidance scores sampled episodes before each update (training_step).
        logger.info(config.recipe_summary())
        needs_demos = (
            config._similarity_state is None and config.similarity_model_path is None and config.uses_similarity
        )
        self.similarity = build_similarity_reward(config, self._demos_of(config) if needs_demos else None)
        self._section_demos = None
        self._guidance = EpisodeGuidance(
            method=config.method_spec,
            schedule=build_schedule(config),
            similarity=self.similarity,
            novelty=config.resolved_novelty(),
            regions=build_regions(config, self.similarity),
            novelty_window=config.novelty_window,
        )
        return None

    @property
    def guidance(self) -> EpisodeGuidance:
        """The on-policy guidance (beta_t, env-step count, R_sim statistics and episode records)."""
        return self._guidance

    @override(PPO)
    def training_step(self) -> None:
        # PPO's step samples episodes, then hands them to learner_group.update(episodes=..., timesteps=...):
        # the episodes are scored in between, once, with the env-step count RLlib passes along.
        group = self.learner_group
        update = group.update

        def guided_update(*args, episodes=None, timesteps=None, **kwargs):
            if episodes:
                lifetime = int((timesteps or {}).get(NUM_ENV_STEPS_SAMPLED_LIFETIME, 0))
                self._guidance.score(episodes, env_steps_before=lifetime - sum(len(e) for e in episodes))
            return update(*args, episodes=episodes, timesteps=timesteps, **kwargs)

        group.update = guided_update
        try:
            super().training_step()
        finally:
            del group.update
