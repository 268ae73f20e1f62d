"""Build the reward pieces a validated ``.moe_guide(...)`` section describes.

The algorithm calls these once, on the driver, while it is set up:

* :func:`load_section_demos` -- the demonstrations at full rate (``num_demos`` and
  ``drop_features`` applied), read **once**; the gap thins them for the fit and for
  pretraining, and the states it skips are the held-out set of ``"auto"`` thresholds;
* :func:`build_similarity_reward` -- the similarity model (fitted, loaded, or taken from a
  checkpoint) composed with its mapping g(L) (:func:`build_mapping`);
* :func:`build_schedule` -- beta_t.

Fitted models can be cached on disk (``similarity_cache_dir``), keyed by content hash and
safe under concurrency: the key hashes the demonstration states actually used (after gap /
num_demos / drop_features), the model class and hyperparameters, and the fit settings
(epochs, lr, seed). Trials that differ only in RL settings (SAC seed, decay, method,
thresholds) share one fit; a per-key file lock makes concurrent trials wait for the first
fit instead of repeating it, and the model file is written atomically.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import time
from collections.abc import Callable

import numpy as np

from rllib_moeguide.demos import Demonstrations, load_demos
from rllib_moeguide.demos.aliasing import gap_aliasing
from rllib_moeguide.demos.stacking import stack_demos
from rllib_moeguide.intrinsic import RegionCounts, SimilarityReward
from rllib_moeguide.log import get_logger
from rllib_moeguide.rewards import BetaSchedule, RewardMapping
from rllib_moeguide.rllib.fields import AUTO
from rllib_moeguide.similarity import SimilarityModel

logger = get_logger(__name__)

__all__ = [
    "load_section_demos",
    "hide_section_features",
    "build_similarity_reward",
    "build_mapping",
    "build_schedule",
    "build_regions",
    "make_similarity_model",
    "fit_similarity_model",
    "cached_fit",
    "cache_key",
]


def load_section_demos(section) -> Demonstrations | None:
    """The section's demonstrations at full rate (``gap`` not applied), or None without ``demos``.

    Demonstrations given by value (a sweep's trial, see :mod:`rllib_moeguide.tune.prepare`) are
    returned as given: the driver already applied ``num_demos`` and ``drop_features``.
    """
    given = getattr(section, "_given_demos", None)
    if given is not None:
        return given
    if section.demos is None:
        return None
    demos = load_demos(section.demos, num_demos=section.num_demos, drop_features=section.drop_features)
    return hide_section_features(section, demos)


def hide_section_features(section, demos: Demonstrations) -> Demonstrations:
    """``demos`` as recorded without the section's ``unobserved_features`` (and ``unobserved_fraction`` of the rest)."""
    if not section.unobserved_features and not section.unobserved_fraction:
        return demos
    features = section.resolved_unobserved_features(demos.obs_dim)
    return demos.hide(features, section.unobserved_fraction, seed=section.similarity_seed)


def build_schedule(section) -> BetaSchedule:
    return BetaSchedule(section.resolved_beta0(), section.resolved_decay())


def build_regions(section, similarity: SimilarityReward | None) -> RegionCounts | None:
    """The regions of ``novelty`` decay, standardised like the similarity model's input; None without ``novelty``."""
    if section.resolved_novelty() is None or similarity is None:
        return None
    normalizer = similarity.model.normalizer
    std = normalizer.std.numpy().astype(np.float64)
    std[list(similarity.model.unobserved_features)] = (
        np.inf
    )  # no scale known: a feature nobody observed shapes no region
    d = similarity.obs_dim  # regions are of the state itself; a stacked model's first d inputs are the state
    return RegionCounts(
        d,
        bits=section.novelty_bits,
        power=section.novelty_power,
        seed=section.similarity_seed,
        mean=normalizer.mean.numpy()[:d],
        std=std[:d],
    )


def build_similarity_reward(section, demos: Demonstrations | None = None) -> SimilarityReward | None:
    """Fit (or load) the similarity model and compose it with the mapping; ``None`` if the method needs none.

    Args:
        section: A validated config with the ``.moe_guide(...)`` section.
        demos: :func:`load_section_demos` of it, if already loaded (else read here when needed).
    """
    if section._similarity_state is not None:
        return SimilarityReward.from_state(section._similarity_state)
    if not section.uses_similarity:
        return None
    if section.similarity_model_path is not None:
        model = SimilarityModel.load(section.similarity_model_path)
        logger.info(
            "MoE-GUIDE: loaded similarity model %s from %s", type(model).__name__, section.similarity_model_path
        )
    else:
        demos = demos if demos is not None else load_section_demos(section)
        scored = scored_demos(section, demos)
        kept = load_demos(scored, gap=section.gap)
        settings = {"epochs": section.similarity_epochs, "lr": section.similarity_lr, "seed": section.similarity_seed}
        choice = resolved_model_size(section, scored, kept, settings) if section.auto_model_size else None
        sizes = {} if choice is None else {"num_experts": choice.num_experts, "bottleneck": choice.bottleneck}
        make = lambda obs_dim: make_similarity_model(section, obs_dim, **sizes)  # noqa: E731
        if choice is not None and choice.model is not None:
            model = choice.model  # the chosen candidate was fitted on exactly these states
        elif section.similarity_cache_dir is not None:
            model = cached_fit(section.similarity_cache_dir, kept, make, settings)
        else:
            model = fit_similarity_model(make(kept.obs_dim), kept, **settings)
        if choice is not None:
            model.fit_info["size_choice"] = choice.to_dict()  # the model's provenance, carried by checkpoints
    try:
        return SimilarityReward(model, build_mapping(section, model, demos), section.resolved_frame_offset())
    except ValueError as err:  # a loaded model of plain states under frame_stack
        raise ValueError(f"{type(section).__name__}.moe_guide(): {err}") from None


def scored_demos(section, demos: Demonstrations, *, check: bool = True) -> Demonstrations:
    """What the model is fitted on and scores, at full rate: ``demos``, or frame-stacked when the section stacks
    (``check=False`` for rollouts: see :func:`~rllib_moeguide.demos.stacking.stack_demos`)."""
    offset = section.resolved_frame_offset()
    return demos if offset is None else stack_demos(demos, offset, check=check)


def resolved_model_size(section, scored: Demonstrations, kept: Demonstrations, settings: dict):
    """The :class:`~rllib_moeguide.similarity.sizing.SizeChoice` for ``num_experts`` / ``bottleneck`` ``"auto"``:
    the smallest model within tolerance of the best loss on the held-out demonstration states (the ones the gap
    skipped; with gap 1 a seeded 20 %, the candidates then fitted on the other 80 % and the chosen size refitted on
    all). Each candidate is fitted with the run's fit settings, through the model cache when there is one."""
    from rllib_moeguide.calibration import split_held_out, with_observed_features
    from rllib_moeguide.similarity.sizing import choose_size

    train_states, held_out = split_held_out(scored, section.gap, seed=section.similarity_seed)
    held_out = with_observed_features(held_out, scored.unobserved)
    if section.gap > 1:
        train = kept
    else:
        train = Demonstrations(
            train_states,
            [len(train_states)],
            source=f"{scored.source} (80 % to size the model)",
            unobserved=scored.unobserved,
        )

    def fit(model: SimilarityModel) -> SimilarityModel:
        if section.similarity_cache_dir is not None:
            return cached_fit(section.similarity_cache_dir, train, lambda _: model, settings)
        return fit_similarity_model(model, train, **settings)

    logger.info(
        f"MoE-GUIDE: sizing the similarity model on {train.summary()} by the loss of {len(held_out)} held-out states "
        f"(num_experts {section.num_experts!r}, bottleneck {section.bottleneck!r}) ..."
    )
    choice = choose_size(
        lambda n, b: make_similarity_model(section, scored.obs_dim, num_experts=n, bottleneck=b),
        fit,
        held_out,
        num_experts=section.num_experts,
        bottleneck=section.bottleneck,
        width=scored.obs_dim,
    )
    if section.gap == 1:
        choice.model = None  # fitted on 80 %: the run's model is fitted on all of them
    logger.info(f"MoE-GUIDE: {choice.summary()}")
    return choice


def build_mapping(section, model: SimilarityModel, demos: Demonstrations | None = None) -> RewardMapping:
    """The mapping g; ``"auto"`` thresholds are suggested by the calibration rule for ``model``."""
    l_min, l_max = section.resolved_thresholds()
    if AUTO in (l_min, l_max):
        from rllib_moeguide.calibration import RandomPolicy, split_held_out, suggest_thresholds, with_observed_features
        from rllib_moeguide.demos import rollout

        demos = demos if demos is not None else load_section_demos(section)
        scored = scored_demos(section, demos)
        _, held_out = split_held_out(scored, section.gap, seed=section.similarity_seed)
        held_out = with_observed_features(held_out, model.unobserved_features)
        env_id = section._pretrain_base_env or section.env
        others = rollout(
            env_id,
            RandomPolicy(section.similarity_seed),
            episodes=section.calibration_episodes,
            seed=section.similarity_seed + 1,
        )
        random_states = scored_demos(section, others.demos, check=False).states  # short episodes: pairs clamp
        calibration = suggest_thresholds(
            model.loss(held_out),
            model.loss(random_states),
            min_quantile=section.auto_min_quantile,
            max_quantile=section.auto_max_quantile,
            steepness=section.steepness,
        )
        l_min = calibration.l_min if l_min == AUTO else l_min
        l_max = calibration.l_max if l_max == AUTO else l_max
        logger.info(
            f"MoE-GUIDE: auto thresholds l_min={l_min:.6g}, l_max={l_max:.6g} (held-out demo vs random-policy "
            "states of "
            f"{env_id}: ROC AUC {calibration.auc:.3f}; rewarded at steepness {section.steepness:g}: "
            f"{calibration.held_out_rewarded:.0%} of held-out demo states, {calibration.other_rewarded:.0%} of "
            "random-policy states)"
        )
        if (warning := calibration.warning()) is not None:
            logger.warning(f"MoE-GUIDE: warning: {warning}")
        if (
            pays := _band_pays(
                model,
                calibration,
                section.steepness,
                scored,
                held_out,
                random_states,
                env_id,
                demos.obs_dim,
                section.resolved_frame_offset() or 1,
            )
        ) is not None:
            logger.info(f"MoE-GUIDE: {pays}")
        if (
            aliasing := gap_aliasing(
                demos, section.gap, section.resolved_frame_offset(), velocities=_velocities(env_id)
            )
        ) is not None:
            logger.warning(f"MoE-GUIDE: warning: {aliasing}")
    try:
        return RewardMapping(l_min, l_max, section.steepness, section.scale, section.mapping)
    except ValueError as err:
        raise ValueError(f"{type(section).__name__}.moe_guide(): {err}") from None


def _velocities(env_id: str) -> slice | None:
    from rllib_moeguide.envs.reset import velocity_features

    return velocity_features(env_id)


def _band_pays(
    model,
    calibration,
    steepness: float,
    demos: Demonstrations,
    held_out,
    random_states,
    env_id: str,
    state_dim: int | None = None,
    frame_offset: int = 1,
) -> str | None:
    """What the calibrated band pays per state (mean R_sim / scale) for held-out demo states, random-policy states and
    the demonstrated poses held still (velocity features zeroed) and run backwards (negated); None where the env's
    velocity features are unknown.

    A band that pays a held pose as much as the demonstrations does not, by itself, ask for motion (seen on
    SparseHalfCheetah-v5, bench/RESULTS.md); one that pays the motion run backwards about as much
    (:data:`~rllib_moeguide.calibration.DIRECTION_BLIND_SHARE`) does not ask for its direction (HalfCheetah's
    ablations: one demonstration, velocities unobserved). The user reads it here, at the start, not after the run.
    """
    from rllib_moeguide.calibration import (
        BACKWARDS_PROBE,
        DIRECTION_BLIND_SHARE,
        HELD_POSE_EVIDENCE,
        STACKED_VELOCITIES_EVIDENCE,
        STILL_PROBE,
        observes_velocities,
        probe_states,
    )
    from rllib_moeguide.envs.reset import velocity_features

    velocities = velocity_features(env_id)  # the calibration rollout has made this env already
    stacked = state_dim is not None and demos.obs_dim == 2 * state_dim
    if velocities is None and not stacked:
        return None
    band = RewardMapping(calibration.l_min, calibration.l_max, steepness=steepness, scale=1.0)
    pay = lambda states: float(np.mean(band(model.loss(states))))  # noqa: E731
    probes = probe_states(demos.states, velocities, changes=slice(state_dim, 2 * state_dim) if stacked else None)
    held_out_pay = pay(held_out)
    still_pay, backwards_pay = pay(probes[STILL_PROBE]), pay(probes[BACKWARDS_PROBE])
    said = (
        f"the band pays per state (mean R_sim / scale): held-out demo {held_out_pay:.2f}, random-policy "
        f"{pay(random_states):.2f}, "
        f"demonstrated poses held still (velocities zeroed) {still_pay:.2f}, "
        f"run backwards (velocities negated) {backwards_pay:.2f}"
    )
    if stacked and held_out_pay > 0 and still_pay >= DIRECTION_BLIND_SHARE * held_out_pay:
        said += (
            f" -- a held pose earns {still_pay / held_out_pay:.0%} of what the demonstrations earn: the change over "
            f"{frame_offset} env step(s) is too small to tell it from the gait; try frame_offset={frame_offset + 1} "
            f"({HELD_POSE_EVIDENCE})"
        )
    elif still_pay >= held_out_pay:
        said += (
            " -- a held pose earns as much as the demonstrations: R_sim alone does not ask for motion here (novelty "
            "'recent', the default, stops one pose paying for long)"
        )
    if held_out_pay > 0 and backwards_pay >= DIRECTION_BLIND_SHARE * held_out_pay:
        said += (
            f" -- the motion run backwards earns {backwards_pay / held_out_pay:.0%} of what the demonstrations earn: "
            "R_sim does not tell the demonstrated direction (typical when the velocities are unobserved, the states "
            "few, or the loss carried by positions, as in a maze); the extrinsic reward has to (on HalfCheetah such "
            "bands lost the default's lead, bench/ablations)"
            + ("" if stacked else "; frame_stack=True scores each state with its change over frame_offset env steps")
        )
    if stacked and observes_velocities(velocities, demos.unobserved):
        said += (
            " -- the demonstrations observe the velocities, so stacking adds nothing they do not tell and loosens the "
            f"band ({STACKED_VELOCITIES_EVIDENCE}); frame_stack=False scores plain states"
        )
    return said


def make_similarity_model(section, obs_dim: int, **sizes) -> SimilarityModel:
    """An unfitted model of the section's kind (``similarity_model``, a registered name) for ``obs_dim`` features;
    ``sizes`` (``num_experts`` / ``bottleneck``) replace the section's, e.g. its ``"auto"`` resolved."""
    settings = {
        "num_experts": section.num_experts,
        "bottleneck": section.bottleneck,
        "hidden": tuple(section.hidden),
        "normalize": section.normalize_states,
        **sizes,
    }
    return SimilarityModel.named(section.similarity_model).from_settings(obs_dim, **settings)


def fit_similarity_model(
    model: SimilarityModel, demos: Demonstrations, *, epochs: int, lr: float, seed: int
) -> SimilarityModel:
    """Fit ``model`` on ``demos`` with progress lines (the fit is the one expensive step of setup)."""
    start = time.perf_counter()
    logger.info(f"MoE-GUIDE: fitting {type(model).__name__} on {demos.summary()} ({epochs} epochs) ...")
    model.fit(demos.states, epochs=epochs, lr=lr, seed=seed, unobserved_features=demos.unobserved or None)
    logger.info(
        f"MoE-GUIDE: fitted in {time.perf_counter() - start:.1f} s, final loss {model.fit_info['final_loss']:.6g}"
    )
    return model


# ---------------------------------------------------------------------- model cache
def cache_key(demos: Demonstrations, model: SimilarityModel, settings: dict) -> str:
    digest = hashlib.sha256()
    digest.update(demos.states.tobytes())
    digest.update(demos.episode_lengths.tobytes())
    digest.update(
        json.dumps(
            {"class": type(model).__name__, "hparams": model.hparams(), "fit": settings}, sort_keys=True
        ).encode()
    )
    if demos.unobserved:  # (absent otherwise: the keys of fully observed demonstrations stay what they were)
        digest.update(json.dumps({"unobserved_features": list(demos.unobserved)}).encode())
    return digest.hexdigest()[:24]


def cached_fit(
    cache_dir: str, demos: Demonstrations, make_model: Callable[[int], SimilarityModel], settings: dict
) -> SimilarityModel:
    """Load the model for this (demos, model, settings) from ``cache_dir``, fitting it once if absent.

    A cached file that can't be read back as the expected model (truncated, overwritten, of
    another class or width) is refitted and replaced, with a warning: a damaged cache never
    fails a run. Writes are atomic (:meth:`SimilarityModel.save`), under a file lock shared by
    the trials of one machine.
    """
    os.makedirs(cache_dir, exist_ok=True)
    model = make_model(demos.obs_dim)
    key = cache_key(demos, model, settings)
    path = os.path.join(cache_dir, f"{type(model).__name__}-{key}.pt")
    with open(path + ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        if os.path.isfile(path):
            try:
                cached = type(model).load(path)
                if cached.obs_dim != model.obs_dim:
                    raise ValueError(f"it holds a model of {cached.obs_dim} features, not {model.obs_dim}")
            except ValueError as err:
                logger.warning(
                    "MoE-GUIDE: the cached similarity model %s is damaged (%s); refitting and replacing it", path, err
                )
            else:
                logger.info(f"MoE-GUIDE: using cached similarity model {path}")
                return cached
        fit_similarity_model(model, demos, **settings)
        model.save(path)
        return model
