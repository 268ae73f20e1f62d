"""The checks of the ``.moe_guide(...)`` section: one validation pass over every value, before anything is built.

:class:`SectionChecks` is the validating half of :class:`~rllib_moeguide.rllib.section.MoEGuideSection` (which
derives from it): each ``_check_*`` method covers one group of settings and raises on the first bad value, naming the
key, the value and what is allowed. Of the data, only the demonstrations' width is read (once per source and env in a
process, :meth:`SectionChecks._check_demo_width`). RLlib's own keys that the paper sets are checked by
:meth:`SectionChecks.validate_training_keys`.
"""

from __future__ import annotations

import re
from typing import Any

from rllib_moeguide.checks import is_int, is_number
from rllib_moeguide.demos.io import DemoFormatError, resolve_demos
from rllib_moeguide.intrinsic.novelty import NOVELTY_MODES
from rllib_moeguide.methods import get_method, method_names
from rllib_moeguide.rewards import MAPPING_KINDS, BetaSchedule, RewardMapping
from rllib_moeguide.rllib.fields import AUTO, FIELDS, PAPER_ENV_STEPS, SAC_NETWORKS

__all__ = ["SectionChecks"]

#: (demos, num_demos, drop_features, env, env_config) -> (env's observation width, demonstrations' width), per process.
_DEMO_WIDTHS: dict = {}


