"""MoE-GUIDE on RLlib's SAC (new API stack): ``MoEGuideConfig(SACConfig)`` and ``MoEGuide(SAC)``.

::

    from rllib_moeguide import MoEGuideConfig

    config = (
        MoEGuideConfig()
        .environment("Hopper-v5")
        .moe_guide(method="moe_guide", demos="shipped:Hopper-v5", gap=5, num_experts=2, bottleneck=4,
                   l_min=0.03, l_max=0.05, steepness=100, scale=2, beta0=1.0, decay=0.999999)
    )
    algo = config.build_algo()
    algo.train()

As RLlib's TQC extends SAC: the config adds its sections (``.moe_guide(...)`` from
:mod:`.section`, ``.fast_path(...)`` here), validation and default learner/module; the
algorithm adds :class:`~rllib_moeguide.rllib.guided.GuidedAlgorithmMixin` (R_sim at buffer
entry, beta_t at sampling, checkpoints, metrics). Defaults are the paper's SAC (Table 7):
gamma 0.99, lr 3e-4 for actor, critic and alpha, tau 0.005, batch 256, 2 x 256 ReLU actor
and critics with the critic on concat(obs, action), automatic entropy, n-step 1.
"""

from __future__ import annotations

import copy

from ray.rllib.algorithms.algorithm_config import NotProvided
from ray.rllib.algorithms.sac.sac import SAC, SACConfig
from ray.rllib.core.rl_module.rl_module import RLModuleSpec
from ray.rllib.utils.annotations import override

from rllib_moeguide.checks import is_int, is_number
from rllib_moeguide.rllib.fast.gemm import resolve_gemm
from rllib_moeguide.rllib.guided import GuidedAlgorithmMixin, PretrainEnvCreator  # noqa: F401  (PretrainEnvCreator: old pickles)
from rllib_moeguide.rllib.section import MoEGuideSection

__all__ = [
    "MoEGuideConfig",
    "MoEGuide",
    "PAPER_SAC_TRAINING",
    "PAPER_MODEL_CONFIG",
    "FAST_REPLAY",
    "SAC_LEARNERS",
    "SAMPLERS",
    "ENV_RUNNERS",
]

#: The paper's SAC (Table 7) as ``.training(...)`` arguments: RLlib's defaults except the actor lr (RLlib: 3e-5).
#: ``MoEGuideConfig`` starts from these; ``SACConfig().training(**PAPER_SAC_TRAINING)`` sets stock RLlib SAC the same.
PAPER_SAC_TRAINING = dict(
    gamma=0.99,
    actor_lr=3e-4,
    critic_lr=3e-4,
    alpha_lr=3e-4,
    tau=5e-3,
    target_network_update_freq=0,
    train_batch_size_per_learner=256,
    n_step=1,
    target_entropy="auto",
)
#: The paper's networks (Table 7) as ``.rl_module(model_config=...)``: 2 x 256 ReLU actor and critics, no extra head
#: layers. ``MoEGuideConfig`` fills these in under a user's own ``model_config``; stock SAC needs them with
#: ``RLModuleSpec(catalog_class=PaperSACCatalog)`` (:mod:`.fast.catalog`) for the same critic on concat(obs, action).
PAPER_MODEL_CONFIG = {"fcnet_hiddens": [256, 256], "fcnet_activation": "relu", "head_fcnet_hiddens": []}

#: ``fast_path(replay=...)``: flat numpy replay + index batches, or RLlib's episode buffers.
FAST_REPLAY = ("flat", "episode")
#: ``fast_path(learner=...)``: this package's SAC learner (same updates, cheaper) or RLlib's.
SAC_LEARNERS = ("fast", "rllib")
#: ``fast_path(sampler=...)``: RLlib's default EnvRunner connector pipelines run as one function each, or piece by
#: piece.
SAMPLERS = ("lean", "rllib")
#: ``fast_path(env_runner=...)``: RLlib's SingleAgentEnvRunner with its metrics buffered per get_metrics(), or
#: RLlib's own.
ENV_RUNNERS = ("lean", "rllib")


