"""MoE-GUIDE on RLlib's SAC (new API stack): ``MoEGuideConfig(SACConfig)`` and ``MoEGuide(SAC)``.

::

    from rllib_moeguide import MoEGuideConfig

    config = (
        MoEGuideConfig()
        .environment("Hopper-v5")
        .moe_guide(method="moe_guide", demos="hopper.npz", gap=5, num_experts=2, bottleneck=4,
                   l_min=0.03, l_max=0.05, steepness=100, scale=2, beta0=1.0, decay=0.999999)
    )
    algo = config.build_algo()
    algo.train()

What it adds to SAC (see :mod:`rllib_moeguide.replay` for the reward composition):

* the similarity model is fitted once, on the driver, when the algorithm is built (from
  ``demos``; or loaded from ``model``), and travels in every checkpoint -- a restore
  needs neither the demo file nor a refit;
* a replay buffer that computes R_sim once per transition as it enters, and applies
  ``beta_t = beta0 * decay**t`` (t = global env steps) when batches are sampled;
* the paper's SAC hyperparameters and networks as defaults (gamma 0.99, lr 3e-4 for
  actor, critic and alpha, tau 0.005, batch 256, 2 x 256 ReLU actor and critics with the
  critic on concat(obs, action), automatic entropy, n-step 1);
* metrics under ``moe_guide/`` in every result (extrinsic returns stay untouched in
  ``env_runners/episode_return_mean``).
"""

from __future__ import annotations

import hashlib
import math
from typing import Optional

import numpy as np

from ray.rllib.algorithms.algorithm import Algorithm
from ray.rllib.algorithms.algorithm_config import AlgorithmConfig, NotProvided
from ray.rllib.algorithms.sac.sac import SAC, SACConfig
from ray.rllib.core import DEFAULT_MODULE_ID
from ray.rllib.core.rl_module.rl_module import RLModuleSpec
from ray.rllib.utils.annotations import override
from ray.rllib.utils.metrics import ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME

from rllib_moeguide.demos.io import load_demos
from rllib_moeguide.envs import GRIDWORLD_ID, SPARSE_ENVS, ExpertStateReset, make_sparse
from rllib_moeguide.envs.metrics import with_sparse_metrics
from rllib_moeguide.envs.gridworld import GridWorld
from rllib_moeguide.fast_training import (
    fast_training_step,
    flush_env_runner_metrics,
    flush_learner_metrics,
    iteration_may_end,
    start_iteration,
)
from rllib_moeguide.flat_replay import FlatReplayBuffer
from rllib_moeguide.intrinsic import ICM, RND, SimilarityReward
from rllib_moeguide.replay import GuidanceMixin, MoEGuidePrioritizedEpisodeReplayBuffer, guided_buffer_class
from rllib_moeguide.rewards import BetaSchedule
from rllib_moeguide.settings import (  # noqa: F401  (re-exported)
    AUTO,
    METHODS,
    SAC_NETWORKS,
    SIMILARITY_MODELS,
    MoEGuideSettings,
    fit_similarity_model,
)

#: ``fast_path(replay=...)``: flat numpy replay + index batches, or RLlib's episode buffers.
FAST_REPLAY = ("flat", "episode")
#: ``fast_path(learner=...)``: this package's SAC learner (same updates, cheaper) or RLlib's.
SAC_LEARNERS = ("fast", "rllib")

__all__ = ["MoEGuideConfig", "MoEGuide", "GuidedAlgorithmMixin", "METHODS", "PretrainEnvCreator", "fit_similarity_model"]

# Metric keys (under the "moe_guide" group of every training result).
MOE_GUIDE = "moe_guide"
BETA = "beta"
NUM_R_SIM_COMPUTED_LIFETIME = "num_r_sim_computed_lifetime"
SAMPLED_R_INT_MEAN = "sampled_intrinsic_mean"
SAMPLED_BONUS_MEAN = "sampled_bonus_mean"
ADDED_R_SIM_MEAN = "added_r_sim_mean"
EPISODE_R_SIM_RETURN_MEAN = "episode_intrinsic_return_mean"
ENV_STEPS = "env_steps"
PRETRAINING = "pretraining"