class SectionChecks:
    """Mixin: validation of the ``.moe_guide(...)`` section (the settings are the subclass's attributes)."""

    def validate_moe_guide(self) -> None:
        """Check the ``.moe_guide(...)`` settings, once per distinct section (cheap: of the data, only the
        demonstrations' width is read, once per source and env).

        RLlib validates a config several times on its way to a running algorithm (``build_algo``,
        ``Algorithm.__init__``, copies); the section's values are fingerprinted and a section
        that passed is not checked again.
        """
        fingerprint = self._moe_guide_fingerprint()
        if self.__dict__.get("_moe_guide_validated") == fingerprint:
            return
        self._check_moe_guide()
        object.__setattr__(self, "_moe_guide_validated", fingerprint)  # also on a frozen config

    #: RLlib keys the paper sets (Table 7) that RLlib's own ``validate()`` lets through with impossible values.
    _TRAINING_LEARNING_RATES = ("lr", "actor_lr", "critic_lr", "alpha_lr")

    def validate_training_keys(self) -> None:
        """Refuse impossible values of RLlib's own keys the paper sets: gamma, tau, learning rates, batch,
        buffer capacity.

        RLlib 2.61 accepts ``gamma=1.5``, ``actor_lr=nan`` or ``train_batch_size_per_learner=0`` and
        fails (or silently diverges) only once training runs. A learning rate may be a number or
        RLlib's schedule ``[[timestep, value], ...]``, or None where the algorithm does not use it
        (``lr`` under SAC, which has per-network rates).
        """
        name = type(self).__name__

        def fail(section: str, key: str, value: Any, allowed: str) -> None:
            raise ValueError(f"{name}.{section}({key}={value!r}): {allowed}")

        if not is_number(self.gamma, low=0.0) or self.gamma > 1:
            fail("training", "gamma", self.gamma, "must be a number in (0, 1] (the discount)")
        tau = getattr(self, "tau", None)
        if tau is not None and (not is_number(tau, low=0.0) or tau > 1):
            fail("training", "tau", tau, "must be a number in (0, 1] (the target networks' soft-update rate)")
        for key in self._TRAINING_LEARNING_RATES:
            value = getattr(self, key, None)
            if value is None:  # not used by this algorithm (lr under SAC, actor_lr under DQN)
                continue
            if isinstance(value, (list, tuple)):
                ok = bool(value) and all(
                    isinstance(p, (list, tuple))
                    and len(p) == 2
                    and is_int(p[0], minimum=0)
                    and is_number(p[1], low=0.0)
                    for p in value
                )
            else:
                ok = is_number(value, positive=True)
            if not ok:
                fail(
                    "training",
                    key,
                    value,
                    "must be a finite number > 0, or a schedule [[timestep, value], ...] of them",
                )
        batch = self._train_batch_size_per_learner
        if batch is not None and not is_int(batch, minimum=1):
            fail("training", "train_batch_size_per_learner", batch, "must be an integer >= 1")
        if not is_int(self.train_batch_size, minimum=1):
            fail("training", "train_batch_size", self.train_batch_size, "must be an integer >= 1")
        buffer = getattr(self, "replay_buffer_config", None) or {}
        if "capacity" in buffer and not is_int(buffer["capacity"], minimum=1):
            fail(
                "training", "replay_buffer_config", {"capacity": buffer["capacity"]}, "capacity must be an integer >= 1"
            )
        alpha = getattr(self, "initial_alpha", None)
        if alpha is not None and not is_number(alpha, positive=True):
            fail("training", "initial_alpha", alpha, "must be a finite number > 0 (SAC's initial entropy weight)")

    def _moe_guide_fingerprint(self) -> str:
        rb = getattr(self, "replay_buffer_config", None) or {}
        values = {name: getattr(self, name) for name in FIELDS}
        values.update(
            n_step=getattr(self, "n_step", 1),
            rb_type=rb.get("type"),
            multi=self.is_multi_agent,
            env=self.env,
            env_config=repr(self.env_config),
            base=self._pretrain_base_env,
            has_state=self._similarity_state is not None,
            has_demos=getattr(self, "_given_demos", None) is not None,
        )
        return repr(sorted(values.items(), key=lambda item: item[0]))

    def _check_moe_guide(self) -> None:
        """Every value of the section, in one pass, before anything is built; the first bad one raises, naming it."""

        def fail(key: str, value: Any, allowed: str) -> None:
            raise ValueError(f"{type(self).__name__}.moe_guide({key}={value!r}): {allowed}")

        self._check_method_and_buffer(fail)
        self._check_choices_and_numbers(fail)
        self._check_unobserved(fail)
        self._check_model_and_novelty(fail)
        self._check_pretraining(fail)
        try:
            BetaSchedule(self.resolved_beta0(), self.resolved_decay())
        except ValueError as err:
            raise ValueError(f"{type(self).__name__}.moe_guide(): {err}") from None
        self._check_thresholds(fail)
        self._check_sources(fail)

    def _check_method_and_buffer(self, fail) -> None:
        """The method exists; an off-policy config's replay buffer can hold R_sim; single-agent."""
        from rllib_moeguide.rllib.replay.episode import guided_buffer_class

        if self.method not in method_names():
            fail("method", self.method, f"must be one of {method_names()}")
        if self._uses_replay_buffer:
            if self.n_step != 1:
                fail(
                    "n_step (training)",
                    self.n_step,
                    "MoE-GUIDE supports n_step=1 only (R_sim is a per-step column the buffer would not discount)",
                )
            try:
                guided_buffer_class(self.replay_buffer_config.get("type"))
            except ValueError as err:
                raise ValueError(f"{type(self).__name__}.training: {err}") from None
        if self.is_multi_agent:
            raise ValueError(f"{type(self).__name__}: multi-agent setups are not supported (single-agent only)")

    def _check_choices_and_numbers(self, fail) -> None:
        """Named choices (networks, similarity model, mapping) and the integer / numeric settings' types and ranges."""
        from rllib_moeguide.similarity import SimilarityModel

        for key, allowed in (
            ("sac_networks", SAC_NETWORKS),
            ("similarity_model", SimilarityModel.names()),
            ("mapping", MAPPING_KINDS),
        ):
            if getattr(self, key) not in allowed:
                fail(
                    key,
                    getattr(self, key),
                    f"must be one of {list(allowed)}"
                    + (
                        " (the registered similarity models; a model of your own: subclass SimilarityModel "
                        "with registry_name = "
                        "'...' and import its module first -- in a sweep file, list it under imports:)"
                        if key == "similarity_model"
                        else ""
                    ),
                )
        for key in ("num_experts", "bottleneck"):
            if getattr(self, key) != AUTO and not is_int(getattr(self, key), minimum=1):
                fail(key, getattr(self, key), f"must be an integer >= 1 or {AUTO!r} (sized to the demonstrations)")
        if not isinstance(self.frame_stack, bool):
            fail("frame_stack", self.frame_stack, "must be True or False")
        if not is_int(self.frame_offset, minimum=1):
            fail(
                "frame_offset",
                self.frame_offset,
                "must be an integer >= 1 (env steps between a state and the frame it is paired with)",
            )
        if self.auto_model_size and self.similarity_model_path is not None:
            fail(
                "num_experts/bottleneck",
                (self.num_experts, self.bottleneck),
                f"{AUTO!r} sizes a model fitted on the demonstrations; the model of similarity_model_path is fitted",
            )
        for key, minimum in (
            ("gap", 1),
            ("similarity_epochs", 1),
            ("intrinsic_feature_dim", 1),
            ("intrinsic_hidden", 1),
            ("similarity_seed", None),
        ):
            if not is_int(getattr(self, key), minimum=minimum):
                fail(key, getattr(self, key), "must be an integer" + ("" if minimum is None else f" >= {minimum}"))
        if self.pretrain_steps != AUTO and not is_int(self.pretrain_steps, minimum=0):
            fail("pretrain_steps", self.pretrain_steps, f"must be an integer >= 0 (env steps; 0 = off) or {AUTO!r}")
        if self.planned_env_steps is not None and not is_int(self.planned_env_steps, minimum=1):
            fail(
                "planned_env_steps",
                self.planned_env_steps,
                f"must be an integer >= 1 (env steps of the run) or None (the paper's {PAPER_ENV_STEPS:,})",
            )
        if not is_number(self.pretrain_fraction) or not 0 <= self.pretrain_fraction <= 1:
            fail(
                "pretrain_fraction",
                self.pretrain_fraction,
                "must be a number in [0, 1] (the share of planned_env_steps spent pretraining)",
            )
        if self.decay != AUTO and not is_number(self.decay):
            fail("decay", self.decay, f"must be a number in (0, 1] or {AUTO!r}")
        if self.num_demos is not None and not is_int(self.num_demos, minimum=1):
            fail("num_demos", self.num_demos, "must be an integer >= 1 or None (all episodes)")
        if (
            not isinstance(self.hidden, (list, tuple))
            or not self.hidden
            or not all(is_int(h, minimum=1) for h in self.hidden)
        ):
            fail("hidden", self.hidden, "must be a list of layer widths >= 1 (at least one layer)")
        if self.drop_features is not None and (
            not isinstance(self.drop_features, (list, tuple)) or not all(is_int(i) for i in self.drop_features)
        ):
            fail("drop_features", self.drop_features, "must be a list of feature indices or None")

    def _check_model_and_novelty(self, fail) -> None:
        """The fit's flags and learning rates, and region-specific decay's settings where it is on."""
        if not isinstance(self.normalize_states, bool):
            fail("normalize_states", self.normalize_states, "must be True or False")
        for key in ("similarity_lr", "intrinsic_lr"):
            if not is_number(getattr(self, key), positive=True):
                fail(key, getattr(self, key), "must be a finite number > 0")
        if self.novelty is not None and self.novelty != AUTO and self.novelty not in NOVELTY_MODES:
            fail("novelty", self.novelty, f"must be None, {AUTO!r} or one of {list(NOVELTY_MODES)}")
        if self.resolved_novelty() is not None:
            if self.novelty != AUTO and not self.method_spec.uses_similarity:
                paying = [name for name in method_names() if get_method(name).uses_similarity]
                fail("novelty", self.novelty, f"decays R_sim: method {self.method!r} pays none (use one of {paying})")
            if not is_int(self.novelty_bits, minimum=1) or self.novelty_bits > 62:
                fail("novelty_bits", self.novelty_bits, "must be an integer in [1, 62]")
            if not is_number(self.novelty_power, positive=True):
                fail("novelty_power", self.novelty_power, "must be a finite number > 0")
            if not is_int(self.novelty_window, minimum=1):
                fail("novelty_window", self.novelty_window, "must be an integer >= 1 (env steps)")
        if self.similarity_cache_dir is not None and not isinstance(self.similarity_cache_dir, str):
            fail("similarity_cache_dir", self.similarity_cache_dir, "must be a directory path (a string) or None")

    def _check_pretraining(self, fail) -> None:
        """Pretraining: supported by the algorithm, required by the method, and what it needs (demos, an env name)."""
        if not self._supports_pretraining and self.pretrain_steps not in (0, AUTO):
            fail(
                "pretrain_steps",
                self.pretrain_steps,
                f"pretraining is SAC-only ({type(self).__name__} resets no simulator): use 0 or {AUTO!r}",
            )
        pretrain_steps = self.resolved_pretrain_steps()
        if self.method_spec.must_pretrain and pretrain_steps == 0:
            why = f" (resolved to 0: {self._auto_pretrain_off_reason()})" if self.pretrain_steps == AUTO else ""
            fail(
                "pretrain_steps", self.pretrain_steps, f"method {self.method!r} pretrains: set pretrain_steps > 0{why}"
            )
        if pretrain_steps > 0:
            if self.demos is None:
                fail(
                    "demos",
                    self.demos,
                    "pretraining (pretrain_steps > 0) resets episodes to demonstration states: give the demo file",
                )
            if not isinstance(self._pretrain_base_env or self.env, str):
                fail(
                    "pretrain_steps",
                    self.pretrain_steps,
                    f"pretraining needs the env given by name (a Gymnasium id or registered name), got {self.env!r}",
                )

    def _check_unobserved(self, fail) -> None:
        """The shape of ``unobserved_features`` / ``unobserved_fraction``; names and ranges are checked against
        the env's
        observation in :meth:`_check_demo_width`."""
        features, fraction = self.unobserved_features, self.unobserved_fraction
        if features is not None:
            if not isinstance(features, (list, tuple)) or not all(isinstance(f, str) or is_int(f) for f in features):
                fail(
                    "unobserved_features",
                    features,
                    "must be a list of feature names (e.g. 'vx', see rllib_moeguide.envs."
                    "observation_names) or indices, or None",
                )
            if len({str(f) for f in features}) != len(features):
                fail("unobserved_features", features, "names a feature twice")
        if not is_number(fraction) or not 0 <= fraction < 1:
            fail(
                "unobserved_fraction",
                fraction,
                "must be a number in [0, 1) (the share of demonstration states each feature is missing from; 0 = off)",
            )
        for key, value, off in (
            ("unobserved_features", features, not features),
            ("unobserved_fraction", fraction, not fraction),
        ):
            if off:
                continue
            if self.demos is None:
                fail(key, value, "hides features of the demonstrations: give demos")
            if self.similarity_model_path is not None:
                fail(
                    key,
                    value,
                    "applies to the demonstrations a model is fitted on; the model of similarity_model_path is "
                    "fitted already (fit it on hidden demonstrations instead, e.g. Demonstrations.hide)",
                )

    def _check_thresholds(self, fail) -> None:
        for key in ("l_min", "l_max"):
            value = getattr(self, key)
            if isinstance(value, str) and value != AUTO:
                fail(
                    key,
                    value,
                    f"must be a number or {AUTO!r} (suggested from the data, see `python -m "
                    "rllib_moeguide.tools.calibrate`)",
                )
        l_min, l_max = self.resolved_thresholds()
        auto = AUTO in (l_min, l_max)
        if auto:
            if self.demos is None:
                fail(
                    "demos",
                    self.demos,
                    f"{AUTO!r} thresholds compare held-out demonstration states with random-policy states: give demos",
                )
            if not isinstance(self._pretrain_base_env or self.env, str):
                fail(
                    "l_min/l_max",
                    (self.l_min, self.l_max),
                    f"{AUTO!r} thresholds roll out a random policy: the env must be given by name",
                )
            if not is_int(self.calibration_episodes, minimum=1):
                fail("calibration_episodes", self.calibration_episodes, "must be an integer >= 1")
            for key in ("auto_min_quantile", "auto_max_quantile"):
                if not is_number(getattr(self, key), low=0, high=1):
                    fail(key, getattr(self, key), "must be a number in (0, 1)")
        if l_min is None or l_max is None:  # only under methods that pay no R_sim (theirs resolve None to 'auto')
            return
        numbers = (0.0, 1.0) if auto else (l_min, l_max)  # auto: checked once computed
        try:
            RewardMapping(*numbers, self.steepness, self.scale, self.mapping)
        except ValueError as err:
            raise ValueError(f"{type(self).__name__}.moe_guide(): {err}") from None

    def _check_sources(self, fail) -> None:
        needs_model = self.method_spec.uses_similarity and self._similarity_state is None
        if needs_model and self.demos is None and self.similarity_model_path is None:
            fail(
                "demos/similarity_model_path",
                (self.demos, self.similarity_model_path),
                f"method {self.method!r} needs one of them (a demonstration file to fit on, or a saved model; "
                "with both, the saved model is used and the demonstrations only for pretraining)",
            )
        if not (needs_model or self.resolved_pretrain_steps() > 0):
            return
        if getattr(self, "_given_demos", None) is not None:
            return  # the demonstrations came by value (a sweep's trial): no file to check here
        if self.demos is not None:
            try:
                resolve_demos(self.demos)  # the file / shipped tier exists; minari datasets open when used
            except (DemoFormatError, FileNotFoundError) as err:
                reason = str(err).removeprefix(f"{self.demos}: ")
                fail("demos", self.demos, "file does not exist" if isinstance(err, FileNotFoundError) else reason)
            self._check_demo_width(fail)
        elif self.similarity_model_path is not None:
            import os

            if not os.path.isfile(os.fspath(self.similarity_model_path)):
                fail("similarity_model_path", self.similarity_model_path, "file does not exist")

    def _check_demo_width(self, fail) -> None:
        """The demonstrations hold the env's observations (same width): refused here, before any fit, not after it."""
        env = self._pretrain_base_env or self.env
        if not isinstance(env, str) or str(self.demos).startswith("minari:"):
            return  # an env class or a Ray-registered name: checked when the algorithm is set up
        key = (
            str(self.demos),
            self.num_demos,
            tuple(self.drop_features or ()),
            env,
            repr(sorted(dict(self.env_config or {}).items())),
        )
        if key not in _DEMO_WIDTHS:
            import gymnasium as gym

            from rllib_moeguide.demos import load_demos

            if env not in gym.registry:
                return
            try:
                made = gym.make(env, **dict(self.env_config or {}))
            except Exception:  # noqa: BLE001 - the env's own error shows when RLlib builds it
                return
            shape = getattr(made.observation_space, "shape", None)
            made.close()
            try:
                loaded = load_demos(self.demos, num_demos=self.num_demos, drop_features=self.drop_features)
            except (ValueError, OSError) as err:
                fail("demos", self.demos, f"with num_demos={self.num_demos}, drop_features={self.drop_features}: {err}")
            _DEMO_WIDTHS[key] = (shape[0] if shape is not None and len(shape) == 1 else None, loaded.obs_dim, loaded)
        env_width, width, loaded = _DEMO_WIDTHS[key]
        if self.frame_stack and self.method_spec.uses_similarity and self.similarity_model_path is None:
            from rllib_moeguide.demos.stacking import check_frame_offset

            try:
                check_frame_offset(loaded, self.frame_offset)
            except ValueError as err:
                fail("frame_offset", self.frame_offset, re.sub(r"^frame_offset( \(\S+\))?:? ?", "", str(err)))
        if env_width is not None and env_width != width:
            fail(
                "demos",
                self.demos,
                f"the demonstrations have {width} features"
                + (f" after drop_features={self.drop_features}" if self.drop_features else "")
                + f" but env {env!r} has {env_width} observation features: demonstrations must hold the env's "
                "observations",
            )
        if self.unobserved_features:
            try:
                hidden = self.resolved_unobserved_features(width)
            except ValueError as err:
                fail("unobserved_features", self.unobserved_features, str(err).removeprefix("unobserved_features: "))
            if len(hidden) == width:
                fail("unobserved_features", self.unobserved_features, f"leaves none of the {width} features observed")