class MoEGuideConfig(MoEGuideSection, SACConfig):
    """SAC config plus the ``.moe_guide(...)`` section. Defaults follow the paper (Table 7)."""

    def __init__(self, algo_class: type | None = None) -> None:
        super().__init__(algo_class=algo_class or MoEGuide)
        for key, value in PAPER_SAC_TRAINING.items():  # the paper's SAC (Table 7)
            setattr(self, key, value)

        self._init_moe_guide()
        # .fast_path(): see rllib_moeguide.rllib.fast.training.
        self.fast_replay = "flat"
        self.replay_ratio = 1.0
        self.sac_learner = "fast"
        self.fast_compile = False
        self.fast_compile_cache_dir = None
        self.fast_sampler = "lean"
        self.fast_env_runner = "lean"
        self.fast_keep_freed_memory = True
        self.fast_gemm = "auto"
        self.fast_update = "torch"
        self.fast_jax_torch_threads = 1

    def fast_path(
        self,
        *,
        replay: str | None = NotProvided,
        replay_ratio: float | None = NotProvided,
        learner: str | None = NotProvided,
        compile: bool | None = NotProvided,
        compile_cache_dir: str | None = NotProvided,
        sampler: str | None = NotProvided,
        env_runner: str | None = NotProvided,
        keep_freed_memory: bool | None = NotProvided,
        gemm: str | None = NotProvided,
        update: str | None = NotProvided,
        jax_torch_threads: int | None = NotProvided,
    ) -> MoEGuideConfig:
        """How SAC trains (the maths is RLlib's either way).

        Args:
            replay: ``"flat"`` (default): transitions in flat numpy ring buffers, batches
                by index, straight to the Learner (:mod:`rllib_moeguide.rllib.fast.training`);
                uniform or prioritized as ``replay_buffer_config["type"]`` says, with its
                ``capacity``, ``alpha`` and ``beta``. ``"episode"``: RLlib's episode
                replay buffers and training step (DQN/SAC's own loop).
            replay_ratio: Gradient updates per env step on the flat path (the paper: 1).
                RLlib's ``training_intensity`` is for the episode path.
            learner: ``"fast"`` (default): :class:`~rllib_moeguide.rllib.fast.learner.MoEGuideSACTorchLearner`
                (one backward pass, one finiteness check, fused target update; same
                updates); ``"rllib"``: RLlib's ``SACTorchLearner``.
            compile: Run the fast learner's SAC update (forward pass, loss, backward) as one
                ``torch.compile``-d function (:mod:`rllib_moeguide.rllib.fast.compiled`; the same
                maths and random draws as eager). The first update compiles (seconds to a
                minute); if compiling fails, one warning and the update runs eagerly. Default
                False. Needs ``learner="fast"`` and plain MLP networks (others run eagerly).
            compile_cache_dir: inductor's on-disk cache for the compiled kernels
                (``TORCHINDUCTOR_CACHE_DIR``): trials and restarts that share it compile from
                cache. None: torch's default (``/tmp/torchinductor_<user>``); the tune CLI
                uses ``<output>/torch_compile_cache``.
            sampler: ``"lean"`` (default): the EnvRunners' default connector pipelines
                (observation to tensor; action sampling, unsquashing) each run as one function
                (:mod:`rllib_moeguide.rllib.fast.connectors`; the same outputs and random draws,
                ~0.4 ms less per env step on Hopper here); custom or multi-agent pipelines run as RLlib builds
                them either way. ``"rllib"``: RLlib's pipelines piece by piece (with a timer per piece).
            env_runner: ``"lean"`` (default): single-agent EnvRunners are
                :class:`~rllib_moeguide.rllib.fast.env_runner.LeanSingleAgentEnvRunner` -- RLlib's
                ``SingleAgentEnvRunner`` building the same episodes, with its per-``sample()`` metrics
                buffered until ``get_metrics()`` (the same reduced values) and unused callback hooks
                skipped; local and remote runners alike. Ignored when ``env_runners(env_runner_cls=...)``
                names a class, for multi-agent configs and when recording (``offline_data(output=...)``).
                ``"rllib"``: RLlib's ``SingleAgentEnvRunner``.
            keep_freed_memory: True (default): the processes that build this config's Learner or EnvRunners keep
                freed heap memory for reuse (glibc's trim and mmap thresholds raised,
                :func:`rllib_moeguide.similarity.memory.keep_freed_memory`): with glibc's defaults every SAC update
                at batch 256 frees its ~256 KB activations back to the OS and faults them in again, ~650-1,100
                minor page faults per update on Hopper here (``bench/update_step.py --part memory``). Process-wide;
                changes when memory returns to the OS, not how much is used. False (or the environment variable
                ``RLLIB_MOEGUIDE_MALLOPT=0``): the allocator's defaults.
            gemm: Which library multiplies the fast learner's matrices (forward and backward, every linear layer with
                at least 8 input and output features; :mod:`rllib_moeguide.rllib.fast.gemm`). ``"auto"`` (default):
                ``"onednn"`` on a non-Intel CPU with AVX-512 (there torch's MKL runs a vendor-generic, AVX2-wide path:
                oneDNN's GEMMs measured ~2x faster, the SAC update 1.5x on one thread of a Zen 5 EPYC), ``"blas"``
                elsewhere; the environment variable ``RLLIB_MOEGUIDE_GEMM=onednn|blas`` overrides ``"auto"``.
                ``"onednn"``: oneDNN's matmul (``torch.ops.mkldnn``, in torch's wheel). ``"blas"``: torch's own
                (MKL). The same maths, equal up to float rounding; the learner's update only, eager or compiled
                (under ``compile=True`` the products are custom ops inductor keeps as oneDNN calls; EnvRunners act
                with torch's own).
            update: How the fast learner computes each SAC update. ``"torch"`` (default): eager torch (or
                ``compile=True``). ``"jax"``: the whole update -- forward passes, losses, gradients, the four Adams,
                the Polyak step -- as one ``jax.jit`` program (:mod:`rllib_moeguide.rllib.fast.jax_update`; needs
                ``pip install 'rllib_moeguide[jax]'``): the same maths up to float32 rounding, its random draws from
                JAX's generator (seeded by ``debugging(seed=...)``); the torch RLModule stays the checkpoint's truth
                (checkpoints restore into either update and into plain RLlib). Needs ``learner="fast"``,
                ``compile=False``, twin Q, plain MLP networks on a Box action space, constant learning rates, no
                ``grad_clip`` and no mixed precision.
            jax_torch_threads: With ``update="jax"``, torch's intra-op threads in each process that builds the
                Learner (with ``num_env_runners=0`` also the EnvRunner's): ``1`` (default) -- torch then only acts (a
                batch-1 policy forward) and copies weights, and XLA's own thread pool has the cores to itself (on a
                2-core Zen 5 EPYC, Hopper-v5: 0.72x SBX's env steps/s against 0.51x with torch's 2 threads, whose
                OpenMP workers spin after each forward and take a core from XLA; ``bench/throughput_vs_sb3.py
                --breakdown``). Process-wide, set when the Learner is built. ``None``: torch's threads left as they
                are. Ignored with ``update="torch"``.
        """
        if replay is not NotProvided:
            self.fast_replay = replay
        if replay_ratio is not NotProvided:
            self.replay_ratio = replay_ratio
        if learner is not NotProvided:
            self.sac_learner = learner
        if compile is not NotProvided:
            self.fast_compile = compile
        if compile_cache_dir is not NotProvided:
            self.fast_compile_cache_dir = compile_cache_dir
        if sampler is not NotProvided:
            self.fast_sampler = sampler
        if env_runner is not NotProvided:
            self.fast_env_runner = env_runner
        if keep_freed_memory is not NotProvided:
            self.fast_keep_freed_memory = keep_freed_memory
        if gemm is not NotProvided:
            self.fast_gemm = gemm
        if update is not NotProvided:
            self.fast_update = update
        if jax_torch_threads is not NotProvided:
            self.fast_jax_torch_threads = jax_torch_threads
        return self

    @override(SACConfig)
    def build_env_to_module_connector(self, env=None, spaces=None, device=None):
        pipeline = super().build_env_to_module_connector(env=env, spaces=spaces, device=device)
        return self._maybe_lean(pipeline)

    @override(SACConfig)
    def build_module_to_env_connector(self, env=None, spaces=None):
        pipeline = super().build_module_to_env_connector(env=env, spaces=spaces)
        return self._maybe_lean(pipeline)

    def _maybe_lean(self, pipeline):
        if self.fast_sampler != "lean":
            return pipeline
        from rllib_moeguide.rllib.fast.connectors import lean_pipeline

        return lean_pipeline(pipeline)

    @override(SACConfig)
    def get_default_learner_class(self):
        if self.sac_learner == "fast" and self.framework_str == "torch":
            from rllib_moeguide.rllib.fast.learner import MoEGuideSACTorchLearner

            return MoEGuideSACTorchLearner
        return super().get_default_learner_class()

    @override(SACConfig)
    def training(self, **kwargs) -> MoEGuideConfig:
        super().training(**kwargs)
        return self

    @override(SACConfig)
    def validate(self) -> None:
        self.validate_training_keys()  # before RLlib's: it divides by some of them
        super().validate()
        self.validate_moe_guide()
        self.validate_fast_path()

    def validate_fast_path(self) -> None:
        """Check the ``.fast_path(...)`` settings."""
        if self.fast_replay not in FAST_REPLAY:
            raise ValueError(
                f"MoEGuideConfig.fast_path(replay={self.fast_replay!r}): must be one of {list(FAST_REPLAY)}"
            )
        if self.sac_learner not in SAC_LEARNERS:
            raise ValueError(
                f"MoEGuideConfig.fast_path(learner={self.sac_learner!r}): must be one of {list(SAC_LEARNERS)}"
            )
        if self.fast_sampler not in SAMPLERS:
            raise ValueError(
                f"MoEGuideConfig.fast_path(sampler={self.fast_sampler!r}): must be one of {list(SAMPLERS)}"
            )
        if self.fast_env_runner not in ENV_RUNNERS:
            raise ValueError(
                f"MoEGuideConfig.fast_path(env_runner={self.fast_env_runner!r}): must be one of {list(ENV_RUNNERS)}"
            )
        self._resolve_env_runner_cls()
        if not isinstance(self.fast_compile, bool):
            raise ValueError(f"MoEGuideConfig.fast_path(compile={self.fast_compile!r}): must be True or False")
        if not isinstance(self.fast_keep_freed_memory, bool):
            raise ValueError(
                f"MoEGuideConfig.fast_path(keep_freed_memory={self.fast_keep_freed_memory!r}): must be True or False"
            )
        resolve_gemm(self.fast_gemm)  # a value not in GEMMS, or 'onednn' where this torch has no oneDNN: refused
        if self.fast_compile and self.sac_learner != "fast":
            raise ValueError(
                f"MoEGuideConfig.fast_path(compile=True): compiles this package's learner; "
                f"learner={self.sac_learner!r} is RLlib's (use learner='fast', or compile=False)"
            )
        self._validate_update()
        if self.fast_compile_cache_dir is not None and not (
            isinstance(self.fast_compile_cache_dir, str) and self.fast_compile_cache_dir
        ):
            raise ValueError(
                f"MoEGuideConfig.fast_path(compile_cache_dir={self.fast_compile_cache_dir!r}): must be a "
                "directory path or None"
            )
        ratio = self.replay_ratio
        if not is_number(ratio, positive=True):
            raise ValueError(
                f"MoEGuideConfig.fast_path(replay_ratio={ratio!r}): must be a finite number > 0 (gradient "
                "updates per env step)"
            )
        if self.fast_replay == "flat":
            if self.training_intensity is not None:
                raise ValueError(
                    f"MoEGuideConfig.training(training_intensity={self.training_intensity!r}): RLlib's replay "
                    "ratio applies to "
                    "its own training loop; on the fast path (fast_path(replay='flat'), the default) set "
                    "fast_path(replay_ratio=...) (gradient updates per env step), or use fast_path(replay='episode')"
                )
            capacity = self.replay_buffer_config.get("capacity")
            if not is_int(capacity, minimum=1):
                raise ValueError(
                    f"MoEGuideConfig.training(replay_buffer_config={{'capacity': {capacity!r}}}): must be an "
                    "integer >= 1"
                )

    def _validate_update(self) -> None:
        """``fast_path(update=...)``: a known value; for ``"jax"``, JAX installed and a config it ports."""
        from rllib_moeguide.rllib.fast.jax_update import JAX_INSTALL, UPDATES, jax_available

        if self.fast_update not in UPDATES:
            raise ValueError(f"MoEGuideConfig.fast_path(update={self.fast_update!r}): must be one of {list(UPDATES)}")
        threads = self.fast_jax_torch_threads
        if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int) or threads < 1):
            raise ValueError(
                f"MoEGuideConfig.fast_path(jax_torch_threads={threads!r}): must be a whole number >= 1 (torch's "
                "intra-op threads beside the JAX update) or None (torch's threads left alone)"
            )
        if self.fast_update != "jax":
            return
        where = "MoEGuideConfig.fast_path(update='jax')"
        if not jax_available():
            raise ValueError(f"{where}: JAX is not installed here; install it with: {JAX_INSTALL}")
        refusals = []
        if self.sac_learner != "fast":
            refusals.append(f"fast_path(learner={self.sac_learner!r}) is RLlib's learner (use learner='fast')")
        if self.fast_compile:
            refusals.append("fast_path(compile=True) compiles the torch update (use compile=False)")
        if self.framework_str != "torch":
            refusals.append(f"framework {self.framework_str!r} (the fast learner is torch's)")
        if not self.twin_q:
            refusals.append("training(twin_q=False) (the JAX update ports twin Q)")
        if self.grad_clip is not None:
            refusals.append(f"training(grad_clip={self.grad_clip!r}) (not ported: use grad_clip=None)")
        if self.torch_skip_nan_gradients:
            refusals.append("learners(torch_skip_nan_gradients=True) (not ported)")
        if self._torch_grad_scaler_class is not None:
            refusals.append("mixed precision (_torch_grad_scaler_class) (not ported)")
        for key in ("actor_lr", "critic_lr", "alpha_lr"):
            value = getattr(self, key)
            if not is_number(value, positive=True):
                refusals.append(f"training({key}={value!r}) (a schedule; the JAX update takes a constant rate)")
        if refusals:
            raise ValueError(f"{where}: not with " + "; ".join(refusals) + " -- or use fast_path(update='torch')")

    def _resolve_env_runner_cls(self) -> None:
        """Point ``env_runner_cls`` at the lean runner unless the user named a class (validate() runs before any
        runner exists)."""
        from rllib_moeguide.rllib.fast.env_runner import LeanSingleAgentEnvRunner

        chosen = self.env_runner_cls
        if chosen is not None and chosen is not LeanSingleAgentEnvRunner:
            return  # the user's own class
        lean = (
            self.fast_env_runner == "lean"
            and not self.is_multi_agent
            and not self.output
            and self.enable_env_runner_and_connector_v2
        )
        self.env_runner_cls = LeanSingleAgentEnvRunner if lean else None

    # ------------------------------------------------------------------ networks
    @override(SACConfig)
    def get_default_rl_module_spec(self) -> RLModuleSpec:
        spec = super().get_default_rl_module_spec()
        from ray.rllib.algorithms.sac.torch.default_sac_torch_rl_module import DefaultSACTorchRLModule

        if spec.module_class is DefaultSACTorchRLModule and self.sac_learner == "fast":
            from rllib_moeguide.rllib.fast.module import MoEGuideSACTorchRLModule

            spec.module_class = MoEGuideSACTorchRLModule  # constant-time train()/eval() (same maths)
        if self.sac_networks == "paper":
            from rllib_moeguide.rllib.fast.catalog import PaperSACCatalog

            spec.catalog_class = PaperSACCatalog
        return spec

    @property
    @override(SACConfig)
    def _model_config_auto_includes(self) -> dict:
        # Lowest precedence: a user's rl_module(model_config=...) overrides these.
        return copy.deepcopy(PAPER_MODEL_CONFIG) | super()._model_config_auto_includes


class MoEGuide(GuidedAlgorithmMixin, SAC):
    """SAC with MoE-GUIDE's intrinsic reward (or the ER / IR / RND / ICM / pretraining variants)."""

    @classmethod
    @override(SAC)
    def get_default_config(cls) -> MoEGuideConfig:
        return MoEGuideConfig()
