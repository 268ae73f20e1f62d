"""MoE-GUIDE for Ray RLlib: guide SAC's exploration with state-only, gappy, incomplete demonstrations.

The pure pieces import without Ray::

    from rllib_moeguide.similarity import MixtureOfAutoencoders
    from rllib_moeguide.rewards import RewardMapping, BetaSchedule
    from rllib_moeguide.demos import load_demos

The RLlib algorithm (imports Ray on first use)::

    from rllib_moeguide import MoEGuideConfig
"""

from __future__ import annotations

from typing import Any

from rllib_moeguide.demos import Demonstrations, load_demos
from rllib_moeguide.rewards import BetaSchedule, RewardMapping

__version__ = "0.1.0"

__all__ = ["MoEGuideConfig", "MoEGuide", "load_demos", "Demonstrations", "RewardMapping", "BetaSchedule", "__version__"]

_LAZY = {"MoEGuideConfig": "rllib_moeguide.algorithm", "MoEGuide": "rllib_moeguide.algorithm"}


def __getattr__(name: str) -> Any:
    # RLlib takes seconds to import: only pay for it when the algorithm is used.
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'rllib_moeguide' has no attribute {name!r}")
