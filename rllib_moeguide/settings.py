"""The ``.moe_guide(...)`` config section, shared by every guided RLlib algorithm.

:class:`MoEGuideSettings` is a mixin for an RLlib ``AlgorithmConfig`` subclass (SAC in
:mod:`rllib_moeguide.algorithm`, DQN in :mod:`rllib_moeguide.dqn`): the section's fields
with their defaults, the builder, its validation, and the construction of the pieces it
describes (similarity model, mapping, schedule). Nothing here depends on the algorithm.
"""

from __future__ import annotations

import logging
import math
import os
import time
from typing import Any, Optional, Sequence

import numpy as np

from ray.rllib.algorithms.algorithm_config import NotProvided

from rllib_moeguide.demos.io import DEMO_EXTENSIONS, MINARI_PREFIX, SHIPPED_PREFIX, load_demos
from rllib_moeguide.demos.shipped import shipped_demo_path
from rllib_moeguide.intrinsic import SimilarityReward
from rllib_moeguide.replay import METHODS as REWARD_METHODS
from rllib_moeguide.replay import guided_buffer_class
from rllib_moeguide.rewards import MAPPING_KINDS, BetaSchedule, RewardMapping
from rllib_moeguide.similarity import Autoencoder, MixtureOfAutoencoders, SimilarityModel, VariationalAutoencoder

logger = logging.getLogger(__name__)

__all__ = ["MoEGuideSettings", "METHODS", "SIMILARITY_MODELS", "SAC_NETWORKS", "AUTO", "fit_similarity_model"]

SIMILARITY_MODELS = ("moe", "ae", "vae")
#: Value of l_min / l_max that asks for thresholds suggested from the data (rllib_moeguide.calibrate).
AUTO = "auto"
SAC_NETWORKS = ("paper", "rllib")
#: The paper's methods. ``*_pretrain`` reset episodes to demonstration states for the first
#: ``pretrain_steps`` env steps, then reward like ``er`` / ``ir``; ``moe_guide`` (and the
#: others) pretrain too when ``pretrain_steps > 0``.
_PRETRAIN_METHODS = {"er_pretrain": "er", "ir_pretrain": "ir"}
METHODS = REWARD_METHODS + tuple(_PRETRAIN_METHODS)
_USES_SIMILARITY = ("moe_guide", "ir", "ir_pretrain")
# beta0 when not given: R_sim is in [0, scale], so 1 is the paper's weight; RND/ICM rewards are
# std-normalised (~1 per step) and the paper sizes their bonus at ~1 % of the extrinsic reward.
_DEFAULT_BETA0 = {"moe_guide": 1.0, "ir": 1.0, "er": 1.0, "er_rnd": 0.01, "er_icm": 0.01, "er_pretrain": 1.0, "ir_pretrain": 1.0}


def fit_similarity_model(model: SimilarityModel, demos, *, epochs: int, lr: float, seed: int) -> SimilarityModel:
    """Fit ``model`` on ``demos`` with progress lines (the fit is the one expensive step of setup)."""
    start = time.perf_counter()
    print(f"MoE-GUIDE: fitting {type(model).__name__} on {demos.summary()} ({epochs} epochs) ...", flush=True)
    model.fit(demos.states, epochs=epochs, lr=lr, seed=seed)
    print(f"MoE-GUIDE: fitted in {time.perf_counter() - start:.1f} s, final loss {model.fit_info['final_loss']:.6g}", flush=True)
    return model


