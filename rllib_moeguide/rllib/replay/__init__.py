"""Replay buffers that compute R_sim as transitions enter and apply beta_t when batches are drawn.

* :mod:`.guidance` -- the reward logic every guided buffer shares (:class:`GuidanceMixin`);
* :mod:`.flat` -- the fast path's flat numpy ring buffer (the default), with :mod:`.sum_tree`;
* :mod:`.episode` -- RLlib's episode buffers with the same logic (``fast_path(replay="episode")``).

Importing this package does not import Ray; :mod:`.episode` does.
"""

from rllib_moeguide.rllib.replay.flat import FlatReplayBuffer
from rllib_moeguide.rllib.replay.guidance import REWARD_COMPOSITIONS, GuidanceMixin
from rllib_moeguide.rllib.replay.sum_tree import SumTree

__all__ = ["FlatReplayBuffer", "GuidanceMixin", "REWARD_COMPOSITIONS", "SumTree"]
