"""What a guided RLlib algorithm adds to RLlib's own (the mixin shared by ``MoEGuide(SAC)`` and ``MoEGuideDQN(DQN)``).

* the similarity model is fitted once, on the driver, when the algorithm is built (from
  ``demos``; or loaded from ``similarity_model_path``), and travels in every checkpoint --
  a restore needs neither the demo file nor a refit;
* the replay buffer is swapped for a guided one (:mod:`rllib_moeguide.rllib.replay`) that
  computes R_sim once per transition as it enters and applies ``beta_t`` at sample time;
  on SAC's default fast path the training step is :class:`~rllib_moeguide.rllib.fast.training.FastTrainingStep`;
* pretraining: episodes start from demonstration states for ``pretrain_steps`` env steps
  (:class:`PretrainEnvCreator`);
* metrics under ``moe_guide/`` in every result (extrinsic returns stay untouched in
  ``env_runners/episode_return_mean``), the sparse envs' episode metrics
  (:mod:`rllib_moeguide.rllib.callbacks`), and ``moe_guide/episodes``: a record of every
  episode that finished in the iteration (env steps, return, length, intrinsic return,
  checkpoints), which the Tune CLI writes to each trial's ``episodes.csv``.
"""

from __future__ import annotations

import hashlib

import numpy as np
from ray.rllib.algorithms.algorithm import Algorithm
from ray.rllib.algorithms.algorithm_config import AlgorithmConfig
from ray.rllib.core import DEFAULT_MODULE_ID
from ray.rllib.utils.annotations import override
from ray.rllib.utils.metrics import ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME

from rllib_moeguide.demos import Demonstrations, load_demos
from rllib_moeguide.envs import GRIDWORLD_ID, SPARSE_ENVS, ExpertStateReset, make_sparse
from rllib_moeguide.envs.gridworld import GridWorld
from rllib_moeguide.intrinsic import ICM, RND, SimilarityReward
from rllib_moeguide.log import get_logger
from rllib_moeguide.rllib.callbacks import with_sparse_metrics
from rllib_moeguide.rllib.damaged import explain_damage
from rllib_moeguide.rllib.fast.training import FastTrainingStep, IterationClock
from rllib_moeguide.rllib.pieces import build_regions, build_schedule, build_similarity_reward, load_section_demos
from rllib_moeguide.rllib.replay import FlatReplayBuffer, GuidanceMixin
from rllib_moeguide.rllib.replay.episode import MoEGuidePrioritizedEpisodeReplayBuffer, guided_buffer_class
from rllib_moeguide.rllib.section import MoEGuideSection
from rllib_moeguide.similarity.memory import keep_freed_memory

__all__ = [
    "GuidedAlgorithmMixin",
    "PretrainEnvCreator",
    "register_envs_with_tune",
    "MOE_GUIDE",
    "BETA",
    "ENV_STEPS",
    "EPISODES",
]

logger = get_logger(__name__)

# Metric keys (under the "moe_guide" group of every training result).
MOE_GUIDE = "moe_guide"
BETA = "beta"
NUM_R_SIM_COMPUTED_LIFETIME = "num_r_sim_computed_lifetime"
SAMPLED_R_INT_MEAN = "sampled_intrinsic_mean"
SAMPLED_BONUS_MEAN = "sampled_bonus_mean"
ADDED_R_SIM_MEAN = "added_r_sim_mean"
EPISODE_R_SIM_RETURN_MEAN = "episode_intrinsic_return_mean"
ADDED_NOVELTY_FACTOR_MEAN = "added_novelty_factor_mean"
NOVELTY_REGIONS = "novelty_regions"
ENV_STEPS = "env_steps"
PRETRAINING = "pretraining"
#: Every episode that finished in the iteration (list of records, see GuidanceMixin.pop_episode_records).
EPISODES = "episodes"


def register_envs_with_tune() -> None:
    """Register the package's envs in Ray's registry too (idempotent).

    Remote EnvRunners (and Tune trials) look env names up in Ray's registry, which travels
    to every worker, so the sparse envs and the gridworld work by name everywhere.
    """
    from ray.tune.registry import register_env

    for env_id in SPARSE_ENVS:
        register_env(env_id, lambda env_config, _id=env_id: make_sparse(_id, **dict(env_config)))
    register_env(GRIDWORLD_ID, lambda env_config: GridWorld(**dict(env_config)))


register_envs_with_tune()


