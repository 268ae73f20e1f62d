"""The ``.moe_guide(...)`` config section, shared by every guided RLlib algorithm.

:class:`MoEGuideSection` is a mixin for an RLlib ``AlgorithmConfig`` subclass (SAC in
:mod:`rllib_moeguide.rllib.sac`, DQN in :mod:`rllib_moeguide.rllib.dqn`): the builder over the section's fields
(:mod:`rllib_moeguide.rllib.fields`: each one's default and line of help, the single source of the builder's
docstring and of the sweep files' keys) and the values the defaults resolve to (``resolved_*``, the recipe line).
Its **one** validation pass is :mod:`rllib_moeguide.rllib.section_checks`. Building the pieces the section describes
(similarity model, mapping, schedule) is :mod:`rllib_moeguide.rllib.pieces`. It depends on no algorithm.
"""

from __future__ import annotations

import inspect
from collections.abc import Sequence

from ray.rllib.algorithms.algorithm_config import NotProvided

from rllib_moeguide.methods import Method, get_method
from rllib_moeguide.rllib.fields import (
    _LIST_FIELDS,
    AUTO,
    FIELDS,
    METHODS,
    PAPER_DECAY,
    PAPER_ENV_STEPS,
    SAC_NETWORKS,
    SIMILARITY_MODELS,
    Field,
)
from rllib_moeguide.rllib.section_checks import SectionChecks

__all__ = [
    "MoEGuideSection",
    "FIELDS",
    "Field",
    "METHODS",
    "SIMILARITY_MODELS",
    "SAC_NETWORKS",
    "AUTO",
    "PAPER_ENV_STEPS",
    "PAPER_DECAY",
]


