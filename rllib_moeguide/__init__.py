"""MoE-GUIDE for Ray RLlib: guide SAC's exploration with state-only, gappy, incomplete demonstrations.

The layout shows the architecture; arrows point down, and nothing below ``rllib/``
imports Ray::

    tune/, tools/        sweeps (Ray Tune), command-line tools
    rllib/               everything that knows RLlib: .moe_guide(...), MoEGuide(SAC), buffers, fast path
    similarity/ rewards demos/ envs/ intrinsic/ calibration    the method itself (torch, numpy, Gymnasium)

The pure pieces import without Ray::

    from rllib_moeguide.similarity import MixtureOfAutoencoders
    from rllib_moeguide.rewards import RewardMapping, BetaSchedule
    from rllib_moeguide.demos import load_demos

The RLlib algorithm (imports Ray on first use)::

    from rllib_moeguide import MoEGuideConfig

Importing the package registers its Gymnasium envs (``rllib_moeguide/SparseAnt-v5``, ...,
``rllib_moeguide/GridWorld-v0``), as ``ale_py`` and ``minigrid`` do, without importing Ray.
"""

from __future__ import annotations

from typing import Any

from rllib_moeguide import _compat
from rllib_moeguide.demos import Demonstrations, load_demos
from rllib_moeguide.envs import register_envs  # importing envs registers them with Gymnasium
from rllib_moeguide.rewards import BetaSchedule, RewardMapping

__version__ = "0.1.0"

__all__ = [
    "MoEGuideConfig",
    "MoEGuide",
    "MoEGuideDQNConfig",
    "MoEGuideDQN",
    "MoEGuidePPOConfig",
    "MoEGuidePPO",
    "load_demos",
    "Demonstrations",
    "RewardMapping",
    "BetaSchedule",
    "register_envs",
    "__version__",
]

_compat.install()  # the first layout's module names (old checkpoints, `python -m rllib_moeguide.calibrate`)

_LAZY = ("MoEGuideConfig", "MoEGuide", "MoEGuideDQNConfig", "MoEGuideDQN", "MoEGuidePPOConfig", "MoEGuidePPO")


def __getattr__(name: str) -> Any:
    # RLlib takes seconds to import: only pay for it when the algorithm is used.
    if name in _LAZY:
        import rllib_moeguide.rllib

        return getattr(rllib_moeguide.rllib, name)
    raise AttributeError(f"module 'rllib_moeguide' has no attribute {name!r}")