class PretrainEnvCreator:
    """Env creator that wraps ``env`` in :class:`ExpertStateReset` (picklable, for remote EnvRunners).

    Args:
        env: The env name the user configured (a Gymnasium id or a name in Ray's registry).
        states: ``(num_states, obs_dim)`` demonstration observations to reset to.
        pretrain_steps: Length of the phase per env copy.
        seed: Base seed of the state choice (offset by worker and vector index).
    """

    def __init__(self, env: str, states: np.ndarray, pretrain_steps: int, seed: int) -> None:
        self.env, self.states, self.pretrain_steps, self.seed = env, states, int(pretrain_steps), int(seed)

    def __call__(self, env_ctx):
        import gymnasium as gym
        from ray.tune.registry import ENV_CREATOR, _global_registry

        env_config = {k: v for k, v in dict(env_ctx).items() if k != "num_envs"}
        if _global_registry.contains(ENV_CREATOR, self.env):
            base = _global_registry.get(ENV_CREATOR, self.env)(env_ctx)
        else:
            base = gym.make(self.env, **env_config)
        offset = 1000 * getattr(env_ctx, "worker_index", 0) + getattr(env_ctx, "vector_index", 0)
        return ExpertStateReset(base, self.states, self.pretrain_steps, seed=self.seed + offset)

    def __repr__(self) -> str:
        return f"PretrainEnvCreator({self.env!r}, {len(self.states)} states, pretrain_steps={self.pretrain_steps})"