def _register_sparse_envs_with_tune() -> None:
    # Remote EnvRunners (and Tune trials) look env names up in Ray's registry, which
    # travels to every worker, so the sparse envs work by name everywhere.
    from ray.tune.registry import register_env

    for env_id in SPARSE_ENVS:
        register_env(env_id, lambda env_config, _id=env_id: make_sparse(_id, **dict(env_config)))
    register_env(GRIDWORLD_ID, lambda env_config: GridWorld(**dict(env_config)))


_register_sparse_envs_with_tune()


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



class MoEGuideConfig(MoEGuideSettings, SACConfig):
    """SAC config plus the ``.moe_guide(...)`` section. Defaults follow the paper (Table 7)."""

    def __init__(self, algo_class: Optional[type] = None) -> None:
        super().__init__(algo_class=algo_class or MoEGuide)
        # The paper's SAC (Table 7): RLlib's defaults except the actor lr (RLlib: 3e-5).
        self.gamma = 0.99
        self.actor_lr = 3e-4
        self.critic_lr = 3e-4
        self.alpha_lr = 3e-4
        self.tau = 5e-3
        self.target_network_update_freq = 0
        self.train_batch_size_per_learner = 256
        self.n_step = 1
        self.target_entropy = "auto"

        self._init_moe_guide()
        # .fast_path(): see rllib_moeguide.fast_training.
        self.fast_replay = "flat"
        self.replay_ratio = 1.0
        self.sac_learner = "fast"

    def fast_path(
        self,
        *,
        replay: Optional[str] = NotProvided,
        replay_ratio: Optional[float] = NotProvided,
        learner: Optional[str] = NotProvided,
    ) -> "MoEGuideConfig":
        """How SAC trains (the maths is RLlib's either way).

        Args:
            replay: ``"flat"`` (default): transitions in flat numpy ring buffers, batches
                by index, straight to the Learner (:mod:`rllib_moeguide.fast_training`);
                uniform or prioritized as ``replay_buffer_config["type"]`` says, with its
                ``capacity``, ``alpha`` and ``beta``. ``"episode"``: RLlib's episode
                replay buffers and training step (DQN/SAC's own loop).
            replay_ratio: Gradient updates per env step on the flat path (the paper: 1).
                RLlib's ``training_intensity`` is for the episode path.
            learner: ``"fast"`` (default): :class:`~rllib_moeguide.learner.MoEGuideSACTorchLearner`
                (one backward pass, one finiteness check, fused target update; same
                updates); ``"rllib"``: RLlib's ``SACTorchLearner``.
        """
        if replay is not NotProvided:
            self.fast_replay = replay
        if replay_ratio is not NotProvided:
            self.replay_ratio = replay_ratio
        if learner is not NotProvided:
            self.sac_learner = learner
        return self

    @override(SACConfig)
    def get_default_learner_class(self):
        if self.sac_learner == "fast" and self.framework_str == "torch":
            from rllib_moeguide.learner import MoEGuideSACTorchLearner

            return MoEGuideSACTorchLearner
        return super().get_default_learner_class()

    @override(SACConfig)
    def training(self, **kwargs) -> "MoEGuideConfig":
        super().training(**kwargs)
        return self

    @override(SACConfig)
    def validate(self) -> None:
        super().validate()
        self.validate_moe_guide()
        self.validate_fast_path()

    def validate_fast_path(self) -> None:
        """Check the ``.fast_path(...)`` settings."""
        if self.fast_replay not in FAST_REPLAY:
            raise ValueError(f"MoEGuideConfig.fast_path(replay={self.fast_replay!r}): must be one of {list(FAST_REPLAY)}")
        if self.sac_learner not in SAC_LEARNERS:
            raise ValueError(f"MoEGuideConfig.fast_path(learner={self.sac_learner!r}): must be one of {list(SAC_LEARNERS)}")
        ratio = self.replay_ratio
        if isinstance(ratio, bool) or not isinstance(ratio, (int, float)) or not (math.isfinite(ratio) and ratio > 0):
            raise ValueError(f"MoEGuideConfig.fast_path(replay_ratio={ratio!r}): must be a finite number > 0 (gradient updates per env step)")
        if self.fast_replay == "flat":
            if self.training_intensity is not None:
                raise ValueError(
                    f"MoEGuideConfig.training(training_intensity={self.training_intensity!r}): RLlib's replay ratio applies to "
                    "its own training loop; on the fast path (fast_path(replay='flat'), the default) set "
                    "fast_path(replay_ratio=...) (gradient updates per env step), or use fast_path(replay='episode')"
                )
            capacity = self.replay_buffer_config.get("capacity")
            if isinstance(capacity, bool) or not isinstance(capacity, (int, np.integer)) or capacity < 1:
                raise ValueError(f"MoEGuideConfig.training(replay_buffer_config={{'capacity': {capacity!r}}}): must be an integer >= 1")

    # ------------------------------------------------------------------ networks
    @override(SACConfig)
    def get_default_rl_module_spec(self) -> RLModuleSpec:
        spec = super().get_default_rl_module_spec()
        from ray.rllib.algorithms.sac.torch.default_sac_torch_rl_module import DefaultSACTorchRLModule

        if spec.module_class is DefaultSACTorchRLModule and self.sac_learner == "fast":
            from rllib_moeguide.module import MoEGuideSACTorchRLModule

            spec.module_class = MoEGuideSACTorchRLModule  # constant-time train()/eval() (same maths)
        if self.sac_networks == "paper":
            from rllib_moeguide.catalog import PaperSACCatalog

            spec.catalog_class = PaperSACCatalog
        return spec

    @property
    @override(SACConfig)
    def _model_config_auto_includes(self) -> dict:
        # Lowest precedence: a user's rl_module(model_config=...) overrides these.
        paper = {"fcnet_hiddens": [256, 256], "fcnet_activation": "relu", "head_fcnet_hiddens": []}
        return paper | super()._model_config_auto_includes

