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


class MoEGuideTrial(MoEGuide):
    """A ``MoEGuide`` whose Tune config is ``{"trial": <expanded sweep trial>}``."""

    def __init__(self, config=None, *args, **kwargs):
        super().__init__(_trial_config(config), *args, **kwargs)

    @classmethod
    def default_resource_request(cls, config):
        return super().default_resource_request(_trial_config(config))