class GuidedAlgorithmMixin:
    """Everything a guided RLlib algorithm adds; put it before the RLlib algorithm class in the bases."""

    def __init__(self, config: AlgorithmConfig | None = None, *args, **kwargs) -> None:
        # The section's demonstrations, read once for pretraining, the fit and "auto" thresholds.
        self._section_demos: Demonstrations | None = None
        if isinstance(config, AlgorithmConfig):
            # Sparse envs' checkpoints reached / x progress per episode (no-op for other envs).
            config = self._with_pretraining_env(with_sparse_metrics(config))
        self._clock = IterationClock(self)
        self._fast_step: FastTrainingStep | None = None
        self._guidance_metrics_pending = False
        super().__init__(config, *args, **kwargs)

    def _demos_of(self, config) -> Demonstrations:
        if self._section_demos is None:
            self._section_demos = load_section_demos(config)
        return self._section_demos

    def _with_pretraining_env(self, config):
        """A copy of ``config`` whose env starts episodes from demonstration states, if asked.

        RLlib takes env names or classes only, so the wrapped env is registered in Ray's
        registry (which reaches remote EnvRunners) under a name derived from the base env
        and the content of the states; the base name stays in ``_pretrain_base_env`` so a
        restored config registers it again.
        """
        if not isinstance(config, MoEGuideSection) or config.resolved_pretrain_steps() <= 0:
            return config
        config = config.copy(copy_frozen=False)
        base_env = config._pretrain_base_env or config.env
        config._pretrain_base_env = None  # validate the user's view of the config
        config.env = base_env
        config.validate_moe_guide()  # clear errors before the demonstrations are read
        states = load_demos(self._demos_of(config), gap=config.gap).states
        copies = max(1, config.num_env_runners) * config.num_envs_per_env_runner
        creator = PretrainEnvCreator(
            base_env, states, -(-config.resolved_pretrain_steps() // copies), seed=config.seed or 0
        )
        digest = hashlib.sha1(
            states.tobytes() + str((base_env, creator.pretrain_steps, creator.seed)).encode()
        ).hexdigest()[:12]
        name = f"rllib_moeguide-pretrain:{base_env}:{digest}"
        from ray.tune.registry import register_env

        register_env(name, creator)
        config.env, config._pretrain_base_env = name, base_env
        return config

    @override(Algorithm)
    def _create_local_replay_buffer_if_necessary(self, config: AlgorithmConfig):
        # SACConfig.validate() only accepts RLlib's type strings, so the buffer is
        # swapped here, built from the same replay_buffer_config.
        buffer_config = dict(config.replay_buffer_config)
        buffer_class = guided_buffer_class(buffer_config.pop("type"))
        if getattr(config, "fast_replay", "episode") == "flat":
            buffer = FlatReplayBuffer(
                buffer_config["capacity"],
                prioritized=buffer_class is MoEGuidePrioritizedEpisodeReplayBuffer,
                alpha=buffer_config.get("alpha", 0.6),
                priority_beta=buffer_config.get("beta", 0.4),
                seed=config.seed,
            )
            self._fast_step = FastTrainingStep(self, self._clock)
        else:
            buffer_config["metrics_num_episodes_for_smoothing"] = config.metrics_num_episodes_for_smoothing
            buffer = buffer_class(**buffer_config)
        # What the defaults resolved to (planned length, decay, pretraining, thresholds, novelty), where the run starts.
        logger.info(config.recipe_summary())
        # Fitted here, on the driver, before any EnvRunner exists.
        needs_demos = (
            config._similarity_state is None and config.similarity_model_path is None and config.uses_similarity
        )
        self.similarity = build_similarity_reward(config, self._demos_of(config) if needs_demos else None)
        self._section_demos = None  # no longer needed: free the memory
        buffer.configure_guidance(
            method=config.method_spec,
            schedule=build_schedule(config),
            similarity=self.similarity,
            novelty=config.resolved_novelty(),
            regions=build_regions(config, self.similarity),
            novelty_window=config.novelty_window,
        )
        return buffer

    @override(Algorithm)
    def setup(self, config: AlgorithmConfig) -> None:
        if getattr(config, "fast_keep_freed_memory", False):  # the local Learner's and EnvRunner's process
            keep_freed_memory()
        super().setup(config)
        obs_space, act_space = self.env_runner_group.get_spaces()[DEFAULT_MODULE_ID]
        obs_shape = getattr(obs_space, "shape", None)
        if self.similarity is not None and obs_shape != (self.similarity.obs_dim,):
            if not self.similarity.stacked and obs_shape == (self.similarity.obs_dim // 2,):
                raise ValueError(
                    f"MoE-GUIDE: the similarity model has {self.similarity.obs_dim} features, twice the env's "
                    f"{obs_shape[0]}: a model of frame-stacked states -- set .moe_guide(frame_stack=True, "
                    "frame_offset=<the k it was fitted with>)"
                )
            raise ValueError(
                f"MoE-GUIDE: the similarity model has {self.similarity.obs_dim} features but the env's observations "
                f"have shape {obs_shape}; demonstrations must hold the env's observations (drop_features "
                "removes extra columns)"
            )
        source = self.config.method_spec.intrinsic
        if source in ("rnd", "icm"):
            if obs_shape is None or len(obs_shape) != 1 or len(getattr(act_space, "shape", ()) or ()) != 1:
                raise ValueError(
                    f"MoE-GUIDE: {self.config.method} needs flat Box observation and action spaces, got "
                    f"{obs_space}, {act_space}"
                )
            module_class = {"rnd": RND, "icm": ICM}[source]
            self.local_replay_buffer.online = module_class(
                obs_shape[0],
                act_space.shape[0],
                feature_dim=self.config.intrinsic_feature_dim,
                hidden=self.config.intrinsic_hidden,
                lr=self.config.intrinsic_lr,
                seed=self.config.seed or 0,
            )

    @property
    def guidance(self) -> GuidanceMixin:
        """The guided replay buffer (beta_t, env-step count, R_sim statistics)."""
        return self.local_replay_buffer

    # ------------------------------------------------------------------ training
    @override(Algorithm)
    def training_step(self) -> None:
        if self._fast_step is not None:
            may_end = self._fast_step()
        else:
            super().training_step()
            may_end = self._clock.may_end()
        # The guidance stats accumulate over the iteration's steps; logged when it may end.
        self._guidance_metrics_pending = True
        if may_end:
            self._log_guidance_metrics()

    @override(Algorithm)
    def _run_one_training_iteration(self):
        self._clock.start()
        out = super()._run_one_training_iteration()
        # Normally flushed inside the last training step; if RLlib's loop ended earlier than
        # foreseen, what is left goes into the next iteration's result (nothing is lost).
        if self._fast_step is not None:
            self._fast_step.flush()
        if self._guidance_metrics_pending:
            self._log_guidance_metrics()
        return out

    @override(Algorithm)
    def step(self) -> dict:
        result = super().step()
        # Not through the MetricsLogger: records are data, not values to reduce. RLlib's own
        # episode_return_mean is the mean over the episodes that ended in this iteration only.
        result.setdefault(MOE_GUIDE, {})[EPISODES] = self.guidance.pop_episode_records()
        return result

    def _log_guidance_metrics(self) -> None:
        self._guidance_metrics_pending = False
        buffer = self.guidance
        stats = buffer.pop_iteration_stats()
        log = self.metrics.log_value
        log((MOE_GUIDE, BETA), buffer.current_beta(), reduce="item")
        log((MOE_GUIDE, ENV_STEPS), buffer.env_steps, reduce="item")
        log((MOE_GUIDE, NUM_R_SIM_COMPUTED_LIFETIME), buffer.num_r_sim_computed, reduce="item")
        log((MOE_GUIDE, PRETRAINING), float(buffer.env_steps < self.config.resolved_pretrain_steps()), reduce="item")
        if stats["sampled"]:
            log((MOE_GUIDE, SAMPLED_R_INT_MEAN), stats["sampled_r_int_sum"] / stats["sampled"], window=1)
            log((MOE_GUIDE, SAMPLED_BONUS_MEAN), stats["sampled_bonus_sum"] / stats["sampled"], window=1)
        if stats["added"]:
            log((MOE_GUIDE, ADDED_R_SIM_MEAN), stats["added_r_sim_sum"] / stats["added"], window=1)
            if buffer.regions is not None:
                log(
                    (MOE_GUIDE, ADDED_NOVELTY_FACTOR_MEAN), stats["added_novelty_factor_sum"] / stats["added"], window=1
                )
        if buffer.regions is not None:
            log((MOE_GUIDE, NOVELTY_REGIONS), buffer.regions.num_regions, reduce="item")
        for value in stats["episode_r_sim_returns"]:
            log((MOE_GUIDE, EPISODE_R_SIM_RETURN_MEAN), value, window=self.config.metrics_num_episodes_for_smoothing)

    # ------------------------------------------------------------------ results
    #: Config attributes that carry data rather than settings: a fitted model and given demonstrations.
    _CONFIG_DATA = ("_similarity_state", "_given_demos")

    @override(Algorithm)
    def get_auto_filled_metrics(self, *args, **kwargs) -> dict:
        # Tune writes this "config" into every line of result.json. A sweep's trial carries its
        # fitted model in the config (~0.3 MB for a 4-expert mixture on Ant): repeated per
        # iteration it made result.json ~95 MB for 300 iterations. The model is in the
        # checkpoints (get_state, get_ctor_args_and_kwargs) and the trial's params; here it is named only.
        filled = super().get_auto_filled_metrics(*args, **kwargs)
        config = filled.get("config")
        if isinstance(config, dict) and any(config.get(key) is not None for key in self._CONFIG_DATA):
            filled["config"] = {
                **config,
                **{
                    key: f"<{type(config[key]).__name__}: in the checkpoints, not repeated in results>"
                    for key in self._CONFIG_DATA
                    if config.get(key) is not None
                },
            }
        return filled

    # ------------------------------------------------------------------ checkpoints
    @override(Algorithm)
    def get_state(self, *args, **kwargs) -> dict:
        state = super().get_state(*args, **kwargs)
        state[MOE_GUIDE] = {
            "guidance": self.guidance.get_guidance_state(),
            "similarity": None if self.similarity is None else self.similarity.get_state(),
            "update_credit": 0.0 if self._fast_step is None else self._fast_step.update_credit,
        }
        # RLlib 2.61 saves the replay buffer only on its old API stack; on the new one,
        # `store_buffer_in_checkpoints=True` is honoured here.
        if self.config.get("store_buffer_in_checkpoints"):
            state[MOE_GUIDE]["replay_buffer"] = self.local_replay_buffer.get_state()
        return state

    @override(Algorithm)
    def set_state(self, state: dict) -> None:
        super().set_state(state)
        if MOE_GUIDE not in state:
            return
        saved = state[MOE_GUIDE]
        if saved.get("similarity") is not None:
            self.similarity = SimilarityReward.from_state(saved["similarity"])
            self.guidance.similarity = self.similarity
        if "replay_buffer" in saved and self.config.get("store_buffer_in_checkpoints"):
            self.local_replay_buffer.set_state(saved["replay_buffer"])
        self.guidance.set_guidance_state(saved["guidance"])
        if self._fast_step is not None:
            self._fast_step.update_credit = float(saved.get("update_credit", 0.0))
        # beta continues from the restored step count, even if the buffer is empty.
        lifetime = self.metrics.peek((ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME), default=0)
        self.guidance.env_steps = max(self.guidance.env_steps, int(lifetime))

    @override(Algorithm)
    def restore_from_path(self, path, *args, **kwargs) -> None:
        # A truncated file fails deep inside RLlib without a path: name the checkpoint and the file.
        with explain_damage(path):
            super().restore_from_path(path, *args, **kwargs)

    @classmethod
    @override(Algorithm)
    def from_checkpoint(cls, path, *args, **kwargs):
        with explain_damage(path):
            return super().from_checkpoint(path, *args, **kwargs)

    @override(Algorithm)
    def get_ctor_args_and_kwargs(self):
        # Embed the fitted model in the checkpointed config: Algorithm.from_checkpoint()
        # rebuilds the algorithm from it without the demo file and without refitting.
        config_state = self.config.get_state()
        if self.similarity is not None:
            config_state["_similarity_state"] = self.similarity.get_state()
        return (config_state,), {}
