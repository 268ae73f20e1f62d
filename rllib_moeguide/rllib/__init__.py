"""Everything that knows RLlib: the ``.moe_guide(...)`` section and the guided algorithms.

::

    from rllib_moeguide.rllib import MoEGuideConfig      # SAC (also: from rllib_moeguide import ...)
    from rllib_moeguide.rllib import MoEGuideDQNConfig   # DQN, discrete actions
    from rllib_moeguide.rllib import MoEGuidePPOConfig   # PPO, on-policy

* :mod:`.section` -- the section's fields, builder and one validation pass;
* :mod:`.pieces` -- the similarity reward, mapping and schedule built from a validated section;
* :mod:`.guided` -- what a guided algorithm adds to RLlib's (mixin shared by SAC and DQN);
* :mod:`.sac`, :mod:`.dqn`, :mod:`.ppo` -- the configs and algorithms, as RLlib's TQC extends SAC;
* :mod:`.callbacks` -- episode metrics of the sparse envs;
* :mod:`.replay` -- the guided replay buffers; :mod:`.fast` -- the fast training path;
* :mod:`.onpolicy` -- PPO's guidance (scored on the driver) and learner connector piece.

Importing this package does not import Ray; its names load RLlib on first use.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["MoEGuideConfig", "MoEGuide", "MoEGuideDQNConfig", "MoEGuideDQN", "MoEGuidePPOConfig", "MoEGuidePPO"]

_LAZY = {
    "MoEGuideConfig": "rllib_moeguide.rllib.sac",
    "MoEGuide": "rllib_moeguide.rllib.sac",
    "MoEGuideDQNConfig": "rllib_moeguide.rllib.dqn",
    "MoEGuideDQN": "rllib_moeguide.rllib.dqn",
    "MoEGuidePPOConfig": "rllib_moeguide.rllib.ppo",
    "MoEGuidePPO": "rllib_moeguide.rllib.ppo",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'rllib_moeguide.rllib' has no attribute {name!r}")
