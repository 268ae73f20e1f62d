"""The Tune trainable of a sweep: a ``MoEGuide`` built from an expanded trial spec."""

from __future__ import annotations

from typing import Any

from rllib_moeguide.algorithm import MoEGuide
from rllib_moeguide.sweep import build_config

__all__ = ["MoEGuideTrial"]


def _trial_config(config: Any):
    if isinstance(config, dict) and "trial" in config:
        return build_config(config["trial"])
    return config


def _limit_torch_threads(config) -> None:
    """Use as many torch threads as the trial has CPUs (at least one).

    Ray does not set ``OMP_NUM_THREADS`` for Tune trials, so torch starts one intra-op thread
    per core in every trial; several trials on a small machine then oversubscribe it (and
    torch's idle threads spin), which slows every trial down. The trial's own CPU request --
    its main-process bundle, where the local Learner runs -- is the fair share.
    """
    import math

    import torch

    cpus = MoEGuide.default_resource_request(config).bundles[0].get("CPU", 1)
    threads = max(1, math.floor(cpus))
    if torch.get_num_threads() != threads:
        torch.set_num_threads(threads)


class MoEGuideTrial(MoEGuide):
    """A ``MoEGuide`` whose Tune config is ``{"trial": <expanded sweep trial>}``."""

    def __init__(self, config=None, *args, **kwargs):
        config = _trial_config(config)
        _limit_torch_threads(config)
        super().__init__(config, *args, **kwargs)

    @classmethod
    def default_resource_request(cls, config):
        return super().default_resource_request(_trial_config(config))