class GuidedAlgorithmMixin:
    """Everything a guided RLlib algorithm adds (used with SAC here, with DQN in :mod:`rllib_moeguide.dqn`)."""

    def __init__(self, config: Optional[AlgorithmConfig] = None, *args, **kwargs) -> None:
        if isinstance(config, AlgorithmConfig):
            # Sparse envs' checkpoints reached / x progress per episode (no-op for other envs).
            config = with_sparse_metrics(config)
        super().__init__(self._with_pretraining_env(config), *args, **kwargs)

    @staticmethod
    def _with_pretraining_env(config):
        """A copy of ``config`` whose env starts episodes from demonstration states, if asked.

        RLlib takes env names or classes only, so the wrapped env is registered in Ray's
        registry (which reaches remote EnvRunners) under a name derived from the base env
        and the content of the states; the base name stays in ``_pretrain_base_env`` so a
        restored config registers it again.
        """
        if not isinstance(config, MoEGuideSettings) or config.pretrain_steps <= 0:
            return config
        config = config.copy(copy_frozen=False)
        base_env = config._pretrain_base_env or config.env
        config._pretrain_base_env = None  # validate the user's view of the config
        config.env = base_env
        config.validate_moe_guide()
        demos = load_demos(config.demos, gap=config.gap, num_demos=config.num_demos, drop_features=config.drop_features)
        copies = max(1, config.num_env_runners) * config.num_envs_per_env_runner
        creator = PretrainEnvCreator(base_env, demos.states, -(-config.pretrain_steps // copies), seed=config.seed or 0)
        digest = hashlib.sha1(demos.states.tobytes() + str((base_env, creator.pretrain_steps, creator.seed)).encode()).hexdigest()[:12]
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
                beta=buffer_config.get("beta", 0.4),
                seed=config.seed,
            )
        else:
            buffer_config["metrics_num_episodes_for_smoothing"] = config.metrics_num_episodes_for_smoothing
            buffer = buffer_class(**buffer_config)
        # Fitted here, on the driver, before any EnvRunner exists.
        self.similarity = config.build_similarity_reward()
        buffer.configure_guidance(method=config.reward_method, schedule=BetaSchedule(config.resolved_beta0(), config.decay), similarity=self.similarity)
        return buffer

    @override(Algorithm)
    def setup(self, config: AlgorithmConfig) -> None:
        super().setup(config)
        obs_space, act_space = self.env_runner_group.get_spaces()[DEFAULT_MODULE_ID]
        obs_shape = getattr(obs_space, "shape", None)
        if self.similarity is not None and obs_shape != (self.similarity.obs_dim,):
            raise ValueError(
                f"MoE-GUIDE: the similarity model has {self.similarity.obs_dim} features but the env's observations "
                f"have shape {obs_shape}; demonstrations must hold the env's observations (drop_features removes extra columns)"
            )
        if self.config.reward_method in ("er_rnd", "er_icm"):
            if obs_shape is None or len(obs_shape) != 1 or len(getattr(act_space, "shape", ()) or ()) != 1:
                raise ValueError(f"MoE-GUIDE: {self.config.method} needs flat Box observation and action spaces, got {obs_space}, {act_space}")
            module_class = RND if self.config.reward_method == "er_rnd" else ICM
            self.local_replay_buffer.online = module_class(
                obs_shape[0], act_space.shape[0], feature_dim=self.config.intrinsic_feature_dim,
                hidden=self.config.intrinsic_hidden, lr=self.config.intrinsic_lr, seed=self.config.seed or 0,
            )

    @property
    def guidance(self) -> GuidanceMixin:
        return self.local_replay_buffer

    @override(Algorithm)
    def training_step(self) -> None:
        if isinstance(self.local_replay_buffer, FlatReplayBuffer):
            may_end = fast_training_step(self)
        else:
            super().training_step()
            may_end = iteration_may_end(self)
        # The guidance stats accumulate over the iteration's steps; logged when it may end.
        self._guidance_metrics_pending = True
        if may_end:
            self._log_guidance_metrics()

    @override(Algorithm)
    def _run_one_training_iteration(self):
        start_iteration(self)
        out = super()._run_one_training_iteration()
        # Normally flushed inside the last training step; if RLlib's loop ended earlier than
        # foreseen, what is left goes into the next iteration's result (nothing is lost).
        if isinstance(self.local_replay_buffer, FlatReplayBuffer):
            flush_env_runner_metrics(self)
            flush_learner_metrics(self)
        if self.__dict__.get("_guidance_metrics_pending"):
            self._log_guidance_metrics()
        return out

    def _log_guidance_metrics(self) -> None:
        self._guidance_metrics_pending = False
        buffer = self.guidance
        stats = buffer.pop_iteration_stats()
        log = self.metrics.log_value
        log((MOE_GUIDE, BETA), buffer.current_beta(), reduce="item")
        log((MOE_GUIDE, ENV_STEPS), buffer.env_steps, reduce="item")
        log((MOE_GUIDE, NUM_R_SIM_COMPUTED_LIFETIME), buffer.num_r_sim_computed, reduce="item")
        log((MOE_GUIDE, PRETRAINING), float(buffer.env_steps < self.config.pretrain_steps), reduce="item")
        if stats["sampled"]:
            log((MOE_GUIDE, SAMPLED_R_INT_MEAN), stats["sampled_r_int_sum"] / stats["sampled"], window=1)
            log((MOE_GUIDE, SAMPLED_BONUS_MEAN), stats["sampled_bonus_sum"] / stats["sampled"], window=1)
        if stats["added"]:
            log((MOE_GUIDE, ADDED_R_SIM_MEAN), stats["added_r_sim_sum"] / stats["added"], window=1)
        for value in stats["episode_r_sim_returns"]:
            log((MOE_GUIDE, EPISODE_R_SIM_RETURN_MEAN), value, window=self.config.metrics_num_episodes_for_smoothing)

    # ------------------------------------------------------------------ checkpoints
    @override(Algorithm)
    def get_state(self, *args, **kwargs) -> dict:
        state = super().get_state(*args, **kwargs)
        state[MOE_GUIDE] = {
            "guidance": self.guidance.get_guidance_state(),
            "similarity": None if self.similarity is None else self.similarity.get_state(),
            "update_credit": getattr(self, "_update_credit", 0.0),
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
        self._update_credit = float(saved.get("update_credit", 0.0))
        # beta continues from the restored step count, even if the buffer is empty.
        lifetime = self.metrics.peek((ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME), default=0)
        self.guidance.env_steps = max(self.guidance.env_steps, int(lifetime))

    @override(Algorithm)
    def get_ctor_args_and_kwargs(self):
        # Embed the fitted model in the checkpointed config: Algorithm.from_checkpoint()
        # rebuilds the algorithm from it without the demo file and without refitting.
        config_state = self.config.get_state()
        if self.similarity is not None:
            config_state["_similarity_state"] = self.similarity.get_state()
        return (config_state,), {}


class MoEGuide(GuidedAlgorithmMixin, SAC):
    """SAC with MoE-GUIDE's intrinsic reward (or the ER / IR / RND / ICM / pretraining variants)."""

    @classmethod
    @override(SAC)
    def get_default_config(cls) -> MoEGuideConfig:
        return MoEGuideConfig()
