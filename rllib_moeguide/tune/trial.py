"""The Tune trainables of a sweep: a ``MoEGuide`` (SAC) or ``MoEGuidePPO`` built from an expanded trial spec.

Tune's param space for a sweep is ``{"trial": <expanded trial>, "model_cache": <dir>}``
(see :mod:`rllib_moeguide.tune.cli`); the trial is built into a ``MoEGuideConfig`` once per
process (:func:`~rllib_moeguide.tune.sweep.validated_config`), and fitted similarity models
are shared through the ``model_cache`` directory.
"""

from __future__ import annotations

import json
import math
from typing import Any

from rllib_moeguide.rllib.ppo import MoEGuidePPO
from rllib_moeguide.rllib.quiet import quiet_libraries, quiet_requested
from rllib_moeguide.rllib.sac import MoEGuide
from rllib_moeguide.tune.prepare import PREPARED, apply_payload, fetch
from rllib_moeguide.tune.sweep import build_config, main_bundle_cpus, validated_config

__all__ = ["MoEGuideTrial", "MoEGuidePPOTrial", "trainable_for"]

#: Param-space key of the fitted-model cache directory (outside the trial spec, so the
#: spec stays what the sweep file says and its validated build is reused).
MODEL_CACHE = "model_cache"


def trial_config(config: Any):
    """The ``MoEGuideConfig`` of Tune's ``config`` (``{"trial": ...}``); any other config passes through.

    A trial the driver prepared (``trial["prepared"]``, :mod:`rllib_moeguide.tune.prepare`) gets
    its similarity model and demonstrations from the cluster's key-value store and reads no
    demonstration file, saved model or model cache: it may run on a node that has none of them.
    Sweeps started before that (no key) build as they always did.
    """
    if not (isinstance(config, dict) and "trial" in config):
        return config
    trial = config["trial"]
    key = trial.get(PREPARED)
    if key is None:
        built = validated_config(trial)
        if config.get(MODEL_CACHE) and built.similarity_cache_dir is None:
            built.moe_guide(similarity_cache_dir=config[MODEL_CACHE])
        return built
    memo = (key, json.dumps(trial["sections"], sort_keys=True, default=repr))
    if memo not in _PREPARED_CONFIGS:
        built = build_config(trial)
        apply_payload(built, fetch(key))
        built.validate()
        _PREPARED_CONFIGS[memo] = built
    return _PREPARED_CONFIGS[memo].copy(copy_frozen=False)


#: Per process: each prepared trial's built, validated config (its resource request and the trial share it).
_PREPARED_CONFIGS: dict[tuple[str, str], Any] = {}


def _limit_torch_threads(config) -> None:
    """Use as many torch threads as the trial has CPUs (at least one).

    Ray does not set ``OMP_NUM_THREADS`` for Tune trials, so torch starts one intra-op thread
    per core in every trial; several trials on a small machine then oversubscribe it (and
    torch's idle threads spin), which slows every trial down. The trial's own CPU request --
    its main-process bundle, where the local Learner runs -- is the fair share.
    """
    import torch

    threads = max(1, math.floor(main_bundle_cpus(config)))
    if torch.get_num_threads() != threads:
        torch.set_num_threads(threads)


class _SweepTrial:
    """What both trainables add to their algorithm: the Tune config ``{"trial": ..., "model_cache": ...}`` built
    into the algorithm's config (:func:`trial_config`), quiet libraries unless the sweep asked for ``--verbose``,
    and torch threads limited to the trial's CPUs. Mixed in before the algorithm class."""

    def __init__(self, config=None, *args, **kwargs):
        if quiet_requested():  # the sweep was started without --verbose
            quiet_libraries()
        config = trial_config(config)
        _limit_torch_threads(config)
        super().__init__(config, *args, **kwargs)

    @classmethod
    def default_resource_request(cls, config):
        return super().default_resource_request(trial_config(config))


class MoEGuideTrial(_SweepTrial, MoEGuide):
    """A ``MoEGuide`` whose Tune config is ``{"trial": <expanded sweep trial>, "model_cache": <dir>}``."""


class MoEGuidePPOTrial(_SweepTrial, MoEGuidePPO):
    """A ``MoEGuidePPO`` whose Tune config is ``{"trial": <expanded sweep trial of an algorithm: ppo file>, ...}``."""


def trainable_for(algorithm: str):
    """The Tune trainable of a sweep file's ``algorithm:`` (``sac`` or ``ppo``)."""
    return {"sac": MoEGuideTrial, "ppo": MoEGuidePPOTrial}[algorithm]