class MoEGuideSection(SectionChecks):
    """Mixin: the ``.moe_guide(...)`` section. Call :meth:`_init_moe_guide` in the config's ``__init__``; its checks
    are :class:`~rllib_moeguide.rllib.section_checks.SectionChecks`."""

    #: Whether the algorithm can pretrain (reset episodes to demonstration states); DQN's configs say no.
    _supports_pretraining = True
    #: Off-policy configs keep R_sim in a guided replay buffer (n_step and buffer type are checked); on-policy ones
    #: (PPO) do not.
    _uses_replay_buffer = True

    def _init_moe_guide(self) -> None:
        for name, field in FIELDS.items():
            setattr(self, name, list(field.default) if isinstance(field.default, list) else field.default)
        # Set by the algorithm when it checkpoints: the fitted model, so a restore needs no demos.
        self._similarity_state: dict | None = None
        # Set by the algorithm when it wraps the env for pretraining: the user's env name.
        self._pretrain_base_env: str | None = None
        # Set by a sweep's trial: the demonstrations (num_demos/drop_features applied), given by value by the
        # driver (rllib_moeguide.tune.prepare), so the trial reads no file that only the driver has.
        self._given_demos = None

    def moe_guide(
        self,
        *,
        method: str | None = NotProvided,
        demos: str | None = NotProvided,
        gap: int | None = NotProvided,
        num_demos: int | None = NotProvided,
        drop_features: Sequence[int] | None = NotProvided,
        unobserved_features: Sequence[str | int] | None = NotProvided,
        unobserved_fraction: float | None = NotProvided,
        similarity_model_path: str | None = NotProvided,
        similarity_model: str | None = NotProvided,
        num_experts: int | str | None = NotProvided,
        bottleneck: int | str | None = NotProvided,
        hidden: Sequence[int] | None = NotProvided,
        frame_stack: bool | None = NotProvided,
        frame_offset: int | None = NotProvided,
        normalize_states: bool | None = NotProvided,
        similarity_epochs: int | None = NotProvided,
        similarity_lr: float | None = NotProvided,
        similarity_seed: int | None = NotProvided,
        l_min: float | None = NotProvided,
        l_max: float | None = NotProvided,
        auto_min_quantile: float | None = NotProvided,
        auto_max_quantile: float | None = NotProvided,
        calibration_episodes: int | None = NotProvided,
        steepness: float | None = NotProvided,
        scale: float | None = NotProvided,
        mapping: str | None = NotProvided,
        beta0: float | None = NotProvided,
        decay: float | None = NotProvided,
        planned_env_steps: int | None = NotProvided,
        intrinsic_feature_dim: int | None = NotProvided,
        intrinsic_hidden: int | None = NotProvided,
        intrinsic_lr: float | None = NotProvided,
        novelty: str | None = NotProvided,
        novelty_bits: int | None = NotProvided,
        novelty_power: float | None = NotProvided,
        novelty_window: int | None = NotProvided,
        pretrain_steps: int | None = NotProvided,
        pretrain_fraction: float | None = NotProvided,
        similarity_cache_dir: str | None = NotProvided,
        sac_networks: str | None = NotProvided,
    ) -> MoEGuideSection:
        # The docstring is made from FIELDS below (one help line per field, next to its default).
        for key, value in list(locals().items()):
            if key != "self" and value is not NotProvided:
                setattr(
                    self,
                    key,
                    list(value) if key in _LIST_FIELDS and value is not None and not isinstance(value, str) else value,
                )
        return self

    moe_guide.__doc__ = (
        "MoE-GUIDE settings. Names follow the paper; unset arguments keep their value.\n\nArgs:\n"
        + "".join(f"    {name}: {field.help} (default {field.default!r}).\n" for name, field in FIELDS.items())
        + "\nReturns:\n    This config.\n"
    )

    # ------------------------------------------------------------------ derived values
    def resolved_unobserved_features(self, dim: int) -> list[int]:
        """``unobserved_features`` as indices among the demonstrations' ``dim`` features (names resolved for the
        env)."""
        from rllib_moeguide.envs.observations import feature_indices

        if not self.unobserved_features:
            return []
        env = self._pretrain_base_env or self.env
        env_id = env if isinstance(env, str) else type(env).__name__
        return feature_indices(list(self.unobserved_features), env_id, dim, what="unobserved_features")

    def resolved_thresholds(self) -> tuple:
        """``(l_min, l_max)`` in force: a threshold left None is ``"auto"`` for the methods that pay R_sim (the
        default recipe)."""
        if not self.method_spec.uses_similarity:
            return self.l_min, self.l_max
        return (AUTO if self.l_min is None else self.l_min), (AUTO if self.l_max is None else self.l_max)

    def resolved_novelty(self) -> str | None:
        """The novelty mode in force: ``novelty``, or for ``"auto"`` ``"recent"`` when a threshold is ``"auto"``
        and the method pays R_sim, else None."""
        if self.novelty != AUTO:
            return self.novelty
        return "recent" if AUTO in self.resolved_thresholds() and self.method_spec.uses_similarity else None

    def resolved_planned_env_steps(self) -> int:
        """``planned_env_steps``, or the paper's run length when not given."""
        return PAPER_ENV_STEPS if self.planned_env_steps is None else int(self.planned_env_steps)

    def resolved_decay(self) -> float:
        """lambda in force: ``decay``, or for ``"auto"`` the decay that ends the planned run at the paper's
        beta_T / beta0."""
        if self.decay != AUTO:
            return self.decay
        return PAPER_DECAY ** (PAPER_ENV_STEPS / self.resolved_planned_env_steps())

    def resolved_pretrain_steps(self) -> int:
        """Env steps of pretraining in force: ``pretrain_steps``, or for ``"auto"`` pretrain_fraction x
        planned_env_steps (or 0, see ``pretrain_steps``)."""
        if self.pretrain_steps != AUTO:
            return self.pretrain_steps
        if self._auto_pretrain_off_reason() is not None:
            return 0
        return int(round(self.pretrain_fraction * self.resolved_planned_env_steps()))

    def _auto_pretrain_off_reason(self) -> str | None:
        """Why ``pretrain_steps="auto"`` is 0 here, or None when it pretrains."""
        if not self._supports_pretraining:
            return f"{type(self).__name__} does not pretrain"
        if not self.method_spec.pretrains_by_default:
            return f"method {self.method!r} does not pretrain by default"
        if self.demos is None:
            return "no demos to reset episodes to"
        env = self._pretrain_base_env or self.env
        if not isinstance(env, str):
            return f"the env is not given by name ({env!r})"
        from rllib_moeguide.envs.reset import can_reset_to_states

        if not can_reset_to_states(env, **dict(self.env_config or {})):
            return f"env {env!r} cannot be reset to demonstration states (not a Gymnasium MuJoCo env with set_state)"
        return None

    def recipe_summary(self) -> str:
        """One line of the settings in force that the defaults resolve (printed where a run starts)."""
        parts = [f"method {self.method}"]
        planned = self.resolved_planned_env_steps()
        if self.decay == AUTO or self.pretrain_steps == AUTO:
            parts.append(
                f"planned {planned:,} env steps"
                + (" (planned_env_steps not set: the paper's budget)" if self.planned_env_steps is None else "")
            )
        if self.method_spec.pays_intrinsic and self.method_spec.decays:
            beta0, decay = self.resolved_beta0(), self.resolved_decay()
            parts.append(
                f"beta0 {beta0:g}, decay {decay:.9g}"
                + (" (auto)" if self.decay == AUTO else "")
                + f": beta {beta0 * decay**planned:.3g} at {planned:,} env steps"
            )
        pretrain = self.resolved_pretrain_steps()
        if self.pretrain_steps == AUTO:
            reason = self._auto_pretrain_off_reason()
            parts.append(
                f"pretraining auto -> {pretrain:,} env steps"
                + (f" ({reason})" if reason else f" ({self.pretrain_fraction:g} of the plan)")
            )
        elif pretrain:
            parts.append(f"pretraining {pretrain:,} env steps")
        if self.unobserved_features:
            parts.append(
                f"demonstrations without {len(self.unobserved_features)} feature(s) {list(self.unobserved_features)}"
            )
        if self.unobserved_fraction:
            parts.append(f"each demonstration feature missing in {self.unobserved_fraction:.0%} of the states")
        if self.method_spec.uses_similarity:
            if self.frame_stack:
                parts.append(f"frame-stacked states (s_t, s_t - s_t-{self.frame_offset})")
            if self.auto_model_size:
                parts.append(
                    f"model size num_experts {self.num_experts!r}, bottleneck {self.bottleneck!r} (auto: chosen by the "
                    "held-out demonstration states' loss at the fit)"
                )
            l_min, l_max = self.resolved_thresholds()
            parts.append(f"thresholds {l_min} / {l_max}, steepness {self.steepness:g}, scale {self.scale:g}")
            novelty = self.resolved_novelty()
            parts.append(
                "novelty off"
                if novelty is None
                else f"novelty {novelty}" + (f" (window {self.novelty_window})" if novelty == "recent" else "")
            )
        return "MoE-GUIDE: " + "; ".join(parts)

    def resolved_frame_offset(self) -> int | None:
        """``k`` of the stacked states the similarity model scores, or None for plain states."""
        return int(self.frame_offset) if self.frame_stack else None

    @property
    def auto_model_size(self) -> bool:
        """Whether ``num_experts`` or ``bottleneck`` is ``"auto"`` (the model sized to its demonstrations)."""
        return AUTO in (self.num_experts, self.bottleneck)

    def resolved_beta0(self) -> float:
        """beta0, or its per-method default when not given."""
        return self.method_spec.default_beta0 if self.beta0 is None else self.beta0

    @property
    def method_spec(self) -> Method:
        """The declaration of ``method`` (:mod:`rllib_moeguide.methods`): what it composes and needs."""
        return get_method(self.method)

    @property
    def uses_similarity(self) -> bool:
        """Whether the method (or a given model/threshold pair, for logging under ``er``) needs a similarity model."""
        if self._similarity_state is not None or self.method_spec.uses_similarity:
            return True
        return (self.demos is not None or self.similarity_model_path is not None) and self.l_min is not None


assert list(inspect.signature(MoEGuideSection.moe_guide).parameters)[1:] == list(FIELDS), (
    "moe_guide()'s arguments must be FIELDS"
)