class MoEGuideSettings:
    """Mixin: the ``.moe_guide(...)`` section. Call :meth:`_init_moe_guide` in the config's ``__init__``."""

    def _init_moe_guide(self) -> None:
        # .moe_guide(): what to add to the extrinsic reward.
        self.method = "moe_guide"
        # Similarity model: fitted on `demos` (or loaded from `similarity_model_path`).
        self.demos: Optional[str] = None
        self.gap = 1
        self.num_demos: Optional[int] = None
        self.drop_features: Optional[list] = None
        self.similarity_model_path: Optional[str] = None
        self.similarity_model = "moe"
        self.num_experts = 2
        self.bottleneck = 4
        self.hidden: list = [32]
        self.normalize_states = True
        self.similarity_epochs = 3000
        self.similarity_lr = 1e-3
        self.similarity_seed = 0
        # Mapping g(L).
        self.l_min: Optional[float] = None
        self.l_max: Optional[float] = None
        # "auto" thresholds: quantiles of held-out demo / random-policy losses, random episodes.
        self.auto_min_quantile = 0.95
        self.auto_max_quantile = 0.5
        self.calibration_episodes = 10
        self.steepness = 100.0
        self.scale = 1.0
        self.mapping = "exponential"
        # Schedule beta_t (beta0 None: 1.0, or 0.01 for er_rnd / er_icm).
        self.beta0: Optional[float] = None
        self.decay = 0.999999
        # RND / ICM baselines.
        self.intrinsic_feature_dim = 128
        self.intrinsic_hidden = 256
        self.intrinsic_lr = 3e-4
        # Pretraining: episodes start from demonstration states for this many env steps.
        self.pretrain_steps = 0
        # Directory of fitted similarity models keyed by content hash (None: no cache).
        self.similarity_cache_dir: Optional[str] = None
        # Networks: "paper" (classic 2x256 ReLU, concat critic) or RLlib's defaults.
        self.sac_networks = "paper"
        # Set by MoEGuide when it checkpoints: the fitted model, so a restore needs no demos.
        self._similarity_state: Optional[dict] = None
        # Set by MoEGuide when it wraps the env for pretraining: the user's env name.
        self._pretrain_base_env: Optional[str] = None

    def moe_guide(
        self,
        *,
        method: Optional[str] = NotProvided,
        demos: Optional[str] = NotProvided,
        gap: Optional[int] = NotProvided,
        num_demos: Optional[int] = NotProvided,
        drop_features: Optional[Sequence[int]] = NotProvided,
        similarity_model_path: Optional[str] = NotProvided,
        similarity_model: Optional[str] = NotProvided,
        num_experts: Optional[int] = NotProvided,
        bottleneck: Optional[int] = NotProvided,
        hidden: Optional[Sequence[int]] = NotProvided,
        normalize_states: Optional[bool] = NotProvided,
        similarity_epochs: Optional[int] = NotProvided,
        similarity_lr: Optional[float] = NotProvided,
        similarity_seed: Optional[int] = NotProvided,
        l_min: Optional[float] = NotProvided,
        l_max: Optional[float] = NotProvided,
        auto_min_quantile: Optional[float] = NotProvided,
        auto_max_quantile: Optional[float] = NotProvided,
        calibration_episodes: Optional[int] = NotProvided,
        steepness: Optional[float] = NotProvided,
        scale: Optional[float] = NotProvided,
        mapping: Optional[str] = NotProvided,
        beta0: Optional[float] = NotProvided,
        decay: Optional[float] = NotProvided,
        intrinsic_feature_dim: Optional[int] = NotProvided,
        intrinsic_hidden: Optional[int] = NotProvided,
        intrinsic_lr: Optional[float] = NotProvided,
        pretrain_steps: Optional[int] = NotProvided,
        similarity_cache_dir: Optional[str] = NotProvided,
        sac_networks: Optional[str] = NotProvided,
    ) -> "MoEGuideSettings":
        """MoE-GUIDE settings. Names follow the paper; unset arguments keep their value.

        Args:
            method: ``"moe_guide"`` (r_env + beta_t R_sim), ``"er"`` (plain SAC),
                ``"ir"`` (beta0 R_sim only), ``"er_rnd"`` / ``"er_icm"`` (r_env + beta_t x
                RND / ICM bonus), ``"er_pretrain"`` / ``"ir_pretrain"`` (er / ir after a
                pretraining phase, ``pretrain_steps`` > 0). One key, so a Tune grid can
                sweep methods.
            demos: Demonstrations to fit the similarity model on: a .npz/.csv/.parquet file,
                ``"shipped:<env id>[@<tier>]"`` (the package's own; tiers ``sac``, ``open-loop``)
                or ``"minari:<dataset id>"`` (local),
                see ``load_demos``. Needed by moe_guide/ir unless ``similarity_model_path``.
            gap: Keep every gap-th demonstration state (paper: 5 = G 4 skipped).
            num_demos: Use the first num_demos episodes (paper: l); None = all.
            drop_features: Feature indices to remove from the demonstrations.
            similarity_model_path: A saved ``SimilarityModel`` to load instead of fitting.
            similarity_model: ``"moe"`` (mixture of autoencoders), ``"ae"``, ``"vae"``.
            num_experts: Autoencoder experts of the mixture (paper: 1-4).
            bottleneck: Code width of each expert (paper: 3-10).
            hidden: Hidden layer widths of each encoder (decoder mirrored).
            normalize_states: Standardise states with the demonstrations' mean/std.
            similarity_epochs: Full-batch Adam epochs (paper: 3000).
            similarity_lr: Adam learning rate of the fit (paper: 1e-3).
            similarity_seed: Seed of the fit.
            l_min: Loss at or below which R_sim = scale (required for moe_guide/ir).
            l_max: Loss at or above which R_sim = 0; > l_min (required for moe_guide/ir).
                Either may be ``"auto"``: suggested when the algorithm is built, by the rule of
                ``python -m rllib_moeguide.calibrate`` (l_min = ``auto_min_quantile`` of the
                losses of the demonstration states the gap skipped, l_max = ``auto_max_quantile``
                of the losses of ``calibration_episodes`` random-policy episodes in the env).
            auto_min_quantile: Quantile for an ``"auto"`` l_min (default 0.95).
            auto_max_quantile: Quantile for an ``"auto"`` l_max (default 0.5).
            calibration_episodes: Random-policy episodes for ``"auto"`` thresholds (default 10).
            steepness: s in f(x) = exp(-s x) (paper: 20-200).
            scale: kappa, R_sim of an expert-like state (paper: 0.01-5).
            mapping: ``"exponential"`` (paper) or ``"linear"``.
            beta0: Weight of the intrinsic reward at t = 0 (default 1.0; 0.01 for
                er_rnd/er_icm, about 1 % of MuJoCo's extrinsic reward per step).
            decay: lambda in (0, 1]: beta_t = beta0 * decay**t per env step (paper:
                0.999995-0.999999). Not applied by method ``"ir"``.
            intrinsic_feature_dim: RND/ICM feature width (paper: 128).
            intrinsic_hidden: RND/ICM hidden width (paper: 256).
            intrinsic_lr: RND/ICM Adam learning rate (paper: 3e-4).
            pretrain_steps: Env steps (over all env copies) during which episodes start
                from random demonstration states (joint angles and velocities written
                into the simulator, body at the initial x). Needs ``demos``; 0 = off.
            similarity_cache_dir: Cache fitted similarity models here, keyed by a hash of
                the demonstrations' content and every fit setting: trials that differ only
                in seed, decay, method, ... share one fit (safe under concurrency).
            sac_networks: SAC only: ``"paper"`` (2x256 ReLU, critic on concat(obs, action)) or
                ``"rllib"`` (RLlib 2.61's default multi-stream critic).

        Returns:
            This config.
        """
        for key, value in list(locals().items()):
            if key != "self" and value is not NotProvided:
                setattr(self, key, list(value) if key in ("hidden", "drop_features") and value is not None else value)
        return self

    # ------------------------------------------------------------------ validation
    def validate_moe_guide(self) -> None:
        """Check the ``.moe_guide(...)`` settings (no RLlib state needed; cheap, no file reads)."""

        def fail(key: str, value: Any, allowed: str) -> None:
            raise ValueError(f"MoEGuideConfig.moe_guide({key}={value!r}): {allowed}")

        if self.method not in METHODS:
            fail("method", self.method, f"must be one of {list(METHODS)}")
        n_step = self.n_step
        if n_step != 1:
            fail("n_step (training)", n_step, "MoE-GUIDE supports n_step=1 only (R_sim is a per-step column the buffer would not discount)")
        rb_type = self.replay_buffer_config.get("type")
        try:
            guided_buffer_class(rb_type)
        except ValueError as err:
            raise ValueError(f"MoEGuideConfig.training: {err}") from None
        if self.is_multi_agent:
            raise ValueError("MoEGuideConfig: multi-agent setups are not supported (single-agent SAC only)")
        if self.sac_networks not in SAC_NETWORKS:
            fail("sac_networks", self.sac_networks, f"must be one of {list(SAC_NETWORKS)}")
        if self.similarity_model not in SIMILARITY_MODELS:
            fail("similarity_model", self.similarity_model, f"must be one of {list(SIMILARITY_MODELS)}")
        for key, minimum in (("gap", 1), ("num_experts", 1), ("bottleneck", 1), ("similarity_epochs", 1),
                             ("intrinsic_feature_dim", 1), ("intrinsic_hidden", 1)):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
                fail(key, value, f"must be an integer >= {minimum}")
        if self.num_demos is not None and (isinstance(self.num_demos, bool) or not isinstance(self.num_demos, (int, np.integer)) or self.num_demos < 1):
            fail("num_demos", self.num_demos, "must be an integer >= 1 or None (all episodes)")
        if not isinstance(self.hidden, (list, tuple)) or not all(isinstance(h, (int, np.integer)) and not isinstance(h, bool) and h >= 1 for h in self.hidden):
            fail("hidden", self.hidden, "must be a list of layer widths >= 1")
        if not isinstance(self.normalize_states, bool):
            fail("normalize_states", self.normalize_states, "must be True or False")
        for key in ("similarity_lr", "intrinsic_lr"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0):
                fail(key, value, "must be a finite number > 0")
        if isinstance(self.pretrain_steps, bool) or not isinstance(self.pretrain_steps, (int, np.integer)) or self.pretrain_steps < 0:
            fail("pretrain_steps", self.pretrain_steps, "must be an integer >= 0")
        if self.method in _PRETRAIN_METHODS and self.pretrain_steps == 0:
            fail("pretrain_steps", self.pretrain_steps, f"method {self.method!r} pretrains: set pretrain_steps > 0")
        if self.pretrain_steps > 0:
            if self.demos is None:
                fail("demos", self.demos, "pretraining (pretrain_steps > 0) resets episodes to demonstration states: give the demo file")
            if not isinstance(self.env, str):
                fail("pretrain_steps", self.pretrain_steps, f"pretraining needs the env given by name (a Gymnasium id or registered name), got {self.env!r}")
        if self.mapping not in MAPPING_KINDS:
            fail("mapping", self.mapping, f"must be one of {list(MAPPING_KINDS)}")
        try:
            BetaSchedule(self.resolved_beta0(), self.decay)
        except ValueError as err:
            raise ValueError(f"MoEGuideConfig.moe_guide(): {err}") from None
        needs_model = self.method in _USES_SIMILARITY
        for key in ("l_min", "l_max"):
            value = getattr(self, key)
            if isinstance(value, str) and value != AUTO:
                fail(key, value, f"must be a number or {AUTO!r} (suggested from the data, see `python -m rllib_moeguide.calibrate`)")
        auto = AUTO in (self.l_min, self.l_max)
        if auto:
            if self.demos is None:
                fail("demos", self.demos, f"{AUTO!r} thresholds compare held-out demonstration states with random-policy states: give demos")
            if not isinstance(self._pretrain_base_env or self.env, str):
                fail("l_min/l_max", (self.l_min, self.l_max), f"{AUTO!r} thresholds roll out a random policy: the env must be given by name")
            for key, minimum in (("calibration_episodes", 1),):
                value = getattr(self, key)
                if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
                    fail(key, value, f"must be an integer >= {minimum}")
            for key in ("auto_min_quantile", "auto_max_quantile"):
                value = getattr(self, key)
                if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < 1:
                    fail(key, value, "must be a number in (0, 1)")
        if needs_model or self.l_min is not None or self.l_max is not None:
            if self.l_min is None or self.l_max is None:
                if needs_model:
                    fail("l_min/l_max", (self.l_min, self.l_max), f"method {self.method!r} needs both thresholds (numbers, paper Table 8, or {AUTO!r})")
            else:
                numbers = (self.l_min, self.l_max) if not auto else (0.0, 1.0)  # auto: checked once computed
                try:
                    RewardMapping(*numbers, self.steepness, self.scale, self.mapping)
                except ValueError as err:
                    raise ValueError(f"MoEGuideConfig.moe_guide(): {err}") from None
        if needs_model and self._similarity_state is None and self.demos is None and self.similarity_model_path is None:
            fail("demos/similarity_model_path", (self.demos, self.similarity_model_path),
                 f"method {self.method!r} needs one of them (a demonstration file to fit on, or a saved model; "
                 "with both, the saved model is used and the demonstrations only for pretraining)")
        if (needs_model and self._similarity_state is None) or self.pretrain_steps > 0:
            if isinstance(self.demos, str) and self.demos.startswith(SHIPPED_PREFIX):
                try:
                    shipped_demo_path(self.demos[len(SHIPPED_PREFIX) :])
                except ValueError as err:
                    fail("demos", self.demos, str(err))
            elif isinstance(self.demos, str) and self.demos.startswith(MINARI_PREFIX):
                pass  # opened (locally, never downloaded) when the model is fitted
            elif self.demos is not None:
                path = os.fspath(self.demos)
                if os.path.splitext(path)[1].lower() not in DEMO_EXTENSIONS:
                    fail("demos", self.demos, f"the file extension must be one of {list(DEMO_EXTENSIONS)}")
                if not os.path.isfile(path):
                    fail("demos", self.demos, "file does not exist")
            elif self.similarity_model_path is not None and not os.path.isfile(os.fspath(self.similarity_model_path)):
                fail("similarity_model_path", self.similarity_model_path, "file does not exist")

    def resolved_beta0(self) -> float:
        return _DEFAULT_BETA0[self.method] if self.beta0 is None else self.beta0

    @property
    def reward_method(self) -> str:
        """How rewards are composed (``er_pretrain`` -> ``er``, ``ir_pretrain`` -> ``ir``)."""
        return _PRETRAIN_METHODS.get(self.method, self.method)

    # ------------------------------------------------------------------ building the pieces
    def build_similarity_reward(self) -> Optional[SimilarityReward]:
        """Fit (or load) the similarity model and compose it with the mapping; ``None`` if unused."""
        if self._similarity_state is not None:
            return SimilarityReward.from_state(self._similarity_state)
        if self.method not in _USES_SIMILARITY and (self.demos is None and self.similarity_model_path is None or self.l_min is None):
            return None
        if self.similarity_model_path is not None:
            model = SimilarityModel.load(self.similarity_model_path)
            logger.info("MoE-GUIDE: loaded similarity model %s from %s", type(model).__name__, self.similarity_model_path)
            return SimilarityReward(model, self.build_mapping(model))
        demos = load_demos(self.demos, gap=self.gap, num_demos=self.num_demos, drop_features=self.drop_features)
        if self.similarity_cache_dir is not None:
            from rllib_moeguide.model_cache import cached_fit

            model = cached_fit(self.similarity_cache_dir, demos, self.make_similarity_model, self.similarity_fit_settings())
        else:
            model = fit_similarity_model(self.make_similarity_model(demos.obs_dim), demos, **self.similarity_fit_settings())
        return SimilarityReward(model, self.build_mapping(model))

    def build_mapping(self, model: SimilarityModel) -> RewardMapping:
        """The mapping g; ``"auto"`` thresholds are suggested by the calibration rule for ``model``."""
        l_min, l_max = self.l_min, self.l_max
        if AUTO in (l_min, l_max):
            from rllib_moeguide.calibrate import RandomPolicy, split_held_out, suggest_thresholds
            from rllib_moeguide.demos import rollout

            full = load_demos(self.demos, num_demos=self.num_demos, drop_features=self.drop_features)
            _, held_out = split_held_out(full, self.gap, seed=self.similarity_seed)
            env_id = self._pretrain_base_env or self.env
            others = rollout(env_id, RandomPolicy(self.similarity_seed), episodes=self.calibration_episodes, seed=self.similarity_seed + 1)
            calibration = suggest_thresholds(model.loss(held_out), model.loss(others.demos.states), min_quantile=self.auto_min_quantile,
                                             max_quantile=self.auto_max_quantile, steepness=self.steepness)
            l_min = calibration.l_min if l_min == AUTO else l_min
            l_max = calibration.l_max if l_max == AUTO else l_max
            print(f"MoE-GUIDE: auto thresholds l_min={l_min:.6g}, l_max={l_max:.6g} (held-out demo vs random-policy states of "
                  f"{env_id}: ROC AUC {calibration.auc:.3f})", flush=True)
        try:
            return RewardMapping(l_min, l_max, self.steepness, self.scale, self.mapping)
        except ValueError as err:
            raise ValueError(f"MoEGuideConfig.moe_guide(): {err}") from None

    def similarity_fit_settings(self) -> dict:
        return {"epochs": self.similarity_epochs, "lr": self.similarity_lr, "seed": self.similarity_seed}

    def make_similarity_model(self, obs_dim: int) -> SimilarityModel:
        common = dict(bottleneck=self.bottleneck, hidden=tuple(self.hidden), normalize=self.normalize_states)
        if self.similarity_model == "moe":
            return MixtureOfAutoencoders(obs_dim, num_experts=self.num_experts, **common)
        if self.similarity_model == "ae":
            return Autoencoder(obs_dim, **common)
        return VariationalAutoencoder(obs_dim, **common)


